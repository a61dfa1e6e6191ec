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
            f"expected LAT,LON,ALT in degrees and metres, e.g. 31.0252,121.4337,5, not {text!r}"
        ) from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180 and -500 <= alt <= 9000):
        raise argparse.ArgumentTypeError(f"home {text!r} is out of range")
    return lat, lon, alt


def parse_speed(text: str) -> float:
    """'1', '10', '0.5' or 'max' (as fast as possible, returned as inf) -> speed factor."""
    if text.strip().lower() == "max":
        return math.inf
    try:
        speed = float(text)
    except ValueError:
        raise ValueError(f"speed must be a number or 'max', not {text!r}") from None
    if not math.isfinite(speed) or speed <= 0:
        raise ValueError(f"speed must be positive, not {text!r}")
    return speed


def _speed(text: str) -> float:
    try:
        return parse_speed(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _sysid(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"system id must be a whole number, not {text!r}"
        ) from None
    if not 1 <= n <= 254:
        raise argparse.ArgumentTypeError(f"system id {n} is out of range 1-254")
    return n


def _firmware_options(group: argparse._ActionsContainer, prefix: str) -> None:
    """What differs between LLP firmwares: the axes and the motor gesture."""
    group.add_argument(
        f"{prefix}axes",
        choices=("ned", "ccny"),
        default="ned",
        help="the LLP firmware's axes: ned (2012 on) or ccny (older)",
    )
    group.add_argument(
        f"{prefix}gesture",
        choices=("sdk", "toggle-negative", "toggle-positive"),
        default="sdk",
        help="the motor start/stop stick gesture's yaw sign",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand that exists."""
    parser = argparse.ArgumentParser(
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
        metavar="URL",
        help="the vehicle: udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT, "
        "DEVICE:BAUD (default: the simulated vehicle, in process)",
    )
    ui.add_argument(
        "--speed",
        type=_speed,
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
    ui.add_argument("--seed", type=int, default=0, help="the simulated vehicle's seed")
    ui.add_argument(
        "--model", choices=("full", "reduced"), default="full", help="the simulated vehicle's model"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    sim = sub.add_parser(
        "sim",
        help="a simulated Hummingbird on MAVLink, as a PX4 vehicle",
        description="A simulated AscTec Hummingbird (the paper's full model and its onboard "
        "loops at 1 kHz) behind a PX4-compatible MAVLink endpoint, for this "
        "ground station, MAVSDK, MAVProxy or QGroundControl. By default it sends "
        "to udpout:127.0.0.1:14540 (offboard APIs) and udpout:127.0.0.1:14550 "
        "(ground stations), like PX4 SITL.",
    )
    sim.add_argument(
        "--mavlink",
        metavar="URL",
        action="append",
        help="udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT "
        "or DEVICE:BAUD; repeat for several (default: PX4 SITL's two)",
    )
    sim.add_argument(
        "--speed",
        type=_speed,
        default=1.0,
        metavar="1|N|max",
        help="real time (1), N times real time, or max: lockstep with a ground "
        "station in fast mode (time stands still until it is granted)",
    )
    sim.add_argument("--params", type=Path, metavar="FILE", help="parameter file (TOML)")
    sim.add_argument("--seed", type=int, default=0, help="seed of every random stream")
    sim.add_argument("--sysid", type=_sysid, default=1, help="MAVLink system id (1-254)")
    sim.add_argument(
        "--home",
        type=_home,
        metavar="LAT,LON,ALT",
        help="where the local origin is (default: Shanghai, the paper's)",
    )
    sim.add_argument(
        "--model",
        choices=("full", "reduced"),
        default="full",
        help="the full model, or the identified one (eqs. 12 and 14)",
    )
    sim.add_argument(
        "--tlog", type=Path, metavar="FILE", help="log every message sent and received (tlog)"
    )
    sim.add_argument("-v", "--verbose", action="store_true", help="log what the vehicle does")
    llp = sim.add_argument_group(
        "emulated Hummingbird",
        "--asctec-serial serves the vehicle as a stock AscTec LLP "
        "(its serial protocol, in real time) instead of on MAVLink, for the bridge",
    )
    llp.add_argument(
        "--asctec-serial",
        metavar="pty|tcp:HOST:PORT",
        help="a pseudo-terminal (its path is printed) or a TCP port",
    )
    llp.add_argument(
        "--asctec-baud",
        type=int,
        default=57600,
        metavar="BAUD",
        help="the serial line's pace (default 57600, 8N1)",
    )
    _firmware_options(llp, "--asctec-")
    llp.add_argument(
        "--rc-serial-switch",
        choices=("on", "off"),
        default="on",
        help="the R/C's serial-interface switch (off: commands are ignored)",
    )
    llp.add_argument(
        "--rc-mode", choices=("acc", "gps"), default="acc", help="the R/C's flight-mode switch"
    )
    sim.set_defaults(run=run_sim)

    bridge = sub.add_parser(
        "bridge",
        help="a real Hummingbird on MAVLink, through its LLP serial port",
        description="The Hummingbird bridge: speaks the AscTec LLP serial protocol to the "
        "vehicle (LL Serial 0) and serves the same PX4-compatible MAVLink endpoint "
        "as the simulated vehicle, running the paper's position, speed and "
        "altitude loops on the bridge. The safety pilot's R/C keeps the serial "
        "switch: when the serial link is lost the bridge lets go.",
    )
    bridge.add_argument(
        "--serial",
        required=True,
        metavar="DEV[:BAUD]",
        help="/dev/ttyUSB0:57600, or socket://HOST:PORT (an emulator)",
    )
    bridge.add_argument(
        "--baud", type=int, metavar="BAUD", help="baud rate when DEV has none (default 57600)"
    )
    bridge.add_argument(
        "--mavlink",
        metavar="URL",
        action="append",
        help="as for sim (default: udpout to 14540 and 14550)",
    )
    bridge.add_argument("--sysid", type=_sysid, default=1, help="MAVLink system id (1-254)")
    _firmware_options(bridge, "--")
    bridge.add_argument(
        "--params",
        type=Path,
        metavar="FILE",
        help="parameter file (TOML): gains, limits, commander settings",
    )
    bridge.add_argument(
        "--home",
        type=_home,
        metavar="LAT,LON,ALT",
        help="the local origin (default: the vehicle's first GPS fix)",
    )
    bridge.add_argument("--tlog", type=Path, metavar="FILE", help="log MAVLink (tlog)")
    bridge.add_argument("-v", "--verbose", action="store_true", help="log what the bridge does")
    bridge.set_defaults(run=run_bridge)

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
        metavar="URL",
        help="the vehicle: udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT, "
        "DEVICE:BAUD (default: the simulated vehicle, in process)",
    )
    fly.add_argument(
        "--speed",
        type=_speed,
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
        "--seed", type=int, help="the simulated vehicle's seed (default: the mission's)"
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
    return parser


def run_sim(args: argparse.Namespace) -> int:
    """`groundstation sim`: serve a simulated vehicle until Ctrl-C or SIGTERM."""
    from common.mavlink.links import LinkError
    from common.param_schema import ParamError
    from sim.mavlink.server import DEFAULT_LINKS, SHANGHAI, ServerConfig, VehicleServer
    from sim.params import SimParams

    try:
        params = SimParams.load(args.params) if args.params else SimParams()
    except ParamError as exc:
        raise UsageError(str(exc)) from None
    if args.asctec_serial:
        return _serve_llp(args, params)
    config = ServerConfig(
        links=args.mavlink or list(DEFAULT_LINKS),
        speed=args.speed,
        sysid=args.sysid,
        seed=args.seed,
        home=args.home or SHANGHAI,
        params=params,
        model=args.model,
        tlog=args.tlog,
    )
    try:
        server = VehicleServer(config)
    except LinkError as exc:
        print(f"groundstation sim: {exc}", file=sys.stderr)
        return EXIT_LINK

    _until_signal(server.stop)
    pace = "lockstep (--speed max)" if config.lockstep else f"{config.speed:g}x real time"
    print(
        f"Hummingbird sim, system {config.sysid}, {config.model} model, {pace}, on "
        + ", ".join(config.links),
        flush=True,
    )
    server.run()
    print("stopped", flush=True)
    return EXIT_OK


def _until_signal(stop: object) -> None:
    """Ctrl-C and SIGTERM call `stop()`."""
    signal.signal(signal.SIGINT, lambda *a: stop())
    signal.signal(signal.SIGTERM, lambda *a: stop())


def _serve_llp(args: argparse.Namespace, params: object) -> int:
    """`groundstation sim --asctec-serial`: the emulated LLP on a pty or a TCP port."""
    from sim.asctec.llp import EmulatedLlp, LlpConfig
    from sim.asctec.serial_server import LlpSerialServer
    from sim.mavlink.backend import SimBackend
    from sim.mavlink.server import SHANGHAI
    from sim.vehicle import SimVehicle

    if args.speed != 1.0:
        raise UsageError("--asctec-serial runs in real time only (the serial line is paced)")
    if args.mavlink:
        raise UsageError(
            "--asctec-serial serves the vehicle on serial instead of MAVLink: "
            "drop --mavlink (the bridge gives it MAVLink)"
        )
    config = LlpConfig(
        axes=args.asctec_axes,
        gesture=args.asctec_gesture,
        serial_switch=args.rc_serial_switch == "on",
        flight_mode=args.rc_mode,
    )
    vehicle = SimVehicle(params, seed=args.seed, model=args.model)
    vehicle.warm_up()
    llp = EmulatedLlp(SimBackend(vehicle), args.home or SHANGHAI, config)
    try:
        server = LlpSerialServer(llp, args.asctec_serial, args.asctec_baud)
    except ValueError as exc:
        raise UsageError(f"--asctec-serial: {exc}") from None
    _until_signal(server.stop)
    print(
        f"Hummingbird LLP emulator on {server.address} at {args.asctec_baud} baud "
        f"({config.axes} axes, serial switch {args.rc_serial_switch}, {config.flight_mode} "
        "mode)",
        flush=True,
    )
    server.run()
    print("stopped", flush=True)
    return EXIT_OK


def run_bridge(args: argparse.Namespace) -> int:
    """`groundstation bridge`: a real Hummingbird on MAVLink until Ctrl-C or SIGTERM."""
    from common.mavlink.links import LinkError
    from common.param_schema import ParamError
    from groundstation.bridge.llp_link import BridgeError, parse_serial_spec
    from groundstation.bridge.server import BridgeConfig, BridgeServer
    from sim.mavlink.server import DEFAULT_LINKS
    from sim.params import SimParams

    try:
        params = SimParams.load(args.params) if args.params else SimParams()
        url, baud = parse_serial_spec(args.serial, args.baud)
    except (ParamError, BridgeError) as exc:
        raise UsageError(str(exc)) from None
    config = BridgeConfig(
        serial_url=url,
        baud=baud,
        links=args.mavlink or list(DEFAULT_LINKS),
        sysid=args.sysid,
        axes=args.axes,
        gesture=args.gesture,
        params=params,
        tlog=args.tlog,
        home=args.home,
    )
    try:
        server = BridgeServer(config)
    except (BridgeError, LinkError) as exc:
        print(f"groundstation bridge: {exc}", file=sys.stderr)
        return EXIT_LINK
    _until_signal(server.stop)
    print(
        f"Hummingbird bridge: {url} at {baud} baud, {server.schedule.rate:g} Hz cycle; "
        f"MAVLink on {', '.join(config.links)}; waiting for the vehicle's GPS fix",
        flush=True,
    )
    try:
        server.run()
    except BridgeError as exc:
        print(f"groundstation bridge: {exc}", file=sys.stderr)
        return EXIT_LINK
    finally:
        print(f"serial: {server.link.summary()}", flush=True)
    print("stopped", flush=True)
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
    from groundstation.console import ProgressPrinter, summary_table
    from groundstation.link import LinkError, LinkLost
    from groundstation.logs import FlightLog
    from groundstation.mission.runner import MissionRunner, Outcome
    from groundstation.mission.schema import MissionError, load_mission
    from groundstation.session import open_session, sim_params
    from sim.mavlink.server import ServerConfig

    try:
        mission = load_mission(args.mission)
    except MissionError as exc:
        raise UsageError(str(exc)) from None
    try:
        log = FlightLog(args.log_dir, mission.name)
    except OSError as exc:
        raise UsageError(f"--log-dir {args.log_dir}: {exc.strerror or exc}") from None
    seed = mission.vehicle.seed if args.seed is None else args.seed
    sim = ServerConfig(
        seed=seed,
        model=args.model or mission.vehicle.model,
        params=sim_params(ServerConfig().params, mission.vehicle.wind, mission.vehicle.gps_noise),
    )
    log.update(
        mission=mission.name,
        mission_file=str(args.mission),
        mission_text=Path(args.mission).read_text(encoding="utf-8"),
        vehicle=args.connect or "in-process simulated vehicle",
        speed=None if args.speed == float("inf") else args.speed,
        seed=seed,
        model=sim.model,
    )
    printer = ProgressPrinter()
    print(
        f"mission {mission.name}: {len(mission.segments)} segments, {mission.duration:.1f} s"
        f"; log {log.dir}",
        flush=True,
    )
    try:
        session = open_session(args.connect, args.speed, sim=sim, tlog=log.tlog)
    except (LinkError, LinkLost) as exc:
        log.finish(status="failed", reason=str(exc))
        print(f"groundstation fly: {exc}", file=sys.stderr)
        return EXIT_LINK
    log.update(parameters=session.link.get_all_params())
    runner = MissionRunner(mission, session.link, session.clock, progress=printer)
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
    log.finish(
        status=result.outcome.value,
        reason=result.reason,
        exit_status=status,
        checks=[log.record(c) | {"passed": c.passed} for c in result.checks],
        stream=log.record(result.stream) if result.stream else None,
        flight_time=result.flight_time,
    )
    return status


def run_tui(args: argparse.Namespace) -> int:
    """No subcommand: the terminal UI until the operator quits."""
    from common.mavlink.links import LinkError, parse_link
    from groundstation.operator_host import RemoteOperator
    from groundstation.tui.app import HummingbirdApp
    from sim.mavlink.server import ServerConfig

    if args.connect is not None:
        try:
            parse_link(args.connect)
        except LinkError as exc:
            raise UsageError(f"--connect {exc}") from None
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
    sim = ServerConfig(seed=args.seed, model=args.model) if args.connect is None else None
    operator = RemoteOperator(
        args.connect,
        args.speed,
        sim=sim,
        log_dir=args.log_dir,
        log_file=args.log_dir / "console.log",
    )
    try:
        HummingbirdApp(operator, missions_dir=args.missions).run()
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
    try:
        return args.run(args)
    except UsageError as exc:
        print(f"groundstation{' ' + args.command if args.command else ''}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def entrypoint() -> None:
    """Console-script entry point."""
    sys.exit(main())
