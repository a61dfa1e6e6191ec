"""The mission that both the runner's and the fly command's tests fly: three laps of a
circle, with a tracking check."""

LONG = """
name = "long"
[[segment]]
type = "circle"
radius = 3
speed = 0.6
laps = 3
[segment.checks]
tracking_error = 0.5
"""
