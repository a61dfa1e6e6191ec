"""The Hummingbird bridge: a real AscTec Hummingbird's LLP serial link (`llp_link`, polled on
`schedule`, estimated by `estimator`) as a `VehicleBackend` running the paper's outer loops
(`backend`), behind the same PX4-compatible MAVLink endpoint as the simulated vehicle
(`server`; docs/bridge.md). A vehicle, so on the vehicle side: it imports nothing of the
ground station."""
