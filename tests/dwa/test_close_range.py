"""No deadlock at close range: vehicles that start (or find themselves) inside each other's safety
distance separate along their paths instead of braking forever.

Closed loop of two vehicles with the live loop's geometry (safety distance 5 m, another fleet
vehicle an obstacle of radius safety - 2 = 3 m, DWA vehicle radius 0.5 m: hard radius 3.5 m), each
the other's obstacle, on two parallel 10-m-apart lanes flown north at 4 m/s from 4 m altitude.
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.dwa import DwaConfig, DwaMode, Obstacles, Reference, dwa_control
from gcs_planner.dwa.vehicle_model import step

CFG = DwaConfig(safety_distance_m=5.0)
FLEET_RADIUS_M = 3.0
LANES = [Reference(path_m=np.array([[x, 0.0, 4.0], [x, 60.0, 4.0]]), times_s=np.array([0.0, 15.0]))
         for x in (-5.0, 5.0)]


def _fly_pair(start: np.ndarray, t_max_s: float = 25.0):
    pos, vel = start.astype(float).copy(), np.zeros((2, 3))
    prev = [None, None]
    n_brake, dists, arrived = 0, [], [None, None]
    for k in range(int(round(t_max_s / CFG.dt_s))):
        t = k * CFG.dt_s
        cmds = []
        for i in range(2):
            j = 1 - i
            obs = Obstacles(pos_m=pos[j:j + 1], vel_mps=vel[j:j + 1], radius_m=np.array([FLEET_RADIUS_M]))
            d = dwa_control(pos_m=pos[i], vel_mps=vel[i], t_s=t, ref=LANES[i], obstacles=obs, cfg=CFG,
                            prev_cmd_mps=prev[i])
            n_brake += d.mode is DwaMode.BRAKE
            cmds.append(d.cmd_vel_mps)
        prev = cmds
        pos, vel = step(pos, vel, np.array(cmds), CFG.dt_s, CFG.limits())
        dists.append(float(np.linalg.norm(pos[0] - pos[1])))
        for i in range(2):
            if arrived[i] is None and np.linalg.norm(pos[i] - LANES[i].goal_m) < 1.5:
                arrived[i] = t
    return arrived, np.array(dists), n_brake


@pytest.mark.parametrize("gap_m", [3.0, 0.0], ids=["3m-apart", "same-spot"])
def test_vehicles_inside_each_others_safety_distance_separate_and_reach_their_goals(gap_m):
    start = np.array([[-gap_m / 2, 0.0, 4.0], [gap_m / 2, 0.0, 4.0]])  # on the pad, already at altitude
    if gap_m == 0.0:
        start[1, 0] += 1e-3  # one spot (a direction to part in must exist)
    arrived, d, n_brake = _fly_pair(start)
    assert all(a is not None for a in arrived), f"goals not reached: {arrived}, {n_brake} brake decisions"
    assert d[-1] > CFG.safety_distance_m  # parted: on their lanes, 10 m apart
    assert d.max() > 9.0
    # they part monotonically enough: never closer than where they started (minus a few cm)
    assert d.min() >= max(gap_m, 0.0) - 0.05
