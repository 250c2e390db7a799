"""The MAVLink mission protocol, ground-station side: upload, download, clear, verify.

Protocol (mavlink.io "Mission Protocol"), mission types MISSION (0), FENCE (1), RALLY (2):

* **upload**: GCS ``MISSION_COUNT`` -> vehicle ``MISSION_REQUEST_INT(seq)`` (or the deprecated
  ``MISSION_REQUEST``; ArduPilot still sends it) -> GCS ``MISSION_ITEM_INT(seq)`` ... -> vehicle
  ``MISSION_ACK``.  The vehicle drives: requests are served in whatever order they arrive and
  re-requests are answered again.
* **download**: GCS ``MISSION_REQUEST_LIST`` -> vehicle ``MISSION_COUNT`` -> GCS
  ``MISSION_REQUEST_INT(seq)`` -> vehicle ``MISSION_ITEM_INT(seq)`` ... -> GCS ``MISSION_ACK``.
  Items of another seq are dropped and the wanted one re-requested.
* **clear**: ``MISSION_CLEAR_ALL`` -> ``MISSION_ACK``.

Timeouts and retries are QGC's / MAVSDK's: 1.5 s for the first answer (count phase), 250 ms per
item afterwards, at most 5 retries.  In the upload item phase the vehicle drives (it re-requests
what it did not get), so the GCS only waits: it gives up when the vehicle stays silent for
``retries + 1`` re-request periods of ``2 * item_s`` (3 s by default: MAVSDK's vehicle side
re-requests every 500 ms; QGC's single 1.5 s window failed about one 31-item upload in two at 20 %
loss each way against it) and then sends ``MISSION_ACK(OPERATION_CANCELLED)`` to end the vehicle's
side.

Error ACKs: an error ``MISSION_ACK`` ends the transfer and is reported with its name and meaning
(``MAV_MISSION_INVALID_PARAM1 (param1 has an invalid value)``) and the item it answered, except
``MAV_MISSION_INVALID_SEQUENCE``: ArduPilot sends it spuriously on lossy links when a duplicate
item (our answer to a re-request) arrives after it moved on, and it keeps requesting; so that ack is
logged and the transfer continues (if the vehicle really gave up, the silence that follows fails the
transfer and the message names that ack).

Verified uploads (upload, read back, compare; per vehicle and per fleet) are in
:mod:`mission_io.verified`.

A fence (rally) upload is refused unless the vehicle reports MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
(_RALLY) in AUTOPILOT_VERSION (requested with MAV_CMD_REQUEST_MESSAGE 512, param1 = 148).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from typing import Callable, Iterator, Sequence

from gcs_planner.errors import LinkError, LinkTimeout, MissionTransferError
from mission_io.items import FRAME_CANON, MissionItem, MissionType
from mission_io.mavconn import MavConn, Mailbox, mavlink

log = logging.getLogger(__name__)

COUNT_TIMEOUT_S = 1.5  # wait for the first answer (MISSION_COUNT / first request) [s]
ITEM_TIMEOUT_S = 0.25  # wait per item afterwards [s]
RETRIES = 5  # resends per step (QGC, MAVSDK)
HEARTBEAT_TIMEOUT_S = 5.0  # wait for a vehicle's heartbeat before a transfer [s]
# MAV_MISSION_NO_SPACE right after boot (ArduCopter's first second): retried this long [s]
BOOT_RETRY_S = 5.0
BOOT_RETRY_FIRST_S, BOOT_RETRY_MAX_S = 0.25, 1.0  # backoff: first wait, longest wait [s]
# a NO_SPACE for at most this many items is a store not ready, not a full one: the smallest
# mission store among the autopilots we know holds several hundred items (the mock: 500)
BOOT_REFUSAL_MAX_ITEMS = 100

ProgressFn = Callable[[int, int], None]  # (items done, items total)

_ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
_INVALID_SEQUENCE = mavlink.MAV_MISSION_INVALID_SEQUENCE
_CANCELLED = mavlink.MAV_MISSION_OPERATION_CANCELLED
_NO_SPACE = mavlink.MAV_MISSION_NO_SPACE
_RETRYABLE_RESULTS = frozenset({_INVALID_SEQUENCE, _CANCELLED})

_CAPABILITY = {
    MissionType.FENCE: ("MAV_PROTOCOL_CAPABILITY_MISSION_FENCE", mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE),
    MissionType.RALLY: ("MAV_PROTOCOL_CAPABILITY_MISSION_RALLY", mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY),
}

_FRAME_CANON = FRAME_CANON
_GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})


def result_text(code: int) -> str:
    """``MAV_MISSION_RESULT`` code -> ``"NAME (meaning)"``, e.g. ``MAV_MISSION_NO_SPACE (Mission
    items exceed storage space)``."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(int(code))
    if entry is None or entry.name.endswith("ENUM_END"):
        return f"unknown MAV_MISSION_RESULT {int(code)}"
    meaning = entry.description.strip().rstrip(".")
    return f"{entry.name} ({meaning})" if meaning else entry.name


@dataclass(frozen=True, slots=True, kw_only=True)
class Timeouts:
    """Transfer timing (defaults: QGC / MAVSDK)."""

    count_s: float = COUNT_TIMEOUT_S  # first answer of a transfer [s]
    item_s: float = ITEM_TIMEOUT_S  # each item afterwards [s]
    retries: int = RETRIES  # resends per step [count]
    heartbeat_s: float = HEARTBEAT_TIMEOUT_S  # wait for the vehicle's heartbeat [s]
    boot_retry_s: float = BOOT_RETRY_S  # retry an upload refused with NO_SPACE right after boot [s]

    def __post_init__(self) -> None:
        if self.boot_retry_s < 0:
            raise ValueError("boot_retry_s must be >= 0")
        if not (self.count_s > 0 and self.item_s > 0 and self.heartbeat_s > 0):
            raise ValueError("timeouts must be positive")
        if self.retries < 0:
            raise ValueError("retries must be >= 0")


DEFAULT_TIMEOUTS = Timeouts()


def _fail(message: str, *, sysid: int, mt: MissionType, seq: int | None = None, result: int | None = None,
          retryable: bool = False) -> MissionTransferError:
    exc = MissionTransferError(message, sysid=sysid, mission_type=mt.label, seq=seq,
                               result=result_text(result) if result is not None else None)
    exc.retryable = retryable  # type: ignore[attr-defined]
    return exc


def _target_compid(link: MavConn, sysid: int, compid: int | None, t: Timeouts) -> int:
    if compid is not None:
        return compid
    return link.wait_autopilot(sysid, timeout_s=t.heartbeat_s).compid


def _checked_items(items: Sequence[MissionItem], mt: MissionType, sysid: int) -> list[MissionItem]:
    out = []
    for i, it in enumerate(items):
        if it.seq != i:
            raise _fail(f"items must be numbered 0..{len(items) - 1} in order; item {i} has seq {it.seq}",
                        sysid=sysid, mt=mt, seq=i)
        out.append(it if it.mission_type == mt else replace(it, mission_type=int(mt)))
    if len(out) > 65535:
        raise _fail(f"{len(out)} items exceed the protocol limit of 65535", sysid=sysid, mt=mt)
    return out


def _item_msg(link: MavConn, sysid: int, compid: int, it: MissionItem) -> object:
    return link.mav.mission_item_int_encode(
        sysid, compid, it.seq, it.frame, it.command, it.current, it.autocontinue,
        it.param1, it.param2, it.param3, it.param4, int(it.x), int(it.y), float(it.z), int(it.mission_type))


def _from_msg(msg: object, mt: MissionType) -> MissionItem:
    """MISSION_ITEM_INT (or deprecated float MISSION_ITEM) -> MissionItem."""
    x, y = msg.x, msg.y  # type: ignore[attr-defined]
    if msg.get_type() == "MISSION_ITEM" and msg.frame in _GLOBAL_FRAMES:  # type: ignore[attr-defined]
        x, y = round(x * 1e7), round(y * 1e7)
    return MissionItem(seq=msg.seq, frame=msg.frame, command=msg.command,  # type: ignore[attr-defined]
                       current=msg.current, autocontinue=msg.autocontinue,  # type: ignore[attr-defined]
                       param1=msg.param1, param2=msg.param2, param3=msg.param3,  # type: ignore[attr-defined]
                       param4=msg.param4, x=int(x), y=int(y), z=float(msg.z),  # type: ignore[attr-defined]
                       mission_type=int(mt))


def _mt_of(msg: object) -> int:
    return int(getattr(msg, "mission_type", 0))


# ------------------------------------------------------------------------------------- upload
def upload(link: MavConn, sysid: int, items: Sequence[MissionItem],
           mission_type: MissionType | int = MissionType.MISSION, *, compid: int | None = None,
           timeouts: Timeouts = DEFAULT_TIMEOUTS, progress: ProgressFn | None = None) -> None:
    """Upload ``items`` (seq 0..n-1) of ``mission_type`` to vehicle ``sysid``; returns when the
    vehicle acknowledged with MAV_MISSION_ACCEPTED.  ``len(items) == 0`` clears that type.

    A refusal of the count itself with MAV_MISSION_NO_SPACE for at most
    :data:`BOOT_REFUSAL_MAX_ITEMS` items is what ArduCopter answers in its first second after boot
    (mavlink-live.md): the upload is tried again with backoff (0.25 s doubling to 1 s) for up to
    ``timeouts.boot_retry_s``, then reported with the ack's name and the vehicle's STATUSTEXT, if
    it sent any.

    Raises :class:`MissionTransferError` (vehicle, type, item, result) on an error ACK or when the
    vehicle stops answering; :class:`LinkTimeout` if no heartbeat from ``sysid`` arrives.
    """
    mt = MissionType(mission_type)
    its = _checked_items(items, mt, sysid)
    n = len(its)
    comp = _target_compid(link, sysid, compid, timeouts)
    said: list[str] = []  # the vehicle's STATUSTEXTs during the attempts
    t0 = time.monotonic()
    delay_s, tries = BOOT_RETRY_FIRST_S, 0
    while True:
        tries += 1
        try:
            return _upload_once(link, sysid, comp, its, mt, timeouts, progress, said)
        except MissionTransferError as exc:
            if not getattr(exc, "boot_refusal", False):
                raise
            waited = time.monotonic() - t0
            if waited + delay_s > timeouts.boot_retry_s:
                words = "; ".join(dict.fromkeys(said))
                told = f"; the vehicle said: {words!r}" if words else "; the vehicle sent no STATUSTEXT"
                raise _fail(f"vehicle refused the upload of {n} items {tries} times over {waited:.1f} s: "
                            f"{exc.result}{told}", sysid=sysid, mt=mt, result=mavlink.MAV_MISSION_NO_SPACE) from None
            log.info("sysid %d %s: %s (right after boot?); trying again in %.2f s", sysid, mt.label,
                     exc.result, delay_s)
            time.sleep(delay_s)
            delay_s = min(2 * delay_s, BOOT_RETRY_MAX_S)


def _upload_once(link: MavConn, sysid: int, comp: int, its: list[MissionItem], mt: MissionType, timeouts: Timeouts,
                 progress: ProgressFn | None, said: list[str]) -> None:
    """One upload attempt (see :func:`upload`); STATUSTEXTs the vehicle sends are added to ``said``."""
    n = len(its)
    count_msg = link.mav.mission_count_encode(sysid, comp, n, int(mt))
    with link.mailbox(sysid) as box:
        link.send(count_msg)
        requested_any = False
        last_sent: int | None = None
        sent: set[int] = set()
        misses = 0
        last_nack: int | None = None
        window_end = time.monotonic() + timeouts.count_s
        while True:
            all_sent = n > 0 and len(sent) == n
            msg = box.get(timeout_s=window_end - time.monotonic())
            if msg is None:  # a whole window without a request: one miss
                misses += 1
                window_end = time.monotonic() + (2 * timeouts.item_s if requested_any else timeouts.count_s)
                if all_sent and misses * 2 * timeouts.item_s >= timeouts.count_s:
                    # the vehicle has every item and sends its final ACK once, at once: after
                    # count_s of silence the ACK is lost (or never comes); the caller decides
                    exc = _fail(f"upload of {n} items: all items sent but no MISSION_ACK within "
                                f"{misses * 2 * timeouts.item_s:.2f} s", sysid=sysid, mt=mt, seq=n - 1, retryable=True)
                    exc.final_ack_missing = True  # type: ignore[attr-defined]
                    raise exc
                if misses <= timeouts.retries:
                    if not requested_any:
                        log.debug("sysid %d %s: resending MISSION_COUNT(%d)", sysid, mt.label, n)
                        link.send(count_msg)
                    continue
                _cancel(link, sysid, comp, mt)
                if not requested_any:
                    raise _fail(f"upload of {n} items: no answer to MISSION_COUNT after {timeouts.retries + 1} "
                                f"tries ({timeouts.count_s:.2f} s each)", sysid=sysid, mt=mt, retryable=True)
                waited = (timeouts.retries + 1) * 2 * timeouts.item_s
                nxt = min(set(range(n)) - sent)  # the first item the vehicle never asked for
                why = f"; its last ack was {result_text(last_nack)}" if last_nack is not None else ""
                span = f"items 0..{nxt - 1} sent, " if nxt > 0 else ""
                raise _fail(f"upload of {n} items: vehicle stopped requesting items for {waited:.2f} s "
                            f"({span}item {nxt} never requested){why}",
                            sysid=sysid, mt=mt, seq=nxt, retryable=True)
            mtype = msg.get_type()
            if mtype == "STATUSTEXT":
                said.append(str(msg.text).rstrip("\x00"))
                continue
            if mtype in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                if _mt_of(msg) != mt:
                    continue
                seq = msg.seq
                if not 0 <= seq < n:
                    log.warning("sysid %d %s: vehicle requested item %d of %d; ignored", sysid, mt.label, seq, n)
                    continue
                requested_any = True
                misses = 0
                window_end = time.monotonic() + 2 * timeouts.item_s
                link.send(_item_msg(link, sysid, comp, its[seq]))
                last_sent = seq
                if seq not in sent:
                    sent.add(seq)
                    if progress is not None:
                        progress(len(sent), n)
            elif mtype == "MISSION_ACK":
                if _mt_of(msg) != mt:
                    continue
                code = msg.type
                if code == _ACCEPTED:
                    if n == 0 or (n - 1) in sent:
                        if n == 0 and progress is not None:
                            progress(0, 0)
                        return
                    log.debug("sysid %d %s: ACCEPTED before item %d was sent: stale ack ignored", sysid, mt.label,
                              n - 1)
                    continue
                if code == _INVALID_SEQUENCE and n > 0:
                    log.info("sysid %d %s: spurious %s after item %s; continuing", sysid, mt.label,
                             result_text(code), last_sent)
                    last_nack = code
                    continue
                where = f"item {last_sent}" if last_sent is not None else "MISSION_COUNT"
                _cancel(link, sysid, comp, mt)  # an ArduPilot NACK may not end its side of the transfer
                exc = _fail(f"vehicle rejected the upload of {n} items at {where}: {result_text(code)}",
                            sysid=sysid, mt=mt, seq=last_sent, result=code, retryable=code in _RETRYABLE_RESULTS)
                exc.boot_refusal = (code == _NO_SPACE and not requested_any  # type: ignore[attr-defined]
                                    and n <= BOOT_REFUSAL_MAX_ITEMS)
                raise exc


def _cancel(link: MavConn, sysid: int, compid: int, mt: MissionType) -> None:
    """Tell the vehicle we gave up (ends its side of the transfer)."""
    try:
        link.send(link.mav.mission_ack_encode(sysid, compid, _CANCELLED, int(mt)))
    except LinkError:  # pragma: no cover - the link is already gone
        pass


# ------------------------------------------------------------------------------------- download
def download(link: MavConn, sysid: int, mission_type: MissionType | int = MissionType.MISSION, *,
             compid: int | None = None, timeouts: Timeouts = DEFAULT_TIMEOUTS,
             progress: ProgressFn | None = None) -> list[MissionItem]:
    """Read vehicle ``sysid``'s ``mission_type`` items (seq 0..n-1); MissionTransferError naming the
    item that never arrived, or the vehicle's error ACK; LinkTimeout without heartbeat."""
    mt = MissionType(mission_type)
    comp = _target_compid(link, sysid, compid, timeouts)
    with link.mailbox(sysid) as box:
        req_list = link.mav.mission_request_list_encode(sysid, comp, int(mt))
        count = _await_count(link, box, req_list, sysid, comp, mt, timeouts)
        out: list[MissionItem] = []
        for seq in range(count):
            out.append(_await_item(link, box, sysid, comp, mt, seq, count, timeouts))
            if progress is not None:
                progress(seq + 1, count)
        if count == 0 and progress is not None:
            progress(0, 0)
        link.send(link.mav.mission_ack_encode(sysid, comp, _ACCEPTED, int(mt)))
        return out


def _replies(link: MavConn, box: Mailbox, request: object, window_s: float, retries: int) -> Iterator[object]:
    """Send ``request`` and yield each message ``box`` receives within ``window_s``; after a silent
    window send it again, ``retries`` times.  The caller returns (or raises) on the reply it wants
    and handles the exhaustion of the generator (no answer) itself."""
    for _attempt in range(retries + 1):
        link.send(request)
        deadline = time.monotonic() + window_s
        while (left := deadline - time.monotonic()) > 0:
            msg = box.get(timeout_s=left)
            if msg is None:
                break
            yield msg


def _await_count(link: MavConn, box: Mailbox, req_list: object, sysid: int, comp: int, mt: MissionType,
                 t: Timeouts) -> int:
    for msg in _replies(link, box, req_list, t.count_s, t.retries):
        mtype = msg.get_type()
        if mtype == "MISSION_COUNT" and _mt_of(msg) == mt:
            return int(msg.count)
        if mtype == "MISSION_ACK" and _mt_of(msg) == mt and msg.type != _ACCEPTED:
            raise _fail(f"vehicle refused the download: {result_text(msg.type)}", sysid=sysid, mt=mt,
                        result=msg.type, retryable=msg.type in _RETRYABLE_RESULTS)
    raise _fail(f"download: no MISSION_COUNT after {t.retries + 1} MISSION_REQUEST_LIST "
                f"({t.count_s:.2f} s each)", sysid=sysid, mt=mt, retryable=True)


def _await_item(link: MavConn, box: Mailbox, sysid: int, comp: int, mt: MissionType, seq: int, count: int,
                t: Timeouts) -> MissionItem:
    req = link.mav.mission_request_int_encode(sysid, comp, seq, int(mt))
    for msg in _replies(link, box, req, t.item_s, t.retries):
        mtype = msg.get_type()
        if mtype in ("MISSION_ITEM_INT", "MISSION_ITEM") and _mt_of(msg) == mt:
            if msg.seq == seq:
                return _from_msg(msg, mt)
            log.debug("sysid %d %s: got item %d while waiting for %d: dropped", sysid, mt.label, msg.seq, seq)
        elif mtype == "MISSION_ACK" and _mt_of(msg) == mt and msg.type != _ACCEPTED:
            raise _fail(f"vehicle aborted the download of {count} items: {result_text(msg.type)}",
                        sysid=sysid, mt=mt, seq=seq, result=msg.type,
                        retryable=msg.type in _RETRYABLE_RESULTS)
    _cancel(link, sysid, comp, mt)
    raise _fail(f"download of {count} items: item {seq} not received after {t.retries + 1} requests",
                sysid=sysid, mt=mt, seq=seq, retryable=True)


# ------------------------------------------------------------------------------------- clear
def clear(link: MavConn, sysid: int, mission_type: MissionType | int = MissionType.MISSION, *,
          compid: int | None = None, timeouts: Timeouts = DEFAULT_TIMEOUTS) -> None:
    """MISSION_CLEAR_ALL for one mission type; returns on MAV_MISSION_ACCEPTED."""
    mt = MissionType(mission_type)
    comp = _target_compid(link, sysid, compid, timeouts)
    msg_out = link.mav.mission_clear_all_encode(sysid, comp, int(mt))
    with link.mailbox(sysid) as box:
        for msg in _replies(link, box, msg_out, timeouts.count_s, timeouts.retries):
            if msg.get_type() == "MISSION_ACK" and _mt_of(msg) == mt:
                if msg.type == _ACCEPTED:
                    return
                raise _fail(f"vehicle refused to clear: {result_text(msg.type)}", sysid=sysid, mt=mt,
                            result=msg.type)
    raise _fail(f"clear: no MISSION_ACK after {timeouts.retries + 1} MISSION_CLEAR_ALL", sysid=sysid, mt=mt,
                retryable=True)


# ------------------------------------------------------------------------------------- capabilities
def autopilot_capabilities(link: MavConn, sysid: int, *, compid: int | None = None,
                           timeouts: Timeouts = DEFAULT_TIMEOUTS) -> int:
    """The vehicle's MAV_PROTOCOL_CAPABILITY bitmask from AUTOPILOT_VERSION (cached per link).

    Asks with MAV_CMD_REQUEST_MESSAGE (512, param1 = 148); if the vehicle answers that command
    with anything but ACCEPTED, falls back to MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES (520).
    Raises :class:`LinkTimeout` if no AUTOPILOT_VERSION arrives after the retries.
    """
    cache = link.cache.setdefault("capabilities", {})
    if sysid in cache:
        if cache[sysid] is None:  # asked before, never answered: do not wait again
            raise LinkTimeout(f"vehicle sysid {sysid}: no AUTOPILOT_VERSION (asked earlier on this link)")
        return cache[sysid]
    comp = _target_compid(link, sysid, compid, timeouts)
    cmd512 = link.mav.command_long_encode(sysid, comp, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                          mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    cmd520 = link.mav.command_long_encode(sysid, comp, mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0,
                                          1, 0, 0, 0, 0, 0, 0)
    cmd = cmd512
    with link.mailbox(sysid) as box:
        for _attempt in range(timeouts.retries + 1):
            link.send(cmd)
            deadline = time.monotonic() + timeouts.count_s
            while (left := deadline - time.monotonic()) > 0:
                msg = box.get(timeout_s=left)
                if msg is None:
                    break
                mtype = msg.get_type()
                if mtype == "AUTOPILOT_VERSION":
                    cache[sysid] = int(msg.capabilities)
                    return cache[sysid]
                if (mtype == "COMMAND_ACK" and msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE
                        and msg.result not in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS)):
                    cmd = cmd520
                    break
    cache[sysid] = None
    raise LinkTimeout(f"vehicle sysid {sysid}: no AUTOPILOT_VERSION after {timeouts.retries + 1} requests "
                      f"({timeouts.count_s:.2f} s each)")


def require_capability(link: MavConn, sysid: int, mission_type: MissionType | int, *,
                       compid: int | None = None, timeouts: Timeouts = DEFAULT_TIMEOUTS) -> None:
    """Refuse a fence / rally transfer to a vehicle that does not report support for it."""
    mt = MissionType(mission_type)
    if mt not in _CAPABILITY:
        return
    name, bit = _CAPABILITY[mt]
    try:
        caps = autopilot_capabilities(link, sysid, compid=compid, timeouts=timeouts)
    except LinkTimeout as exc:
        raise _fail(f"cannot confirm {mt.label} support ({exc}); not uploading", sysid=sysid, mt=mt) from None
    if not caps & bit:
        raise _fail(f"vehicle does not report {name} in AUTOPILOT_VERSION (capabilities 0x{caps:x}): "
                    f"it does not take {mt.label} uploads", sysid=sysid, mt=mt)


__all__ = [
    "COUNT_TIMEOUT_S", "ITEM_TIMEOUT_S", "RETRIES", "Timeouts", "DEFAULT_TIMEOUTS", "result_text",
    "upload", "download", "clear", "autopilot_capabilities", "require_capability", "request_home",
]


# ------------------------------------------------------------------------------------- home
def request_home(link: MavConn, sysid: int, *, compid: int | None = None,
                 timeouts: Timeouts = DEFAULT_TIMEOUTS) -> tuple[float, float, float] | None:
    """The vehicle's HOME_POSITION as (lat [deg], lon [deg], alt AMSL [m]), asked for with
    MAV_CMD_REQUEST_MESSAGE (512, param1 = 242); None if the vehicle does not answer."""
    comp = _target_compid(link, sysid, compid, timeouts)
    cmd = link.mav.command_long_encode(sysid, comp, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                       mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)
    with link.mailbox(sysid) as box:
        for _attempt in range(min(timeouts.retries, 1) + 1):
            link.send(cmd)
            deadline = time.monotonic() + timeouts.count_s
            while (left := deadline - time.monotonic()) > 0:
                msg = box.get(timeout_s=left)
                if msg is None:
                    break
                if msg.get_type() == "HOME_POSITION":
                    return msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1e3
                if (msg.get_type() == "COMMAND_ACK" and msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE
                        and msg.result not in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS)):
                    return None
    return None
