"""The operator's console without its screen: the operator behind `OperatorApi`, its
process host, and what the screen reads (message log, track)."""
