"""The AscTec Hummingbird LLP's serial protocol: packet layouts, framing and CRC, units and
axes, the motor stick gesture (docs/asctec-protocol.md)."""
