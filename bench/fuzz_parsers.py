"""Fuzz every parser with 100,000 inputs each, seeded, and print what came of them (#12).

    python -m bench.fuzz_parsers [--inputs 100000] [--seed N] [--only sim,bridge,serial,host,tlog]

The inputs are `tests/fuzzing.py`'s (random datagrams, mutated frames, frames with absurd
values; noisy serial lines; damaged tlogs), drawn by hypothesis from `--seed` (a random one
if not given; printed first either way, so that a run that finds a fault can be replayed:
the same seed, the same inputs, with the same hypothesis). For each
parser: inputs, what its counters rejected, faults (exceptions caught by the endpoint's
guard: must be 0), inputs no counter saw (must be 0), wall time. Then the paced simulated
vehicle flooded with the same datagrams for 10 s: how far its 1 kHz loop fell behind real
time (its pace under attack).
"""

from __future__ import annotations

import argparse
import logging
import random
import socket
import threading
import time
from collections.abc import Callable

from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st

from asctec.protocol import HostStreamParser, VehicleStreamParser
from common.mavlink.tlog import TlogReader
from sim.server import ServerConfig, VehicleServer
from tests.fuzzing import (
    EndpointRig,
    bridge_rig,
    command_inputs,
    mavlink_inputs,
    mutated,
    serial_inputs,
    sim_rig,
    tlog_bytes,
)


def drive(
    strategy: st.SearchStrategy[bytes], n: int, each: Callable[[bytes], None], draws: int
) -> float:
    """Feed `n` inputs drawn from seed `draws` to `each`; wall seconds taken."""

    @seed(draws)
    @settings(
        max_examples=n,
        derandomize=False,
        database=None,
        deadline=None,
        phases=[Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    @given(strategy)
    def run(data: bytes) -> None:
        each(data)

    t0 = time.perf_counter()
    run()
    return time.perf_counter() - t0


def endpoint(name: str, rig: EndpointRig, n: int, draws: int) -> None:
    wall = drive(mavlink_inputs(), n, rig.feed, draws)
    c = rig.endpoint.counters
    print(
        f"{name:8s} {rig.inputs:7d} inputs in {wall:6.1f} s: {c.bad_packets} bad packets, "
        f"{c.refused} refused, {c.other_system} for another system, {c.received} received; "
        f"faults {c.faults}, uncounted {rig.uncounted}; answers after: {rig.answers()}"
    )
    rig.close()


def serial(n: int, draws: int) -> None:
    rig = bridge_rig()
    wall = drive(serial_inputs(), n, rig.feed_serial, draws)
    assert rig.line is not None
    rig.line.run(2.0 + 3.0 * rig.serial_bytes / 5760, each=lambda _: rig.endpoint.tick())
    p = rig.line.link.parser.counters
    print(
        f"serial   {rig.inputs:7d} inputs ({rig.serial_bytes} bytes) in {wall:6.1f} s: "
        f"{p.messages} frames, {p.garbage_bytes} garbage bytes, {p.crc_errors} bad CRCs, "
        f"{p.length_errors} bad lengths; endpoint faults {rig.endpoint.counters.faults}; "
        f"answers after: {rig.answers()}"
    )
    rig.close()


def host(n: int, draws: int) -> None:
    parser = HostStreamParser()
    count = [0]

    def feed(data: bytes) -> None:
        count[0] += 1
        parser.feed(data)

    wall = drive(command_inputs(), n, feed, draws)
    c = parser.counters
    print(
        f"LLP side {count[0]:7d} inputs in {wall:6.1f} s: {c.messages} commands, "
        f"{c.garbage_bytes} garbage bytes, {c.crc_errors} bad checksums"
    )


def tlog(n: int, draws: int) -> None:
    totals = [0, 0, 0, 0, 0]

    def read(data: bytes) -> None:
        reader = TlogReader(data)
        totals[0] += 1
        totals[1] += sum(1 for _ in reader)
        totals[2] += reader.bad_packets
        totals[3] += reader.skipped_bytes
        totals[4] += reader.truncated
        VehicleStreamParser().feed(data)  # and the vehicle-side serial parser, for free

    inputs = tlog_bytes() | mutated(tlog_bytes()) | st.binary(max_size=2000)
    wall = drive(inputs, n, read, draws)
    print(
        f"tlog     {totals[0]:7d} inputs in {wall:6.1f} s: {totals[1]} records read, "
        f"{totals[2]} bad packets, {totals[3]} bytes skipped, {totals[4]} logs cut short"
    )


def pace(draws: int, seconds: float = 10.0, rate: float = 2000.0) -> None:
    """The paced vehicle's loop while bad datagrams come at `rate` a second."""
    pool: list[bytes] = []
    drive(mavlink_inputs(), 5000, pool.append, draws)
    server = VehicleServer(ServerConfig(links=["udpin:127.0.0.1:0"], speed=1.0))
    to = ("127.0.0.1", server.host.links[0].local_port())
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0, v0 = time.monotonic(), server.vehicle.time
    sent = 0
    while (now := time.monotonic()) - t0 < seconds:
        if sent < (now - t0) * rate:
            sock.sendto(pool[sent % len(pool)], to)
            sent += 1
        else:
            time.sleep(0.0005)
    wall, vt = time.monotonic() - t0, server.vehicle.time - v0
    c = server.endpoint.counters
    server.stop()
    thread.join(2)
    print(
        f"pace     {sent} datagrams in {wall:.1f} s ({sent / wall:.0f}/s): the vehicle ran "
        f"{vt:.2f} s of its time, {1000 * (wall - vt):.0f} ms behind real time; "
        f"faults {c.faults}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--inputs", type=int, default=100_000)
    parser.add_argument("--seed", type=int, help="of the draws (default: a random one)")
    parser.add_argument("--only", default="sim,bridge,serial,host,tlog,pace")
    args = parser.parse_args()
    logging.disable(logging.WARNING)  # the endpoint's complaints: the counters say it all
    draws = args.seed if args.seed is not None else random.SystemRandom().randrange(2**32)
    print(f"seed {draws} (replay: python -m bench.fuzz_parsers --seed {draws} ...)", flush=True)
    only = set(args.only.split(","))
    n = args.inputs
    if "sim" in only:
        endpoint("sim", sim_rig(), n, draws)
    if "bridge" in only:
        endpoint("bridge", bridge_rig(), n, draws)
    if "serial" in only:
        serial(n, draws)
    if "host" in only:
        host(n, draws)
    if "tlog" in only:
        tlog(n, draws)
    if "pace" in only:
        pace(draws)


if __name__ == "__main__":
    main()
