"""The Hummingbird bridge: a real AscTec Hummingbird's LLP serial link behind the same
PX4-compatible MAVLink endpoint as the simulated vehicle."""
