"""The flight core that `groundstation fly` (the mission runner) and the operator's console
share: the trajectory player, the time driver, the offboard entry, the geofence, and what a
flight's result holds. The setpoint streamer (`groundstation.streamer`) and the flight log
(`groundstation.logs`) are the other two parts; a session (`groundstation.session`) owns one
streamer for all its flights."""
