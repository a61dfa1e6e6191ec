"""The PX4-compatible MAVLink side of a vehicle, for any backend: the endpoint and what it
routes to (commands, offboard setpoints, parameters, missions, lockstep), the commander
with its arm state, modes, failsafe watchers and their actions, and the navigator, the
telemetry it streams and when, the seam to the vehicle (`vehicle_backend`), and the host
that runs it (docs/px4-compat.md)."""
