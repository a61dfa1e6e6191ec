"""MAVSDK's mission upload and download and its full parameter download through a radio
losing a share of everything both ways (#12), against `groundstation sim`.

    python -m bench.lossy_transfers [--loss 20] [--rounds 3] [--seed 1]

A relay between MAVSDK and the vehicle impairs both directions (`common.mavlink.impair`)
and counts the messages that cross it, so the retries are seen from the wire: MISSION_
REQUEST_INTs beyond one per item, MISSION_ITEM_INTs beyond one per item, PARAM_REQUEST_
READs (MAVSDK's re-asks for lost parameters). Prints, per round: what completed, how long
it took, and those counts.
"""

from __future__ import annotations

import argparse
import asyncio
import socket
import subprocess
import sys
import threading
import time
from collections import Counter

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.mission import MissionAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.plugins.mission import MissionItem, MissionPlan

from common.mavlink.dialect import mavlink
from common.mavlink.impair import ImpairedSender, Impairment

ITEMS = 8


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Relay:
    """UDP between MAVSDK (which listens on `client_port`) and the vehicle (which listens
    on `vehicle_port`), each direction impaired; counts messages by (direction, type)."""

    def __init__(self, vehicle_port: int, client_port: int, imp: Impairment) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.1)
        self.vehicle, self.client = ("127.0.0.1", vehicle_port), ("127.0.0.1", client_port)
        self.up = ImpairedSender(lambda d: self.sock.sendto(d, self.vehicle), imp)
        self.down = ImpairedSender(lambda d: self.sock.sendto(d, self.client), imp.reseeded(1))
        self.counts: Counter[tuple] = Counter()
        self._parsers = {"up": mavlink.MAVLink(None), "down": mavlink.MAVLink(None)}
        self._stop = threading.Event()
        # a udpin vehicle answers whoever spoke last, MAVSDK's udpin too: the relay speaks
        # first, so that the vehicle's stream comes to it and, through it, to MAVSDK
        self._hello = bytes(
            mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(
                mavlink.MAVLink(None, 250, 190)
            )
        )
        threading.Thread(target=self._run, daemon=True).start()

    def _count(self, way: str, data: bytes) -> None:
        for m in self._parsers[way].parse_buffer(data) or []:
            kind = m.get_type()
            self.counts[(way, kind)] += 1
            if kind in ("MISSION_REQUEST_INT", "PARAM_REQUEST_READ"):
                key = m.seq if kind == "MISSION_REQUEST_INT" else m.param_index
                self.counts[(way, kind, key)] += 1  # type: ignore[index]

    def _run(self) -> None:
        heard = False
        while not self._stop.is_set():
            if not heard:  # until the vehicle (still starting, maybe) answers
                self.sock.sendto(self._hello, self.vehicle)
            try:
                data, addr = self.sock.recvfrom(65536)
            except TimeoutError:
                continue
            way = "down" if addr == self.vehicle else "up"
            heard = heard or way == "down"
            self._count(way, data)
            (self.down if way == "down" else self.up).send(data)

    def close(self) -> None:
        self._stop.set()
        self.up.close()
        self.down.close()


def plan() -> MissionPlan:
    """Eight waypoints a few metres apart around the simulated vehicle's home."""
    return MissionPlan(
        [
            MissionItem(
                latitude_deg=31.0252 + 1e-5 * (k % 4),
                longitude_deg=121.4337 + 1e-5 * (k // 4),
                relative_altitude_m=3.0,
                speed_m_s=1.0,
                is_fly_through=True,
                acceptance_radius_m=0.5,
            )
            for k in range(ITEMS)
        ]
    )


async def round_trip(client_port: int, relay: Relay) -> str:
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    await mavsdk.add_any_connection(f"udpin://127.0.0.1:{client_port}")
    system = await mavsdk.first_autopilot(timeout_s=60.0)
    mission, param = MissionAsync(system), ParamAsync(system)
    try:
        return await _transfers(mission, param, relay)
    finally:  # also after a failure: a Mavsdk left to the garbage collector while its
        del mission, param, system  # system is still referenced aborts the process
        done = mavsdk.destroy()
        if asyncio.iscoroutine(done):
            await done


async def _transfers(mission: MissionAsync, param: ParamAsync, relay: Relay) -> str:
    """Upload, download and the parameter list, timed, with the retries counted."""
    before = relay.counts.copy()
    t0 = time.monotonic()
    await mission.upload_mission(plan())
    t_up = time.monotonic() - t0
    got = await mission.download_mission()
    t_down = time.monotonic() - t0 - t_up
    params = await param.get_all_params()
    t_par = time.monotonic() - t0 - t_up - t_down
    c = relay.counts - before

    def again(way: str, kind: str) -> int:
        """Requests of `kind` going `way` beyond the first of each item."""
        distinct = sum(1 for k in c if len(k) == 3 and k[:2] == (way, kind))
        return c[way, kind] - distinct

    n_params = len(params.float_params) + len(params.int_params)
    return (
        f"upload {t_up:.1f} s ({again('down', 'MISSION_REQUEST_INT')} items asked again by the "
        f"vehicle), download {t_down:.1f} s, {len(got.mission_items)} of {ITEMS} items "
        f"({again('up', 'MISSION_REQUEST_INT')} asked again by MAVSDK); parameters "
        f"{t_par:.1f} s, {n_params} ({c['up', 'PARAM_REQUEST_READ']} asked again by MAVSDK)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loss", type=float, default=20.0, help="percent, each way")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    vehicle_port, client_port = free_port(), free_port()
    sim = subprocess.Popen(
        [
            *(sys.executable, "-m", "groundstation", "sim"),
            "--mavlink",
            f"udpin:127.0.0.1:{vehicle_port}",
        ],
        stdout=subprocess.DEVNULL,
    )
    relay = Relay(vehicle_port, client_port, Impairment(loss=args.loss / 100, seed=args.seed))
    try:
        for k in range(args.rounds):
            try:
                said = asyncio.run(asyncio.wait_for(round_trip(client_port, relay), 180))
                print(f"round {k + 1}, {args.loss:g}% lost each way: {said}")
            except Exception as exc:  # a failed transfer is a figure too
                print(f"round {k + 1}: failed: {type(exc).__name__}: {exc}")
    finally:
        relay.close()
        sim.terminate()
        sim.wait(10)


if __name__ == "__main__":
    main()
