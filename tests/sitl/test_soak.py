"""A 30-minute flight (simulated time) at 50 Hz over a bad radio, with bad input thrown in,
and every setpoint accounted for (#12): each one the ground station streamed is in its tlog,
each one that reached the vehicle is in the vehicle's tlog and was applied, refused or is
still pending, and the two logs reconcile with what the radio lost and duplicated."""

from __future__ import annotations

import math
import socket
from collections import Counter

import pytest

from common.mavlink.dialect import mavlink
from common.mavlink.impair import parse_impairment
from common.mavlink.tlog import RECEIVED, SENT, TlogReader, TlogWriter
from groundstation.flight.result import Outcome
from groundstation.flight.session import open_session
from groundstation.mission.runner import MissionRunner, Phase
from groundstation.mission.schema import parse_mission
from sim.params import BatteryParams, SimParams
from sim.server import ServerConfig

SOAK = """
name = "soak"
description = "30 minutes of circles, a height step, a hover and rectangles"
height = 3.0
[vehicle]
seed = 30
[[segment]]
type = "circle"
radius = 3
period = 28
laps = 29
[[segment]]
type = "altitude_step"
height = 4.0
duration = 60
[[segment]]
type = "hover"
duration = 60
[[segment]]
type = "rectangle"
length = 7
width = 5
speed = 0.5
laps = 20
corners = "round"
corner_radius = 1.0
[segment.checks]
tracking_error = 0.6
"""
SETPOINT = "SET_POSITION_TARGET_LOCAL_NED"
BAD_EVERY = 60.0
"""Seconds of flight between two bad inputs: a NaN setpoint and a datagram of garbage."""


def _setpoints(tlog, direction: int) -> tuple[Counter, set[bytes]]:
    """The setpoints a tlog holds in one direction, by their bytes (the same on both ends
    of the radio), and which of them are the bad ones (a NaN position)."""
    found: Counter = Counter()
    bad = set()
    for r in TlogReader(tlog):
        if r.direction == direction and r.msg.get_type() == SETPOINT:
            key = bytes(r.msg.get_msgbuf())
            found[key] += 1
            if math.isnan(r.msg.x):
                bad.add(key)
    return found, bad


@pytest.mark.slow
def test_a_30_minute_soak_accounts_for_every_setpoint(tmp_path):
    mission = parse_mission(SOAK)
    assert mission.duration >= 1800
    # a pack that lasts the soak: the battery's failsafe is tested elsewhere
    params = SimParams(battery=BatteryParams(capacity=8000))
    gcs_tlog, vehicle_tlog = tmp_path / "gcs.tlog", tmp_path / "vehicle.tlog"
    writer = TlogWriter(gcs_tlog)
    session = open_session(
        None,
        math.inf,
        sim=ServerConfig(seed=30, params=params, tlog=vehicle_tlog),
        tlog=writer,
        impairment=parse_impairment("loss=10%,duplicate=1%,reorder=1%,seed=30"),
    )
    endpoint = session.vehicle.server.endpoint
    port = session.vehicle.server.host.links[0].local_port()
    bad = {"setpoints": 0, "garbage": 0}

    def progress(phase, segment, t, total, err):
        if phase == Phase.FLYING and t >= BAD_EVERY * (bad["setpoints"] + 1):
            bad["setpoints"] += 1
            session.link.send(
                mavlink.MAVLink_set_position_target_local_ned_message(
                    bad["setpoints"],  # due at once, and each its own bytes
                    *(1, 1, 1, 0b1111_1111_1000, math.nan, 0, -3, 0, 0, 0, 0, 0, 0, 0, 0),
                )
            )
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.sendto(b"\xfd\x09garbage" * 7, ("127.0.0.1", port))
            bad["garbage"] += 1

    try:
        result = MissionRunner(mission, session, progress).run()
        streamed = session.streamer.stats().sent
        peers = set(session.vehicle.server.host.links[0].conn.clients)
    finally:
        session.close()  # the vehicle's tlog with it
        writer.close()
    assert result.outcome == Outcome.COMPLETED, result.reason
    assert result.passed, [str(c) for c in result.checks]
    assert bad["setpoints"] >= 25

    (sent, bad_sent), (came, bad_came) = (
        _setpoints(gcs_tlog, SENT),
        _setpoints(vehicle_tlog, RECEIVED),
    )
    n = endpoint.counters
    # every setpoint streamed is in the ground station's log, and the bad ones beside them
    assert sum(sent.values()) == len(sent) == streamed + bad["setpoints"]
    assert streamed >= 50 * 1800 and len(bad_sent) == bad["setpoints"]
    # every setpoint that came is in the vehicle's log, and each was applied, refused or
    # is still held for its instant
    assert n.setpoints == sum(came.values())
    assert n.setpoints == n.setpoints_applied + n.setpoints_refused + endpoint.setpoints_pending
    assert n.setpoints_refused == sum(came[k] for k in bad_came)
    # what came is what was sent, less what the radio lost, plus what it duplicated
    assert set(came) <= set(sent) and max(came.values()) <= 2
    lost = len(sent) - len(came)
    duplicated = sum(came.values()) - len(came)
    assert 0.08 < lost / len(sent) < 0.12
    assert 0.005 < duplicated / len(came) < 0.015
    # the garbage was dropped and counted, its senders got nothing back, and nothing failed
    # in the vehicle
    assert n.bad_packets >= bad["garbage"]
    assert len(peers) == 1  # the ground station only
    assert n.faults == 0
