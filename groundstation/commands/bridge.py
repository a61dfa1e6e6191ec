"""`groundstation bridge`: a real Hummingbird on MAVLink through its LLP serial port, or its
guided props-off check (`--props-off-check`). Its parser and its runners; the bridge and
the simulator's parameters are loaded only when it runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from groundstation.commands.args import (
    EXIT_CHECK_FAILED,
    EXIT_LINK,
    EXIT_OK,
    UsageError,
    link_argument,
    link_failure_status,
    tlog_argument,
)
from groundstation.commands.vehicle_options import (
    firmware_options,
    home_argument,
    mavlink_options,
    until_signal,
)

if TYPE_CHECKING:
    from bridge.check_file import CheckFile
    from sim.params import SimParams

__all__ = ["add_bridge_parser", "run_bridge"]


def add_bridge_parser(sub: argparse._SubParsersAction) -> None:
    """The `bridge` subcommand."""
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
    mavlink_options(bridge)
    firmware_options(bridge, "--", default=None)
    bridge.add_argument(
        "--params",
        type=Path,
        metavar="FILE",
        help="the bridge's parameter file (TOML, as sim --params takes): read at start, "
        "written on every change (default: beside --check-file, NAME.params.toml)",
    )
    bridge.add_argument(
        "--reset-params",
        action="store_true",
        help="start from the default parameters, emptying the parameter file",
    )
    bridge.add_argument(
        "--home",
        type=home_argument,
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


def _check(args: argparse.Namespace) -> CheckFile | None:
    """The vehicle's props-off check (--check-file), agreeing with --axes and --gesture."""
    from bridge.check_file import load_check
    from common.param_schema import ParamError

    if not args.check_file:
        return None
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
    return check


def _parameters(args: argparse.Namespace) -> tuple[SimParams, Path | None, str]:
    """The parameters in force at start, the file that keeps them (--params, or beside
    --check-file; None: in memory only), and what to say of them."""
    from bridge.param_file import ParamFile
    from common.param_schema import ParamError
    from sim.params import SimParams

    path = args.params or (
        args.check_file.with_name(args.check_file.stem + ".params.toml")
        if args.check_file
        else None
    )
    params, said = SimParams(), "defaults, not kept (no --params file)"
    if path is not None:
        param_file = ParamFile(path)
        try:
            params = param_file.defaults if args.reset_params else param_file.load()
            if args.reset_params:
                param_file.save(params)
        except ParamError as exc:
            raise UsageError(str(exc)) from None
        except OSError as exc:
            raise UsageError(f"--params {path}: {exc.strerror or exc}") from None
        said = f"{param_file.describe(params)} (kept in {path})"
    return params, path, said


def run_bridge(args: argparse.Namespace) -> int:
    """`groundstation bridge`: a real Hummingbird on MAVLink until Ctrl-C or SIGTERM."""
    from autopilot.host import DEFAULT_LINKS
    from bridge.llp_link import BridgeError, parse_serial_spec
    from bridge.server import BridgeConfig, BridgeServer
    from common.mavlink.links import LinkError

    try:
        url, baud = parse_serial_spec(args.serial, args.baud)
    except BridgeError as exc:
        raise UsageError(str(exc)) from None
    if args.props_off_check:
        return _run_props_off_check(args, url, baud)
    if args.yes or args.name or args.no_hover:
        raise UsageError("--yes, --name and --no-hover go with --props-off-check")
    if args.check_file and args.unchecked:
        raise UsageError("--check-file and --unchecked: one or the other")
    check = _check(args)
    params, param_path, params_said = _parameters(args)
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
        param_file=param_path,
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
    until_signal(server.stop)
    print(
        f"Hummingbird bridge: {url} at {baud} baud, {server.schedule.rate:g} Hz cycle; "
        f"MAVLink on {', '.join(config.links)}; kernels ready in {server.kernels_time:.1f} s; "
        f"parameters: {params_said}; waiting for the vehicle's GPS fix",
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
