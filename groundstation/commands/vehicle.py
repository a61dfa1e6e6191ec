"""The subcommands that run a vehicle: `groundstation sim` (the simulated Hummingbird on
MAVLink, or behind the emulated LLP's serial protocol) and `groundstation bridge` (a real
Hummingbird on MAVLink through its LLP serial port). Their parsers and their runners; the
rest of the command line is `groundstation.cli`. These are the only subcommands that load
the simulator, when they run.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from groundstation.cli import (
    EXIT_CHECK_FAILED,
    EXIT_LINK,
    EXIT_OK,
    UsageError,
    add_link_options,
    compile_simulator,
    link_argument,
    link_failure_status,
    seed_argument,
    speed_argument,
    tlog_argument,
)

if TYPE_CHECKING:
    from sim.params import SimParams

__all__ = ["add_vehicle_parsers", "run_bridge", "run_sim"]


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


GCS_SYSID_HELP = (
    "obey only the ground station with this MAVLink system id: what others send that "
    "would change anything is ignored and counted (default: any)"
)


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


def _firmware_options(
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


def add_vehicle_parsers(sub: argparse._SubParsersAction) -> None:
    """The `sim` and `bridge` subcommands."""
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
        type=link_argument,
        metavar="URL",
        action="append",
        help="udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT "
        "or DEVICE:BAUD; repeat for several (default: PX4 SITL's two)",
    )
    sim.add_argument(
        "--speed",
        type=speed_argument,
        default=1.0,
        metavar="1|N|max",
        help="real time (1), N times real time, or max: lockstep with a ground "
        "station in fast mode (time stands still until it is granted)",
    )
    sim.add_argument("--params", type=Path, metavar="FILE", help="parameter file (TOML)")
    sim.add_argument("--seed", type=seed_argument, default=0, help="seed of every random stream")
    sim.add_argument("--sysid", type=_sysid, default=1, help="MAVLink system id (1-254)")
    sim.add_argument("--gcs-sysid", type=_sysid, metavar="N", help=GCS_SYSID_HELP)
    add_link_options(sim)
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
        "--tlog",
        type=tlog_argument,
        metavar="FILE",
        help="log every message sent and received (tlog)",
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
        type=link_argument,
        metavar="URL",
        action="append",
        help="as for sim (default: udpout to 14540 and 14550)",
    )
    bridge.add_argument("--sysid", type=_sysid, default=1, help="MAVLink system id (1-254)")
    bridge.add_argument("--gcs-sysid", type=_sysid, metavar="N", help=GCS_SYSID_HELP)
    add_link_options(bridge)
    _firmware_options(bridge, "--", default=None)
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
    bridge.add_argument("--tlog", type=tlog_argument, metavar="FILE", help="log MAVLink (tlog)")
    bridge.add_argument("-v", "--verbose", action="store_true", help="log what the bridge does")
    safety = bridge.add_argument_group(
        "first flight",
        "The bridge arms only a vehicle whose props-off check passed (docs/bridge.md).",
    )
    safety.add_argument(
        "--check-file",
        type=Path,
        metavar="FILE",
        help="the vehicle's props-off check (written by --props-off-check, loaded otherwise)",
    )
    safety.add_argument(
        "--props-off-check",
        action="store_true",
        help="run the guided props-off check, write --check-file, and exit",
    )
    safety.add_argument(
        "--yes",
        action="store_true",
        help="with --props-off-check: nobody at the frame (steps that need hands fail)",
    )
    safety.add_argument("--name", help="with --props-off-check: the vehicle's name")
    safety.add_argument(
        "--no-hover",
        action="store_true",
        help="with --props-off-check: skip the last step (an R/C hover, props on)",
    )
    safety.add_argument(
        "--allow-takeover",
        action="store_true",
        help="a forced arm over motors the R/C started takes over at the current height",
    )
    safety.add_argument(
        "--unchecked",
        action="store_true",
        help="DANGER: arm without a props-off check of this vehicle (said on every arm)",
    )
    bridge.set_defaults(run=run_bridge)


def run_sim(args: argparse.Namespace) -> int:
    """`groundstation sim`: serve a simulated vehicle until Ctrl-C or SIGTERM."""
    from autopilot.host import DEFAULT_LINKS
    from common.mavlink.links import LinkError
    from common.param_schema import ParamError
    from sim.params import SimParams
    from sim.server import SHANGHAI, ServerConfig, VehicleServer

    try:
        params = SimParams.load(args.params) if args.params else SimParams()
    except ParamError as exc:
        raise UsageError(str(exc)) from None
    compile_simulator()
    if args.asctec_serial:
        return _serve_llp(args, params)
    config = ServerConfig(
        links=args.mavlink or list(DEFAULT_LINKS),
        speed=args.speed,
        sysid=args.sysid,
        gcs_sysid=args.gcs_sysid,
        signing_key=args.signing_key,
        impairment=args.impair,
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
        return link_failure_status(exc)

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


def _until_signal(stop: Callable[[], None]) -> None:
    """Ctrl-C and SIGTERM call `stop()`."""
    signal.signal(signal.SIGINT, lambda *a: stop())
    signal.signal(signal.SIGTERM, lambda *a: stop())


def _serve_llp(args: argparse.Namespace, params: SimParams) -> int:
    """`groundstation sim --asctec-serial`: the emulated LLP on a pty or a TCP port."""
    from asctec.emulator.llp import EmulatedLlp, LlpConfig
    from asctec.emulator.serial_server import LlpSerialServer
    from sim.backend import SimBackend
    from sim.server import SHANGHAI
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
    from autopilot.host import DEFAULT_LINKS
    from bridge.check_file import load_check
    from bridge.llp_link import BridgeError, parse_serial_spec
    from bridge.server import BridgeConfig, BridgeServer
    from common.mavlink.links import LinkError
    from common.param_schema import ParamError
    from sim.params import SimParams

    try:
        params = SimParams.load(args.params) if args.params else SimParams()
        url, baud = parse_serial_spec(args.serial, args.baud)
    except (ParamError, BridgeError) as exc:
        raise UsageError(str(exc)) from None
    if args.props_off_check:
        return _run_props_off_check(args, url, baud)
    if args.yes or args.name or args.no_hover:
        raise UsageError("--yes, --name and --no-hover go with --props-off-check")
    if args.check_file and args.unchecked:
        raise UsageError("--check-file and --unchecked: one or the other")
    check = None
    if args.check_file:
        try:
            check = load_check(args.check_file)
        except ParamError as exc:
            raise UsageError(str(exc)) from None
        for name in ("axes", "gesture"):
            given, checked = getattr(args, name), getattr(check.vehicle, name)
            if given is not None and given != checked:
                raise UsageError(
                    f"--{name} {given}: the props-off check found {checked} on this vehicle"
                )
    if args.unchecked:
        print(
            "groundstation bridge: WARNING: --unchecked: this vehicle's axes, gesture and "
            "timeouts were never checked with the props off",
            file=sys.stderr,
        )
    config = BridgeConfig(
        serial_url=url,
        baud=baud,
        links=args.mavlink or list(DEFAULT_LINKS),
        sysid=args.sysid,
        gcs_sysid=args.gcs_sysid,
        signing_key=args.signing_key,
        impairment=args.impair,
        axes=args.axes or "ned",
        gesture=args.gesture or "sdk",
        params=params,
        tlog=args.tlog,
        home=args.home,
        check=check,
        unchecked=args.unchecked,
        allow_takeover=args.allow_takeover,
    )
    try:
        server = BridgeServer(config)
    except (BridgeError, LinkError) as exc:
        print(f"groundstation bridge: {exc}", file=sys.stderr)
        return link_failure_status(exc)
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


def _run_props_off_check(args: argparse.Namespace, url: str, baud: int) -> int:
    """`groundstation bridge --props-off-check`: the guided procedure, its file, its
    verdict."""
    from bridge.check_file import save_check
    from bridge.llp_link import BridgeError, LlpLink, open_serial
    from bridge.props_off_check import run_props_off_check
    from bridge.props_off_person import AbsentPerson, TerminalPerson
    from bridge.props_off_rig import PropsOffRig

    if not args.check_file:
        raise UsageError("--props-off-check needs --check-file FILE: where to write the result")
    if args.unchecked or args.allow_takeover or args.mavlink or args.tlog:
        raise UsageError("--props-off-check talks to the vehicle only: no MAVLink options")
    try:
        link = LlpLink(open_serial(url, baud))
    except BridgeError as exc:
        print(f"groundstation bridge: {exc}", file=sys.stderr)
        return EXIT_LINK
    rig = PropsOffRig(link)
    thread = rig.run_thread()
    person = AbsentPerson() if args.yes else TerminalPerson()
    print(f"Props-off check of the vehicle on {url} at {baud} baud: props OFF.", flush=True)
    try:
        check = run_props_off_check(
            rig,
            person,
            name=args.name or url,
            baud=baud,
            axes=args.axes or "ned",
            gesture=args.gesture or "sdk",
            hover=not args.no_hover,
        )
    finally:
        rig.stop()
        thread.join(1.0)
        link.drain()
        link.close()
    save_check(check, args.check_file)
    problem = check.problem()
    print(f"{args.check_file}: {'passed' if problem is None else problem}", flush=True)
    return EXIT_OK if problem is None else EXIT_CHECK_FAILED
