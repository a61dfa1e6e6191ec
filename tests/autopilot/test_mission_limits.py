"""The mission protocol's limits (#27): a plan larger than the vehicle stores is refused with
MAV_MISSION_NO_SPACE, as PX4 refuses one beyond its storage; an upload belongs to the (link,
system, component) that sent its MISSION_COUNT, so an item from anyone else is ignored and
counted, and only the owner hears the upload's requests and its ACK. In process, two links
of one endpoint, each with a client of its own."""

from __future__ import annotations

import math

import pytest

from autopilot.endpoint import Px4Endpoint
from autopilot.mission import MAX_ITEMS
from common.mavlink.dialect import Message, mavlink
from common.mavlink.links import Link
from sim.backend import SimBackend
from sim.vehicle import SimVehicle
from tests.boundaries import pack
from tests.fuzzing import ENCODER, HOME, SYSID, EndpointRig

M = mavlink
SPOOFER = M.MAVLink(None, srcSystem=255, srcComponent=190)  # the ground station's own ids


def waypoint(seq: int, north_m: float) -> Message:
    lat = HOME[0] + north_m / 110_850
    return M.MAVLink_mission_item_int_message(
        SYSID, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, 0, 1,
        0, 0, 0, math.nan, round(lat * 1e7), round(HOME[1] * 1e7), 3.0, 0,
    )  # fmt: skip


@pytest.fixture
def links():
    """The ground station's rig on one link, a spoofer's on the other, one endpoint."""
    vehicle = SimVehicle(seed=1)
    backend = SimBackend(vehicle)
    both = [Link("udpin:127.0.0.1:0", SYSID, 1) for _ in range(2)]
    ep = Px4Endpoint(backend, both, sysid=SYSID, origin=HOME, now=vehicle.time)

    def advance() -> None:
        backend.advance(20)
        ep.tick()

    gcs, spoofer = (EndpointRig(ep, link, advance) for link in both)
    yield gcs, spoofer
    gcs.close()
    spoofer._sock.close()


def kinds(replies: list[Message], *names: str) -> list[Message]:
    return [r for r in replies if r.get_type() in names]


def test_a_plan_beyond_the_vehicles_storage_is_refused_no_space(links):
    gcs, _ = links
    ep = gcs.endpoint
    gcs.exchange(pack(M.MAVLink_mission_count_message(SYSID, 1, 1, 0), ENCODER))
    gcs.exchange(pack(waypoint(0, 5.0), ENCODER))
    assert len(ep.mission.items) == 1
    for count in (MAX_ITEMS + 1, 65535):
        got = gcs.exchange(pack(M.MAVLink_mission_count_message(SYSID, 1, count, 0), ENCODER))
        acks = kinds(got, "MISSION_ACK", "MISSION_REQUEST_INT")
        assert [a.get_type() for a in acks] == ["MISSION_ACK"], got
        assert acks[0].type == M.MAV_MISSION_NO_SPACE
        assert len(ep.mission.items) == 1 and not ep.mission.uploading  # the plan kept
    got = gcs.exchange(pack(M.MAVLink_mission_count_message(SYSID, 1, MAX_ITEMS, 0), ENCODER))
    assert [r.seq for r in kinds(got, "MISSION_REQUEST_INT")] == [0]  # as many as it holds


def test_an_upload_takes_items_only_from_the_peer_that_began_it(links):
    gcs, spoofer = links
    ep = gcs.endpoint
    got = gcs.exchange(pack(M.MAVLink_mission_count_message(SYSID, 1, 1, 0), ENCODER))
    assert [r.seq for r in kinds(got, "MISSION_REQUEST_INT")] == [0]
    # the spoofer, with the ground station's ids on the other link, answers first
    got = spoofer.exchange(pack(waypoint(0, 900.0), SPOOFER))
    assert not kinds(got, "MISSION_ACK", "MISSION_REQUEST_INT")
    assert ep.mission.items == [] and ep.mission.uploading and ep.mission.ignored == 1
    # nor may it take the upload over, or clear it, while it runs: busy
    for msg in (
        M.MAVLink_mission_count_message(SYSID, 1, 1, 0),
        M.MAVLink_mission_clear_all_message(SYSID, 1, 0),
    ):
        got = spoofer.exchange(pack(msg, SPOOFER))
        assert [a.type for a in kinds(got, "MISSION_ACK")] == [M.MAV_MISSION_ERROR]
        assert ep.mission.uploading and ep.mission.ignored
    # the owner's item is the one stored, and the ACK is the owner's alone
    got = gcs.exchange(pack(waypoint(0, 5.0), ENCODER))
    assert [a.type for a in kinds(got, "MISSION_ACK")] == [M.MAV_MISSION_ACCEPTED]
    assert not kinds(spoofer.replies(), "MISSION_ACK")
    assert [it.x for it in ep.mission.items] == [waypoint(0, 5.0).x]
    assert ep.mission.ignored == 3 and ep.counters.faults == 0


def test_once_the_upload_ended_anyone_may_begin_the_next(links):
    gcs, spoofer = links
    ep = gcs.endpoint
    gcs.exchange(pack(M.MAVLink_mission_count_message(SYSID, 1, 1, 0), ENCODER))
    gcs.exchange(pack(waypoint(0, 5.0), ENCODER))
    other = M.MAVLink(None, srcSystem=254, srcComponent=190)  # another ground station
    got = spoofer.exchange(pack(M.MAVLink_mission_count_message(SYSID, 1, 1, 0), other))
    assert [r.seq for r in kinds(got, "MISSION_REQUEST_INT")] == [0]
    got = spoofer.exchange(pack(waypoint(0, 7.0), other))
    assert [a.type for a in kinds(got, "MISSION_ACK")] == [M.MAV_MISSION_ACCEPTED]
    assert [it.x for it in ep.mission.items] == [waypoint(0, 7.0).x]
