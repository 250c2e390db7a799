"""``gcs-planner start`` against sitl_mock over 127.0.0.1: real MAVLink packets, both flavours, both
backends (pymavlink for PX4, mavsdk for ArduPilot), the CLI as a user runs it.

Each flight is a short copter-scale export (three 48 m lanes at 6 m/s, 8 s of plan) flown by three
mock vehicles standing on the plan's start slots.  What is asserted is measured at the mock (its
mode history, the MISSION_ITEM_REACHED it sent with their times, positions sampled from it).  The
flights run on the FAST clock (the mock's, and ``start --clock-rate`` the same): every time below is
in its seconds.
Ports 26000-26199 (this file's range); every wait is bounded (LiveConfig / StartConfig timeouts).
"""

from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
import pytest
from typer.testing import CliRunner

from gcs_planner.cli.app import app
from gcs_planner.clock import REAL_CLOCK
from gcs_planner.plan_file import write_plan
from mission_io.fleet import read_fleet
from sitl_mock.fleet import MockFleet
from sitl_mock.modes import ApMode, Px4Mode
from sitl_mock.placement import placement_from_file
from .helpers import FAST, Sampler, lanes_plan

runner = CliRunner()
MISSION_MODE = {"px4": Px4Mode.MISSION, "ardupilot": ApMode.AUTO}


def _export(tmp_path, flavour: str, *, relative: bool = False):
    """The plan's export; ``relative``: as the README's flow types it, from ``tmp_path`` (the working
    directory then), ``out/result.json`` exported to ``missions-<flavour>/``."""
    plan = lanes_plan(3, length_m=48.0, speed_mps=6.0, spacing_m=15.0, alt_m=4.0, safety_m=5.0)
    base = "" if relative else f"{tmp_path}/"
    (tmp_path / "out").mkdir(exist_ok=True)
    res = write_plan(plan, f"{base}out/result.json")
    out = f"{base}missions-{flavour}"
    r = runner.invoke(app, ["export", str(res), "-d", out, "--flavour", flavour, "-f", "plan"])
    assert r.exit_code == 0, r.output
    return plan, tmp_path / f"missions-{flavour}"


def _fleet(out, flavour: str, port: int, clock=FAST, **kw) -> MockFleet:
    pl = placement_from_file(out)
    return MockFleet(n_vehicles=pl.n_vehicles, flavour=flavour, base_port=port, gcs_port=port + 5, homes=list(pl.homes),
                     sysid_base=pl.sysid_base, arm_delay_s=0.5, clock=clock, **kw)


FAST_START = ("--clock-rate", str(FAST.rate))  # start on the mock's clock


def _mission_starts(fleet, mode) -> list[float]:
    """Time (the fleet's clock) each mock vehicle entered mission mode (the last time)."""
    return [max(t for t, m in v.mode_history if m is mode) for v in fleet.vehicles]


@pytest.mark.parametrize("flavour, backend, port", [("px4", "pymavlink", 26010), ("ardupilot", "mavsdk", 26030)])
def test_start_keeps_the_plans_clock(tmp_path, flavour, backend, port, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the README's flow: relative paths (issue 20, finding 6: the record)
    plan, out = _export(tmp_path, flavour, relative=True)
    manifest = read_fleet(out)
    assert manifest.source["path"] == "../out/result.json"  # from fleet.json's own folder
    with _fleet(out, flavour, port) as fleet:
        with Sampler(fleet, plan) as smp:
            r = runner.invoke(app, ["start", f"missions-{flavour}", "--connect", fleet.gcs_url(), "--upload", "--keep-time",
                                    "--backend", backend, "--quiet", "--timeout", "60", *FAST_START])
        starts = _mission_starts(fleet, MISSION_MODE[flavour])
        reached = {v.sysid: dict(v.reached_at) for v in fleet.vehicles}
        speed_cmds = {v.sysid: [m for _, m in v.received if m.get_type() == "COMMAND_LONG" and m.command == 178]
                      for v in fleet.vehicles}
    print(r.output)
    assert r.exit_code == 0, r.output
    assert "missions started within" in r.output and "no flight record" not in r.output
    # every mission started at one instant (at the mock)
    assert max(starts) - min(starts) < 0.5, starts
    t0 = min(starts)
    arrivals = []
    for fv in manifest.vehicles:
        for leg in fv.legs:  # at the mock: every node reached within 2 s of the plan's time
            t = reached[fv.sysid].get(leg.waypoint_seq)
            assert t is not None, (fv.sysid, leg.waypoint_seq, reached[fv.sysid])
            assert abs((t - t0) - leg.end_s) < 2.0, (fv.sysid, leg.index, t - t0, leg.end_s)
        arrivals.append(reached[fv.sysid][fv.legs[-1].waypoint_seq])
        assert speed_cmds[fv.sysid], "keep-time sent no DO_CHANGE_SPEED"
    assert max(arrivals) - min(arrivals) < 1.0, arrivals
    # the flight record, next to the export folder, as fly's (tracks, events, tlogs, summary, picture)
    from gcs_planner.live.record import read_events, read_tracks

    (folder,) = list((out.parent / "flights").iterdir())
    kinds = [e["kind"] for e in read_events(folder)]
    assert "started" in kinds and "end" in kinds, kinds
    tracks = read_tracks(folder)
    assert set(tracks) == {1, 2, 3} and all(len(t["plan_t_s"]) > 20 for t in tracks.values())
    assert (folder / "summary.json").is_file() and (folder / "flight.png").is_file()
    assert all((folder / f"link{k}.tlog").stat().st_size > 0 for k in (1,))
    vv, _ = smp.min_separations(from_t=t0)
    assert vv > plan.safety_distance_m, vv


@pytest.mark.parametrize("flavour, port", [("px4", 26060), ("ardupilot", 26080)])
def test_a_vehicle_holding_another_mission_is_refused_before_anything_arms(tmp_path, flavour, port):
    _plan, out = _export(tmp_path, flavour)
    with _fleet(out, flavour, port) as fleet:
        r = runner.invoke(app, ["upload", str(out), "--connect", fleet.gcs_url()])
        assert r.exit_code == 0, r.output
        # vehicle 2 now gets vehicle 1's mission (a different lane)
        from mission_io.fleet import load_fleet_missions
        from mission_io.mavconn import MavConn
        from mission_io.verified import upload_verified

        _m, vms = load_fleet_missions(out)
        with MavConn(fleet.url(2)).open() as link:
            upload_verified(link, 2, vms[0].items)
        r = runner.invoke(app, ["start", str(out), "--connect", fleet.gcs_url(), "--quiet"])
        armed = [v.arm_history for v in fleet.vehicles]
    assert r.exit_code == 6, r.output
    err = r.output.strip().splitlines()[-1]
    assert err.startswith("error: refusing to start") and "vehicle sysid 2" in err and "different item" in err, err
    assert all(not h for h in armed), armed


def test_ardupilot_entering_auto_in_flight_sends_reached_65535(tmp_path):
    """The mock traces "What a real ArduCopter does": switched to AUTO in flight it first sends a
    MISSION_ITEM_REACHED with seq 65535 (no such item)."""
    from mission_io.fleet import load_fleet_missions
    from sitl_mock.testing import PymavlinkClient, wait_mission_store_ready

    _plan, out = _export(tmp_path, "ardupilot")
    _m, vms = load_fleet_missions(out)
    with _fleet(out, "ardupilot", 26100, clock=REAL_CLOCK) as fleet, PymavlinkClient(fleet.url(1)) as c:
        c.send_heartbeat()
        c.heartbeat(sysid=1)
        wait_mission_store_ready(fleet)  # a mock ArduCopter refuses uploads in its first second (NO_SPACE)
        assert c.upload(vms[0].items, sysid=1) == 0
        assert c.command(176, 1, 4, sysid=1) == 0  # GUIDED
        assert c.command(400, 1, sysid=1) == 0
        assert c.command(22, 0, 0, 0, 0, 0, 0, 4.0, sysid=1) == 0  # the take-off item's altitude
        fleet.wait_until(lambda: -fleet.vehicle(1).position_ned_m[2] > 3.9, 20.0)
        c.mav.command_long_send(1, 1, 176, 0, 1, 3, 0, 0, 0, 0, 0)  # AUTO, in flight (its ACK comes after)
        m = c.wait("MISSION_ITEM_REACHED", timeout_s=3.0, sysid=1)
        assert m.seq == 65535
        m = c.wait("MISSION_ITEM_REACHED", timeout_s=5.0, sysid=1)
        assert m.seq == 1  # then the mission's take-off item, already at its altitude: passed at once


def test_route_lag_and_keep_time_law():
    from gcs_planner.live.route import MissionRoute, fence_breach, fence_shapes, keep_time_speed

    r = MissionRoute(sysid=1, start_seq=1, node_seq=(1, 3, 4), nodes_m=np.array([[0, 0, 5], [30, 0, 5], [60, 0, 5.0]]),
                     node_t_s=(0.0, 5.0, 10.0), leg_speed_mps=(6.0, 6.0))
    assert r.leg_of(1) == 0 and r.leg_of(3) == 0 and r.leg_of(4) == 1 and r.leg_of(65535) == 2
    assert r.leg_of(3, reached_nodes=[1]) == 1
    assert r.node_of_seq(65535) is None and r.node_of_seq(3) == 1
    # at x = 12 m on leg 0 the plan is at 2 s: at plan time 4 s the vehicle is 2 s behind
    assert math.isclose(r.lag_s(4.0, 0, np.array([12.0, 1.0, 5.0])), 2.0)
    assert math.isclose(r.lag_s(1.0, 0, np.array([12.0, 0.0, 5.0])), -1.0)
    assert r.lag_s(50.0, 2, np.array([60.0, 0.0, 5.0])) == 0.0
    v, sat = keep_time_speed(6.0, 2.0, gain_per_s=0.5, speed_min_mps=0.5, speed_max_mps=9.0)
    assert (v, sat) == (9.0, True)  # 6 x (1 + 1) = 12 asked, 9 allowed
    v, sat = keep_time_speed(6.0, -1.0, gain_per_s=0.5, speed_min_mps=0.5, speed_max_mps=9.0)
    assert (v, sat) == (3.0, False)
    from gcs_planner.geo import enu_to_geodetic
    from mission_io.items import MissionItem, deg_to_e7
    from .helpers import ORIGIN

    c = enu_to_geodetic(np.array([20.0, 0.0, 0.0]), ORIGIN).reshape(3)
    excl = MissionItem(seq=0, frame=0, command=5004, param1=5.0, x=deg_to_e7(c[0]), y=deg_to_e7(c[1]), mission_type=1)
    shapes = fence_shapes([excl], ORIGIN)
    assert fence_breach(shapes, np.array([20.0, 3.0, 5.0])) == "exclusion 0"
    assert fence_breach(shapes, np.array([20.0, 6.0, 5.0])) == ""


def test_start_signs_with_the_key_and_without_it_exits_5(tmp_path):
    """A signing mock: ``start --signing-key K`` checks, arms and flies; without the key: exit 5, one
    line, nothing armed (the same signing path as upload and fly, docs/live.md "Signing")."""
    from gcs_planner.link.signing import write_new_key

    key_path = tmp_path / "fleet.key"
    key = write_new_key(key_path)
    plan, out = _export(tmp_path, "px4")
    pl = placement_from_file(out)
    with _fleet(out, "px4", 26100, signing_key=key) as fleet:
        bad = runner.invoke(app, ["start", str(out), "--connect", fleet.gcs_url(), "--upload", "--quiet",
                                  "--connect-timeout", "5", *FAST_START])
        assert bad.exit_code == 5, bad.output
        assert "signs its messages: pass --signing-key" in bad.output and "Traceback" not in bad.output
        assert not any(v.armed for v in fleet.vehicles)
        ok = runner.invoke(app, ["start", str(out), "--connect", fleet.gcs_url(), "--upload", "--quiet",
                                 "--timeout", "60", "--signing-key", str(key_path), *FAST_START])
        arrived = [v.reached_at for v in fleet.vehicles]
    assert ok.exit_code == 0, ok.output
    assert all(arrived), arrived


def test_ctrl_c_during_start_holds_every_vehicle_and_exits_130(tmp_path):
    """SIGINT to a real ``gcs-planner start`` process mid-mission: every vehicle is told to hold
    (PX4 AUTO.LOITER at the mock), the process exits 130 with one line, no traceback."""
    import signal
    import subprocess
    import sys

    plan = lanes_plan(3, length_m=90.0, speed_mps=5.0, spacing_m=15.0, alt_m=4.0, safety_m=5.0)
    res = write_plan(plan, tmp_path / "result.json")
    out = tmp_path / "missions"
    r = runner.invoke(app, ["export", str(res), "-d", str(out), "--flavour", "px4", "-f", "plan"])
    assert r.exit_code == 0, r.output
    with _fleet(out, "px4", 26120) as fleet:
        cmd = [sys.executable, "-m", "gcs_planner", "start", str(out), "--connect", fleet.gcs_url(), "--upload",
               "--quiet", "--no-record", *FAST_START]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=dict(os.environ, MAVLINK20="1"))
        try:
            fleet.wait_until(lambda: all(v.mode is Px4Mode.MISSION and math.hypot(*v.velocity_ned_mps[:2]) > 2.0
                                         for v in fleet.vehicles), timeout_s=60.0, what="every mission flying")
            proc.send_signal(signal.SIGINT)
            stdout, stderr = proc.communicate(timeout=30.0)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        modes = [v.mode for v in fleet.vehicles]
    assert proc.returncode == 130, stderr
    assert modes == [Px4Mode.HOLD] * 3, modes
    assert "interrupted" in stderr and "Traceback" not in stderr


def _converging_plan():
    """Two lanes east, 14 m apart at the ends, vehicle 2's middle node 3 m from vehicle 1's lane at
    the same time (safety 5 m): flown on the plan's clock they come within 3 m."""
    from gcs_planner.plan import Plan

    from .helpers import ORIGIN

    wp = np.zeros((2, 3, 3))
    wp[:, :, 0] = [0.0, 24.0, 48.0]
    wp[0, :, 1] = 0.0
    wp[1, :, 1] = [14.0, 3.0, 14.0]
    wp[:, :, 2] = 4.0
    return Plan(scenario_name="converging", origin=ORIGIN, waypoints_m=wp, times_s=np.array([0.0, 4.5, 9.0]),
                safety_distance_m=5.0, speed_min_mps=0.0, speed_max_mps=9.0)


@pytest.mark.parametrize("guard, port", [(True, 26140), (False, 26160)])
def test_the_separation_guard_holds_the_approaching_vehicle_before_the_safety_distance(tmp_path, guard, port):
    """Issue 20, finding 7: ``start`` watches the pairs in AUTO and holds the one closing in (here
    vehicle 2, whose lane bends toward vehicle 1's; vehicle 1 too if it then flies at the held one)
    before the safety distance, resumes it when clear, and says so; every vehicle still reaches its
    last node.  Without the guard the same flight comes
    within 3.5 m (what the plan asks for: 3 m)."""
    plan = _converging_plan()
    (tmp_path / "out").mkdir()
    res = write_plan(plan, tmp_path / "out" / "result.json")
    out = tmp_path / "missions"
    assert runner.invoke(app, ["export", str(res), "-d", str(out), "--flavour", "px4", "-f", "plan"]).exit_code == 0
    with _fleet(out, "px4", port) as fleet:
        with Sampler(fleet, plan) as smp:
            r = runner.invoke(app, ["start", str(out), "--connect", fleet.gcs_url(), "--upload", "--backend", "pymavlink",
                                    "--quiet", "--timeout", "60", "--no-record"]
                              + ([] if guard else ["--no-separation-guard"]))
        starts = _mission_starts(fleet, Px4Mode.MISSION)
        modes2 = [m for t, m in fleet.vehicle(2).mode_history if t >= min(starts)]
    print(r.output)
    assert r.exit_code == 0, r.output
    vv, _ = smp.min_separations(from_t=min(starts))
    lines = [ln for ln in r.output.splitlines() if ln.startswith("sysid ") and "last node" in ln]
    assert len(lines) == 2 and all("last node reached" in ln for ln in lines), r.output
    if guard:
        assert vv > plan.safety_distance_m, vv
        assert "separation holds" in lines[1], lines  # vehicle 2, the one closing in (vehicle 1 may hold too)
        held = modes2.index(Px4Mode.HOLD)  # held in flight, then back on its mission
        assert Px4Mode.MISSION in modes2[held:], modes2
        assert "sysid 2: warning: separation guard: held" in r.output and "from vehicle(s) 1" in r.output
    else:
        assert vv < 4.0, vv
        assert "separation holds" not in r.output
