"""The flight core that `groundstation fly` (the mission runner) and the operator's console
share: the session (`session`: the link, the clock and the one setpoint streamer of all its
flights), the streamer, the trajectory player, the time driver, the offboard entry, the
geofence, the flight log and what a flight's result holds."""
