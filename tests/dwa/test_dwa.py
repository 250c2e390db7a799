"""DWA invariants: limits, exact rollout, braking, avoidance, path following, zones, determinism."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from gcs_planner.dwa import (
    DwaConfig, DwaMode, Obstacles, Reference, dwa_control, path_following_velocity, raw_terms, rollout,
    sample_velocities,
)
from gcs_planner.dwa.vehicle_model import step

CFG = DwaConfig()
# straight 200 m leg flown at 8 m/s at 30 m
REF = Reference(path_m=np.array([[0.0, 0.0, 30.0], [200.0, 0.0, 30.0]]), times_s=np.array([0.0, 25.0]))


def _within_limits(cmd: np.ndarray, cfg: DwaConfig) -> bool:
    return (np.all(np.isfinite(cmd)) and np.hypot(cmd[0], cmd[1]) <= cfg.speed_max_mps + 1e-9
            and abs(cmd[2]) <= cfg.vz_max_mps + 1e-9)


def _fly(obs_p, obs_v, obs_r, *, nfz=None, cfg=CFG, t_max=40.0, static_prediction=False):
    """Closed loop on REF: returns (final pos, min surface gap to obstacles/zone wall, arrival time)."""
    pos, vel, prev = np.array([0.0, 0.0, 30.0]), np.array([8.0, 0.0, 0.0]), None
    op, ov = np.array(obs_p, float).reshape(-1, 3), np.array(obs_v, float).reshape(-1, 3)
    r = np.array(obs_r, float)
    gap, arrival = np.inf, None
    for k in range(int(round(t_max / cfg.dt_s))):
        t = k * cfg.dt_s
        obs = Obstacles(pos_m=op + ov * t, vel_mps=ov, radius_m=r)
        d = dwa_control(pos_m=pos, vel_mps=vel, t_s=t, ref=REF, obstacles=obs.static() if static_prediction else obs,
                        nfz=nfz, cfg=cfg, prev_cmd_mps=prev)
        assert _within_limits(d.cmd_vel_mps, cfg)
        prev = d.cmd_vel_mps
        pos, vel = step(pos, vel, d.cmd_vel_mps, cfg.dt_s, cfg.limits())
        if len(op):
            gap = min(gap, float((np.linalg.norm(op + ov * (t + cfg.dt_s) - pos, axis=1) - r).min()) - cfg.radius_m)
        if nfz is not None:
            gap = min(gap, float(np.hypot(pos[0] - nfz[0, 0], pos[1] - nfz[0, 1]) - nfz[0, 2]) - cfg.radius_m)
        if arrival is None and np.linalg.norm(pos - REF.goal_m) < 1.0:
            arrival = t
    return pos, gap, arrival


def test_rollout_equals_vehicle_model_step():
    rng = np.random.default_rng(3)
    pos, vel = np.array([1.0, 2.0, 30.0]), np.array([3.0, -2.0, 0.5])
    cmds = rng.uniform(-15, 15, (200, 3))
    cmds[:3] = vel  # zero error rows
    traj, tv = rollout(pos, vel, cmds, CFG)
    assert traj.shape == tv.shape == (200, CFG.n_steps + 1, 3)
    p, v = np.tile(pos, (200, 1)), np.tile(vel, (200, 1))
    for k in range(CFG.n_steps):
        p, v = step(p, v, cmds, CFG.dt_s, CFG.limits())
        np.testing.assert_allclose(traj[:, k + 1], p, atol=1e-9)
        np.testing.assert_allclose(tv[:, k + 1], v, atol=1e-9)


def test_numba_kernel_matches_numpy_reference():
    rng = np.random.default_rng(11)
    for _ in range(25):
        pos = rng.uniform([0, -20, 20], [150, 40, 40])
        vel = rng.uniform(-12, 12, 3) * [1, 1, 0.25]
        k = int(rng.integers(0, 6))
        obs = Obstacles(pos_m=pos + rng.normal(0, 15, (k, 3)), vel_mps=rng.normal(0, 5, (k, 3)),
                        radius_m=rng.uniform(0.5, 3, k))
        nfz = np.column_stack([pos[:2] + rng.normal(0, 30, (3, 2)), rng.uniform(5, 20, 3), rng.uniform(10, 80, 3)])
        t = float(rng.uniform(-2, 30))
        cmds = sample_velocities(vel, path_following_velocity(pos, t, REF, CFG), None, CFG)
        a = raw_terms(pos, vel, cmds, t, REF, obs, nfz, CFG, backend="numba")
        b = raw_terms(pos, vel, cmds, t, REF, obs, nfz, CFG, backend="numpy")
        np.testing.assert_allclose(a[0], b[0])
        np.testing.assert_allclose(a[1], b[1], atol=1e-9)
        assert a[3] == b[3]
        for key in a[2]:
            np.testing.assert_allclose(a[2][key], b[2][key], atol=1e-9, err_msg=key)  # inf == inf too
        da = dwa_control(pos_m=pos, vel_mps=vel, t_s=t, ref=REF, obstacles=obs, nfz=nfz, cfg=CFG)
        db = dwa_control(pos_m=pos, vel_mps=vel, t_s=t, ref=REF, obstacles=obs, nfz=nfz, cfg=CFG, backend="numpy")
        np.testing.assert_allclose(da.cmd_vel_mps, db.cmd_vel_mps, atol=1e-9)
        assert da.mode == db.mode and da.n_admissible == db.n_admissible


def test_samples_inside_window_and_limits():
    vel = np.array([10.0, 5.0, 2.5])  # fast: part of the window is cut by the limits
    cmds = sample_velocities(vel, np.array([12.0, 0, 0]), None, CFG)
    assert cmds.shape == (CFG.n_samples, 3)
    assert np.all(np.hypot(cmds[:, 0], cmds[:, 1]) <= CFG.speed_max_mps + 1e-9)
    assert np.all(np.abs(cmds[:, 2]) <= CFG.vz_max_mps + 1e-9)
    grid = cmds[:-3]
    # the grid lies in the dynamic window around the current velocity (clipping only pulls inward)
    assert np.all(np.hypot(*(grid[:, :2] - vel[:2]).T) <= CFG.accel_max_mps2 * CFG.window_s + 1e-9 + 3.0)
    np.testing.assert_allclose(cmds[-3], 0.0)  # brake row


def test_commands_finite_and_within_limits_for_random_states():
    rng = np.random.default_rng(7)
    for _ in range(60):
        pos = rng.uniform([-50, -50, 0], [250, 50, 60])
        vel = rng.uniform(-20, 20, 3)  # may exceed the limits (telemetry noise)
        k = int(rng.integers(0, 6))
        obs = Obstacles(pos_m=pos + rng.normal(0, 10, (k, 3)), vel_mps=rng.normal(0, 8, (k, 3)),
                        radius_m=rng.uniform(0.5, 4, k))
        nfz = np.column_stack([pos[:2] + rng.normal(0, 30, (2, 2)), rng.uniform(5, 20, 2), rng.uniform(10, 80, 2)])
        prev = rng.uniform(-15, 15, 3) if rng.random() < 0.5 else None
        d = dwa_control(pos_m=pos, vel_mps=vel, t_s=float(rng.uniform(-5, 40)), ref=REF, obstacles=obs, nfz=nfz,
                        cfg=CFG, prev_cmd_mps=prev)
        assert _within_limits(d.cmd_vel_mps, CFG)
        assert d.trajectory_m.shape == (CFG.n_steps + 1, 3) and np.all(np.isfinite(d.trajectory_m))
        assert d.mode in (DwaMode.FOLLOW, DwaMode.AVOID, DwaMode.BRAKE) and 0 <= d.n_admissible <= CFG.n_samples
        assert (d.mode == "brake") == (d.n_admissible == 0)


def test_deterministic():
    obs = Obstacles(pos_m=[[60.0, 1.0, 30.0]], vel_mps=[[-5.0, 0.0, 0.0]], radius_m=[2.0])
    args = dict(pos_m=[20.0, 0.0, 30.0], vel_mps=[8.0, 0.0, 0.0], t_s=2.5, ref=REF, obstacles=obs, cfg=CFG,
                prev_cmd_mps=[8.0, 0.0, 0.0])
    a, b = dwa_control(**args), dwa_control(**args)
    np.testing.assert_array_equal(a.cmd_vel_mps, b.cmd_vel_mps)
    np.testing.assert_array_equal(a.trajectory_m, b.trajectory_m)
    assert a.cost == b.cost and a.mode == b.mode


def test_brakes_when_boxed_in():
    # a ring of static obstacles 4 m around the vehicle: every way out collides within the horizon
    ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = np.column_stack([20 + 4 * np.cos(ang), 4 * np.sin(ang), np.full(16, 30.0)])
    ring = np.vstack([ring, [[20, 0, 34.5]], [[20, 0, 25.5]]])  # and above / below
    obs = Obstacles(pos_m=ring, vel_mps=np.zeros_like(ring), radius_m=np.full(len(ring), 1.0))
    d = dwa_control(pos_m=[20.0, 0.0, 30.0], vel_mps=[1.0, 0.0, 0.0], t_s=2.5, ref=REF, obstacles=obs, cfg=CFG)
    assert d.mode in ("brake", "avoid")
    np.testing.assert_allclose(d.cmd_vel_mps, 0.0, atol=1e-12)  # the maximum-deceleration command
    # an obstacle closing head-on at 30 m/s from 8 m: nothing is admissible -> brake
    obs2 = Obstacles(pos_m=[[28.0, 0.0, 30.0]], vel_mps=[[-30.0, 0.0, 0.0]], radius_m=[6.0])
    d2 = dwa_control(pos_m=[20.0, 0.0, 30.0], vel_mps=[8.0, 0.0, 0.0], t_s=2.5, ref=REF, obstacles=obs2, cfg=CFG)
    assert d2.mode == "brake" and d2.n_admissible == 0 and d2.cost == np.inf
    assert _within_limits(d2.cmd_vel_mps, CFG)
    assert d2.min_ttc_s > 0.0  # the least-bad escape: it does not stay in the obstacle's way
    # same, but the obstacle is a wall that everything hits at once: the maximum-deceleration command
    wall = np.column_stack([np.full(41, 24.5), np.linspace(-40, 40, 41), np.full(41, 30.0)])
    wall = np.vstack([wall, wall + [0, 0, 4], wall - [0, 0, 4]])
    obs3 = Obstacles(pos_m=wall, vel_mps=np.tile([-40.0, 0, 0], (len(wall), 1)), radius_m=np.full(len(wall), 3.0))
    d3 = dwa_control(pos_m=[20.0, 0.0, 30.0], vel_mps=[8.0, 0.0, 0.0], t_s=2.5, ref=REF, obstacles=obs3, cfg=CFG)
    assert d3.mode == "brake" and d3.n_admissible == 0
    np.testing.assert_allclose(d3.cmd_vel_mps, 0.0)


def test_follows_path_without_obstacles():
    pos, gap, arrival = _fly(np.zeros((0, 3)), np.zeros((0, 3)), [])
    assert arrival is not None and arrival < 25.0 + 4.0
    np.testing.assert_allclose(pos, REF.goal_m, atol=0.5)
    # and converges back to the reference from an offset start, staying in sync with the clock
    p, v, prev = np.array([10.0, 15.0, 22.0]), np.zeros(3), None
    for k in range(150):
        d = dwa_control(pos_m=p, vel_mps=v, t_s=k * 0.1, ref=REF, cfg=CFG, prev_cmd_mps=prev)
        assert d.mode == "follow"
        prev = d.cmd_vel_mps
        p, v = step(p, v, d.cmd_vel_mps, 0.1, CFG.limits())
    assert np.linalg.norm(p - REF.at(15.0)) < 1.5


@pytest.mark.parametrize(
    ("name", "obs_p", "obs_v", "r"),
    [
        ("head-on", [[200.0, 0.0, 30.0]], [[-8.0, 0.0, 0.0]], [2.0]),
        ("head-on slow", [[150.0, 0.0, 30.0]], [[-2.0, 0.0, 0.0]], [2.0]),
        ("crossing", [[100.0, -100.0, 30.0]], [[0.0, 8.0, 0.0]], [2.0]),
        ("crossing offset", [[104.0, -100.0, 30.0]], [[0.0, 8.0, 0.0]], [3.0]),
        ("overtaking", [[40.0, 0.0, 30.0]], [[3.0, 0.0, 0.0]], [2.0]),
        ("static on path", [[100.0, 0.0, 30.0]], [[0.0, 0.0, 0.0]], [3.0]),
    ],
)
def test_passes_obstacle_instead_of_hitting_it(name, obs_p, obs_v, r):
    # without avoidance each of these hits: the obstacle meets the planned point
    pos, gap, arrival = _fly(obs_p, obs_v, r)
    assert gap > 0.5, f"{name}: came within {gap:.2f} m of the obstacle"
    assert arrival is not None, f"{name}: did not arrive"


def test_respects_no_fly_zone_across_path():
    nfz = np.array([[100.0, 0.0, 10.0, 100.0]])
    pos, gap, arrival = _fly(np.zeros((0, 3)), np.zeros((0, 3)), [], nfz=nfz)
    assert gap > 0.0 and arrival is not None
    # a zone whose top is below the vehicle does not matter
    low = np.array([[100.0, 0.0, 10.0, 20.0]])
    d = dwa_control(pos_m=[90.0, 0.0, 30.0], vel_mps=[8.0, 0, 0], t_s=11.25, ref=REF, nfz=low, cfg=CFG)
    assert d.mode == "follow"


def test_prediction_beats_static_treatment():
    # fast crosser: treated as static (where it is now) the vehicle flies into its path
    obs_p, obs_v, r = [[100.0, -60.0, 30.0]], [[0.0, 5.0, 0.0]], [2.0]
    _, gap_pred, _ = _fly(obs_p, obs_v, r)
    _, gap_static, _ = _fly(obs_p, obs_v, r, static_prediction=True)
    assert gap_pred > 0.5
    assert gap_static < 0.0  # a collision


def test_from_plan_scales_limits():
    from gcs_planner.plan import GeoOrigin, Plan

    wp = np.array([[[0, 0, 100.0], [4000, 0, 100], [8000, 0, 100]]])
    plan = Plan(scenario_name="x", origin=GeoOrigin(lat_deg=0, lon_deg=0, alt_m=0), waypoints_m=wp,
                times_s=np.array([0.0, 40.0, 80.0]), safety_distance_m=250.0, speed_min_mps=102.1,
                speed_max_mps=238.2)
    cfg = DwaConfig.from_plan(plan)
    s = 238.2 / 12
    assert cfg.speed_max_mps == pytest.approx(238.2) and cfg.accel_max_mps2 == pytest.approx(4.0 * s)
    assert cfg.radius_m == pytest.approx(0.5 * s) and cfg.horizon_s == CFG.horizon_s
    assert cfg.safety_distance_m == 250.0


def test_core_does_not_import_io_libraries():
    code = ("import sys, gcs_planner.dwa, gcs_planner.dwa.traffic, gcs_planner.dwa.simulate;"
            "bad=[m for m in ('matplotlib','pymavlink','mavsdk','typer') if m in sys.modules];"
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.parametrize("bad", [dict(dt_s=0.0), dict(horizon_s=-1.0), dict(n_headings=0), dict(w_sync=-1.0),
                                 dict(speed_min_mps=20.0), dict(accel_max_mps2=float("nan"))])
def test_config_validation(bad):
    with pytest.raises(ValueError):
        DwaConfig(**bad)


def test_reference_interpolates_and_clamps():
    np.testing.assert_allclose(REF.at(12.5), [100.0, 0.0, 30.0])
    np.testing.assert_allclose(REF.at(np.array([-5.0, 0.0, 99.0])), [[0, 0, 30], [0, 0, 30], [200, 0, 30]])
    with pytest.raises(ValueError):
        Reference(path_m=np.zeros((2, 3)), times_s=np.array([1.0, 1.0]))
