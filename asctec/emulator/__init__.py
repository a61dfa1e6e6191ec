"""The emulated AscTec LLP: the simulated Hummingbird behind the stock low-level processor's
serial protocol (`llp`, its settings `config`, the packets it reports `reports`), on a
pseudo-terminal or a TCP port paced at the baud rate (`serial_server`); the codec is
`asctec`."""
