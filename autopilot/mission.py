"""Missions: the stored plan and the MAVLink mission protocol (upload, download, clear, set
current), enough for QGroundControl, MAVProxy and MAVSDK's mission plugin.

`MissionItem` is one MISSION_ITEM_INT, kept as sent. `MissionTransfer` runs the vehicle's
side of the protocol: on MISSION_COUNT it requests every item with MISSION_REQUEST_INT,
re-requests one that does not come within `ITEM_TIMEOUT` (up to `RETRIES` times), checks each
(sequence, frame, command, coordinates) and ends with MISSION_ACK; on MISSION_REQUEST_LIST it
answers MISSION_COUNT and then each requested item. Only the mission type 0 is stored; fence
and rally plans are answered as empty and refused on upload (AUTOPILOT_VERSION does not claim
them). Time is passed in (`now`), so timeouts follow the vehicle's clock.

An upload belongs to the (link, system, component) whose MISSION_COUNT began it: items from
anyone else are ignored and counted (`ignored`), another MISSION_COUNT or MISSION_CLEAR_ALL
is answered busy (MAV_MISSION_ERROR) while it runs, and its requests and ACK go to its owner
only. A plan of more than `MAX_ITEMS` is refused with MAV_MISSION_NO_SPACE, as PX4 refuses
one beyond its storage; an item whose numbers are absurd (an altitude beyond
`limits.FARTHEST`, an infinite speed) with the MAV_MISSION_RESULT naming the field.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from autopilot.limits import FARTHEST, FASTEST
from common.frames import geodetic_to_local
from common.mavlink.dialect import Message, mavlink

__all__ = ["MAX_ITEMS", "MissionItem", "MissionTransfer", "item_target_enu"]

ITEM_TIMEOUT = 0.2
"""Seconds to wait for a requested item before asking again (PX4: 0.25 s,
MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT in mavlink_mission.h). MAVSDK counts each 0.5 s
without a request as one of its 5 tries of the item it sent last
(UploadWorkItem::process_timeout), so two re-requests must fit in 0.5 s: a vehicle asking
again every second let a link losing a fifth each way spend them all (7 of 12 uploads timed
out in bench/lossy_transfers.py; 2, each a lost final ACK, at 0.2 s)."""
RETRIES = 25
"""Re-requests of one item before the upload is given up: 5 s without it, as PX4 gives up
after MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT (5 s) with nothing received."""
MAX_ITEMS = 500
"""The most items a plan may have: a MISSION_COUNT beyond is answered MAV_MISSION_NO_SPACE,
as PX4 answers a count beyond its storage (`current_max_item_count()` in
mavlink_mission.cpp: NUM_MISSIONS_SUPPORTED of navigation.h, 2000 items on a flight
controller's SD card, 50 on a memory-constrained board, 65534 in its simulator). 500 waypoints
are hours of flight for a Hummingbird; 65,535 took 40 s and 27 MiB to upload (#27)."""

NAV_COMMANDS = {
    mavlink.MAV_CMD_NAV_WAYPOINT,
    mavlink.MAV_CMD_NAV_TAKEOFF,
    mavlink.MAV_CMD_NAV_LAND,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM,
    mavlink.MAV_CMD_NAV_LOITER_TIME,
}
NAV_LAST = 100
"""MAV_CMD ids below this are navigation commands (NAV_*)."""
GLOBAL_FRAMES = {
    mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
}
RELATIVE_FRAMES = {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}


NOT_A_COORDINATE = 2**31
"""x or y of a legacy MISSION_ITEM whose float degrees are not a number (out of range)."""


@dataclass(frozen=True)
class MissionItem:
    """One mission item as MISSION_ITEM_INT carries it (x, y: degrees x 1e7 in global frames)."""

    seq: int
    frame: int
    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    autocontinue: int = 1

    @classmethod
    def from_msg(cls, msg: Message) -> MissionItem:
        """From MISSION_ITEM_INT, or legacy MISSION_ITEM (float degrees)."""
        if msg.get_type() == "MISSION_ITEM":
            # degrees as floats; NaN or infinite: out of range, refused as invalid coordinates
            x, y = (
                round(v * 1e7) if math.isfinite(v) else NOT_A_COORDINATE for v in (msg.x, msg.y)
            )
        else:
            x, y = msg.x, msg.y
        return cls(
            msg.seq,
            msg.frame,
            msg.command,
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            int(x),
            int(y),
            float(msg.z),
            msg.autocontinue,
        )

    def problem(self) -> str | None:
        """Why this item cannot be flown, or None (MAVLink's MAV_MISSION_RESULT reasons).

        A navigation command this vehicle cannot fly is refused; other commands (camera,
        gimbal, conditions) do not change the path and are accepted, then skipped in flight.
        An altitude beyond `limits.FARTHEST`, either way, is refused too (a waypoint
        however far away is a plan, as PX4 takes it: the geofence is the flight's).
        """
        if self.command < NAV_LAST and self.command not in NAV_COMMANDS:
            return "unsupported command"
        speed = self.param2  # of DO_CHANGE_SPEED; NaN, -1: no change
        if self.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and (
            math.isinf(speed) or speed > FASTEST
        ):
            return "invalid speed"
        if self.command in NAV_COMMANDS and self.command != mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if self.frame not in GLOBAL_FRAMES:
                return "unsupported frame"
            if not (math.isfinite(self.z) and abs(self.z) <= FARTHEST):
                return "invalid altitude"
            lat, lon = self.x * 1e-7, self.y * 1e-7
            if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                return "invalid coordinates"
        return None


def item_target_enu(
    item: MissionItem, origin: tuple[float, float, float], home_alt_amsl: float
) -> np.ndarray:
    """The local ENU position a navigation item flies to (lat/lon 0/0 or NaN: none, NaN)."""
    alt = item.z + home_alt_amsl if item.frame in RELATIVE_FRAMES else item.z
    if item.x == 0 and item.y == 0:
        up = geodetic_to_local(origin[0], origin[1], alt, origin)[2]
        return np.array([math.nan, math.nan, up])
    return geodetic_to_local(item.x * 1e-7, item.y * 1e-7, alt, origin)


Send = Callable[[Message], None]
"""Sends a MAVLink message back on the link the protocol runs on."""
Peer = tuple[object, int, int]
"""Who sent a message: (the link it came on, its system, its component)."""
PROBLEM_RESULTS = {
    "unsupported command": mavlink.MAV_MISSION_UNSUPPORTED,
    "unsupported frame": mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
    "invalid speed": mavlink.MAV_MISSION_INVALID_PARAM2,
    "invalid altitude": mavlink.MAV_MISSION_INVALID_PARAM7,
    "invalid coordinates": mavlink.MAV_MISSION_INVALID_PARAM5_X,
}
"""The MISSION_ACK result of each reason an item is refused for."""


def _unsent(msg: Message) -> None:
    """Where requests would go with no upload under way (none are sent then)."""


class MissionTransfer:
    """The vehicle side of one mission upload or download at a time."""

    def __init__(self, on_new_plan: Callable[[list[MissionItem]], None]) -> None:
        self.items: list[MissionItem] = []
        self._on_new_plan = on_new_plan
        self._upload: list[MissionItem | None] | None = None
        self._owner: Peer = (None, 0, 0)
        """Who began the upload under way, or the last one."""
        self._send: Send = _unsent  # the owner's, while an upload runs
        self._asked_seq = -1
        self._asked_at = 0.0
        self._tries = 0
        self.retries = 0
        """Items asked for again after a timeout (for tests and logs)."""
        self.ignored = 0
        """Mission messages ignored or answered busy because they came from another peer
        than the owner of the upload under way."""

    @property
    def uploading(self) -> bool:
        """An upload is in progress."""
        return self._upload is not None

    def _ack(self, send: Send, peer: Peer, result: int, mission_type: int = 0) -> None:
        send(mavlink.MAVLink_mission_ack_message(peer[1], peer[2], result, mission_type))

    def _request(self, seq: int, now: float) -> None:
        self._asked_seq, self._asked_at = seq, now
        self._send(
            mavlink.MAVLink_mission_request_int_message(
                self._owner[1], self._owner[2], seq, mavlink.MAV_MISSION_TYPE_MISSION
            )
        )

    def _busy(self, who: Peer) -> bool:
        """An upload runs, and `who` is not its owner."""
        if self._upload is None or who == self._owner:
            return False
        self.ignored += 1
        return True

    def handle(self, msg: Message, send: Send, now: float, link: object = None) -> None:
        """Process one mission-protocol message from its sender (system/component) on `link`
        (any object naming the link it came on: uploads are tied to it)."""
        kind = msg.get_type()
        who: Peer = (link, msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = getattr(msg, "mission_type", 0)
        if kind == "MISSION_COUNT":
            if mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
                self._ack(send, who, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
            elif self._busy(who):  # PX4: "WPM: REJ. CMD: Busy"
                self._ack(send, who, mavlink.MAV_MISSION_ERROR)
            elif msg.count > MAX_ITEMS:
                self._upload = None
                self._ack(send, who, mavlink.MAV_MISSION_NO_SPACE)
            else:
                self._owner, self._send = who, send
                if msg.count == 0:
                    self._finish([])
                    return
                self._upload = [None] * msg.count
                self._tries = 0
                self._request(0, now)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._receive_item(MissionItem.from_msg(msg), mission_type, send, who, now)
        elif kind == "MISSION_REQUEST_LIST":
            count = len(self.items) if mission_type == mavlink.MAV_MISSION_TYPE_MISSION else 0
            send(mavlink.MAVLink_mission_count_message(who[1], who[2], count, mission_type))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._send_item(msg.seq, kind == "MISSION_REQUEST_INT", send, who, mission_type)
        elif kind == "MISSION_CLEAR_ALL":
            if self._busy(who):  # PX4: "WPM: IGN CLEAR CMD: Busy"
                self._ack(send, who, mavlink.MAV_MISSION_ERROR, mission_type)
                return
            if mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
                self.items = []
                self._upload = None
                self._on_new_plan([])
            self._ack(send, who, mavlink.MAV_MISSION_ACCEPTED, mission_type)

    def _receive_item(
        self, item: MissionItem, mission_type: int, send: Send, who: Peer, now: float
    ) -> None:
        if self._upload is None and who == self._owner and item.seq == len(self.items) - 1:
            # the last item again after the upload ended: the ground station missed the
            # ACK; say it again, as PX4 does (mavlink_mission.cpp, state IDLE)
            self._ack(send, who, mavlink.MAV_MISSION_ACCEPTED)
            return
        if self._upload is None:
            return  # not uploading: ignore as PX4 does
        if who != self._owner:
            self.ignored += 1  # someone else's: ignored, as PX4 does ("partner id mismatch")
            return
        if mission_type != mavlink.MAV_MISSION_TYPE_MISSION:  # PX4: "Unexpected mission type"
            self._ack(self._send, who, mavlink.MAV_MISSION_ERROR, mission_type)
            return
        if item.seq != self._asked_seq:
            return  # a duplicate or an item we did not ask for yet
        problem = item.problem()
        if problem is not None:
            self._upload = None
            self._ack(self._send, who, PROBLEM_RESULTS[problem])
            return
        self._upload[item.seq] = item
        self._tries = 0
        if item.seq + 1 < len(self._upload):
            self._request(item.seq + 1, now)
        else:
            self._finish([it for it in self._upload if it is not None])

    def _finish(self, items: list[MissionItem]) -> None:
        self._upload = None
        self.items = items
        self._on_new_plan(items)
        self._ack(self._send, self._owner, mavlink.MAV_MISSION_ACCEPTED)

    def _send_item(self, seq: int, as_int: bool, send: Send, who: Peer, mission_type: int) -> None:
        if mission_type != mavlink.MAV_MISSION_TYPE_MISSION or not 0 <= seq < len(self.items):
            self._ack(send, who, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)
            return
        it = self.items[seq]
        x: float
        y: float
        if as_int:
            make, x, y = mavlink.MAVLink_mission_item_int_message, it.x, it.y
        else:  # legacy MISSION_ITEM: degrees as floats
            make, x, y = mavlink.MAVLink_mission_item_message, it.x * 1e-7, it.y * 1e-7
        send(
            make(
                who[1],
                who[2],
                it.seq,
                it.frame,
                it.command,
                0,
                it.autocontinue,
                it.param1,
                it.param2,
                it.param3,
                it.param4,
                x,
                y,
                it.z,
                mission_type,
            )
        )

    def tick(self, now: float) -> None:
        """Re-request a late item; give up (MISSION_ACK error) after `RETRIES`."""
        if self._upload is None or now - self._asked_at < ITEM_TIMEOUT:
            return
        if self._tries >= RETRIES:
            self._upload = None
            self._ack(self._send, self._owner, mavlink.MAV_MISSION_OPERATION_CANCELLED)
            return
        self._tries += 1
        self.retries += 1
        self._request(self._asked_seq, now)
