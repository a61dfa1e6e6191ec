"""The `groundstation` command line: one entry point, a subcommand per job; with none, the
terminal UI (`groundstation [--connect URL]`).

`build_parser()` builds the parser; `main(argv)` parses, dispatches to one function per
subcommand and returns the exit status; `entrypoint()` is the console script. Every error a
user can cause ends in one line on stderr and a non-zero status, never a traceback.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import sys
from collections.abc import Sequence
from importlib.metadata import version
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn, cast

if TYPE_CHECKING:
    from collections.abc import Callable

    from common.mavlink.impair import Impairment
    from groundstation.flight.result import FlightResult
    from groundstation.flight.session import Session
    from groundstation.mission.runner import MissionRunner, Progress
    from groundstation.mission.schema import Mission
    from sim.server import ServerConfig
    from sim.vehicle import Model

EXIT_OK, EXIT_CHECK_FAILED, EXIT_BAD_INPUT, EXIT_LINK = 0, 1, 2, 3
MIN_SPEED, MAX_SPEED = 0.01, 1000.0
"""A paced speed factor's bounds (beyond them the clocks' arithmetic overflows; faster than
1000x is `max`, lockstep)."""
MAX_SEED = 2**31 - 1


class UsageError(Exception):
    """Bad input from the user: one line, exit status 2."""


def parse_speed(text: str) -> float:
    """'1', '10', '0.5' or 'max' (as fast as possible, returned as inf) -> speed factor."""
    if text.strip().lower() == "max":
        return math.inf
    try:
        speed = float(text)
    except ValueError:
        raise ValueError(f"speed must be a number or 'max', not {text!r}") from None
    if not MIN_SPEED <= speed <= MAX_SPEED:  # (NaN is neither)
        raise ValueError(
            f"speed must be from {MIN_SPEED:g} to {MAX_SPEED:g} times real time, or 'max', "
            f"not {text!r}"
        )
    return speed


def seed_argument(text: str) -> int:
    """--seed: an integer the random streams take (0 to 2^31 - 1, as a mission's seed)."""
    try:
        seed = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed must be an integer, not {text!r}") from None
    if not 0 <= seed <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"seed must be from 0 to {MAX_SEED}, not {seed}")
    return seed


def tlog_argument(text: str) -> Path:
    """--tlog FILE: a file that can be written, checked now (the log opens only once the
    vehicle's link is up, and a bad path would end the run then)."""
    path = Path(text)
    try:
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{text}: is a directory")
        ancestor = path.parent
        while not ancestor.exists():
            ancestor = ancestor.parent
        if not ancestor.is_dir():
            raise argparse.ArgumentTypeError(f"{text}: {ancestor} is not a directory")
    except OSError as exc:  # (a directory it may not enter)
        raise argparse.ArgumentTypeError(f"{text}: {exc.strerror or exc}") from None
    if not os.access(path if path.exists() else ancestor, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text}: permission denied")
    return path


def speed_argument(text: str) -> float:
    try:
        return parse_speed(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def key_argument(text: str) -> bytes:
    """A signing key file that reads (`common.mavlink.signing`); a bad one is a usage error."""
    from common.mavlink.signing import SigningKeyError, read_key

    try:
        return read_key(text)
    except SigningKeyError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def impair_argument(text: str) -> Impairment:
    """An impairment spec that parses (`common.mavlink.impair`); a bad one is a usage error."""
    from common.mavlink.impair import ImpairmentError, parse_impairment

    try:
        return parse_impairment(text)
    except ImpairmentError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_link_options(parser: argparse._ActionsContainer) -> None:
    """--signing-key and --impair, the same on every command that opens a MAVLink link."""
    parser.add_argument(
        "--signing-key",
        type=key_argument,
        metavar="FILE",
        help="sign every message with this key and accept only messages signed with it "
        "(MAVLink 2 signing; make one with `groundstation keygen FILE`)",
    )
    parser.add_argument(
        "--impair",
        type=impair_argument,
        metavar="SPEC",
        help="a bad radio on purpose, on what this end sends (and on what the in-process "
        "vehicle sends): loss=10%%,delay=50ms,jitter=20ms,duplicate=1%%,reorder=1%%,"
        "cut=30s+2s,seed=N; add ',both' to impair what this end receives instead of the "
        "in-process vehicle's end, or a real vehicle's downlink (udpout and serial links)",
    )


def link_argument(text: str) -> str:
    """A connection string that parses (a bad one is a usage error, before anything opens)."""
    from common.mavlink.links import LinkError, parse_link

    try:
        parse_link(text)
    except LinkError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def link_failure_status(exc: Exception) -> int:
    """The exit status for a link that did not open: bad input if the fault is in what was
    asked for (`LinkError.usage`), else a link failure."""
    return EXIT_BAD_INPUT if getattr(exc, "usage", False) else EXIT_LINK


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (the usage is a --help away)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand that exists."""
    from groundstation.commands.analysis import add_analysis_parsers
    from groundstation.commands.sweep import add_sweep_parser
    from groundstation.commands.vehicle import add_vehicle_parsers

    parser = _Parser(
        prog="groundstation",
        description="Ground station, Hummingbird bridge and simulator for the AscTec "
        "Hummingbird (Dong et al., 'Modeling and Control of a Quadrotor UAV "
        "with Aerodynamic Concepts').",
    )
    parser.add_argument(
        "--version", action="version", version=f"%(prog)s {version('hummingbird-gcs')}"
    )
    ui = parser.add_argument_group(
        "terminal UI",
        "with no COMMAND, the operator's console opens: on the simulated "
        "vehicle in this process, or on --connect URL",
    )
    ui.add_argument(
        "--connect",
        type=link_argument,
        metavar="URL",
        help="the vehicle: udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT, "
        "DEVICE:BAUD (default: the simulated vehicle, in process)",
    )
    ui.add_argument(
        "--speed",
        type=speed_argument,
        default=1.0,
        metavar="1|N|max",
        help="the simulated vehicle's pace: real time, N times, or max (lockstep)",
    )
    ui.add_argument(
        "--log-dir",
        type=Path,
        default=Path("logs"),
        metavar="DIR",
        help="where flight logs go (default: ./logs)",
    )
    ui.add_argument(
        "--missions",
        type=Path,
        default=Path("missions"),
        metavar="DIR",
        help="the mission files offered (default: ./missions)",
    )
    ui.add_argument("--seed", type=seed_argument, default=0, help="the simulated vehicle's seed")
    add_link_options(ui)
    ui.add_argument(
        "--model", choices=("full", "reduced"), default="full", help="the simulated vehicle's model"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    add_vehicle_parsers(sub)
    add_analysis_parsers(sub)
    add_sweep_parser(sub)

    fly = sub.add_parser(
        "fly",
        help="fly a mission file and check it",
        description="Fly a mission (missions/*.toml): pre-flight checks, arm, take off, the "
        "segments in offboard with setpoints at 50 Hz, land, and the mission's "
        "checks. With no --connect, on the simulated vehicle in this process. "
        "Ctrl-C aborts (hold, then land). Exit status: 0 every check passed, "
        "1 a check failed or the flight was aborted, 2 bad input, 3 link or "
        "vehicle failure.",
    )
    fly.add_argument("mission", type=Path, help="mission file (TOML)")
    fly.add_argument(
        "--connect",
        type=link_argument,
        metavar="URL",
        help="the vehicle: udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT, "
        "DEVICE:BAUD (default: the simulated vehicle, in process)",
    )
    fly.add_argument(
        "--speed",
        type=speed_argument,
        default=1.0,
        metavar="1|N|max",
        help="real time, N times real time, or max (lockstep with the simulated "
        "vehicle: a 140 s mission in seconds)",
    )
    fly.add_argument(
        "--log-dir",
        type=Path,
        default=Path("logs"),
        metavar="DIR",
        help="where flight logs go (default: ./logs)",
    )
    fly.add_argument(
        "--seed", type=seed_argument, help="the simulated vehicle's seed (default: the mission's)"
    )
    fly.add_argument(
        "--model",
        choices=("full", "reduced"),
        help="the simulated vehicle's model (default: the mission's)",
    )
    add_link_options(fly)
    fly.add_argument("-v", "--verbose", action="store_true", help="log what happens")
    fly.set_defaults(run=run_fly)

    check = sub.add_parser(
        "check",
        help="validate mission files without flying",
        description="Validate mission files: every error names the file, "
        "the line and the key. Exit status 2 if one is bad.",
    )
    check.add_argument("missions", type=Path, nargs="+", metavar="MISSION")
    check.set_defaults(run=run_check)

    keygen = sub.add_parser(
        "keygen",
        help="make a MAVLink signing key",
        description="Write a new MAVLink 2 signing key (32 random bytes, as hex) to FILE, "
        "readable by its owner only; never over an existing file. Give the same file to "
        "the vehicle (sim, bridge) and the ground station (fly, tune, the UI) with "
        "--signing-key.",
    )
    keygen.add_argument("file", type=Path, metavar="FILE")
    keygen.set_defaults(run=run_keygen)
    return parser


def run_keygen(args: argparse.Namespace) -> int:
    """`groundstation keygen`: a new signing key file."""
    from common.mavlink.signing import SigningKeyError, write_key

    try:
        write_key(args.file)
    except SigningKeyError as exc:
        raise UsageError(str(exc)) from None
    print(f"signing key written to {args.file}; keep it secret, copy it to the vehicle")
    return EXIT_OK


def run_check(args: argparse.Namespace) -> int:
    """`groundstation check`: validate mission files."""
    from groundstation.mission.schema import MissionError, load_mission

    status = EXIT_OK
    for path in args.missions:
        try:
            m = load_mission(path)
        except MissionError as exc:
            print(exc, file=sys.stderr)
            status = EXIT_BAD_INPUT
            continue
        checks = sum(len(s.checks.limits()) for s in m.segments)
        print(
            f"{path}: ok: {m.name}, {len(m.segments)} segments, {m.duration:.1f} s, {checks} checks"
        )
    return status


def run_fly(args: argparse.Namespace) -> int:
    """`groundstation fly`: fly one mission; the exit status says how it went."""
    from groundstation.mission.schema import MissionError, load_mission

    try:
        mission = load_mission(args.mission)
    except MissionError as exc:
        raise UsageError(str(exc)) from None
    text = Path(args.mission).read_text(encoding="utf-8")
    return fly_mission(args, mission, text, str(args.mission))[0]


def fly_mission(
    args: argparse.Namespace,
    mission: Mission,
    mission_text: str,
    mission_file: str,
    make_runner: Callable[[Mission, Session, Progress], MissionRunner] | None = None,
) -> tuple[int, FlightResult | None]:
    """Fly `mission` as `fly` does (log, session, runner, Ctrl-C, summary); `make_runner`
    gives another runner (`tune`'s). Returns the exit status and the result (None when the
    vehicle could not be reached)."""
    from groundstation.commands.fly_progress import ProgressPrinter, summary_table
    from groundstation.flight.flight_log import FlightLog
    from groundstation.flight.result import Outcome
    from groundstation.flight.session import open_session
    from groundstation.link.vehicle_link import LinkError, LinkLost
    from groundstation.mission.runner import MissionRunner

    try:
        log = FlightLog(args.log_dir, mission.name)
    except OSError as exc:
        raise UsageError(f"--log-dir {args.log_dir}: {exc.strerror or exc}") from None
    seed = mission.vehicle.seed if args.seed is None else args.seed
    model = getattr(args, "model", None) or mission.vehicle.model
    log.update(
        mission=mission.name,
        mission_file=mission_file,
        mission_text=mission_text,
        vehicle=args.connect or "in-process simulated vehicle",
        speed=None if args.speed == float("inf") else args.speed,
        seed=seed,
        model=model,
    )
    printer = ProgressPrinter()
    print(
        f"mission {mission.name}: {len(mission.segments)} segments, {mission.duration:.1f} s"
        f"; log {log.dir}",
        flush=True,
    )
    sim = _embedded_vehicle(mission, seed, model) if args.connect is None else None
    try:
        session = open_session(
            args.connect,
            args.speed,
            sim=sim,
            tlog=log.tlog,
            setpoint_rate=mission.link.setpoint_rate,
            signing_key=args.signing_key,
            impairment=args.impair,
        )
    except (LinkError, LinkLost) as exc:
        log.finish(status="failed", reason=str(exc))
        print(f"groundstation {args.command}: {exc}", file=sys.stderr)
        return link_failure_status(exc), None
    log.update(parameters=session.params.get_all())
    runner = (make_runner or MissionRunner)(mission, session, printer)
    previous = signal.signal(signal.SIGINT, lambda *a: runner.abort())
    try:
        result = runner.run()
    finally:
        signal.signal(signal.SIGINT, previous)
        session.close()
        printer.close()
    print(summary_table(result))
    status = (
        EXIT_OK
        if result.passed
        else (EXIT_LINK if result.outcome == Outcome.FAILED else EXIT_CHECK_FAILED)
    )
    log.close_with(result, exit_status=status)
    return status, result


def _embedded_vehicle(mission: Mission, seed: int, model: str) -> ServerConfig:
    """The simulated vehicle a mission flies when no --connect is given (the only path of
    `fly` that loads the simulator)."""
    from groundstation.flight.session import sim_params
    from sim.server import ServerConfig

    compile_simulator()
    base = ServerConfig().params
    params = sim_params(base, mission.vehicle.wind, mission.vehicle.gps_noise)
    # the mission schema and the argument parser allow "full" and "reduced" only
    return ServerConfig(seed=seed, model=cast("Model", model), params=params)


def compile_simulator() -> None:
    """Compile the simulator now if it is not in the cache yet, saying so on stderr (before
    a flight or the terminal UI starts, so that the first run does not sit silent)."""
    from sim.vehicle import compile_kernels

    compile_kernels(lambda line: print(f"groundstation: {line}", file=sys.stderr, flush=True))


def run_tui(args: argparse.Namespace) -> int:
    """No subcommand: the terminal UI until the operator quits."""
    from groundstation.console.host import RemoteOperator
    from groundstation.tui.app import HummingbirdApp

    try:
        args.log_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--log-dir {args.log_dir}: {exc.strerror or exc}") from None
    if not args.missions.is_dir():
        print(
            f"groundstation: no mission directory {args.missions}; open missions by path",
            file=sys.stderr,
        )
    # the screen is the terminal's: log lines go to a file, not through stderr
    root = logging.getLogger()
    for handler in list(root.handlers):
        root.removeHandler(handler)
    handler = logging.FileHandler(args.log_dir / "console.log", encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s: %(message)s"))
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    sim = None
    if args.connect is None:  # the embedded vehicle: the only path that loads the simulator
        from sim.server import ServerConfig

        compile_simulator()
        sim = ServerConfig(seed=args.seed, model=args.model)
    operator = RemoteOperator(
        args.connect,
        args.speed,
        sim=sim,
        log_dir=args.log_dir,
        log_file=args.log_dir / "console.log",
        signing_key=args.signing_key,
        impairment=args.impair,
    )
    try:
        HummingbirdApp(operator.api, missions_dir=args.missions).run()
    finally:
        operator.shutdown()
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with `argv` (default: sys.argv[1:]); returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        args.command, args.run = "", run_tui
    logging.basicConfig(
        level=logging.INFO if getattr(args, "verbose", False) else logging.WARNING,
        format="%(asctime)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    impairment = getattr(args, "impair", None)
    if impairment is not None and impairment.timed and math.isinf(getattr(args, "speed", 1.0)):
        parser.error("--impair: delay, jitter and cut are wall time: not with --speed max")
    try:
        return args.run(args)
    except UsageError as exc:
        print(f"groundstation{' ' + args.command if args.command else ''}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def entrypoint() -> None:
    """Console-script entry point."""
    sys.exit(main())
