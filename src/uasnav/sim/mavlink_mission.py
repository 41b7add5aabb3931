"""The MAVLink mission protocol, vehicle side: upload, download, clear, set current.

Upload: client ``MISSION_COUNT`` -> vehicle ``MISSION_REQUEST_INT(seq)`` for each item -> client
``MISSION_ITEM_INT`` -> ... -> vehicle ``MISSION_ACK``. The vehicle re-requests an item that
does not arrive within :data:`REQUEST_TIMEOUT_S` (link time), at most :data:`MAX_RETRIES`
times, then abandons the transfer (as PX4). Download: ``MISSION_REQUEST_LIST`` ->
``MISSION_COUNT`` -> ``MISSION_REQUEST_INT`` -> ``MISSION_ITEM_INT`` ... -> ``MISSION_ACK``.
Mission type 0 (the flight plan) goes to the commander; fence (1) and rally (2) lists are
stored and served (QGroundControl asks for them) but not flown.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink2

from uasnav.sim.commander import Commander
from uasnav.sim.mission_items import GLOBAL_FRAMES, MissionItem, deg_e7
from uasnav.sim.mission_progress import MAX_MISSION_ITEMS

logger = logging.getLogger(__name__)

M = mavlink2
REQUEST_TIMEOUT_S = 0.5
MAX_RETRIES = 5
MISSION_TYPE_MISSION = 0
MISSION_TYPE_FENCE = int(M.MAV_MISSION_TYPE_FENCE)
MISSION_TYPE_ALL = 255

Address = tuple[int, int]  # (system id, component id) of the client
Send = Callable[[mavlink2.MAVLink_message], None]


@dataclass
class _Upload:
    client: Address
    mission_type: int
    count: int
    items: list[MissionItem]
    last_activity_s: float
    send: Send
    mav: mavlink2.MAVLink
    retries: int = 0


def item_from_message(msg: mavlink2.MAVLink_message) -> MissionItem:
    """A stored item from MISSION_ITEM_INT or the float MISSION_ITEM (degrees -> deg_e7)."""
    if msg.get_type() == "MISSION_ITEM_INT":
        x, y = int(msg.x), int(msg.y)
    elif msg.frame in GLOBAL_FRAMES:
        x, y = deg_e7(float(msg.x)), deg_e7(float(msg.y))
    else:
        x = int(msg.x) if math.isfinite(msg.x) else 0
        y = int(msg.y) if math.isfinite(msg.y) else 0
    return MissionItem(
        seq=int(msg.seq),
        frame=int(msg.frame),
        command=int(msg.command),
        current=int(msg.current),
        autocontinue=int(msg.autocontinue),
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        x=x,
        y=y,
        z=float(msg.z),
        mission_type=int(getattr(msg, "mission_type", 0)),
    )


class MissionProtocol:
    """Per-vehicle mission transfer state (one upload at a time, as PX4)."""

    def __init__(self, commander: Commander) -> None:
        self.commander = commander
        self._upload: _Upload | None = None
        self._other_lists: dict[int, list[MissionItem]] = {1: [], 2: []}
        self.uploads_completed = 0

    def _items(self, mission_type: int) -> list[MissionItem]:
        if mission_type == MISSION_TYPE_MISSION:
            return self.commander.mission_items
        return self._other_lists.get(mission_type, [])

    def handle(
        self, msg: mavlink2.MAVLink_message, client: Address, mav: mavlink2.MAVLink, send: Send, now_s: float
    ) -> bool:
        """Handle a mission message; False when ``msg`` is not part of the mission protocol."""
        kind = msg.get_type()
        sysid, compid = client
        mission_type = int(getattr(msg, "mission_type", 0))
        if kind == "MISSION_COUNT":
            count = int(msg.count)
            if mission_type not in (0, 1, 2):
                send(mav.mission_ack_encode(sysid, compid, M.MAV_MISSION_UNSUPPORTED, mission_type))
                return True
            if count > MAX_MISSION_ITEMS:
                send(mav.mission_ack_encode(sysid, compid, M.MAV_MISSION_NO_SPACE, mission_type))
                return True
            if count == 0:
                self._commit(mission_type, [], client, mav, send)
                return True
            self._upload = _Upload(client, mission_type, count, [], now_s, send, mav)
            send(mav.mission_request_int_encode(sysid, compid, 0, mission_type))
            return True
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            up = self._upload
            if up is None or up.client != client or up.mission_type != mission_type:
                # PX4 NACKs items outside a transfer.
                send(mav.mission_ack_encode(sysid, compid, M.MAV_MISSION_OPERATION_CANCELLED, mission_type))
                return True
            seq = int(msg.seq)
            expected = len(up.items)
            if seq == expected:
                up.items.append(item_from_message(msg))
                up.last_activity_s = now_s
                up.retries = 0
                if len(up.items) == up.count:
                    self._upload = None
                    self._commit(mission_type, up.items, client, mav, send)
                else:
                    send(mav.mission_request_int_encode(sysid, compid, len(up.items), mission_type))
            elif seq < expected:
                # A retransmission of an item we already have: ask again for the one we need.
                send(mav.mission_request_int_encode(sysid, compid, expected, mission_type))
            else:
                send(mav.mission_ack_encode(sysid, compid, M.MAV_MISSION_INVALID_SEQUENCE, mission_type))
            return True
        if kind == "MISSION_REQUEST_LIST":
            items = self._items(mission_type)
            send(mav.mission_count_encode(sysid, compid, len(items), mission_type))
            return True
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            items = self._items(mission_type)
            seq = int(msg.seq)
            if not 0 <= seq < len(items):
                send(mav.mission_ack_encode(sysid, compid, M.MAV_MISSION_INVALID_SEQUENCE, mission_type))
                return True
            item = items[seq]
            current = 1 if (mission_type == 0 and seq == self.commander.status().mission_current) else 0
            if kind == "MISSION_REQUEST_INT":
                send(
                    mav.mission_item_int_encode(
                        sysid,
                        compid,
                        seq,
                        item.frame,
                        item.command,
                        current,
                        item.autocontinue,
                        item.param1,
                        item.param2,
                        item.param3,
                        item.param4,
                        item.x,
                        item.y,
                        item.z,
                        mission_type,
                    )
                )
            else:
                global_frame = item.frame in GLOBAL_FRAMES
                x = item.x * 1e-7 if global_frame else float(item.x)
                y = item.y * 1e-7 if global_frame else float(item.y)
                send(
                    mav.mission_item_encode(
                        sysid,
                        compid,
                        seq,
                        item.frame,
                        item.command,
                        current,
                        item.autocontinue,
                        item.param1,
                        item.param2,
                        item.param3,
                        item.param4,
                        x,
                        y,
                        item.z,
                        mission_type,
                    )
                )
            return True
        if kind == "MISSION_ACK":
            return True  # end of a download; nothing to do
        if kind == "MISSION_CLEAR_ALL":
            types = (0, 1, 2) if mission_type == MISSION_TYPE_ALL else (mission_type,)
            for t in types:
                if t == MISSION_TYPE_MISSION:
                    self.commander.clear_mission()
                elif t in self._other_lists:
                    self._other_lists[t] = []
                    if t == MISSION_TYPE_FENCE:
                        self.commander.set_fence([])
            send(mav.mission_ack_encode(sysid, compid, M.MAV_MISSION_ACCEPTED, mission_type))
            return True
        if kind == "MISSION_SET_CURRENT":
            self.commander.set_mission_current(int(msg.seq))
            return True
        return False

    def _commit(
        self, mission_type: int, items: list[MissionItem], client: Address, mav: mavlink2.MAVLink, send: Send
    ) -> None:
        if mission_type == MISSION_TYPE_MISSION:
            result = self.commander.set_mission(items)
        else:
            result = (
                self.commander.set_fence(items)
                if mission_type == MISSION_TYPE_FENCE
                else M.MAV_MISSION_ACCEPTED
            )
            if result == M.MAV_MISSION_ACCEPTED:
                self._other_lists[mission_type] = list(items)
        if result == M.MAV_MISSION_ACCEPTED:
            self.uploads_completed += 1
            logger.info("mission type %d uploaded: %d items", mission_type, len(items))
        send(mav.mission_ack_encode(client[0], client[1], result, mission_type))

    def tick(self, now_s: float) -> None:
        """Re-request a missing item; give the transfer up after :data:`MAX_RETRIES`."""
        up = self._upload
        if up is None or now_s - up.last_activity_s < REQUEST_TIMEOUT_S:
            return
        mav, send = up.mav, up.send
        if up.retries >= MAX_RETRIES:
            logger.warning(
                "mission upload from %s abandoned at item %d/%d", up.client, len(up.items), up.count
            )
            send(
                mav.mission_ack_encode(
                    up.client[0], up.client[1], M.MAV_MISSION_OPERATION_CANCELLED, up.mission_type
                )
            )
            self._upload = None
            return
        up.retries += 1
        up.last_activity_s = now_s
        send(mav.mission_request_int_encode(up.client[0], up.client[1], len(up.items), up.mission_type))


__all__ = ["MissionProtocol", "item_from_message"]
