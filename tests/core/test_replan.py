"""The in-flight replan on its own (gcs_planner.replan): warm start, zone containing a vehicle,
continuous plan clock, separation, a goal inside a zone; the zones / zone-events readers; the
closed-loop simulation with a zone event; the live replanner's zones-file watch."""

from __future__ import annotations

import asyncio
import math
from types import SimpleNamespace

import numpy as np
import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.plan import NoFlyZoneM
from gcs_planner.plan_file import read_plan, write_plan
from gcs_planner.replan import ReplanError, ReplanState, plan_world, replan, vehicles_in_zones


@pytest.fixture(scope="module")
def copter():
    from gcs_planner.planner import plan_mission
    from gcs_planner.scenario import load_scenario

    plan = plan_mission(load_scenario("copter-3uav-v"), seed=1)
    assert plan.success
    return plan, plan_world(plan)


def _state(plan, frac=0.3):
    t = frac * plan.arrival_time_s
    vel = (plan.position_at(t + 0.05) - plan.position_at(t - 0.05)) / 0.1
    return ReplanState(pos_m=plan.position_at(t), vel_mps=vel, t_plan_s=t)


def _dense(plan, n=600):
    t = np.linspace(plan.times_s[0], plan.times_s[-1], n)
    return t, plan.position_at(t)  # (M, T, 3)


def test_unchanged_zones_give_nearly_the_same_path_and_a_continuous_clock(copter):
    plan, world = copter
    st = _state(plan)
    rp = replan(plan, st, plan.nfz, world=world)
    new = rp.plan
    assert new.times_s[0] == pytest.approx(st.t_plan_s) and np.all(np.diff(new.times_s) > 0)
    np.testing.assert_allclose(new.waypoints_m[:, 0], st.pos_m)
    np.testing.assert_allclose(new.waypoints_m[:, -1], plan.waypoints_m[:, -1])
    assert new.arrival_time_s == pytest.approx(plan.arrival_time_s)  # the planned arrival is kept
    t, p_new = _dense(new)
    dev = np.linalg.norm(p_new - plan.position_at(t), axis=2).max(axis=1)
    assert np.all(dev < 0.75 * 12.0), dev  # under the formation spacing: the same paths, resampled
    assert new.success and rp.escapes == ()


def test_small_zone_on_one_path_moves_that_vehicle_only_a_little(copter):
    plan, world = copter
    st = _state(plan)
    t, p_old = _dense(plan)
    late = t > 0.6 * plan.arrival_time_s
    k = 0
    c = p_old[k, np.nonzero(late)[0][0], :2]
    zone = NoFlyZoneM(x_m=float(c[0]), y_m=float(c[1]), radius_m=4.0, height_m=60.0)
    rp = replan(plan, st, (*plan.nfz, zone), world=world)
    new = rp.plan
    assert new.success and new.metrics["nfz_crossings"] == 0 and new.metrics["conflicts"] == 0
    tn, p_new = _dense(new)
    arr = np.array([[zone.x_m, zone.y_m, zone.radius_m, zone.height_m]])
    assert not np.any(vehicles_in_zones(p_new.reshape(-1, 3), arr) >= 0)  # the flown plan keeps out
    dev = np.linalg.norm(p_new - plan.position_at(tn), axis=2).max(axis=1)
    # a detour around an 8 m wide zone (its neighbour makes room), not a new route: under the zone's
    # width plus the formation spacing for every vehicle (a new route differs by tens of metres)
    assert np.all(dev < 8.0 + 12.0), dev


def test_separation_is_kept_along_the_new_plan(copter):
    plan, world = copter
    t, p_old = _dense(plan)
    mid = 0.5 * (p_old[0] + p_old[1])[np.argmin(np.abs(t - 0.6 * plan.arrival_time_s))]
    zone = NoFlyZoneM(x_m=float(mid[0]), y_m=float(mid[1]), radius_m=12.0, height_m=60.0)
    rp = replan(plan, _state(plan), (*plan.nfz, zone), world=world)
    assert rp.plan.success
    _, p = _dense(rp.plan, 2000)
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    d[np.arange(3), np.arange(3)] = np.inf
    assert d.min() > plan.safety_distance_m * 0.9  # nodes keep the distance; legs between them nearly


def test_a_zone_on_a_vehicle_is_an_escape_then_the_replan(copter):
    plan, world = copter
    st = _state(plan)
    p0 = st.pos_m[0]
    zone = NoFlyZoneM(x_m=float(p0[0]) + 3.0, y_m=float(p0[1]), radius_m=8.0, height_m=60.0)
    rp = replan(plan, st, (*plan.nfz, zone), world=world)
    assert rp.escapes == (plan.vehicle_sysids[0],)
    new = rp.plan
    assert new.times_s[0] == pytest.approx(st.t_plan_s)
    np.testing.assert_allclose(new.waypoints_m[:, 0], st.pos_m)
    out = new.waypoints_m[0, 1]  # the escape node: the nearest wall, beyond it
    assert math.hypot(out[0] - zone.x_m, out[1] - zone.y_m) > zone.radius_m
    assert np.linalg.norm(out[:2] - p0[:2]) < zone.radius_m - 3.0 + 5.0  # the short way (out the near side)
    assert new.success  # the remainder from the escape node is clear


def test_a_goal_inside_the_new_zone_is_a_one_line_error(copter):
    plan, world = copter
    g = plan.waypoints_m[1, -1]
    with pytest.raises(ReplanError, match="sysid 2: its goal is inside"):
        replan(plan, _state(plan), (NoFlyZoneM(x_m=g[0], y_m=g[1], radius_m=5.0, height_m=60.0),), world=world)


def test_the_new_plan_is_a_result_file_export_accepts(copter, tmp_path):
    from typer.testing import CliRunner

    from gcs_planner.cli.app import app

    plan, world = copter
    rp = replan(plan, _state(plan), plan.nfz, world=world)
    path = write_plan(rp.plan, tmp_path / "replan-1.json")
    back = read_plan(path)
    np.testing.assert_allclose(back.times_s, rp.plan.times_s)
    res = CliRunner().invoke(app, ["export", str(path), "--dir", str(tmp_path / "m")])
    assert res.exit_code == 0, res.output
    assert any((tmp_path / "m").iterdir())


def test_plan_without_scenario_replans_in_a_flat_world():
    from tests.live.helpers import lanes_plan

    plan = lanes_plan(3, length_m=60.0, speed_mps=6.0)
    st = ReplanState(pos_m=plan.position_at(2.0), vel_mps=np.tile([6.0, 0, 0], (3, 1)), t_plan_s=2.0)
    zone = NoFlyZoneM(x_m=38.0, y_m=-7.5, radius_m=8.0, height_m=100.0)
    rp = replan(plan, st, (zone,))
    assert rp.plan.success and rp.plan.times_s[0] == 2.0


# ---------------------------------------------------------------------- files


def test_zones_file_rules(tmp_path):
    from gcs_planner.scenario.zones import parse_zone_events, parse_zones

    z = parse_zones("[[nfz]]\nx_m = 1\ny_m = 2\nradius_m = 3\n", "z.toml", height_default_m=60.0)
    assert z == (NoFlyZoneM(x_m=1.0, y_m=2.0, radius_m=3.0, height_m=60.0),)
    with pytest.raises(ConfigError, match=r"z.toml.*nfz\[0\]\.height_m"):
        parse_zones("[[nfz]]\nx_m = 1\ny_m = 2\nradius_m = 3\n", "z.toml")
    with pytest.raises(ConfigError, match=r"nfz\[0\].*radius_m"):
        parse_zones("[[nfz]]\nx_m = 1\ny_m = 2\nradius_m = -3\nheight_m = 5\n", "z.toml")
    with pytest.raises(ConfigError, match="unknown key 'colour'"):
        parse_zones("[[nfz]]\nx_m = 1\ny_m = 2\nradius_m = 3\nheight_m = 5\ncolour = 1\n", "z.toml")
    ev = parse_zone_events("[[event]]\nt_s = 9\n[[event.nfz]]\nx_m = 1\ny_m = 2\nradius_m = 3\nheight_m = 4\n"
                           "[[event]]\nt_s = 2\n[[event.nfz]]\nx_m = 5\ny_m = 6\nradius_m = 7\nheight_m = 8\n", "e.toml")
    assert [e.t_s for e in ev] == [2.0, 9.0] and ev[1].zones[0].x_m == 1.0
    with pytest.raises(ConfigError, match=r"event\[0\]\.nfz"):
        parse_zone_events("[[event]]\nt_s = 1\n", "e.toml")
    with pytest.raises(ConfigError, match=r"event\[0\]\.t_s"):
        parse_zone_events("[[event]]\nt_s = -1\n[[event.nfz]]\nx_m = 1\ny_m = 2\nradius_m = 3\nheight_m = 4\n",
                          "e.toml")


def test_live_replanner_watches_the_file_and_survives_bad_content(tmp_path):
    import os

    from gcs_planner.live.replanning import LiveReplanner
    from tests.live.helpers import lanes_plan

    plan = lanes_plan(2)
    events = []
    zones_set = []
    ctl = SimpleNamespace(set_zones=lambda z: zones_set.append(list(z)))
    loop = SimpleNamespace(plan=plan, controller=ctl, t_plan_s=1.0, started=False, runs=[])
    f = tmp_path / "zones.toml"
    rp = LiveReplanner(loop, zones_file=f, on_event=lambda k, t, s, **kw: events.append((k, kw)))
    rp._poll_file()  # no file yet: nothing
    f.write_text("[[nfz]]\nx_m = 1\n")
    rp._poll_file()
    assert events[-1][0] == "zones_file_error" and "\n" not in events[-1][1]["error"]
    good = "[[nfz]]\nx_m = 30\ny_m = 0\nradius_m = 4\nheight_m = 50\n"
    f.write_text(good)
    os.utime(f, ns=(1, 1))
    rp._poll_file()
    assert [k for k, _ in events].count("zone_added") == 1 and len(rp.zones) == 1
    assert zones_set[-1] == rp.zones  # the DWA has the zone at once
    f.write_text(good + "[[nfz]]\nx_m = 50\ny_m = 5\nradius_m = 3\nheight_m = 50\n")  # appended
    os.utime(f, ns=(2, 2))
    rp._poll_file()
    assert [k for k, _ in events].count("zone_added") == 2 and rp.zones[-1].x_m == 50.0
    assert rp._pending  # a replan is asked for (it runs once the flight has started)


def test_simulation_replans_on_a_zone_event_and_keeps_out():
    from gcs_planner.dwa.simulate import simulate
    from gcs_planner.scenario.zones import ZoneEvent
    from tests.live.helpers import lanes_plan

    plan = lanes_plan(3, length_m=60.0, speed_mps=6.0)
    zone = NoFlyZoneM(x_m=38.0, y_m=-7.5, radius_m=8.0, height_m=100.0)
    t = np.linspace(0, plan.arrival_time_s, 300)
    assert (np.hypot(plan.position_at(t)[..., 0] - 38.0, plan.position_at(t)[..., 1] + 7.5).min(axis=1) < 8.0).sum() == 2
    res = simulate(plan, zone_events=[ZoneEvent(t_s=2.0, zones=(zone,))], replan_delay_s=0.3)
    m = res.metrics
    assert len(m["replans"]) == 1 and m["replans"][0]["feasible"]
    assert m["replans"][0]["t_switch_s"] == pytest.approx(2.3)
    assert m["nfz_entries"] == 0 and m["n_arrived"] == 3 and m["separation_violations"] == 0
    without = simulate(plan)  # the same flight without the event flies through where the zone would be
    p = without.pos_m
    assert np.hypot(p[..., 0] - 38.0, p[..., 1] + 7.5).min() < 8.0


def test_simulate_cli_zone_events(tmp_path):
    import json

    from typer.testing import CliRunner

    from gcs_planner.cli.app import app
    from tests.live.helpers import lanes_plan

    res_path = write_plan(lanes_plan(3, length_m=60.0, speed_mps=6.0), tmp_path / "result.json")
    ev = tmp_path / "events.toml"
    ev.write_text("[[event]]\nt_s = 2.0\n[[event.nfz]]\nx_m = 38.0\ny_m = -7.5\nradius_m = 8.0\nheight_m = 100.0\n")
    r = CliRunner().invoke(app, ["simulate", str(res_path), "--zone-events", str(ev), "--out", str(tmp_path / "o"),
                                 "--no-plot", "--strict"])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "o" / "sim.json").read_text())
    assert len(doc["metrics"]["replans"]) == 1 and doc["metrics"]["nfz_entries"] == 0
    ev.write_text("[[event]]\nt_s = 2.0\n")
    r = CliRunner().invoke(app, ["simulate", str(res_path), "--zone-events", str(ev), "--out", str(tmp_path / "o")])
    assert r.exit_code == 3 and "event[0].nfz" in r.output and "Traceback" not in r.output
