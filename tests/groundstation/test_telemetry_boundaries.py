"""What the ground station parses from a vehicle, at every boundary (#25): a PX4 vehicle can
send NaN too, and a buggy or spoofed one anything. Every field of every message the
telemetry decodes (`groundstation.link.telemetry`), and of those the link and the mission
protocol read (TIMESYNC, COMMAND_ACK, PARAM_VALUE, MISSION_*), at the extremes of its type
(`tests/boundaries.py`): the telemetry stays what the rest of the ground station may trust
(a position is a number, a home is on the globe, a battery is 0-100 % or unknown, a landed
state one it knows), the reader reads on with no fault, and a mission transfer ends in a
plan or a `MissionTransferError`, nothing else.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from common.mavlink.dialect import LandedState, Message, mavlink
from common.mavlink.px4 import Px4Mode
from groundstation.link import mission_transfer
from groundstation.link.mission_transfer import MissionTransferError, PlanItem
from groundstation.link.telemetry import Position, StatusText, VehicleTelemetry
from tests.boundaries import make, variants
from tests.groundstation.link_fakes import fake_link

M = mavlink
LAT, LON = 310252000, 1214337000


def decoded() -> list[Message]:
    """A valid message of each kind the telemetry decodes."""
    return [
        make(
            "HEARTBEAT",
            type=M.MAV_TYPE_QUADROTOR,
            autopilot=M.MAV_AUTOPILOT_PX4,
            base_mode=M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_SAFETY_ARMED,
            custom_mode=Px4Mode.POSCTL.custom_mode,
            system_status=M.MAV_STATE_ACTIVE,
            mavlink_version=3,
        ),
        make("LOCAL_POSITION_NED", time_boot_ms=1000, x=1.0, y=2.0, z=-3.0, vx=0.1),
        make("ATTITUDE", time_boot_ms=1000, roll=0.1, pitch=0.2, yaw=0.3, yawspeed=0.1),
        make("POSITION_TARGET_LOCAL_NED", time_boot_ms=1000, x=1.0, y=2.0, z=-3.0),
        make("EXTENDED_SYS_STATE", landed_state=M.MAV_LANDED_STATE_IN_AIR),
        make("GPS_RAW_INT", fix_type=3, lat=LAT, lon=LON, satellites_visible=10),
        make("SYS_STATUS", voltage_battery=12000, battery_remaining=80),
        make("BATTERY_STATUS", battery_remaining=80, voltages=[4000, 4000, 4000] + [0] * 7),
        make(
            "HOME_POSITION",
            latitude=LAT,
            longitude=LON,
            altitude=5000,
            x=0.5,
            y=0.5,
            q=[1, 0, 0, 0],
        ),
        make("MISSION_CURRENT", seq=1, total=4, mission_state=M.MISSION_STATE_ACTIVE),
        make("STATUSTEXT", severity=M.MAV_SEVERITY_INFO, text=b"Takeoff complete"),
    ]


def distrust(tel: VehicleTelemetry) -> list[str]:
    """What in `tel` the rest of the ground station could not trust."""
    found = []
    if tel.mode is not None and not isinstance(tel.mode, Px4Mode):
        found.append(f"mode {tel.mode!r}")
    if not isinstance(tel.landed, LandedState):
        found.append(f"landed {tel.landed!r}")
    if not (math.isnan(tel.battery_remaining) or 0.0 <= tel.battery_remaining <= 1.0):
        found.append(f"battery {tel.battery_remaining}")
    if not (math.isnan(tel.battery_voltage) or 0.0 <= tel.battery_voltage < 65.535):
        found.append(f"voltage {tel.battery_voltage}")
    for name in ("pos_enu", "vel_enu"):
        if not np.all(np.isfinite(getattr(tel, name))):
            found.append(f"{name} {getattr(tel, name)}")
    for name in ("home_lla", "origin_lla"):
        lla = getattr(tel, name)
        if lla is None or not (abs(lla[0]) <= 90 and abs(lla[1]) <= 180):
            found.append(f"{name} {lla}")
    if tel.home_enu is None or not np.all(np.isfinite(tel.home_enu)):
        found.append(f"home {tel.home_enu}")
    return found


def test_the_telemetry_takes_every_field_at_its_boundaries():
    """Each variant on top of good telemetry: nothing raises, nothing untrustworthy stays."""
    good = decoded()
    problems = []
    n = 0
    for base in good:
        for v in variants(base):
            n += 1
            tel = VehicleTelemetry()
            for msg in good:
                tel.update(msg, 1.0)
            assert not distrust(tel)
            try:
                item = tel.update(v.msg, 2.0)
            except Exception as exc:  # the finding, said with its case
                problems.append(f"{v}: {exc!r}")
                continue
            if isinstance(item, Position) and not np.all(np.isfinite(item.pos)):
                problems.append(f"{v}: a position {item.pos}")
            if item is not None and not isinstance(item, Position | StatusText):
                problems.append(f"{v}: {item!r}")
            problems += [f"{v}: {p}" for p in distrust(tel)]
            pickle.loads(pickle.dumps(tel.snapshot()))  # it crosses to the console's process
    assert not problems, "\n".join(problems[:60])
    assert n > 300


@pytest.fixture
def scripted():
    """A fake vehicle that answers the mission and parameter protocols with what the test
    puts in `v.answers` (message kind -> the reply), and the link to it."""
    with fake_link() as (v, link, _):
        v.answers = {}
        take = v._take

        def answer(m: Message) -> None:
            reply = v.answers.get(m.get_type())
            if reply is None:
                take(m)
            else:
                v.conn.mav.send(reply)

        v._take = answer
        yield v, link


def read_by_the_link() -> list[Message]:
    """Everything the link's reader and the mission and parameter protocols read."""
    return [
        *decoded(),
        make("TIMESYNC", tc1=123, ts1=456),
        make("COMMAND_ACK", command=M.MAV_CMD_COMPONENT_ARM_DISARM, target_system=255),
        make(
            "PARAM_VALUE",
            param_id=b"MPC_XY_CRUISE",
            param_value=2.0,
            param_type=9,
            param_count=50,
            param_index=3,
        ),
        make("MISSION_REQUEST_INT", target_system=255, target_component=190),
        make("MISSION_ACK", target_system=255, target_component=190),
        make("MISSION_COUNT", target_system=255, target_component=190, count=2),
        make("MISSION_ITEM_INT", target_system=255, target_component=190, command=16, frame=6),
    ]


def test_the_link_reads_on_through_every_field_at_its_boundaries(scripted):
    v, link = scripted
    sent = 0
    for base in read_by_the_link():
        for variant in variants(base):
            v.soon(lambda msg=variant.msg: v.conn.mav.send(msg))
            sent += 1
        v.heard_by(link)  # all of it handled
    assert sent > 500
    assert link.faults == 0 and link._thread.is_alive()
    assert link.state.value == "connected"
    assert not [p for p in distrust(link.telemetry) if not p.startswith(("home", "origin"))]


def test_a_mission_transfer_ends_in_a_plan_or_its_error(scripted, monkeypatch):
    """The vehicle answers an upload and a download with each field of its answer at each
    boundary: the transfer returns or raises MissionTransferError, nothing else."""
    monkeypatch.setattr(mission_transfer, "ANSWER_TIMEOUT", 0.02)  # silence ends it soon
    monkeypatch.setattr(mission_transfer, "TRIES", 2)
    v, link = scripted
    plan = [PlanItem(M.MAV_CMD_NAV_WAYPOINT, 6, LAT, LON, 3.0)] * 2
    problems = []
    ours = {"target_system": 255, "target_component": 190}
    for kind, base in (
        ("MISSION_COUNT", make("MISSION_REQUEST_INT", seq=1, **ours)),
        ("MISSION_COUNT", make("MISSION_ACK", type=M.MAV_MISSION_NO_SPACE, **ours)),
        ("MISSION_REQUEST_LIST", make("MISSION_COUNT", count=1, **ours)),
        ("MISSION_REQUEST_INT", make("MISSION_ITEM_INT", command=16, frame=6, x=LAT, **ours)),
    ):
        for variant in variants(base):
            v.answers = {kind: variant.msg}
            if kind == "MISSION_COUNT":  # and every item: a vehicle that never ends
                v.answers["MISSION_ITEM_INT"] = variant.msg
            if kind == "MISSION_REQUEST_INT":  # a download: its count first
                v.answers["MISSION_REQUEST_LIST"] = make("MISSION_COUNT", count=1, **ours)
            try:
                if kind == "MISSION_COUNT":
                    mission_transfer.upload_plan(link, plan)
                else:
                    items, _ = mission_transfer.download_plan(link)
                    assert all(isinstance(it, PlanItem) for it in items)
            except MissionTransferError:
                pass
            except Exception as exc:  # the finding, said with its case
                problems.append(f"{kind} answered {variant}: {exc!r}")
    assert not problems, "\n".join(problems[:40])
    assert link.faults == 0
