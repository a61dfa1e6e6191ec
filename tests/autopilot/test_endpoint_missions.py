"""The mission protocol through the endpoint, in lockstep: upload, download and clear, lost
and repeated items, a bad item, a four-waypoint mission flown, and the current item set."""

import math

import pytest

from common.mavlink.px4 import Px4Mode
from tests.autopilot.endpoint_harness import ACCEPTED, DENIED, M, mode_of
from tests.autopilot.mavlink_client import Client


def square_mission(c: Client, side_m: float = 4.0, alt: float = 3.0) -> list:
    lat0, lon0 = 31.0252, 121.4337
    dlat = side_m / 110_850
    dlon = side_m / (111_320 * math.cos(math.radians(lat0)))
    pts = [(lat0 + dlat, lon0), (lat0 + dlat, lon0 + dlon), (lat0, lon0 + dlon), (lat0, lon0)]
    items = [
        M.MAVLink_mission_item_int_message(
            1,
            1,
            i,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            M.MAV_CMD_NAV_WAYPOINT,
            0,
            1,
            0,
            0,
            0,
            math.nan,
            round(lat * 1e7),
            round(lon * 1e7),
            alt,
            0,
        )
        for i, (lat, lon) in enumerate(pts)
    ]
    return items


def upload(c: Client, items: list, drop_first_request_of: int | None = None) -> object:
    c.conn.mav.mission_count_send(1, 1, len(items), 0)
    dropped = False
    again = None
    while True:
        m = again or c.wait("MISSION_REQUEST_INT", timeout=10)
        again = None
        if m.seq == drop_first_request_of and not dropped:
            dropped = True  # the item got lost: after its timeout the vehicle asks again
            again = next(x for x in c.run(0.3) if x.get_type() == "MISSION_REQUEST_INT")
            assert again.seq == m.seq
            continue
        c.conn.mav.send(items[m.seq])
        if m.seq == len(items) - 1:
            return c.wait("MISSION_ACK")


def test_mission_upload_download_clear(sim):
    _, c = sim
    items = square_mission(c)
    assert upload(c, items).type == M.MAV_MISSION_ACCEPTED
    c.conn.mav.mission_request_list_send(1, 1, 0)
    count = c.wait("MISSION_COUNT")
    assert count.count == 4 and count.mission_type == 0
    for i in range(4):
        c.conn.mav.mission_request_int_send(1, 1, i, 0)
        got = c.wait("MISSION_ITEM_INT")
        assert (got.seq, got.x, got.y, got.z) == (i, items[i].x, items[i].y, items[i].z)
    c.conn.mav.mission_ack_send(1, 1, 0, 0)
    c.conn.mav.mission_request_list_send(1, 1, 1)  # geofence: none
    assert c.wait("MISSION_COUNT").count == 0
    c.conn.mav.mission_clear_all_send(1, 1, 0)
    assert c.wait("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    c.conn.mav.mission_request_list_send(1, 1, 0)
    assert c.wait("MISSION_COUNT").count == 0


def test_a_lost_mission_item_is_asked_for_again(sim):
    vehicle, c = sim
    items = square_mission(c)
    ack = upload(c, items, drop_first_request_of=2)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    assert vehicle.server.endpoint.mission.retries == 1


def test_a_last_item_sent_again_gets_the_ack_again(sim):
    # the ground station missed the MISSION_ACK and sends the last item again (MAVSDK does):
    # PX4 answers with the ACK again; without it MAVSDK's upload times out on a lossy link
    _, c = sim
    items = square_mission(c)
    assert upload(c, items).type == M.MAV_MISSION_ACCEPTED
    c.conn.mav.send(items[-1])
    assert c.wait("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED


def test_a_bad_mission_item_is_refused(sim):
    _, c = sim
    items = square_mission(c)
    bad = M.MAVLink_mission_item_int_message(
        1, 1, 1, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 0, 0, 3.0, 0
    )
    c.conn.mav.mission_count_send(1, 1, 2, 0)
    assert c.wait("MISSION_REQUEST_INT").seq == 0
    c.conn.mav.send(items[0])
    assert c.wait("MISSION_REQUEST_INT").seq == 1
    c.conn.mav.send(bad)
    assert c.wait("MISSION_ACK").type == M.MAV_MISSION_UNSUPPORTED_FRAME


def test_fly_a_four_waypoint_mission(sim):
    _, c = sim
    assert upload(c, square_mission(c)).type == M.MAV_MISSION_ACCEPTED
    assert c.set_mode(4, 4).result == ACCEPTED
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    msgs = c.run(60.0)
    reached = [m.seq for m in msgs if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached[:4] == [0, 1, 2, 3]
    currents = {m.seq for m in msgs if m.get_type() == "MISSION_CURRENT"}
    assert {0, 1, 2, 3} <= currents
    lp = c.last("LOCAL_POSITION_NED")
    assert math.hypot(lp.x, lp.y) < 0.6 and -lp.z == pytest.approx(3.0, abs=0.3)
    assert mode_of(c.last("HEARTBEAT")) == Px4Mode.LOITER  # holds at the end


def test_mission_set_current(sim):
    _, c = sim
    upload(c, square_mission(c))
    c.conn.mav.mission_set_current_send(1, 1, 2)
    c.run(1.5)
    assert c.last("MISSION_CURRENT").seq == 2
    assert c.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 7).result == DENIED
