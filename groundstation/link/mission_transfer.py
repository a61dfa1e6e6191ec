"""The MAVLink mission protocol, the ground station's side: uploading a plan of mission items
to the vehicle and downloading its plan, over a `VehicleLink`, on a lossy radio.

Upload: MISSION_COUNT, then each MISSION_ITEM_INT the vehicle asks for (MISSION_REQUEST_INT,
or the legacy MISSION_REQUEST), until its MISSION_ACK. Download: MISSION_REQUEST_LIST, the
vehicle's MISSION_COUNT, then MISSION_REQUEST_INT for each item, and a MISSION_ACK. Unlike
MAVSDK, which resends nothing once the last item is out, a wait that times out sends the
last message again, whatever it was: the count, an item, the last item (which PX4 and the
simulated vehicle answer with their ACK again, so a lost final ACK costs one round trip),
the request list or an item's request. A message is sent at most `TRIES` times. Each
transfer returns the number of messages sent again, so that a bad link's cost can be counted.
Only the mission plan (MAV_MISSION_TYPE_MISSION) is handled.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from common.mavlink.dialect import Message, mavlink
from groundstation.link.vehicle_link import VehicleLink

__all__ = ["MissionTransferError", "PlanItem", "download_plan", "upload_plan"]

M = mavlink
ANSWER_TIMEOUT = 0.5
"""[s of wall time] How long to wait for the vehicle's next message before sending again."""
TRIES = 10
"""Sends of one message before the transfer is given up (at a fifth lost each way a round
trip fails 36% of the time: all 10 fail once in 30,000)."""
ANSWERS_PER_ITEM = 30
"""An upload is given up after this many answers per item (and one more item's worth) without
ending: more than the vehicle's own re-requests of one item (25), so a lossy link is not
cut short, but a vehicle that asks for the same item for ever, or acknowledges every
MISSION_COUNT without asking for an item, does not hold the ground station for ever."""
MISSION = M.MAV_MISSION_TYPE_MISSION
RESULTS = {
    value: entry.name.removeprefix("MAV_MISSION_").lower().replace("_", " ")
    for value, entry in M.enums["MAV_MISSION_RESULT"].items()
}
"""MISSION_ACK's result, in words ("unsupported frame", "invalid param7", ...)."""


class MissionTransferError(Exception):
    """An upload or download that the vehicle refused or never finished answering."""


@dataclass(frozen=True)
class PlanItem:
    """One mission item as MISSION_ITEM_INT carries it (x, y: degrees x 1e7 in global
    frames; z metres)."""

    command: int
    frame: int
    x: int
    y: int
    z: float
    params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    autocontinue: bool = True

    @classmethod
    def from_msg(cls, msg: Message) -> PlanItem:
        """From a MISSION_ITEM_INT."""
        p = (msg.param1, msg.param2, msg.param3, msg.param4)
        return cls(msg.command, msg.frame, msg.x, msg.y, msg.z, p, bool(msg.autocontinue))

    def message(self, target: tuple[int, int], seq: int) -> Message:
        """As MISSION_ITEM_INT number `seq` for `target` (system, component)."""
        return M.MAVLink_mission_item_int_message(
            *target,
            seq,
            self.frame,
            self.command,
            0,
            int(self.autocontinue),
            *self.params,
            self.x,
            self.y,
            self.z,
            MISSION,
        )


def _exchange(
    link: VehicleLink, msg: Message, answer: Callable[[Message], bool], what: str
) -> tuple[Message, int]:
    """Send `msg` until an answer that `answer` accepts comes; (the answer, resends)."""
    ours = _ours(link)
    reply, resent = link.exchange(msg, lambda m: answer(m) and ours(m), ANSWER_TIMEOUT, TRIES)
    if reply is None:
        raise MissionTransferError(f"{what}: no answer from the vehicle after {TRIES} tries")
    return reply, resent


def _mission(msg: Message, *kinds: str) -> bool:
    return msg.get_type() in kinds and getattr(msg, "mission_type", 0) == MISSION


def _ours(link: VehicleLink) -> Callable[[Message], bool]:
    """Addressed to this ground station (or to all): the vehicle's answers to another one's
    transfer are not answers to ours."""
    return lambda m: (
        getattr(m, "target_system", 0) in (0, link.sysid)
        and getattr(m, "target_component", 0) in (0, link.compid)
    )


def _refused(ack: Message, what: str) -> MissionTransferError:
    return MissionTransferError(f"{what}: refused ({RESULTS.get(ack.type, ack.type)})")


def upload_plan(link: VehicleLink, items: list[PlanItem]) -> int:
    """Give the vehicle `items` as its mission plan; returns the messages sent again.
    Raises MissionTransferError with the vehicle's reason when it refuses an item."""
    target = link.vehicle_id()
    msg: Message = M.MAVLink_mission_count_message(*target, len(items), MISSION)
    resent = 0
    for _ in range(ANSWERS_PER_ITEM * (len(items) + 1)):
        reply, again = _exchange(
            link,
            msg,
            lambda m: _mission(m, "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"),
            "mission upload",
        )
        resent += again
        if reply.get_type() == "MISSION_ACK":
            if reply.type != M.MAV_MISSION_ACCEPTED:
                raise _refused(reply, "mission upload")
            if items and msg.get_type() == "MISSION_COUNT":
                continue  # an ACK left over from an earlier transfer: ask again
            return resent
        if not 0 <= reply.seq < len(items):
            raise MissionTransferError(f"mission upload: the vehicle asked for item {reply.seq}")
        msg = items[reply.seq].message(target, reply.seq)
    raise MissionTransferError(
        f"mission upload: no end after {ANSWERS_PER_ITEM * (len(items) + 1)} answers"
    )


def download_plan(link: VehicleLink) -> tuple[list[PlanItem], int]:
    """The vehicle's mission plan, and the messages sent again to get it."""
    target = link.vehicle_id()
    ask = M.MAVLink_mission_request_list_message(*target, MISSION)
    count, resent = _exchange(link, ask, lambda m: _mission(m, "MISSION_COUNT"), "mission download")
    items = []
    for seq in range(count.count):

        def is_item(m: Message, seq: int = seq) -> bool:
            return _mission(m, "MISSION_ITEM_INT") and m.seq == seq

        request = M.MAVLink_mission_request_int_message(*target, seq, MISSION)
        item, again = _exchange(link, request, is_item, f"mission download, item {seq}")
        items.append(PlanItem.from_msg(item))
        resent += again
    link.send(M.MAVLink_mission_ack_message(*target, M.MAV_MISSION_ACCEPTED, MISSION))
    return items, resent
