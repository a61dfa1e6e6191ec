"""What both sides of the link share, and nothing else: the wire formats (MAVLink with PX4's
conventions, links, tlogs, the parameter codec; the AscTec LLP serial protocol), the frame
conversions, the parameter schema and the motion profiles.

The vehicle side (`sim`: the simulated Hummingbird, its PX4-compatible endpoint, the LLP
emulator and the Hummingbird bridge) and the operator's side (`groundstation`) both import
from here; `common` imports neither, nor numba: a ground station flying a real vehicle loads
this layer and no simulator (`tests/test_import_hygiene.py` holds every package to its
rules, `docs/architecture.md` draws them).
"""
