"""Verified uploads: upload, read back, compare; one vehicle's mission, fence and rally; a fleet.

:func:`upload_verified` uploads, downloads and compares what the vehicle holds with what its
autopilot keeps of what was sent (:mod:`mission_io.storage`: ArduCopter truncates altitudes to
the centimetre, drops the waypoint radii and yaw, ...; PX4 keeps what it is sent).  A real
difference (another position, command, count, or a value off by more than the storage precision)
fails; a sent field the vehicle does not keep is a warning in the result, once per kind.  On
ArduPilot, mission item 0 is home and the vehicle overwrites it with its real home (all zeros
until it has one), so the comparison starts at seq 1 there (the report says so).  A vehicle
sends its final ACK once: when every item went out but that ACK was lost, the read-back decides
(a lost ACK costs no re-upload).  Transfers that fail from loss (timeouts, ``INVALID_SEQUENCE``,
``OPERATION_CANCELLED``) are repeated as a whole, up to ``attempts`` times; an error ACK about an
item's content or a mismatch is not.  A failed upload says which vehicle, type and item failed and
what the vehicle holds afterwards (ArduPilot uploads are not atomic).  The protocol itself
(including the retry of an upload refused right after boot) is :mod:`mission_io.transfer`.
:func:`verify_vehicle` / :func:`verify_fleet` compare without uploading (``gcs-planner start``
refuses to fly a vehicle that holds anything else than its files).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass, replace
from typing import Callable, Sequence

from gcs_planner.errors import GcsPlannerError, MissionTransferError
from mission_io.items import MissionItem, MissionType
from mission_io.mavconn import MavConn, mavlink
from mission_io.mission import VehicleMission
from mission_io.storage import fence_storage_problem, flavour_label, held_mismatch, storage_notes, stored_form
from mission_io.transfer import (DEFAULT_TIMEOUTS, ProgressFn, Timeouts, _checked_items, _fail, _FRAME_CANON,
                                 download, require_capability, upload)

log = logging.getLogger(__name__)

__all__ = [
    "FleetProgressFn", "VehicleResult", "VehicleUpload", "VerifiedUpload", "canonical_frame", "compare_items",
    "upload_fleet", "upload_vehicle", "upload_verified", "verify_fleet", "verify_vehicle",
]


# ------------------------------------------------------------------------------------- verify
def canonical_frame(it: MissionItem) -> MissionItem:
    """The item with frame 5/6/11 spelled 0/3/10 (what files use) and ``current`` = 0."""
    return replace(it, frame=_FRAME_CANON.get(it.frame, it.frame), current=0)



def compare_items(sent: Sequence[MissionItem], held: Sequence[MissionItem], *, sysid: int,
                  mission_type: MissionType | int, skip_home: bool = False,
                  flavour: int | None = None) -> tuple[str, ...]:
    """Raise MissionTransferError naming the first item the vehicle holds differently from what a
    vehicle of ``flavour`` (MAV_AUTOPILOT; None: keeps everything as sent) keeps of ``sent``;
    return the warnings: one line per kind of sent field the vehicle does not keep, and a note
    when an ArduPilot home row (item 0) reads all zeros.

    ``skip_home``: do not compare item 0 (ArduPilot replaces the mission's item 0 with its home).
    Frames 5/6/11 compare equal to 0/3/10 (the INT spellings of the same frame)."""
    mt = MissionType(mission_type)
    if len(held) != len(sent):
        raise _fail(f"vehicle holds {len(held)} items after an upload of {len(sent)}", sysid=sysid, mt=mt)
    label = flavour_label(flavour)
    for a, b in zip(sent, held):
        if skip_home and a.seq == 0:
            continue
        why = held_mismatch(a, b, flavour, home_at_seq0=skip_home)
        if why is not None:
            k = stored_form(a, flavour, home_at_seq0=skip_home)
            kept = "" if k == canonical_frame(a) else f" ({label} keeps it as {_short(k)})"
            raise _fail(f"vehicle holds a different item: sent {_short(a)}{kept}, holds {_short(b)}: {why}",
                        sysid=sysid, mt=mt, seq=a.seq)
    warnings = [str(n) for n in storage_notes(sent, flavour, home_at_seq0=skip_home)]
    if skip_home and held and held[0].x == 0 and held[0].y == 0 and held[0].z == 0:
        warnings.append(f"item 0 (home) reads all zeros: {label} has not set its home yet (it does once its "
                        "EKF has a position, 30-40 s after boot); the mission is stored")
    return tuple(warnings)


def _short(it: MissionItem) -> str:
    p = ", ".join("nan" if math.isnan(v) else f"{v:g}" for v in it.params)
    return f"(cmd {it.command}, frame {it.frame}, params [{p}], x {it.x}, y {it.y}, z {it.z:g})"


@dataclass(frozen=True, slots=True, kw_only=True)
class VerifiedUpload:
    """Outcome of :func:`upload_verified`."""

    sysid: int  # vehicle system id
    mission_type: MissionType
    n_items: int  # items uploaded and read back [count]
    attempts: int  # whole-transfer attempts used [count]
    home_skipped: bool  # item 0 not compared (ArduPilot home)
    elapsed_s: float  # wall time [s]
    warnings: tuple[str, ...] = ()  # sent fields the vehicle does not keep, one line per kind


def upload_verified(link: MavConn, sysid: int, items: Sequence[MissionItem],
                    mission_type: MissionType | int = MissionType.MISSION, *, compid: int | None = None,
                    home_at_seq0: bool | None = None, flavour: int | None = None, attempts: int = 3,
                    timeouts: Timeouts = DEFAULT_TIMEOUTS,
                    progress: ProgressFn | None = None) -> VerifiedUpload:
    """Upload, download and compare; repeat the whole transfer after a loss-type failure.

    ``home_at_seq0``: item 0 is home and the vehicle may overwrite it (ArduPilot); None decides from
    the vehicle's heartbeat (MAV_AUTOPILOT_ARDUPILOTMEGA).  Only the MISSION type has a home item.
    ``flavour``: the storage model to compare with (MAV_AUTOPILOT); None: from the heartbeat.
    ``progress(done, total)`` counts upload then read-back items (total = 2 n).

    On failure the MissionTransferError names the vehicle, type and item, and tells what the
    vehicle holds afterwards (read back once more, best effort).
    """
    mt = MissionType(mission_type)
    its = _checked_items(items, mt, sysid)
    n = len(its)
    t0 = time.monotonic()
    if compid is None or home_at_seq0 is None or flavour is None:
        info = link.wait_autopilot(sysid, timeout_s=timeouts.heartbeat_s)
        compid = info.compid if compid is None else compid
        home_at_seq0 = info.is_ardupilot if home_at_seq0 is None else home_at_seq0
        flavour = info.autopilot if flavour is None else flavour
    skip_home = bool(home_at_seq0) and mt is MissionType.MISSION and n > 0
    up = (lambda d, _t: progress(d, 2 * n)) if progress is not None else None
    down = (lambda d, _t: progress(n + d, 2 * n)) if progress is not None else None
    history: list[MissionTransferError] = []
    for attempt in range(1, attempts + 1):
        try:
            ack_missing = False
            try:
                upload(link, sysid, its, mt, compid=compid, timeouts=timeouts, progress=up)
            except MissionTransferError as exc:
                if not getattr(exc, "final_ack_missing", False):
                    raise
                # every item went out but the vehicle's single final ACK was lost: the read-back
                # below decides whether the vehicle holds the mission
                log.info("sysid %d %s: %s; verifying by download", sysid, mt.label, exc)
                ack_missing = True
            try:
                held = download(link, sysid, mt, compid=compid, timeouts=timeouts, progress=down)
            except MissionTransferError as exc:
                acked = "no final ACK" if ack_missing else "the vehicle ACKed the upload"
                new = MissionTransferError(f"read-back after the upload ({acked}) failed: {_bare(exc)}",
                                           sysid=exc.sysid, mission_type=exc.mission_type, seq=exc.seq,
                                           result=exc.result)
                new.retryable = getattr(exc, "retryable", False)  # type: ignore[attr-defined]
                raise new from None
            try:
                warnings = compare_items(its, held, sysid=sysid, mission_type=mt, skip_home=skip_home,
                                         flavour=flavour)
            except MissionTransferError as exc:
                if ack_missing:  # the upload had not completed after all: worth another attempt
                    exc.retryable = True  # type: ignore[attr-defined]
                raise
            return VerifiedUpload(sysid=sysid, mission_type=mt, n_items=n, attempts=attempt,
                                  home_skipped=skip_home, elapsed_s=time.monotonic() - t0,
                                  warnings=warnings)
        except MissionTransferError as exc:
            history.append(exc)
            if getattr(exc, "retryable", False) and attempt < attempts:
                log.info("sysid %d %s: attempt %d of %d failed (%s); retrying", sysid, mt.label, attempt,
                         attempts, exc)
                continue
            raise _annotated(history, link, sysid, compid, mt, n, timeouts) from None
    raise AssertionError("unreachable")  # pragma: no cover


def _bare(exc: MissionTransferError) -> str:
    """The message without the "vehicle sysid N, type, item k: " prefix."""
    text = str(exc)
    return text.split(": ", 1)[1] if ": " in text else text


def _annotated(history: list[MissionTransferError], link: MavConn, sysid: int, compid: int, mt: MissionType,
               n: int, timeouts: Timeouts) -> MissionTransferError:
    """The last failure, with where earlier attempts failed and what the vehicle holds now, so
    nothing half-written goes unreported.  ``seq``: the last attempt's item, else the latest known."""
    exc = history[-1]
    seq = exc.seq if exc.seq is not None else next((e.seq for e in reversed(history) if e.seq is not None), None)
    try:
        held = download(link, sysid, mt, compid=compid, timeouts=timeouts)
        state = f"the vehicle now holds {len(held)} {mt.label} items (sent {n})"
    except GcsPlannerError as exc2:
        state = f"what the vehicle holds now is unknown ({_bare(exc2) if isinstance(exc2, MissionTransferError) else exc2})"
    k = len(history)
    tries = f" (gave up after {k} attempt{'s' if k > 1 else ''})"
    earlier = "".join(
        f"; attempt {i} failed at {f'item {e.seq}' if e.seq is not None else 'the start'}: {_bare(e)}"
        for i, e in enumerate(history[:-1], start=1))
    new = MissionTransferError(f"{_bare(exc)}{tries}{earlier}; {state}", sysid=exc.sysid,
                               mission_type=exc.mission_type, seq=seq, result=exc.result)
    new.retryable = False  # type: ignore[attr-defined]
    return new


# ------------------------------------------------------------------------------------- fleet
@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleUpload:
    """What to upload to one vehicle (seq 0..n-1 per type; an empty fence / rally clears it when the
    vehicle supports that type and is otherwise skipped)."""

    sysid: int  # target system id
    mission: tuple[MissionItem, ...]
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    flavour: int | None = None  # MAV_AUTOPILOT the files were made for (3: home at mission seq 0)
    upload_fence: bool = True  # False: leave fence and rally untouched (--no-fence)
    name: str = ""  # label for reports ("uav2")

    @classmethod
    def from_mission(cls, m: "VehicleMission", *, upload_fence: bool = True) -> "VehicleUpload":
        """From a :class:`~mission_io.mission.VehicleMission` (files read by mission_io)."""
        return cls(sysid=m.sysid, mission=tuple(m.items), fence=tuple(m.fence_items), rally=tuple(m.rally_items),
                   flavour=int(m.flavour), upload_fence=upload_fence, name=m.name)


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleResult:
    """Per-vehicle outcome of :func:`upload_fleet`."""

    sysid: int
    ok: bool
    detail: str  # "mission 31, fence 2, rally 1 verified" or the error message
    done: tuple[VerifiedUpload, ...] = ()  # the transfers that completed and verified
    error: GcsPlannerError | None = None
    exit_code: int = 0  # the error's exit code (0 if ok)
    elapsed_s: float = 0.0  # [s]
    warnings: tuple[str, ...] = ()  # fields the vehicle does not keep ("mission: ArduCopter does not keep ...")


FleetProgressFn = Callable[[int, str, int, int], None]  # (sysid, mission-type label, done, total)


def upload_vehicle(link: MavConn, job: VehicleUpload, *, attempts: int = 3, timeouts: Timeouts = DEFAULT_TIMEOUTS,
                   progress: FleetProgressFn | None = None) -> VehicleResult:
    """Mission, then fence, then rally (QGC's order), each verified; never raises a
    GcsPlannerError (it is in the result)."""
    t0 = time.monotonic()
    done: list[VerifiedUpload] = []
    try:
        info, home_at_seq0, todo = _job_plan(link, job, timeouts)
        for mt, items in todo:
            if mt is not MissionType.MISSION:
                if not items:
                    try:
                        require_capability(link, job.sysid, mt, timeouts=timeouts)
                    except MissionTransferError:
                        continue  # nothing to upload and the vehicle has no such store
                else:
                    require_capability(link, job.sysid, mt, timeouts=timeouts)
                if mt is MissionType.FENCE and items:
                    full = fence_storage_problem(items, info.autopilot)
                    if full:  # refused before a byte is sent (ArduCopter can crash on an overfull store)
                        raise MissionTransferError(full, sysid=job.sysid, mission_type="fence")
            cb = (lambda d, tot, _mt=mt: progress(job.sysid, _mt.label, d, tot)) if progress else None
            done.append(upload_verified(link, job.sysid, items, mt, home_at_seq0=home_at_seq0,
                                        flavour=info.autopilot, attempts=attempts, timeouts=timeouts,
                                        progress=cb))
    except GcsPlannerError as exc:
        ok_part = ", ".join(f"{d.mission_type.label} {d.n_items}" for d in done)
        tail = f" (verified before the failure: {ok_part})" if ok_part else ""
        return VehicleResult(sysid=job.sysid, ok=False, detail=f"{exc}{tail}", done=tuple(done), error=exc,
                             exit_code=exc.exit_code, elapsed_s=time.monotonic() - t0)
    detail = ", ".join(f"{d.mission_type.label} {d.n_items}" for d in done) + " verified"
    if any(d.home_skipped for d in done):
        detail += " (item 0 = home not compared)"
    warnings = tuple(f"{d.mission_type.label}: {w}" for d in done for w in d.warnings)
    if warnings:
        detail += f", {len(warnings)} warning{'s' if len(warnings) > 1 else ''}"
    return VehicleResult(sysid=job.sysid, ok=True, detail=detail, done=tuple(done),
                         elapsed_s=time.monotonic() - t0, warnings=warnings)


def _job_plan(link: MavConn, job: VehicleUpload, timeouts: Timeouts):
    """(the vehicle's AutopilotInfo, home at mission item 0, [(type, items)] to transfer) of one job;
    MissionTransferError when the files were made for another autopilot family."""
    info = link.wait_autopilot(job.sysid, timeout_s=timeouts.heartbeat_s)
    home_at_seq0 = info.is_ardupilot
    if job.flavour is not None:
        _check_flavour(job, info.autopilot)
        home_at_seq0 = job.flavour == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    todo: list[tuple[MissionType, tuple[MissionItem, ...]]] = [(MissionType.MISSION, job.mission)]
    if job.upload_fence:
        todo += [(MissionType.FENCE, job.fence), (MissionType.RALLY, job.rally)]
    return info, home_at_seq0, todo


def _autopilot_name(code: int) -> str:
    entry = mavlink.enums["MAV_AUTOPILOT"].get(int(code))
    return entry.name if entry is not None else f"MAV_AUTOPILOT {code}"


def _check_flavour(job: VehicleUpload, vehicle_autopilot: int) -> None:
    """An ArduPilot mission (home at item 0) must go to an ArduPilot vehicle, and only there."""
    ap = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    if (job.flavour == ap) != (vehicle_autopilot == ap):
        made = "ardupilot (home at item 0)" if job.flavour == ap else f"{_autopilot_name(job.flavour)} (no home item)"
        raise MissionTransferError(
            f"the mission files were made for {made} but the vehicle reports {_autopilot_name(vehicle_autopilot)}: "
            "its item list would be off by the home item; re-export for this autopilot",
            sysid=job.sysid, mission_type="mission")


def upload_fleet(jobs: Sequence[tuple[MavConn, VehicleUpload]], *, attempts: int = 3,
                 timeouts: Timeouts = DEFAULT_TIMEOUTS, progress: FleetProgressFn | None = None,
                 parallel: bool = True) -> list[VehicleResult]:
    """Upload to several vehicles (one thread per vehicle when ``parallel``; vehicles may share a
    link).  Returns one :class:`VehicleResult` per job, in job order."""
    return _for_each_job(jobs, lambda link, job: upload_vehicle(link, job, attempts=attempts, timeouts=timeouts,
                                                                progress=progress), parallel)


def verify_vehicle(link: MavConn, job: VehicleUpload, *, attempts: int = 3,
                   timeouts: Timeouts = DEFAULT_TIMEOUTS) -> VehicleResult:
    """Download what the vehicle holds (mission, then fence and rally unless ``job.upload_fence`` is
    False) and compare with what its autopilot keeps of ``job`` (as :func:`upload_verified` compares a
    read-back); ``ok`` False with the first difference (vehicle, type, item, sent / held) in
    ``detail`` and a MissionTransferError otherwise.  Never raises a GcsPlannerError.  A type the
    vehicle has no store for counts as empty."""
    t0 = time.monotonic()
    done: list[VerifiedUpload] = []
    try:
        info, home_at_seq0, todo = _job_plan(link, job, timeouts)
        for mt, items in todo:
            its = _checked_items(items, mt, job.sysid)
            if mt is not MissionType.MISSION:
                try:
                    require_capability(link, job.sysid, mt, timeouts=timeouts)
                except MissionTransferError:
                    if not its:
                        continue  # nothing expected and the vehicle has no such store
                    raise
            held = _download_retried(link, job.sysid, mt, info.compid, attempts, timeouts)
            if len(held) != len(its):
                raise _fail(f"vehicle holds {len(held)} items, the files have {len(its)}", sysid=job.sysid, mt=mt)
            skip_home = home_at_seq0 and mt is MissionType.MISSION and bool(its)
            warnings = compare_items(its, held, sysid=job.sysid, mission_type=mt, skip_home=skip_home,
                                     flavour=info.autopilot)
            done.append(VerifiedUpload(sysid=job.sysid, mission_type=mt, n_items=len(its), attempts=1,
                                       home_skipped=skip_home, elapsed_s=time.monotonic() - t0, warnings=warnings))
    except GcsPlannerError as exc:
        return VehicleResult(sysid=job.sysid, ok=False, detail=str(exc), done=tuple(done), error=exc,
                             exit_code=exc.exit_code, elapsed_s=time.monotonic() - t0)
    detail = ", ".join(f"{d.mission_type.label} {d.n_items}" for d in done) + " held as in the files"
    return VehicleResult(sysid=job.sysid, ok=True, detail=detail, done=tuple(done), elapsed_s=time.monotonic() - t0,
                         warnings=tuple(f"{d.mission_type.label}: {w}" for d in done for w in d.warnings))


def _download_retried(link: MavConn, sysid: int, mt: MissionType, compid: int, attempts: int,
                      timeouts: Timeouts) -> list[MissionItem]:
    for attempt in range(1, attempts + 1):
        try:
            return download(link, sysid, mt, compid=compid, timeouts=timeouts)
        except MissionTransferError as exc:
            if not getattr(exc, "retryable", False) or attempt == attempts:
                raise
    raise AssertionError("unreachable")  # pragma: no cover


def verify_fleet(jobs: Sequence[tuple[MavConn, VehicleUpload]], *, attempts: int = 3,
                 timeouts: Timeouts = DEFAULT_TIMEOUTS, parallel: bool = True) -> list[VehicleResult]:
    """:func:`verify_vehicle` for several vehicles (one thread each when ``parallel``), in job order."""
    return _for_each_job(jobs, lambda link, job: verify_vehicle(link, job, attempts=attempts, timeouts=timeouts),
                         parallel)


def _for_each_job(jobs: Sequence[tuple[MavConn, VehicleUpload]],
                  fn: Callable[[MavConn, VehicleUpload], VehicleResult], parallel: bool) -> list[VehicleResult]:
    results: list[VehicleResult | None] = [None] * len(jobs)
    bugs: list[BaseException] = []

    def run(i: int) -> None:
        link, job = jobs[i]
        try:
            results[i] = fn(link, job)
        except BaseException as exc:  # a bug: re-raised in the caller's thread below
            bugs.append(exc)

    if not parallel:
        for i in range(len(jobs)):
            run(i)
    else:
        threads = [threading.Thread(target=run, args=(i,), name=f"mission-{jobs[i][1].sysid}", daemon=True)
                   for i in range(len(jobs))]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    if bugs:
        raise bugs[0]
    return [r for r in results if r is not None]
