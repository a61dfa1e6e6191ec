"""The ground station's mission protocol: a plan goes up and comes back whole over a
radio losing a fifth of everything both ways, with the messages sent again counted; a
refused item says why."""

from __future__ import annotations

import math

import pytest

from common.mavlink.dialect import mavlink
from common.mavlink.impair import parse_impairment
from groundstation.flight.session import open_session
from groundstation.link.mission_transfer import (
    MissionTransferError,
    PlanItem,
    download_plan,
    upload_plan,
)

HOME = (47.397742, 8.545594)  # the simulated vehicle's origin (PX4 SITL's)


def square(n: int) -> list[PlanItem]:
    """`n` waypoints 10 m apart, 5 m up, each with a hold time and a heading."""
    return [
        PlanItem(
            mavlink.MAV_CMD_NAV_WAYPOINT,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            round((HOME[0] + 9e-5 * (k % 4 in (1, 2))) * 1e7),
            round((HOME[1] + 1.3e-4 * (k % 4 in (2, 3))) * 1e7),
            5.0,
            (float(k % 3), 0.5, 0.0, 90.0 * (k % 4)),
        )
        for k in range(n)
    ]


def test_a_plan_goes_up_and_comes_back_whole_at_a_fifth_lost_both_ways():
    # paced (at 4x): the vehicle asks again for a lost item on its own clock, which a
    # lockstep vehicle's stands still between grants, and none come during a transfer
    session = open_session(None, 4.0, impairment=parse_impairment("loss=20%,seed=8"))
    try:
        resent = []
        for n in (16, 5, 16):  # three rounds, as bench.lossy_transfers does with MAVSDK
            plan = square(n)
            up = upload_plan(session.link, plan)
            got, down = download_plan(session.link)
            assert got == plan  # every field
            stored = session.vehicle.server.endpoint.mission.items
            assert len(stored) == n
            resent.append((up, down))
        assert sum(u + d for u, d in resent) > 0  # the loss did cost something
    finally:
        session.close()


def test_an_item_the_vehicle_cannot_fly_is_refused_with_its_reason():
    session = open_session(None, math.inf)
    try:
        frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        pole = PlanItem(mavlink.MAV_CMD_NAV_WAYPOINT, frame, 950_000_000, 0, 5.0)  # 95 deg N
        with pytest.raises(MissionTransferError, match=r"refused \(invalid param5 x\)"):
            upload_plan(session.link, [*square(2), pole])
        assert upload_plan(session.link, []) == 0  # an empty plan clears it
        assert download_plan(session.link) == ([], 0)
    finally:
        session.close()
