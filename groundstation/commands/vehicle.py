"""The subcommands that run a vehicle, for `groundstation.cli`: `groundstation sim`
(`groundstation.commands.sim`) and `groundstation bridge` (`groundstation.commands.bridge`).
They are the only subcommands that load the simulator, when they run.
"""

from __future__ import annotations

import argparse

from groundstation.commands.bridge import add_bridge_parser
from groundstation.commands.sim import add_sim_parser

__all__ = ["add_vehicle_parsers"]


def add_vehicle_parsers(sub: argparse._SubParsersAction) -> None:
    """The `sim` and `bridge` subcommands."""
    add_sim_parser(sub)
    add_bridge_parser(sub)
