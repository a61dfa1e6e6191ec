"""`groundstation fly` and `groundstation check`: fly a mission file (pre-flight checks, arm,
take off, the segments in offboard, land, the mission's checks; the exit status says how it
went) or only validate mission files. `fly_mission` is the flight as `fly` runs it, which
`tune` uses with a runner of its own.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import signal
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, cast

from groundstation.commands.args import (
    EXIT_BAD_INPUT,
    EXIT_CHECK_FAILED,
    EXIT_LINK,
    EXIT_OK,
    UsageError,
    add_flight_options,
    link_failure_status,
)

if TYPE_CHECKING:
    from groundstation.flight.result import FlightResult
    from groundstation.flight.session import Session
    from groundstation.mission.runner import MissionRunner, Progress
    from groundstation.mission.schema import Mission
    from sim.server import ServerConfig
    from sim.vehicle import Model

__all__ = ["add_fly_parsers", "compile_simulator", "fly_mission", "run_check", "run_fly"]


def add_fly_parsers(sub: argparse._SubParsersAction) -> None:
    """The `fly` and `check` subcommands."""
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
    add_flight_options(
        fly, seed_default=None, seed_help="the simulated vehicle's seed (default: the mission's)"
    )
    fly.add_argument(
        "--model",
        choices=("full", "reduced"),
        help="the simulated vehicle's model (default: the mission's)",
    )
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
    vehicle could not be reached). No garbage collection until the session is open (see
    `_start_up_uncollected`)."""
    with _start_up_uncollected() as started:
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
        started()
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


@contextlib.contextmanager
def _start_up_uncollected() -> Iterator[Callable[[], None]]:
    """Garbage collection paused until the function given is called (the start-up is over);
    then what is alive is frozen out of every collection until the block ends, and
    collection resumes. On leaving, the frozen objects are given back and collection is as
    it was.

    The start-up (the simulator's modules, numba's registries, the cached kernels) makes
    some 190,000 objects that live as long as the process and about 1,500 that are garbage:
    its 300 collections, two of them full, cost 50 ms and freed next to nothing."""
    collecting = gc.isenabled()
    gc.disable()

    def started() -> None:
        gc.freeze()
        if collecting:
            gc.enable()

    try:
        yield started
    finally:
        gc.unfreeze()
        if collecting:
            gc.enable()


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
