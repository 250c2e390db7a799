"""The cylinder-only plans the polygon work must not change, bit for bit.

``python tests/model/cylinder_golden.py`` rewrites ``tests/model/data/cylinder_plans.json`` from the
current code.  It was recorded at main 68c3d4d (before polygon zones entered the model); rerun it
only when a change of the cylinder model's numbers is intended, and say so in the commit.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

CASES = (("copter-3uav-v", 1, 30, 5), ("paper-5uav-v-7nfz", 2, 30, 5))
DATA = Path(__file__).parent / "data" / "cylinder_plans.json"


def plan_case(name: str, seed: int, n_agents: int, n_iter: int):
    from gcs_planner.planner import plan_mission
    from gcs_planner.scenario import load_scenario

    return plan_mission(load_scenario(name), n_agents=n_agents, n_iter=n_iter, seed=seed)


def record() -> dict:
    out = {}
    for name, seed, n_agents, n_iter in CASES:
        plan = plan_case(name, seed, n_agents, n_iter)
        out[name] = {"seed": seed, "n_agents": n_agents, "n_iter": n_iter, "fitness": plan.fitness,
                     "waypoints_m": np.asarray(plan.waypoints_m).tolist(),
                     "convergence_best": np.asarray(plan.convergence_best).tolist()}
    return out


if __name__ == "__main__":
    DATA.write_text(json.dumps(record(), indent=1) + "\n")
    print(f"wrote {DATA}")
