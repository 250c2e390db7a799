"""Shared pieces of the bench tests: a fast deterministic stand-in for plan_mission."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.plan import GeoOrigin, Plan


def standin_plan(scenario, *, algorithm, n_agents, n_iter, seed, polish):
    """A Plan whose numbers are a pure function of (scenario, algorithm, budget, seed, polish)."""
    rng = np.random.default_rng([seed, n_agents, n_iter, int(polish), len(algorithm)])
    m = 3
    wp = np.zeros((m, 4, 3))
    wp[:, :, 0] = np.linspace(0.0, 1000.0, 4)
    wp[:, 1:-1, 1] = rng.normal(0.0, 50.0, (m, 2))
    wp[:, :, 2] = 100.0
    best = np.minimum.accumulate(1000.0 + rng.gamma(2.0, 100.0, n_iter))
    crossings = int(rng.integers(0, 3))
    conflicts = int(rng.integers(0, 2))
    length = float(np.mean(np.sum(np.linalg.norm(np.diff(wp, axis=1), axis=2), axis=1)))
    return Plan(
        scenario_name=scenario.name, origin=GeoOrigin(lat_deg=0.0, lon_deg=0.0, alt_m=0.0),
        waypoints_m=wp, times_s=np.arange(4.0), algorithm=algorithm, seed=seed, n_agents=n_agents,
        n_iter=n_iter, nfev=n_agents * (n_iter + 1), runtime_s=float(rng.uniform(0.01, 0.02)),
        fitness=float(best[-1]),
        costs={"length": length * m, "threat": float(crossings), "chara": 1.0, "coord": 10.0 * conflicts,
               "yaw": 0.5, "pitch": 0.5, "height": 0.0},
        metrics={"path_length_mean_m": length, "path_length_mean_cells": length / 10.0,
                 "path_length_total_m": length * m, "nfz_crossings": crossings, "conflicts": conflicts,
                 "feasible": crossings == 0 and conflicts == 0, "min_separation_m": 30.0},
        convergence_best=best, convergence_mean=best * 1.5, success=crossings == 0 and conflicts == 0)


@pytest.fixture()
def standin():
    return standin_plan
