"""The onboard control loops of the paper's eq. 15 (rate, attitude, speed, position) and the
altitude sliding mode, wired together at 1 kHz by `cascade`."""
