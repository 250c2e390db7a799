"""Vehicle side of the MAVLink mission protocol (mission, fence, rally) for one mock vehicle.

Upload: MISSION_COUNT -> MISSION_REQUEST_INT (PX4) / MISSION_REQUEST (ArduPilot) per seq, resent
every 0.25 s, given up after 5 s without progress -> MISSION_ACK with a MAV_MISSION_RESULT.
Download: MISSION_REQUEST_LIST -> MISSION_COUNT -> items on request (MISSION_ITEM_INT for
MISSION_REQUEST_INT, MISSION_ITEM for the deprecated MISSION_REQUEST).  PX4 uploads are atomic
(the old mission survives a failed upload) and PX4 keeps what it is sent but for a few params
(:func:`sitl_mock.px4_storage.px4_stored`: yaw wrapped to [0, 360), no pass radius, abort altitude
or minimum pitch), spelling global frames 5/6/11 in MISSION_ITEM_INT.  ArduPilot truncates and
overwrites as items arrive, and, as a real ArduCopter does (mavlink-live.md, "What a real
ArduCopter does"):

* stores each item as :func:`sitl_mock.ap_storage.ap_stored` says (cm-truncated altitudes,
  whole-second holds, dropped waypoint radii and yaw, NAV_LAND's param4 direction bit, the frame
  of items without a position, whole-metre rally altitudes);
* holds its own home at mission item 0, whatever was sent there, and all zeros until its home is
  set: :attr:`MissionServer.home_set_s` after boot (real: 30-40 s, until the EKF has a position;
  default 0 s, home at boot, so that tests need not wait half a minute);
* refuses a mission upload with MAV_MISSION_NO_SPACE for its first :attr:`MissionServer.
  refuse_uploads_s` after boot (real: "the first second or so"; default 1 s).  No STATUSTEXT
  goes with it: the reference does not record one.  Fence and rally uploads are not refused (not
  measured).

Both figures are per vehicle (``fleet.vehicles[i].missions.home_set_s = 35``) and count from the
fleet's start (the vehicle's ``boot_s``).  Faults (item rejection, QGC MockLink failure modes)
come from the vehicle's :class:`~sitl_mock.faults.Faults`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from mission_io.items import MissionItem, MissionType
from mission_io.items import FRAME_CANON
from sitl_mock.ap_storage import ap_stored
from sitl_mock.px4_storage import int_frame, px4_stored
from sitl_mock.faults import MissionFailure
from sitl_mock.modes import Flavour

if TYPE_CHECKING:  # pragma: no cover
    from sitl_mock.vehicle import MockVehicle

log = logging.getLogger(__name__)

# MAV_MISSION_RESULT
ACCEPTED, ERROR, UNSUPPORTED_FRAME, UNSUPPORTED, NO_SPACE, INVALID = 0, 1, 2, 3, 4, 5
INVALID_PARAM1, INVALID_PARAM5, INVALID_PARAM6, INVALID_PARAM7, INVALID_SEQUENCE, DENIED = 6, 10, 11, 12, 13, 14
MISSION_TYPE_ALL = 255

RETRY_S = 0.25  # re-request an item after this long without it
GIVE_UP_S = 5.0  # abandon an upload after this long without progress

MAX_ITEMS = {MissionType.MISSION: 500, MissionType.FENCE: 64, MissionType.RALLY: 20}
AP_REFUSE_UPLOADS_S = 1.0  # ArduCopter refuses mission uploads (NO_SPACE) this long after boot [s]
AP_HOME_SET_S = 0.0  # ArduCopter's home (mission item 0) reads zeros until this long after boot [s]

FENCE_CMDS = {5001, 5002, 5003, 5004}
RALLY_CMDS = {5100}
# mission commands the mock accepts (NAV + common DO/CONDITION); anything else: UNSUPPORTED
POSITIONAL_CMDS = {16, 17, 18, 19, 21, 22, 31, 82, 84, 85}
MISSION_CMDS = POSITIONAL_CMDS | {20, 93, 112, 113, 114, 115, 159, 177, 178, 179, 181, 183, 184,
                                  189, 194, 195, 197, 200, 201, 203, 205, 206, 207, 214, 530, 531,
                                  2000, 2001, 2500, 2501, 3000}
GLOBAL_FRAMES = {0, 3, 5, 6, 10, 11}
PX4_POSITION_FRAMES = {0, 3, 5, 6}


@dataclass(slots=True)
class _Upload:
    link: Any  # the link the upload came in on
    peer: tuple[int, int]  # (sysid, compid) of the uploader
    mission_type: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    next_seq: int = 0
    last_tx_s: float = 0.0  # last request sent (wall monotonic: the protocol's retries)
    last_progress_s: float = 0.0  # last accepted item (wall monotonic)


class MissionServer:
    """Holds the vehicle's mission, fence and rally lists and serves the protocol."""

    def __init__(self, vehicle: "MockVehicle"):
        self.v = vehicle
        self.held: dict[int, list[MissionItem]] = {0: [], 1: [], 2: []}
        self._upload: _Upload | None = None
        self._last_done: tuple[Any, int, int, float] | None = None  # (link, type, last seq, t)
        self._count_seen: int = 0
        # PX4 asks for items with MISSION_REQUEST_INT once the client has used the _INT messages
        # (it starts with MISSION_REQUEST after boot: measured, conformance probe storage.items)
        self._int_mode = False
        self.refuse_uploads_s: float = AP_REFUSE_UPLOADS_S  # ArduPilot only [s after boot]
        self.home_set_s: float = AP_HOME_SET_S  # ArduPilot only [s after boot]
        if vehicle.flavour is Flavour.ARDUPILOT:
            self.held[0] = [self._home_item()]

    # -- helpers --------------------------------------------------------------------------------
    def _home_item(self) -> MissionItem:
        """ArduPilot's item 0: its home, all zeros until the home is set."""
        if self.v.uptime_s() < self.home_set_s:
            return MissionItem(seq=0, frame=0, command=16, mission_type=0)
        lat, lon, alt = self.v.home
        return MissionItem(seq=0, frame=0, command=16, current=0, autocontinue=1,
                           x=int(round(lat * 1e7)), y=int(round(lon * 1e7)), z=float(alt),
                           mission_type=0)

    def items(self, mission_type: int = 0) -> list[MissionItem]:
        return list(self.held.get(int(mission_type), []))

    def _ack(self, link, peer, mission_type: int, result: int) -> None:
        self.v.reply(link, self.v.mav.mission_ack_encode(peer[0], peer[1], result, mission_type))

    def _fail(self, mode: MissionFailure, mission_type: int, seq: int | None = None) -> bool:
        f = self.v.faults
        if not f.mission_mode_active(mode, mission_type):
            return False
        return seq is None or seq == f.mission_failure_seq

    # -- dispatch ---------------------------------------------------------------------------------
    def handle(self, msg, link, now: float) -> bool:
        """Handle a mission-protocol message; False if ``msg`` is not one."""
        t = msg.get_type()
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if t in ("MISSION_ITEM_INT", "MISSION_REQUEST_INT"):
            self._int_mode = True
        elif t in ("MISSION_ITEM", "MISSION_REQUEST"):
            self._int_mode = False
        if t == "MISSION_COUNT":
            self._on_count(msg, link, peer, now)
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._on_item(msg, link, peer, now)
        elif t == "MISSION_REQUEST_LIST":
            self._on_request_list(msg, link, peer)
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._on_request(msg, link, peer)
        elif t == "MISSION_CLEAR_ALL":
            self._on_clear(msg, link, peer)
        elif t == "MISSION_ACK":
            up = self._upload
            if (up is not None and self.v.flavour is Flavour.PX4 and not self._int_mode and int(msg.type) == UNSUPPORTED
                    and peer == up.peer):
                # MAVSDK NACKs a MISSION_REQUEST ("we only support int"): PX4 asks again with _INT
                self._int_mode = True
                self._send_request(up, now)
            # else the end of a download: nothing to keep
        elif t == "MISSION_SET_CURRENT":
            self.v.set_mission_current(int(msg.seq))
        else:
            return False
        return True

    # -- upload -----------------------------------------------------------------------------------
    def _on_count(self, msg, link, peer, now: float) -> None:
        mtype = int(getattr(msg, "mission_type", 0))
        count = int(msg.count)
        if self._fail(MissionFailure.WRITE_COUNT_NO_RESPONSE, mtype):
            return
        if self._fail(MissionFailure.WRITE_COUNT_FIRST_NO_RESPONSE, mtype):
            self._count_seen += 1
            if self._count_seen == 1:
                return
        else:
            self._count_seen = 0
        up = self._upload
        if up is not None and up.mission_type == mtype and up.count == count and up.peer == peer:
            self._send_request(up, now)  # a resent COUNT: keep the progress, ask again
            return
        if mtype not in (0, 1, 2):
            self._ack(link, peer, mtype, UNSUPPORTED)
            return
        if self._ap_home(mtype) and self.v.uptime_s() < self.refuse_uploads_s:
            self._ack(link, peer, mtype, NO_SPACE)  # ArduCopter's first second after boot
            return
        limit = MAX_ITEMS[MissionType(mtype)] + (1 if self._ap_home(mtype) else 0)
        if count > limit:
            self._ack(link, peer, mtype, NO_SPACE)
            return
        if count == 0:
            self._store(mtype, [])
            self._upload = None
            self._ack(link, peer, mtype, ACCEPTED)
            return
        self._upload = _Upload(link=link, peer=peer, mission_type=mtype, count=count,
                               last_progress_s=now)
        if self.v.flavour is Flavour.ARDUPILOT:  # not atomic: truncate now
            self.held[mtype] = self.held[mtype][:count]
            self.v.on_mission_changed(mtype)
        self._send_request(self._upload, now)

    def _ap_home(self, mtype: int) -> bool:
        return self.v.flavour is Flavour.ARDUPILOT and mtype == 0

    def _send_request(self, up: _Upload, now: float) -> None:
        seq = up.next_seq
        up.last_tx_s = now
        mtype = up.mission_type
        if self._fail(MissionFailure.WRITE_REQUEST_NO_RESPONSE, mtype, seq):
            return
        if self._fail(MissionFailure.WRITE_REQUEST_ERROR_ACK, mtype, seq):
            self._ack(up.link, up.peer, mtype, ERROR)
            self._abort()
            return
        if self._fail(MissionFailure.WRITE_FINAL_ACK_MISSING_REQUESTS, mtype, seq):
            self._ack(up.link, up.peer, mtype, ACCEPTED)
            self._upload = None
            return
        if self._fail(MissionFailure.WRITE_REQUEST_WRONG_SEQUENCE, mtype, seq):
            seq = seq + 1
        if self.v.flavour is Flavour.ARDUPILOT or not self._int_mode:
            m = self.v.mav.mission_request_encode(up.peer[0], up.peer[1], seq, mtype)
        else:
            m = self.v.mav.mission_request_int_encode(up.peer[0], up.peer[1], seq, mtype)
        self.v.reply(up.link, m)

    def _abort(self) -> None:
        self._upload = None

    def _on_item(self, msg, link, peer, now: float) -> None:
        mtype = int(getattr(msg, "mission_type", 0))
        seq = int(msg.seq)
        up = self._upload
        if up is None or up.mission_type != mtype or up.peer != peer:
            ld = self._last_done
            if ld is not None and ld[1] == mtype and ld[2] == seq and now - ld[3] < 5.0:
                self._ack(link, peer, mtype, ACCEPTED)  # the final ACK was lost: say it again
            return
        if seq != up.next_seq:
            if seq < up.next_seq:
                return  # duplicate of an item we have: drop
            if self.v.flavour is Flavour.ARDUPILOT:
                self._ack(link, peer, mtype, INVALID_SEQUENCE)  # not fatal on ArduPilot
                self._send_request(up, now)
            else:
                self._ack(link, peer, mtype, INVALID_SEQUENCE)
                self._abort()
            return
        item = self._to_item(msg, mtype)
        rej = self.v.faults.rejection_for(seq, mtype)
        result = rej.result if rej is not None else self._validate(item)
        if result != ACCEPTED:
            log.debug("sysid %d rejects %s item %d: result %d", self.v.sysid, mtype, seq, result)
            self._ack(link, peer, mtype, result)
            self._abort()
            return
        up.items.append(item)
        if self.v.flavour is Flavour.ARDUPILOT:
            lst = self.held[mtype]
            stored = self._home_item() if (mtype == 0 and seq == 0) else ap_stored(item)
            if seq < len(lst):
                lst[seq] = stored
            else:
                lst.append(stored)
        up.next_seq += 1
        up.last_progress_s = now
        if up.next_seq < up.count:
            self._send_request(up, now)
            return
        # complete
        self._upload = None
        if self.v.flavour is Flavour.PX4:
            self._store(mtype, [px4_stored(it) for it in up.items])
        else:
            self._store(mtype, self.held[mtype])
        self._last_done = (link, mtype, seq, now)
        if self._fail(MissionFailure.WRITE_FINAL_ACK_NO_RESPONSE, mtype):
            return
        if self._fail(MissionFailure.WRITE_FINAL_ACK_ERROR_ACK, mtype):
            self._ack(link, peer, mtype, ERROR)
            return
        self._ack(link, peer, mtype, ACCEPTED)

    def _to_item(self, msg, mtype: int) -> MissionItem:
        frame = int(msg.frame)
        if msg.get_type() == "MISSION_ITEM" and frame in GLOBAL_FRAMES:
            x, y = int(round(msg.x * 1e7)), int(round(msg.y * 1e7))
        elif msg.get_type() == "MISSION_ITEM":
            x, y = int(round(msg.x)), int(round(msg.y))  # local frames: keep as given
        else:
            x, y = int(msg.x), int(msg.y)
        return MissionItem(seq=int(msg.seq), frame=frame, command=int(msg.command),
                           current=int(msg.current), autocontinue=int(msg.autocontinue),
                           param1=float(msg.param1), param2=float(msg.param2),
                           param3=float(msg.param3), param4=float(msg.param4),
                           x=x, y=y, z=float(msg.z), mission_type=mtype)

    def _validate(self, it: MissionItem) -> int:
        """MAV_MISSION_RESULT for one uploaded item (ACCEPTED if fine).  Measured on the rigs
        (conformance probe mission.acks): ArduCopter refuses NaN where a number is needed
        (INVALID_PARAM1..4, INVALID_PARAM7 for the altitude; NaN param4 of WAYPOINT / LAND / TAKEOFF
        is allowed), a latitude out of range (INVALID_PARAM5) and a fence circle without radius
        (ERROR); PX4 v1.16 takes all of those (it checks a mission's feasibility later)."""
        cmd, frame, mtype = it.command, it.frame, it.mission_type
        ap = self.v.flavour is Flavour.ARDUPILOT
        if ap and mtype == 0 and not (it.seq == 0):
            nan_ok = (3,) if cmd in (16, 21, 22) else ()
            for k, v in enumerate(it.params):
                if math.isinf(v) or (math.isnan(v) and k not in nan_ok):
                    return INVALID_PARAM1 + k  # MAV_MISSION_INVALID_PARAM1..4 = 6..9
            if cmd in POSITIONAL_CMDS and not math.isfinite(it.z):
                return INVALID_PARAM7
        if mtype == 1:
            if cmd not in FENCE_CMDS:
                return UNSUPPORTED
            if cmd in (5003, 5004) and not (math.isfinite(it.param1) and it.param1 > 0) and ap:
                return ERROR
            if cmd in (5001, 5002) and not (math.isfinite(it.param1) and it.param1 >= 3):
                return INVALID_PARAM1
        elif mtype == 2:
            if cmd not in RALLY_CMDS:
                return UNSUPPORTED
        else:
            if self._ap_home(mtype) and it.seq == 0:
                return ACCEPTED  # the home slot: overwritten anyway
            if cmd not in MISSION_CMDS:
                return UNSUPPORTED
        positional = cmd in POSITIONAL_CMDS or cmd in FENCE_CMDS or cmd in RALLY_CMDS
        if positional:
            if self.v.flavour is Flavour.PX4 and frame not in PX4_POSITION_FRAMES:
                return UNSUPPORTED_FRAME
            if self.v.flavour is Flavour.ARDUPILOT and frame not in GLOBAL_FRAMES | {2}:
                return UNSUPPORTED_FRAME
            if frame in GLOBAL_FRAMES and ap:
                if abs(it.x) > 900_000_000:
                    return INVALID_PARAM5
                if abs(it.y) > 1_800_000_000:
                    return INVALID_PARAM6
        return ACCEPTED

    def _store(self, mtype: int, items: list[MissionItem]) -> None:
        items = [it.with_seq(i) for i, it in enumerate(items)]
        if self._ap_home(mtype):
            items = [self._home_item()] + items[1:]
        self.held[mtype] = items
        self.v.on_mission_changed(mtype)

    def tick(self, now: float) -> None:
        """Resend the pending item request; give up a stalled upload."""
        up = self._upload
        if up is None:
            return
        if now - up.last_progress_s > GIVE_UP_S:
            log.debug("sysid %d: mission upload timed out at item %d", self.v.sysid, up.next_seq)
            self.v.statustext(up.link, 3, "Mission upload timed out")
            self._ack(up.link, up.peer, up.mission_type, ERROR)
            self._abort()
            return
        if now - up.last_tx_s >= RETRY_S:
            self._send_request(up, now)

    # -- download ---------------------------------------------------------------------------------
    def _on_request_list(self, msg, link, peer) -> None:
        mtype = int(getattr(msg, "mission_type", 0))
        if self._fail(MissionFailure.READ_REQUEST_LIST_NO_RESPONSE, mtype):
            return
        if mtype not in (0, 1, 2):
            self._ack(link, peer, mtype, UNSUPPORTED)
            return
        if self._ap_home(mtype):
            self.held[0][:1] = [self._home_item()]
        n = len(self.held[mtype])
        self.v.reply(link, self.v.mav.mission_count_encode(peer[0], peer[1], n, mtype))

    def _on_request(self, msg, link, peer) -> None:
        mtype = int(getattr(msg, "mission_type", 0))
        seq = int(msg.seq)
        items = self.held.get(mtype, [])
        if self._fail(MissionFailure.READ_REQUEST_NO_RESPONSE, mtype, seq):
            return
        if self._fail(MissionFailure.READ_REQUEST_ERROR_ACK, mtype, seq):
            self._ack(link, peer, mtype, ERROR)
            return
        send_seq = seq + 1 if self._fail(MissionFailure.READ_REQUEST_WRONG_SEQUENCE, mtype, seq) else seq
        if not 0 <= seq < len(items):
            self._ack(link, peer, mtype, INVALID_SEQUENCE)
            return
        it = items[min(send_seq, len(items) - 1)]
        current = 1 if (mtype == 0 and it.seq == self.v.mission_seq) else 0
        mav = self.v.mav
        frame = it.frame
        if self.v.flavour is Flavour.PX4:  # PX4 spells global frames by the message: 6 in _INT, 3 in the float one
            frame = FRAME_CANON.get(frame, frame)
            frame = int_frame(frame) if msg.get_type() == "MISSION_REQUEST_INT" else frame
        if msg.get_type() == "MISSION_REQUEST_INT":
            m = mav.mission_item_int_encode(peer[0], peer[1], send_seq, frame, it.command, current,
                                            it.autocontinue, it.param1, it.param2, it.param3,
                                            it.param4, it.x, it.y, it.z, mtype)
        else:
            glob = it.frame in GLOBAL_FRAMES
            m = mav.mission_item_encode(peer[0], peer[1], send_seq, frame, it.command, current,
                                        it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                        it.x / 1e7 if glob else float(it.x),
                                        it.y / 1e7 if glob else float(it.y), it.z, mtype)
        self.v.reply(link, m)

    def _on_clear(self, msg, link, peer) -> None:
        mtype = int(getattr(msg, "mission_type", 0))
        types = (0, 1, 2) if mtype == MISSION_TYPE_ALL else (mtype,)
        if any(t not in (0, 1, 2) for t in types):
            self._ack(link, peer, mtype, UNSUPPORTED)
            return
        for t in types:
            self._store(t, [])
        self._upload = None
        self._ack(link, peer, mtype, ACCEPTED)
