"""The flight record: what a flight leaves behind in a folder (pure I/O of the live layer, no plots).

:class:`FlightRecorder` is independent of the live loop: anything that flies (``fly``'s
:class:`~gcs_planner.live.loop.LiveLoop`, a second flow such as a synchronized ``start``) feeds it
through five calls, all non-blocking and safe from the event loop's thread:

* ``track(sample)``: one :class:`TrackSample` of one vehicle (its telemetry as received);
* ``traffic(track, link)``: one ADSB_VEHICLE report as received (:class:`~gcs_planner.link.base.TrafficTrack`);
* ``event(kind, t_plan_s, sysid, **fields)``: one event (a state change, a failsafe, a refusal, a
  replan, ...), any JSON-ready fields;
* ``tlog_tap(name)``: a raw-MAVLink tap for one link (``Link.set_raw_tap``), written as ``name.tlog``;
* ``close(vehicles=..., **summary)``: drain, close the files, write ``summary.json`` atomically.

Each call puts one item on a bounded queue (``queue_size``; an item that does not fit is counted
in ``dropped`` and left out, never waited for); one writer thread wakes every ``flush_s`` (<= 1 s),
writes everything queued and flushes every file, so a crash or Ctrl-C leaves a readable record
(the last line of a CSV may be cut).  The ENU position of a sample and the plan's position at its
plan time are computed on the writer thread, vectorized per batch.

Layout of a record folder (docs/live.md has the columns with their units)::

    record.json            what was flown: format version, UTC start, result file, links, sysids
    plan.json              the plan flown (a result file, ``read_plan`` / ``export`` accept it)
    vehicle_<sysid>.csv    the track of one vehicle at its telemetry rate (TRACK_COLUMNS)
    traffic.csv            every ADSB_VEHICLE report as received (TRAFFIC_COLUMNS)
    events.jsonl           one JSON object a line: t_s, unix_s, t_plan_s, kind, sysid, fields
    <link>.tlog            the MAVLink of one link (8-byte big-endian UNIX microseconds + packet)
    summary.json           written at the end: per vehicle the summary line's figures and node lags
    flight.png             drawn by the CLI (gcs_planner.figures.flight)

:class:`LoopSampler` is the adapter for a ``LiveLoop`` (polls its per-vehicle records and links at
``period_s``); :func:`load_record` reads a folder back; :func:`node_lags_s` is the lag behind the
plan's timestamps.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import queue
import struct
import threading
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from gcs_planner.clock import REAL_CLOCK, Clock
from gcs_planner.errors import PlanFileError
from gcs_planner.geo import geodetic_to_enu
from gcs_planner.link.base import TrafficTrack
from gcs_planner.plan import Plan
from gcs_planner.plan_file import atomic_write_text, json_ready, read_plan, write_plan

log = logging.getLogger(__name__)

FORMAT = "gcs-planner flight record"
VERSION = 1

TRACK_COLUMNS = (
    "t_s", "plan_t_s", "x_m", "y_m", "z_m", "lat_deg", "lon_deg", "alt_amsl_m", "rel_alt_m",
    "vn_mps", "ve_mps", "vd_mps", "mode", "armed", "state", "reason",
    "cmd_vn_mps", "cmd_ve_mps", "cmd_vd_mps", "dwa_mode", "nearest_id", "nearest_m", "dist_goal_m",
    "plan_x_m", "plan_y_m", "plan_z_m",
)
TRAFFIC_COLUMNS = (
    "t_s", "plan_t_s", "icao", "callsign", "link", "lat_deg", "lon_deg", "alt_amsl_m", "x_m", "y_m", "z_m",
    "vn_mps", "ve_mps", "vd_mps", "tslc_s",
)

# a tap receives (UNIX time [s], the packet's bytes, or a callable making them on the writer thread)
RawFrame = "bytes | Callable[[], bytes | None]"
RawTap = Callable[[float, Any], None]


@dataclass(frozen=True, slots=True, kw_only=True)
class TrackSample:
    """One vehicle at one telemetry update (what the flying side knows then).  NaN / "" = unknown."""

    sysid: int
    t_mono_s: float  # time of the update on the recorder's clock (time.monotonic() in real time) [s]
    plan_t_s: float  # the plan clock then [s]; NaN before the synchronized start
    lat_deg: float  # [deg]
    lon_deg: float  # [deg]
    alt_amsl_m: float  # [m]
    rel_alt_m: float  # above home [m]
    vel_ned_mps: tuple[float, float, float]  # [m/s]
    mode: str  # autopilot flight mode (FlightMode value)
    armed: bool
    state: str  # the flying side's state of the vehicle (VehicleState value)
    reason: str = ""  # failsafe reason, if any
    cmd_vel_ned_mps: tuple[float, float, float] | None = None  # velocity setpoint being sent [m/s]; None = none
    dwa_mode: str = ""  # controller label (follow / avoid / brake / ...)
    nearest_id: str = ""  # nearest obstacle track: "v<sysid>" or the ICAO address in hex
    nearest_m: float = math.nan  # centre distance to it [m]
    dist_goal_m: float = math.nan  # [m]


def _f(x: float, nd: int = 3) -> str:
    return "" if x is None or not math.isfinite(x) else f"{x:.{nd}f}"


class FlightRecorder:
    """Writes one flight's record folder from a bounded queue on a writer thread (see the module doc).

    ``folder`` is created (it must not exist: a record is never overwritten, see :func:`new_record_dir`).
    ``plan`` gives the ENU frame (its origin) and the planned positions; ``meta`` goes to record.json.
    ``clock`` (:mod:`gcs_planner.clock`): the flight's; every time in the record is in its seconds.
    """

    def __init__(self, folder: str | Path, plan: Plan, *, meta: Mapping[str, Any] | None = None,
                 queue_size: int = 50_000, flush_s: float = 0.5, clock: Clock = REAL_CLOCK):
        if not 0 < flush_s <= 1.0:
            raise ValueError("flush_s must be in (0, 1] s")
        self.folder = Path(folder)
        self.plan = plan
        self.meta = dict(meta or {})
        self.flush_s = flush_s
        self.dropped = 0  # items that did not fit in the queue
        self.counts: dict[str, int] = {}  # rows / events / packets written, by file
        self._q: queue.Queue = queue.Queue(maxsize=queue_size)
        self.clock = clock
        self._t0_mono = clock.now_s()
        self._t0_unix = clock.unix_s()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._closed = False
        self._files: dict[str, Any] = {}
        self._writers: dict[str, Any] = {}
        self.error: str = ""  # the writer's I/O error, if it died

    # ------------------------------------------------------------------ lifecycle
    def open(self) -> "FlightRecorder":
        """Create the folder, write record.json and plan.json, start the writer thread."""
        self.folder.mkdir(parents=True, exist_ok=False)
        meta = {"format": FORMAT, "version": VERSION,
                "start_utc": datetime.fromtimestamp(self._t0_unix, timezone.utc).isoformat(timespec="milliseconds"),
                "start_unix_s": self._t0_unix, "sysids": list(self.plan.vehicle_sysids),
                "scenario": self.plan.scenario_name, **self.meta}
        atomic_write_text(self.folder / "record.json", json.dumps(json_ready(meta), indent=1) + "\n")
        write_plan(self.plan, self.folder / "plan.json")
        self._thread = threading.Thread(target=self._run, name="flight-record writer", daemon=True)
        self._thread.start()
        return self

    def __enter__(self) -> "FlightRecorder":
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def t_s(self, t_mono_s: float | None = None) -> float:
        """Seconds since the record started (of a time on the recorder's clock, default now)."""
        return (self.clock.now_s() if t_mono_s is None else t_mono_s) - self._t0_mono

    # ------------------------------------------------------------------ feeding (never blocks)
    def _put(self, item: tuple) -> None:
        if self._closed:
            return
        try:
            self._q.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def track(self, s: TrackSample) -> None:
        """One vehicle sample -> ``vehicle_<sysid>.csv``."""
        self._put(("track", s))

    def traffic(self, tr: TrafficTrack, link: str, plan_t_s: float = math.nan) -> None:
        """One ADSB_VEHICLE report as received on ``link`` -> ``traffic.csv``."""
        self._put(("traffic", tr, link, plan_t_s))

    def event(self, kind: str, t_plan_s: float | None, sysid: int | None, *, at_mono_s: float | None = None,
              **fields: Any) -> None:
        """One event -> a line of ``events.jsonl``: ``{t_s, unix_s, t_plan_s, kind, sysid, **fields}``.

        ``kind`` names it (``state``, ``failsafe``, ``arm_refused``, ``warning``, ``start``, ``end``,
        ``replan``, ...); ``t_plan_s`` the plan clock [s] (None before the start); ``fields`` any
        JSON-ready values (numpy and NaN are converted: NaN -> null); ``at_mono_s`` when it happened
        (on the recorder's clock; default now)."""
        now = self.clock.now_s() if at_mono_s is None else at_mono_s
        t_plan = None if t_plan_s is None or not math.isfinite(t_plan_s) else round(float(t_plan_s), 3)
        self._put(("event", {"t_s": round(now - self._t0_mono, 3), "unix_s": round(self._t0_unix + now - self._t0_mono, 3),
                             "t_plan_s": t_plan, "kind": str(kind), "sysid": sysid, **fields}))

    def tlog_tap(self, name: str) -> RawTap:
        """A tap for one link's raw MAVLink: ``tap(unix_s, frame)`` -> ``<name>.tlog``.  ``frame`` is
        the packet's bytes, or a callable returning them (called on the writer thread; None = skip)."""
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)

        def tap(unix_s: float, frame: Any) -> None:
            self._put(("tlog", safe, unix_s, frame))

        return tap

    def close(self, *, vehicles: Sequence[Mapping[str, Any]] | None = None, **summary: Any) -> Path | None:
        """Drain the queue, close every file; with ``vehicles`` (one mapping per vehicle with at least
        ``sysid``) write ``summary.json`` atomically, the node lags added from the tracks.  Idempotent;
        returns the summary's path (None without one)."""
        if self._thread is not None and not self._closed:
            self._closed = True
            self._stop.set()
            self._thread.join(timeout=30.0)
        self._closed = True
        if vehicles is None:
            return None
        return write_summary(self.folder, self.plan, vehicles, dropped=self.dropped, **summary)

    # ------------------------------------------------------------------ the writer thread
    def _run(self) -> None:
        """Every ``flush_s``: take everything queued (in chunks), write it, flush every file.  Items
        are written in batches, not one by one: the ENU conversion is vectorized per batch."""
        try:
            while True:
                stopping = self._stop.wait(self.flush_s)
                while True:
                    batch: list[tuple] = []
                    try:
                        while len(batch) < 5000:
                            batch.append(self._q.get_nowait())
                    except queue.Empty:
                        pass
                    if batch:
                        self._write_batch(batch)
                    if len(batch) < 5000:
                        break
                self._flush()
                if stopping:
                    break
        except Exception as exc:  # an I/O error must not take the flight down: it stops the record
            self.error = f"{type(exc).__name__}: {exc}"
            log.warning("flight record %s: writer stopped: %s", self.folder, self.error)
        finally:
            for fh in self._files.values():
                try:
                    fh.flush()
                    fh.close()
                except OSError:
                    pass
            self._files.clear()

    def _flush(self) -> None:
        for fh in self._files.values():
            fh.flush()

    def _csv(self, name: str, columns: Sequence[str]) -> Any:
        w = self._writers.get(name)
        if w is None:
            fh = open(self.folder / name, "w", newline="", encoding="utf-8")
            self._files[name] = fh
            w = csv.writer(fh)
            w.writerow(columns)
            self._writers[name] = w
        return w

    def _count(self, name: str) -> None:
        self.counts[name] = self.counts.get(name, 0) + 1

    def _write_batch(self, batch: list[tuple]) -> None:
        """Write a batch of items in queue order; the geodetic -> ENU conversion and the plan's
        positions of all its samples are computed at once (vectorized: per row they would cost ~1 ms)."""
        geo = np.array([(it[1].lat_deg, it[1].lon_deg, it[1].alt_amsl_m) for it in batch
                        if it[0] in ("track", "traffic")], dtype=float).reshape(-1, 3)
        enu = np.full_like(geo, np.nan)
        ok = np.all(np.isfinite(geo), axis=1)
        if ok.any():
            enu[ok] = geodetic_to_enu(geo[ok], self.plan.origin).reshape(-1, 3)
        sysids = self.plan.vehicle_sysids
        tracks = [it[1] for it in batch if it[0] == "track"]
        t_plan = np.array([s.plan_t_s for s in tracks], dtype=float)
        fin = np.isfinite(t_plan)
        planned = np.full((len(tracks), 3), np.nan)
        if fin.any():
            p = self.plan.position_at(t_plan[fin])  # (M, T', 3)
            rows = np.flatnonzero(fin)
            for j, r in enumerate(rows):
                if tracks[r].sysid in sysids:
                    planned[r] = p[sysids.index(tracks[r].sysid), j]
        k = kt = 0
        for it in batch:
            kind = it[0]
            if kind == "track":
                self._write_track(it[1], enu[k], planned[kt])
                k += 1
                kt += 1
            elif kind == "traffic":
                self._write_traffic(it[1], it[2], it[3], enu[k])
                k += 1
            elif kind == "event":
                fh = self._files.get("events.jsonl")
                if fh is None:
                    fh = self._files["events.jsonl"] = open(self.folder / "events.jsonl", "w", encoding="utf-8")
                fh.write(json.dumps(json_ready(it[1]), allow_nan=False) + "\n")
                self._count("events.jsonl")
            elif kind == "tlog":
                self._write_tlog(*it[1:])

    def _write_tlog(self, name: str, unix_s: float, frame: Any) -> None:
        if callable(frame):
            try:
                frame = frame()
            except Exception as exc:  # a message the encoder does not know: leave it out
                log.debug("flight record: tlog frame not encoded: %s", exc)
                frame = None
        if not frame:
            return
        fname = f"{name}.tlog"
        fh = self._files.get(fname)
        if fh is None:
            fh = self._files[fname] = open(self.folder / fname, "wb")
        fh.write(struct.pack(">Q", int(unix_s * 1e6)) + bytes(frame))
        self._count(fname)

    def _write_track(self, s: TrackSample, enu: np.ndarray, planned: np.ndarray) -> None:
        name = f"vehicle_{s.sysid}.csv"
        w = self._csv(name, TRACK_COLUMNS)
        x, y, z = (float(c) for c in enu)
        px, py, pz = (float(c) for c in planned)
        cmd = s.cmd_vel_ned_mps or (math.nan, math.nan, math.nan)
        w.writerow((_f(self.t_s(s.t_mono_s)), _f(s.plan_t_s), _f(x), _f(y), _f(z), _f(s.lat_deg, 8),
                    _f(s.lon_deg, 8), _f(s.alt_amsl_m), _f(s.rel_alt_m), _f(s.vel_ned_mps[0]), _f(s.vel_ned_mps[1]),
                    _f(s.vel_ned_mps[2]), s.mode, int(bool(s.armed)), s.state, s.reason, _f(cmd[0]), _f(cmd[1]),
                    _f(cmd[2]), s.dwa_mode, s.nearest_id, _f(s.nearest_m, 2), _f(s.dist_goal_m, 2),
                    _f(px), _f(py), _f(pz)))
        self._count(name)

    def _write_traffic(self, tr: TrafficTrack, link: str, plan_t_s: float, enu: np.ndarray) -> None:
        w = self._csv("traffic.csv", TRAFFIC_COLUMNS)
        x, y, z = (float(c) for c in enu)
        w.writerow((_f(self.t_s(tr.t_s)), _f(plan_t_s), f"{tr.icao:06X}", tr.callsign, link, _f(tr.lat_deg, 8),
                    _f(tr.lon_deg, 8), _f(tr.alt_amsl_m), _f(x), _f(y), _f(z), _f(tr.vel_ned_mps[0]),
                    _f(tr.vel_ned_mps[1]), _f(tr.vel_ned_mps[2]), _f(tr.tslc_s)))
        self._count("traffic.csv")


# ---------------------------------------------------------------------------- folders
def new_record_dir(parent: str | Path, now: datetime | None = None) -> Path:
    """A fresh, not yet existing ``parent/<UTC timestamp>`` (``20250301T141503Z``, then ``-2``, ``-3``
    ... if taken).  The folder itself is created by :meth:`FlightRecorder.open` (``exist_ok=False``)."""
    parent = Path(parent)
    stamp = (now or datetime.now(timezone.utc)).strftime("%Y%m%dT%H%M%SZ")
    cand = parent / stamp
    k = 2
    while cand.exists():
        cand = parent / f"{stamp}-{k}"
        k += 1
    return cand


def open_recorder(parent: str | Path, plan: Plan, *, meta: Mapping[str, Any] | None = None,
                  **kw: Any) -> FlightRecorder:
    """A started :class:`FlightRecorder` in a new folder under ``parent`` (retried if another
    process took the same name meanwhile)."""
    for _ in range(100):
        rec = FlightRecorder(new_record_dir(parent), plan, meta=meta, **kw)
        try:
            return rec.open()
        except FileExistsError:
            continue
    raise FileExistsError(f"{parent}: no free record folder name")  # pragma: no cover


# ---------------------------------------------------------------------------- the live loop's adapter
class LoopSampler:
    """Feeds a :class:`FlightRecorder` from a running ``LiveLoop`` (or anything with ``runs`` of
    :class:`~gcs_planner.live.run.VehicleRun`, ``t_plan_s``, ``started`` and ``traffic_links``).

    Every ``period_s`` (default 20 ms, faster than any telemetry stream asked for: 20 Hz) it records
    each vehicle whose position update time changed (so the CSV runs at the telemetry rate), every
    traffic report whose receive time changed, and as events every new state change (with its
    failsafe reason or error), failsafe, arm refusal (with the vehicle's STATUSTEXTs) and warning.
    Reads only; the loop never waits for it.
    """

    def __init__(self, loop: Any, recorder: FlightRecorder, *, period_s: float = 0.02):
        self.loop, self.rec, self.period_s = loop, recorder, period_s
        self._t_pos: dict[int, float] = {}
        self._n_hist: dict[int, int] = {}
        self._n_fs: dict[int, int] = {}
        self._n_arm: dict[int, int] = {}
        self._n_warn: dict[int, int] = {}
        self._traffic_t: dict[tuple[int, int], float] = {}
        self._started = False

    async def run(self) -> None:
        """Poll until cancelled (then poll once more)."""
        try:
            while True:
                self.poll()
                await self.rec.clock.sleep(self.period_s)
        finally:
            self.poll()

    def _t_plan(self) -> float:
        return float(self.loop.t_plan_s) if self.loop.started else math.nan

    def poll(self) -> None:
        loop, rec = self.loop, self.rec
        t_plan = self._t_plan()
        tp = t_plan if math.isfinite(t_plan) else None
        if loop.started and not self._started:
            self._started = True
            rec.event("start", 0.0, None, vehicles=[v.sysid for v in loop.runs])
        for v in loop.runs:
            s = v.sysid
            hist = v.sm.history
            for now_s, state, reason in hist[self._n_hist.get(s, 0):]:
                f: dict[str, Any] = {"state": state.value}
                if reason is not None:
                    f["reason"] = reason.value
                if state.value == "aborted" and v.sm.error:
                    f["error"] = v.sm.error
                # the plan clock at the change: back from now (exact unless it paused in between)
                t_at = None if tp is None else max(0.0, tp - (rec.clock.now_s() - now_s))
                rec.event("state", t_at, s, at_mono_s=now_s, **f)
            self._n_hist[s] = len(hist)
            for t_fs, why in v.failsafes[self._n_fs.get(s, 0):]:
                rec.event("failsafe", t_fs, s, reason=why)
            self._n_fs[s] = len(v.failsafes)
            for msg in v.arm_refusals[self._n_arm.get(s, 0):]:
                texts = v.link.status_texts(s) if hasattr(v.link, "status_texts") else ()
                rec.event("arm_refused", tp, s, message=msg, statustext=list(texts[-3:]))
            self._n_arm[s] = len(v.arm_refusals)
            for w in v.warnings[self._n_warn.get(s, 0):]:
                rec.event("warning", tp, s, message=w)
            self._n_warn[s] = len(v.warnings)
            tel = v.link.telemetry(s)
            if tel is None or tel.t_position_s <= 0 or tel.t_position_s == self._t_pos.get(s):
                continue
            self._t_pos[s] = tel.t_position_s
            cmd = None
            if v.streaming:
                following = v.sm.state.value == "following"
                cmd = tuple(v.setpoint.vel_ned_mps) if following else (0.0, 0.0, 0.0)
            rec.track(TrackSample(
                sysid=s, t_mono_s=tel.t_position_s, plan_t_s=t_plan, lat_deg=tel.lat_deg, lon_deg=tel.lon_deg,
                alt_amsl_m=tel.alt_amsl_m, rel_alt_m=tel.rel_alt_m, vel_ned_mps=tuple(tel.vel_ned_mps),
                mode=tel.mode.value, armed=tel.armed, state=v.sm.state.value,
                reason=v.sm.reason.value if v.sm.reason is not None else "", cmd_vel_ned_mps=cmd,
                dwa_mode=v.control_mode, nearest_id=v.nearest_id, nearest_m=v.nearest_m, dist_goal_m=v.dist_goal_m))
        for lk in getattr(loop, "traffic_links", ()):
            name = str(getattr(lk, "url", ""))
            for tr in lk.traffic():
                key = (id(lk), tr.icao)
                if self._traffic_t.get(key) != tr.t_s:
                    self._traffic_t[key] = tr.t_s
                    rec.traffic(tr, name, t_plan)


# ---------------------------------------------------------------------------- summary and reading back
def node_lags_s(plan_t_s: np.ndarray, pos_m: np.ndarray, nodes_m: np.ndarray, times_s: np.ndarray) -> list[float | None]:
    """Lag behind the plan's timestamps at every node [s]: plan time at which the vehicle passed
    closest to node k minus the node's plan time ``times_s[k]`` (the first such sample: a vehicle
    waiting at a node counts from its arrival there, so the start node's lag is 0 when it is there at
    plan time 0).

    ``plan_t_s`` (T,) the track's plan clock (NaN before the start: left out), ``pos_m`` (T, 3) ENU,
    ``nodes_m`` (N, 3) the vehicle's planned nodes, ``times_s`` (N,).  Nodes are passed in order: the
    closest sample to node k is searched from node k-1's onwards.  None where the track has no sample
    (or stops before the node: its closest point is the track's last sample and more than the
    node's leg length away)."""
    ok = np.isfinite(plan_t_s) & np.all(np.isfinite(pos_m), axis=1)
    t, p = plan_t_s[ok], pos_m[ok]
    out: list[float | None] = []
    start = 0
    for k in range(len(times_s)):
        if start >= len(t):
            out.append(None)
            continue
        d = np.linalg.norm(p[start:] - nodes_m[k], axis=1)
        j = start + int(np.argmin(d))
        leg = float(np.linalg.norm(nodes_m[k] - nodes_m[k - 1])) if k else 0.0
        if j == len(t) - 1 and k and d[j - start] > max(leg, 1.0):
            out.append(None)
            continue
        out.append(round(float(t[j] - times_s[k]), 3))
        start = j
    return out


def write_summary(folder: str | Path, plan: Plan, vehicles: Sequence[Mapping[str, Any]], **extra: Any) -> Path:
    """``summary.json`` (atomic): per vehicle the given figures plus ``node_lag_s`` (from its CSV)."""
    folder = Path(folder)
    tracks = read_tracks(folder)
    out = []
    for v in vehicles:
        v = dict(v)
        s = int(v["sysid"])
        tr = tracks.get(s)
        if tr is not None and s in plan.vehicle_sysids:
            i = plan.vehicle_sysids.index(s)
            pos = np.stack([tr["x_m"], tr["y_m"], tr["z_m"]], axis=1)
            v["node_lag_s"] = node_lags_s(tr["plan_t_s"], pos, plan.waypoints_m[i], plan.times_s)
            v["track_rows"] = int(len(tr["t_s"]))
        else:
            v["node_lag_s"] = [None] * len(plan.times_s)
            v["track_rows"] = 0
        out.append(v)
    tree = {"format": FORMAT, "version": VERSION, "node_times_s": plan.times_s, "vehicles": out, **extra}
    path = folder / "summary.json"
    atomic_write_text(path, json.dumps(json_ready(tree), indent=1, allow_nan=False) + "\n")
    return path


def report_summary(report: Any) -> dict[str, Any]:
    """The summary figures of a :class:`~gcs_planner.live.run.FlightReport` (what ``fly`` prints):
    ``{"vehicles": [...], "duration_s", "interrupted", "all_arrived", "warnings" (the fleet's),
    "link_stats" (per link URL, ``Link.stats()``)}`` for :meth:`FlightRecorder.close`."""
    vs = []
    for v in report.vehicles:
        vs.append({"sysid": v.sysid, "state": v.state.value, "reached_goal": v.reached_goal,
                   "dist_goal_m": v.dist_goal_m, "min_sep_traffic_m": v.min_sep_traffic_m,
                   "min_sep_fleet_m": v.min_sep_fleet_m, "setpoints_sent": v.setpoints_sent,
                   "setpoints_rejected": v.setpoints_rejected, "arm_refusals": list(v.arm_refusals),
                   "failsafes": [{"t_plan_s": t, "reason": r} for t, r in v.failsafes],
                   "warnings": list(v.warnings), "error": v.error,
                   "max_position_age_s": round(v.max_position_age_s, 3)})
    return {"vehicles": vs, "duration_s": report.duration_s, "interrupted": report.interrupted,
            "all_arrived": report.all_arrived, "warnings": list(report.warnings),
            "link_stats": {url: dict(st) for url, st in report.link_stats},
            "max_tick_gap_s": round(report.max_tick_gap_s, 3)}


_TEXT_COLUMNS = {"mode", "state", "reason", "dwa_mode", "nearest_id", "icao", "callsign", "link"}


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    """Columns of a record CSV: numbers as float arrays (empty -> NaN), text columns as str arrays.
    A cut last line (a crash mid-write) is left out."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return {}
    head, body = rows[0], [r for r in rows[1:] if len(r) == len(rows[0])]
    out: dict[str, np.ndarray] = {}
    for j, col in enumerate(head):
        vals = [r[j] for r in body]
        if col in _TEXT_COLUMNS:
            out[col] = np.array(vals, dtype=str)
        else:
            try:
                out[col] = np.array([float(x) if x != "" else math.nan for x in vals], dtype=float)
            except ValueError:  # a cut line with a torn number: keep the rows before it
                good = []
                for x in vals:
                    try:
                        good.append(float(x) if x != "" else math.nan)
                    except ValueError:
                        break
                out[col] = np.array(good, dtype=float)
    n = min(len(a) for a in out.values()) if out else 0
    return {k: a[:n] for k, a in out.items()}


def read_tracks(folder: str | Path) -> dict[int, dict[str, np.ndarray]]:
    """sysid -> the columns of ``vehicle_<sysid>.csv`` (see :func:`_read_csv`)."""
    out = {}
    for p in sorted(Path(folder).glob("vehicle_*.csv")):
        try:
            s = int(p.stem.split("_", 1)[1])
        except ValueError:
            continue
        out[s] = _read_csv(p)
    return out


def read_traffic(folder: str | Path) -> dict[str, dict[str, np.ndarray]]:
    """ICAO (hex) -> the columns of its rows of ``traffic.csv`` (time order)."""
    p = Path(folder) / "traffic.csv"
    if not p.exists():
        return {}
    cols = _read_csv(p)
    if not cols:
        return {}
    out = {}
    for icao in sorted(set(cols["icao"].tolist())):
        m = cols["icao"] == icao
        out[icao] = {k: a[m] for k, a in cols.items()}
    return out


def read_events(folder: str | Path) -> list[dict[str, Any]]:
    """The events (a cut last line left out)."""
    p = Path(folder) / "events.jsonl"
    if not p.exists():
        return []
    out = []
    for line in p.read_text(encoding="utf-8").splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class FlightRecord:
    """A record folder read back (:func:`load_record`)."""

    folder: Path
    meta: dict[str, Any]
    plan: Plan
    tracks: dict[int, dict[str, np.ndarray]]  # sysid -> columns
    traffic: dict[str, dict[str, np.ndarray]]  # ICAO hex -> columns
    events: list[dict[str, Any]]
    summary: dict[str, Any] | None  # None if the flight ended before writing it (a crash)
    tlogs: tuple[Path, ...]


def is_record_dir(path: str | Path) -> bool:
    """Whether ``path`` is a flight record folder (has a record.json of this format)."""
    p = Path(path) / "record.json"
    if not p.is_file():
        return False
    try:
        return json.loads(p.read_text(encoding="utf-8")).get("format") == FORMAT
    except (OSError, ValueError, AttributeError):
        return False


def load_record(folder: str | Path) -> FlightRecord:
    """Read a record folder; PlanFileError naming the file if record.json or plan.json is unusable."""
    folder = Path(folder)
    meta_path = folder / "record.json"
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise PlanFileError(f"not a readable flight record ({exc})", path=meta_path) from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise PlanFileError(f"not a flight record (format is not {FORMAT!r})", path=meta_path)
    plan = read_plan(folder / "plan.json")
    summary = None
    sp = folder / "summary.json"
    if sp.exists():
        try:
            summary = json.loads(sp.read_text(encoding="utf-8"))
        except ValueError as exc:
            raise PlanFileError(f"unreadable ({exc})", path=sp) from None
    return FlightRecord(folder=folder, meta=meta, plan=plan, tracks=read_tracks(folder), traffic=read_traffic(folder),
                        events=read_events(folder), summary=summary, tlogs=tuple(sorted(folder.glob("*.tlog"))))


def summary_lines(rec: FlightRecord) -> list[str]:
    """Human lines of a record: what flew, per vehicle the summary line and the node lags."""
    m = rec.meta
    lines = [f"{rec.folder}: {m.get('scenario', '?')}, {len(rec.plan.vehicle_sysids)} vehicle(s), "
             f"started {m.get('start_utc', '?')}, backend {m.get('backend', '?')}"]
    s = rec.summary
    if s is None:
        lines.append("no summary.json (the flight did not end cleanly); from the tracks:")
        for sid, tr in rec.tracks.items():
            i = rec.plan.vehicle_sysids.index(sid) if sid in rec.plan.vehicle_sysids else None
            lag = (node_lags_s(tr["plan_t_s"], np.stack([tr["x_m"], tr["y_m"], tr["z_m"]], axis=1),
                               rec.plan.waypoints_m[i], rec.plan.times_s) if i is not None else [])
            last = tr["state"][-1] if len(tr["state"]) else "?"
            lines.append(f"sysid {sid}: last state {last}, {len(tr['t_s'])} samples, node lag [s] {_lags(lag)}")
    else:
        lines.append(f"flown {s.get('duration_s', math.nan):.1f} s of plan time"
                     + (", interrupted" if s.get("interrupted") else "")
                     + (f", {s['dropped']} record items dropped" if s.get("dropped") else ""))
        for v in s.get("vehicles", []):
            lines.append(summary_line(v) + f"; node lag [s] {_lags(v.get('node_lag_s', []))}")
    kinds: dict[str, int] = {}
    for e in rec.events:
        kinds[e.get("kind", "?")] = kinds.get(e.get("kind", "?"), 0) + 1
    lines.append("events: " + (", ".join(f"{k} {n}" for k, n in sorted(kinds.items())) or "none")
                 + f"; tlogs: {', '.join(p.name for p in rec.tlogs) or 'none'}")
    return lines


def _num(x: Any) -> float:
    return math.inf if x is None else float(x)  # json_ready wrote inf as null


def summary_line(v: Mapping[str, Any]) -> str:
    """The per-vehicle summary line ``fly`` prints, from a summary mapping (:func:`report_summary`)."""
    return (f"sysid {v['sysid']}: {v['state']}, goal {'reached' if v['reached_goal'] else 'NOT reached'} "
            f"({_num(v['dist_goal_m']):.1f} m), min separation traffic {_num(v['min_sep_traffic_m']):.1f} m / fleet "
            f"{_num(v['min_sep_fleet_m']):.1f} m, {v['setpoints_sent']} setpoints, failsafes {len(v['failsafes'])}"
            + (f", error: {v['error']}" if v.get("error") else ""))


def _lags(lags: Iterable[float | None]) -> str:
    return "[" + ", ".join("-" if x is None else f"{x:+.1f}" for x in lags) + "]"


__all__ = ["FORMAT", "TRACK_COLUMNS", "TRAFFIC_COLUMNS", "FlightRecord", "FlightRecorder", "LoopSampler",
           "RawTap", "TrackSample", "is_record_dir", "load_record", "new_record_dir", "node_lags_s",
           "open_recorder", "read_events", "read_tracks", "read_traffic", "report_summary", "summary_line",
           "summary_lines", "write_summary"]
