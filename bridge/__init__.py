"""The Hummingbird bridge: a real AscTec Hummingbird's LLP serial link (`llp_link`, polled on
`schedule`, estimated by `estimator`) as a `VehicleBackend` (`backend`) that runs the
paper's outer loops (`outer_loops`) when it has the vehicle (`ownership`), behind the same
PX4-compatible MAVLink endpoint as the simulated vehicle (`server`; docs/bridge.md); and
the props-off check a vehicle must pass before it flies (`props_off_check`, writing
`check_file`). A vehicle, so on the vehicle side: it imports nothing of the ground station.
"""
