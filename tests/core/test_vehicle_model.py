import numpy as np

from gcs_planner.dwa.vehicle_model import MultirotorLimits, step


def test_velocity_converges_to_command_within_limits():
    lim = MultirotorLimits(tau_s=0.4, accel_max_mps2=4.0, speed_max_mps=10.0, vz_max_mps=2.0)
    pos, vel = np.zeros(3), np.zeros(3)
    cmd = np.array([20.0, 0.0, -5.0])  # beyond both limits
    speeds = []
    for _ in range(200):
        new_pos, new_vel = step(pos, vel, cmd, 0.05, lim)
        assert np.linalg.norm(new_vel[:2] - vel[:2]) <= 4.0 * 0.05 + 1e-9  # acceleration bound
        pos, vel = new_pos, new_vel
        speeds.append(np.linalg.norm(vel[:2]))
    np.testing.assert_allclose(vel, [10.0, 0.0, -2.0], atol=1e-6)
    assert np.all(np.diff(speeds) >= -1e-12) and pos[0] > 0 and pos[2] < 0


def test_batched_states():
    lim = MultirotorLimits()
    pos = np.zeros((7, 600, 3))
    vel = np.zeros((7, 600, 3))
    cmd = np.random.default_rng(0).normal(size=(7, 600, 3))
    p, v = step(pos, vel, cmd, 0.1, lim)
    assert p.shape == v.shape == (7, 600, 3) and np.all(np.isfinite(p))
