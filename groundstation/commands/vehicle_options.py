"""What the two subcommands that run a vehicle, `groundstation sim` and `groundstation
bridge`, share on their command lines: the home position, the vehicle's MAVLink identity
and links, the LLP firmware's axes and gesture; and how both stop on Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
from collections.abc import Callable

from groundstation.commands.args import add_link_options

__all__ = ["firmware_options", "home_argument", "mavlink_options", "until_signal"]


def home_argument(text: str) -> tuple[float, float, float]:
    """--home LAT,LON,ALT: degrees and metres, within range."""
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected LAT,LON,ALT in degrees and metres, e.g. 31.0252,121.4337,5, not {text!r}"
        ) from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180 and -500 <= alt <= 9000):
        raise argparse.ArgumentTypeError(f"home {text!r} is out of range")
    return lat, lon, alt


GCS_SYSID_HELP = (
    "obey only the ground station with this MAVLink system id (255: this ground station's, "
    "QGroundControl's and MAVProxy's): what others send that would change anything is "
    "ignored and counted (default: any). A system id is no authentication: sign too"
)


def _system_id(text: str, highest: int) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"system id must be a whole number, not {text!r}"
        ) from None
    if not 1 <= n <= highest:
        raise argparse.ArgumentTypeError(f"system id {n} is out of range 1-{highest}")
    return n


def sysid_argument(text: str) -> int:
    """A vehicle's MAVLink system id, 1-254."""
    return _system_id(text, 254)


def gcs_sysid_argument(text: str) -> int:
    """A ground station's MAVLink system id, 1-255 (255 is the ground stations' usual)."""
    return _system_id(text, 255)


def mavlink_options(parser: argparse.ArgumentParser) -> None:
    """--sysid and --gcs-sysid, then the options of every MAVLink link (`add_link_options`)."""
    parser.add_argument("--sysid", type=sysid_argument, default=1, help="MAVLink system id (1-254)")
    parser.add_argument("--gcs-sysid", type=gcs_sysid_argument, metavar="N", help=GCS_SYSID_HELP)
    add_link_options(parser)


def firmware_options(
    group: argparse._ActionsContainer, prefix: str, default: str | None = "the default"
) -> None:
    """What differs between LLP firmwares: the axes and the motor gesture (`default`
    None: no default, the props-off check's file decides)."""
    group.add_argument(
        f"{prefix}axes",
        choices=("ned", "ccny"),
        default="ned" if default else None,
        help="the LLP firmware's axes: ned (2012 on) or ccny (older)"
        + ("" if default else "; default: the check file's, else ned"),
    )
    group.add_argument(
        f"{prefix}gesture",
        choices=("sdk", "toggle-negative", "toggle-positive"),
        default="sdk" if default else None,
        help="the motor start/stop stick gesture's yaw sign"
        + ("" if default else "; default: the check file's, else sdk"),
    )


def until_signal(stop: Callable[[], None]) -> None:
    """Ctrl-C and SIGTERM call `stop()`."""
    signal.signal(signal.SIGINT, lambda *a: stop())
    signal.signal(signal.SIGTERM, lambda *a: stop())
