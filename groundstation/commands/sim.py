"""`groundstation sim`: the simulated Hummingbird on MAVLink as a PX4 vehicle, or behind the
emulated LLP's serial protocol (`--asctec-serial`) for the bridge. Its parser and its
runners; the simulator is loaded only when it runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from groundstation.commands.args import (
    EXIT_OK,
    UsageError,
    link_argument,
    link_failure_status,
    seed_argument,
    speed_argument,
    tlog_argument,
)
from groundstation.commands.fly import compile_simulator
from groundstation.commands.vehicle_options import (
    firmware_options,
    home_argument,
    mavlink_options,
    until_signal,
)

if TYPE_CHECKING:
    from sim.params import SimParams
    from sim.reduced import ReducedParams

__all__ = ["add_sim_parser", "run_sim"]


def add_sim_parser(sub: argparse._SubParsersAction) -> None:
    """The `sim` subcommand."""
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
    sim.add_argument(
        "--params",
        type=Path,
        metavar="FILE",
        help="parameter file (TOML: sim.params' tables, and [reduced] for --model reduced, "
        "as `identify --write-params` writes it)",
    )
    sim.add_argument("--seed", type=seed_argument, default=0, help="seed of every random stream")
    mavlink_options(sim)
    sim.add_argument(
        "--home",
        type=home_argument,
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
    firmware_options(llp, "--asctec-")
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


def run_sim(args: argparse.Namespace) -> int:
    """`groundstation sim`: serve a simulated vehicle until Ctrl-C or SIGTERM."""
    from autopilot.host import DEFAULT_LINKS
    from common.mavlink.links import LinkError
    from common.param_schema import ParamError
    from sim.param_file import load_param_file
    from sim.params import SimParams
    from sim.reduced import ReducedParams
    from sim.server import SHANGHAI, ServerConfig, VehicleServer

    try:
        params, reduced = load_param_file(args.params) if args.params else (SimParams(), None)
    except ParamError as exc:
        raise UsageError(str(exc)) from None
    compile_simulator()
    if args.asctec_serial:
        return _serve_llp(args, params, reduced or ReducedParams())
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
        reduced_params=reduced,
        tlog=args.tlog,
    )
    try:
        server = VehicleServer(config)
    except LinkError as exc:
        print(f"groundstation sim: {exc}", file=sys.stderr)
        return link_failure_status(exc)

    until_signal(server.stop)
    pace = "lockstep (--speed max)" if config.lockstep else f"{config.speed:g}x real time"
    print(
        f"Hummingbird sim, system {config.sysid}, {config.model} model, {pace}, on "
        + ", ".join(config.links),
        flush=True,
    )
    server.run()
    print("stopped", flush=True)
    return EXIT_OK


def _serve_llp(args: argparse.Namespace, params: SimParams, reduced: ReducedParams) -> int:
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
    vehicle = SimVehicle(params, seed=args.seed, model=args.model, reduced_params=reduced)
    vehicle.warm_up()
    llp = EmulatedLlp(SimBackend(vehicle), args.home or SHANGHAI, config)
    try:
        server = LlpSerialServer(llp, args.asctec_serial, args.asctec_baud)
    except ValueError as exc:
        raise UsageError(f"--asctec-serial: {exc}") from None
    until_signal(server.stop)
    print(
        f"Hummingbird LLP emulator on {server.address} at {args.asctec_baud} baud "
        f"({config.axes} axes, serial switch {args.rc_serial_switch}, {config.flight_mode} "
        "mode)",
        flush=True,
    )
    server.run()
    print("stopped", flush=True)
    return EXIT_OK
