"""The flight record of ``fly``: a real flight against sitl_mock over 127.0.0.1 (both backends), a
Ctrl-C and a kill mid-flight (subprocess), ``show RECORD_DIR``, and the pure parts (node lags, the
bounded queue, a torn CSV line).  Ports 22600-22699."""

from __future__ import annotations

import collections
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
import pytest
from pymavlink import mavutil
from typer.testing import CliRunner

from gcs_planner.cli.app import app
from gcs_planner.live.record import (TRACK_COLUMNS, FlightRecorder, TrackSample, load_record, new_record_dir,
                                     node_lags_s, read_events, read_tracks)
from gcs_planner.plan_file import write_plan
from sitl_mock.fleet import MockFleet
from sitl_mock.modes import Px4Mode
from .helpers import FAST, StandInLink, crossing_traffic, ensure_avoidance_param, homes_for, lanes_plan

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _tlog_counts(path: Path, t_from: float = -math.inf, t_to: float = math.inf) -> collections.Counter:
    """(message type, source sysid) -> count of a .tlog read back by pymavlink, within [t_from, t_to] (UNIX s)."""
    m = mavutil.mavlink_connection(str(path))
    c: collections.Counter = collections.Counter()
    while True:
        msg = m.recv_match(blocking=False)
        if msg is None:
            break
        if t_from <= getattr(msg, "_timestamp", 0.0) <= t_to:
            c[(msg.get_type(), msg.get_srcSystem())] += 1
    return c


def _wait_for(pred, timeout_s: float, what: str, period_s: float = 0.1):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = pred()
        if got:
            return got
        time.sleep(period_s)
    raise AssertionError(f"not within {timeout_s} s: {what}")


def _record_dirs(parent: Path) -> list[Path]:
    return sorted(p for p in parent.iterdir() if p.is_dir()) if parent.exists() else []


def _clear_refusal_once_refused(parent: Path, fleet, stop: threading.Event) -> None:
    """Every mock vehicle refuses to arm until the record shows one refusal per vehicle (the record
    is flushed within a second, so this also checks the flush while the loop runs)."""
    sysids = {v.sysid for v in fleet.vehicles}
    while not stop.is_set():
        dirs = _record_dirs(parent)
        if dirs:
            refused = {e["sysid"] for e in read_events(dirs[-1]) if e["kind"] == "arm_refused"}
            if refused >= sysids:
                for v in fleet.vehicles:
                    v.faults.refuse_arm = False
                return
        stop.wait(0.1)


@pytest.mark.parametrize("flavour, backend, port", [("px4", "pymavlink", 22610), ("ardupilot", "mavsdk", 22630)])
def test_a_flight_writes_its_record_folder(tmp_path, flavour, backend, port):
    plan = lanes_plan(2, length_m=30.0, speed_mps=6.0, spacing_m=12.0, alt_m=4.0)
    result = write_plan(plan, tmp_path / "result.json")
    parent = tmp_path / "records"
    far = crossing_traffic(200.0, y0_m=-30.0, speed_mps=3.0)  # reported, far from the lanes
    with MockFleet(n_vehicles=2, flavour=flavour, base_port=port, gcs_port=port + 5, homes=homes_for(plan),
                   arm_delay_s=0.5, traffic=far, clock=FAST) as fleet:
        ensure_avoidance_param(fleet, flavour, 0.0)
        for v in fleet.vehicles:
            v.faults.refuse_arm = True
        stop = threading.Event()
        th = threading.Thread(target=_clear_refusal_once_refused, args=(parent, fleet, stop), daemon=True)
        th.start()
        try:
            r = CliRunner().invoke(app, ["fly", str(result), "--connect", fleet.gcs_url(), "--backend", backend,
                                         "--quiet", "--record", str(parent), "--connect-timeout", "10",
                                         "--clock-rate", str(FAST.rate)])
        finally:
            stop.set()
            th.join(2.0)
    assert r.exit_code == 0, r.output
    dirs = _record_dirs(parent)
    assert len(dirs) == 1
    d = dirs[0]
    rec = load_record(d)
    assert rec.meta["backend"] == backend and rec.meta["sysids"] == [1, 2]
    assert np.allclose(rec.plan.waypoints_m, plan.waypoints_m)

    # tracks: the columns, rows at the telemetry rate, the plan clock increasing
    tlog = d / "link1.tlog"
    t0 = rec.meta["start_unix_s"]
    for s in (1, 2):
        header = (d / f"vehicle_{s}.csv").read_text().splitlines()[0].split(",")
        assert tuple(header) == TRACK_COLUMNS
        tr = rec.tracks[s]
        pt = tr["plan_t_s"][np.isfinite(tr["plan_t_s"])]
        assert len(pt) > 10 and np.all(np.diff(pt) >= 0) and pt[-1] - pt[0] > 0.5 * plan.arrival_time_s
        flying = np.isfinite(tr["plan_t_s"])
        # the flown track ends at the goal (ENU frame of the plan) and the states are the loop's
        goal = plan.waypoints_m[s - 1, -1]
        end = np.array([tr["x_m"][-1], tr["y_m"][-1], tr["z_m"][-1]])
        assert np.linalg.norm(end - goal) < 3.0, end
        assert {"following"} <= set(tr["state"][flying].tolist())
        assert set(tr["mode"][flying].tolist()) >= {"offboard"}
        # one row per position update: as many as GLOBAL_POSITION_INT of that vehicle in the tlog, same window
        t_lo, t_hi = t0 + tr["t_s"][0], t0 + tr["t_s"][-1]
        n_gpi = _tlog_counts(tlog, t_lo, t_hi)[("GLOBAL_POSITION_INT", s)]
        assert n_gpi > 20 and len(tr["t_s"]) >= 0.6 * n_gpi, (len(tr["t_s"]), n_gpi)

    # traffic as received: the intruder's reports in the plan's frame, moving north along x = 200
    (icao, tr), = rec.traffic.items()
    assert icao == "ABC001" and len(tr["t_s"]) >= 3
    assert np.allclose(tr["x_m"], 200.0, atol=1.0) and tr["y_m"][-1] > tr["y_m"][0]

    # events: every state change of each vehicle, in order, and the refusals with their STATUSTEXT
    for s in (1, 2):
        states = [e["state"] for e in rec.events if e["kind"] == "state" and e["sysid"] == s]
        assert states == ["connected", "healthy", "armed", "airborne", "offboard", "following", "arrived", "done"]
        refusals = [e for e in rec.events if e["kind"] == "arm_refused" and e["sysid"] == s]
        assert refusals and ("refused" in refusals[0]["message"])
        texts = " ".join(refusals[0]["statustext"])
        assert ("Arming denied" in texts) if flavour == "px4" else ("PreArm" in texts)
    assert [e["kind"] for e in rec.events].count("start") == 1 and rec.events[-1]["kind"] == "end"

    # the tlog: pymavlink reads it back and finds both vehicles' heartbeats
    counts = _tlog_counts(tlog)
    assert counts[("HEARTBEAT", 1)] > 0 and counts[("HEARTBEAT", 2)] > 0
    if backend == "pymavlink":  # what was sent is in it too
        assert counts[("SET_POSITION_TARGET_LOCAL_NED", 255)] > 10
    m = mavutil.mavlink_connection(str(tlog))
    seen = set()
    while (hb := m.recv_match(type="HEARTBEAT")) is not None:
        seen.add(hb.get_srcSystem())
    assert {1, 2} <= seen

    # summary (the figures of the summary line, node lags) and the picture
    s = rec.summary
    assert s is not None and s["all_arrived"] and not s["interrupted"]
    for v in s["vehicles"]:
        assert v["reached_goal"] and v["state"] == "done" and v["setpoints_sent"] > 0
        lags = v["node_lag_s"]
        assert len(lags) == len(plan.times_s) and all(x is not None and abs(x) < 5.0 for x in lags)
        assert len(v["arm_refusals"]) >= 1
    assert (d / "flight.png").read_bytes()[:8] == PNG_MAGIC

    # show RECORD_DIR: the summary again, the picture redrawn
    (d / "flight.png").unlink()
    r2 = CliRunner().invoke(app, ["show", str(d)])
    assert r2.exit_code == 0, r2.output
    assert "sysid 1: done, goal reached" in r2.output and "node lag" in r2.output
    assert (d / "flight.png").read_bytes()[:8] == PNG_MAGIC

    # a second flight (here one that finds nobody) makes a new folder next to the first
    r3 = CliRunner().invoke(app, ["fly", str(result), "--connect", f"udpin://127.0.0.1:{port + 9}", "--quiet",
                                  "--record", str(parent), "--connect-timeout", "0.5"])
    assert r3.exit_code == 5, r3.output
    dirs2 = _record_dirs(parent)
    assert len(dirs2) == 2 and dirs[0] in dirs2
    assert "sysid" in json.loads((dirs2[1] / "summary.json").read_text())["error"]
    assert rec.summary == json.loads((d / "summary.json").read_text())  # the first one untouched


def _fly_subprocess(result: Path, fleet, parent: Path, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "gcs_planner", "fly", str(result), "--connect", fleet.url(1), "--connect",
           fleet.url(2), "--backend", "pymavlink", "--connect-timeout", "10", "--record", str(parent),
           "--clock-rate", str(fleet.clock.rate), *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, MAVLINK20="1"))


def _following_rows(parent: Path) -> bool:
    dirs = _record_dirs(parent)
    if not dirs:
        return False
    tr = read_tracks(dirs[-1])
    return len(tr) == 2 and all(np.isfinite(t["plan_t_s"]).sum() >= 5 for t in tr.values())


@pytest.mark.parametrize("how, port", [("sigint", 22650), ("sigkill", 22670)])
def test_ctrl_c_or_a_kill_mid_flight_leaves_a_readable_record(tmp_path, how, port):
    plan = lanes_plan(2, length_m=60.0, speed_mps=6.0, spacing_m=12.0, alt_m=4.0)
    result = write_plan(plan, tmp_path / "result.json")
    parent = tmp_path / "rec"
    with MockFleet(n_vehicles=2, flavour="px4", base_port=port, homes=homes_for(plan), arm_delay_s=0.5,
                   clock=FAST) as fleet:
        ensure_avoidance_param(fleet, "px4", 0.0)
        proc = _fly_subprocess(result, fleet, parent, "--quiet")
        try:
            fleet.wait_until(lambda: all(v.mode is Px4Mode.OFFBOARD and abs(v.velocity_ned_mps[1]) > 2.0
                                         for v in fleet.vehicles), timeout_s=40.0, what="both following")
            # rows written while flying reach the disk (flushed at least every second)
            _wait_for(lambda: _following_rows(parent), 10.0, "following rows of both vehicles on disk")
            proc.send_signal(signal.SIGINT if how == "sigint" else signal.SIGKILL)
            out, err = proc.communicate(timeout=20.0)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode == (130 if how == "sigint" else -signal.SIGKILL), err
    (d,) = _record_dirs(parent)
    rec = load_record(d)
    for s in (1, 2):
        tr = rec.tracks[s]
        assert np.isfinite(tr["plan_t_s"]).sum() >= 5 and np.all(np.isfinite(tr["x_m"][np.isfinite(tr["plan_t_s"])]))
        assert any(e["kind"] == "state" and e["sysid"] == s and e["state"] == "following" for e in rec.events)
    counts = _tlog_counts(d / "link1.tlog")
    assert counts[("HEARTBEAT", 1)] > 0 and counts[("SET_POSITION_TARGET_LOCAL_NED", 255)] > 0
    assert _tlog_counts(d / "link2.tlog")[("HEARTBEAT", 2)] > 0
    if how == "sigint":  # a clean end: summary and picture, the stop in the events
        assert rec.summary is not None and rec.summary["interrupted"]
        assert (d / "flight.png").read_bytes()[:8] == PNG_MAGIC
        assert [e["state"] for e in rec.events if e["kind"] == "state" and e["sysid"] == 1][-1] == "done"
    else:  # killed: no summary, but show still tells what the tracks hold
        assert rec.summary is None
    r = CliRunner().invoke(app, ["show", str(d)])
    assert r.exit_code == 0, r.output
    assert ("no summary.json" in r.output) == (how == "sigkill")


def test_no_record_writes_nothing(tmp_path):
    result = write_plan(lanes_plan(1), tmp_path / "result.json")
    r = CliRunner().invoke(app, ["fly", str(result), "--connect", "udpin://127.0.0.1:22690", "--quiet",
                                 "--no-record", "--connect-timeout", "0.5"])
    assert r.exit_code == 5, r.output
    assert not (tmp_path / "flights").exists()
    r = CliRunner().invoke(app, ["fly", str(result), "--connect", "udpin://127.0.0.1:22691", "--quiet",
                                 "--connect-timeout", "0.5"])
    assert r.exit_code == 5 and len(_record_dirs(tmp_path / "flights")) == 1  # the default: next to the result


# ------------------------------------------------------------------------- pure parts
def test_node_lags_of_a_vehicle_one_and_a_half_seconds_late():
    plan = lanes_plan(1, length_m=60.0, speed_mps=6.0)
    t = np.linspace(0.0, plan.arrival_time_s + 3.0, 400)
    pos = plan.position_at(t - 1.5)[0]  # (T, 3): where the plan was 1.5 s before
    lags = node_lags_s(t, pos, plan.waypoints_m[0], plan.times_s)
    assert lags[0] == 0.0  # at the start node from t = 0: the first closest sample counts
    assert lags[1] == pytest.approx(1.5, abs=0.05) and lags[2] == pytest.approx(1.5, abs=0.05)
    short = node_lags_s(t[:100], pos[:100], plan.waypoints_m[0], plan.times_s)  # stopped half-way
    assert short[-1] is None


def test_the_queue_is_bounded_and_a_torn_last_line_is_left_out(tmp_path):
    plan = lanes_plan(1)
    rec = FlightRecorder(tmp_path / "r", plan, queue_size=3)  # not opened: nobody drains the queue
    sample = TrackSample(sysid=1, t_mono_s=time.monotonic(), plan_t_s=1.0, lat_deg=plan.origin.lat_deg,
                         lon_deg=plan.origin.lon_deg, alt_amsl_m=plan.origin.alt_m + 5.0, rel_alt_m=5.0,
                         vel_ned_mps=(0.0, 1.0, 0.0), mode="offboard", armed=True, state="following")
    for _ in range(10):
        rec.track(sample)
    assert rec.dropped == 7

    rec = FlightRecorder(new_record_dir(tmp_path), plan).open()
    for k in range(5):
        rec.track(sample)
        rec.event("state", 1.0 + k, 1, state="following")
    rec.close(vehicles=[{"sysid": 1}])
    path = rec.folder / "vehicle_1.csv"
    assert len(read_tracks(rec.folder)[1]["t_s"]) == 5
    assert read_tracks(rec.folder)[1]["z_m"][0] == pytest.approx(5.0, abs=1e-3)
    with open(path, "a") as fh:
        fh.write("12.5,3.0,1.0")  # a crash mid-line
    assert len(read_tracks(rec.folder)[1]["t_s"]) == 5
    with open(rec.folder / "events.jsonl", "a") as fh:
        fh.write('{"t_s": 1')
    assert len(read_events(rec.folder)) == 5
    assert json.loads((rec.folder / "summary.json").read_text())["vehicles"][0]["track_rows"] == 5
    with pytest.raises(FileExistsError):  # never overwritten
        FlightRecorder(rec.folder, plan).open()


def test_the_loop_sampler_records_failsafes_with_their_reason_and_rows_per_update(tmp_path):
    """The LiveLoop adapter on a stand-in loop: a row per new position time, the state changes and
    the failsafe with its reason as events."""
    from gcs_planner.live.record import LoopSampler
    from gcs_planner.live.run import VehicleRun
    from gcs_planner.live.state import FailsafeReason, VehicleState, VehicleStateMachine

    plan = lanes_plan(1)

    link = StandInLink((plan.origin.lat_deg, plan.origin.lon_deg, plan.origin.alt_m + 5.0))
    run = VehicleRun(index=0, sysid=1, link=link, sm=VehicleStateMachine(sysid=1), goal_m=plan.waypoints_m[0, -1])

    class Loop:
        runs, t_plan_s, started, traffic_links = [run], 0.0, False, (link,)

    rec = FlightRecorder(tmp_path / "r", plan).open()
    smp = LoopSampler(Loop, rec)
    for st in (VehicleState.CONNECTED, VehicleState.HEALTHY, VehicleState.ARMED, VehicleState.AIRBORNE,
               VehicleState.OFFBOARD):
        run.sm.to(st, time.monotonic())
    smp.poll()
    smp.poll()  # no new position time: no new row
    Loop.started = True
    run.sm.to(VehicleState.FOLLOWING, time.monotonic())
    link.t = 2.0
    Loop.t_plan_s = 3.0
    run.failsafes.append((3.0, FailsafeReason.STALE_OWN.value))
    run.sm.to(VehicleState.FAILSAFE, time.monotonic(), reason=FailsafeReason.STALE_OWN)
    smp.poll()
    rec.close()
    ev = read_events(rec.folder)
    tr = read_tracks(rec.folder)[1]
    assert len(tr["t_s"]) == 2 and math.isnan(tr["plan_t_s"][0]) and tr["plan_t_s"][1] == 3.0
    assert tr["state"].tolist() == ["offboard", "failsafe"] and tr["reason"][1] == "own telemetry stale"
    fs = [e for e in ev if e["kind"] == "failsafe"]
    assert fs == [dict(fs[0], t_plan_s=3.0, sysid=1, reason="own telemetry stale")]
    st = [(e["state"], e.get("reason")) for e in ev if e["kind"] == "state"]
    assert st[-2:] == [("following", None), ("failsafe", "own telemetry stale")]
    assert [e["kind"] for e in ev].count("start") == 1
