"""The `groundstation` command line: one entry point, a subcommand per job.

`build_parser()` builds the parser; `main(argv)` parses, dispatches to one function per
subcommand and returns the exit status; `entrypoint()` is the console script. Every error a
user can cause ends in one line on stderr and a non-zero status, never a traceback.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from collections.abc import Sequence
from importlib.metadata import version
from pathlib import Path

EXIT_OK, EXIT_CHECK_FAILED, EXIT_BAD_INPUT, EXIT_LINK = 0, 1, 2, 3


class UsageError(Exception):
    """Bad input from the user: one line, exit status 2."""


def _home(text: str) -> tuple[float, float, float]:
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected LAT,LON,ALT in degrees and metres, e.g. 31.0252,121.4337,5, "
            f"not {text!r}") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180 and -500 <= alt <= 9000):
        raise argparse.ArgumentTypeError(f"home {text!r} is out of range")
    return lat, lon, alt


def _speed(text: str) -> float:
    from sim.clock import parse_speed
    try:
        return parse_speed(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _sysid(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"system id must be a whole number, not {text!r}") \
            from None
    if not 1 <= n <= 254:
        raise argparse.ArgumentTypeError(f"system id {n} is out of range 1-254")
    return n


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand that exists."""
    parser = argparse.ArgumentParser(
        prog="groundstation",
        description="Ground station, Hummingbird bridge and simulator for the AscTec "
                    "Hummingbird (Dong et al., 'Modeling and Control of a Quadrotor UAV "
                    "with Aerodynamic Concepts').")
    parser.add_argument("--version", action="version",
                        version=f"%(prog)s {version('hummingbird-gcs')}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    sim = sub.add_parser(
        "sim", help="a simulated Hummingbird on MAVLink, as a PX4 vehicle",
        description="A simulated AscTec Hummingbird (the paper's full model and its onboard "
                    "loops at 1 kHz) behind a PX4-compatible MAVLink endpoint, for this "
                    "ground station, MAVSDK, MAVProxy or QGroundControl. By default it sends "
                    "to udpout:127.0.0.1:14540 (offboard APIs) and udpout:127.0.0.1:14550 "
                    "(ground stations), like PX4 SITL.")
    sim.add_argument("--mavlink", metavar="URL", action="append",
                     help="udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT "
                          "or DEVICE:BAUD; repeat for several (default: PX4 SITL's two)")
    sim.add_argument("--speed", type=_speed, default=1.0, metavar="1|N|max",
                     help="real time (1), N times real time, or max: lockstep with a ground "
                          "station in fast mode (time stands still until it is granted)")
    sim.add_argument("--params", type=Path, metavar="FILE", help="parameter file (TOML)")
    sim.add_argument("--seed", type=int, default=0, help="seed of every random stream")
    sim.add_argument("--sysid", type=_sysid, default=1, help="MAVLink system id (1-254)")
    sim.add_argument("--home", type=_home, metavar="LAT,LON,ALT",
                     help="where the local origin is (default: Shanghai, the paper's)")
    sim.add_argument("--model", choices=("full", "reduced"), default="full",
                     help="the full model, or the identified one (eqs. 12 and 14)")
    sim.add_argument("--tlog", type=Path, metavar="FILE",
                     help="log every message sent and received (tlog)")
    sim.add_argument("-v", "--verbose", action="store_true", help="log what the vehicle does")
    sim.set_defaults(run=run_sim)
    return parser


def run_sim(args: argparse.Namespace) -> int:
    """`groundstation sim`: serve a simulated vehicle until Ctrl-C or SIGTERM."""
    from sim.mavlink.links import LinkError
    from sim.mavlink.server import DEFAULT_LINKS, SHANGHAI, ServerConfig, VehicleServer
    from sim.param_schema import ParamError
    from sim.params import SimParams

    try:
        params = SimParams.load(args.params) if args.params else SimParams()
    except ParamError as exc:
        raise UsageError(str(exc)) from None
    config = ServerConfig(links=args.mavlink or list(DEFAULT_LINKS), speed=args.speed,
                          sysid=args.sysid, seed=args.seed, home=args.home or SHANGHAI,
                          params=params, model=args.model, tlog=args.tlog)
    try:
        server = VehicleServer(config)
    except LinkError as exc:
        print(f"groundstation sim: {exc}", file=sys.stderr)
        return EXIT_LINK

    def _stop(signum: int, frame: object) -> None:
        server.stop()

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    pace = "lockstep (--speed max)" if config.lockstep else f"{config.speed:g}x real time"
    print(f"Hummingbird sim, system {config.sysid}, {config.model} model, {pace}, on "
          + ", ".join(config.links), flush=True)
    server.run()
    print("stopped", flush=True)
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with `argv` (default: sys.argv[1:]); returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_OK
    logging.basicConfig(level=logging.INFO if getattr(args, "verbose", False) else logging.WARNING,
                        format="%(asctime)s %(name)s: %(message)s", stream=sys.stderr)
    try:
        return args.run(args)
    except UsageError as exc:
        print(f"groundstation {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def entrypoint() -> None:
    """Console-script entry point."""
    sys.exit(main())
