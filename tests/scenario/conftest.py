"""Shared fixtures: a small valid scenario tree to mutate, and a TOML writer to a temp folder."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Callable

import pytest

from gcs_planner.scenario import to_toml

BASE: dict[str, Any] = {
    "name": "tiny",
    "description": "a small valid scenario for tests",
    "n_waypoints": 5,
    "cell_size_m": 1.0,
    "start_m": [0.0, 0.0, 20.0],
    "goal_m": [200.0, 0.0, 20.0],
    "origin": {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_m": 488.0},
    "bounds": {"x_min_m": -50.0, "x_max_m": 250.0, "y_min_m": -100.0, "y_max_m": 100.0},
    "formation": {"kind": "v", "n_uav": 3, "spacing_m": 10.0},
    "limits": {
        "speed_min_mps": 2.0,
        "speed_max_mps": 12.0,
        "yaw_max_deg": 60.0,
        "pitch_max_deg": 30.0,
        "alt_max_m": 60.0,
        "clearance_m": 10.0,
        "safety_distance_m": 5.0,
    },
    "terrain": {"kind": "analytic", "base_m": 0.0, "hills": [[100.0, 50.0, 8.0, 30.0, 30.0]]},
    "nfz": [{"x_m": 100.0, "y_m": 0.0, "radius_m": 20.0, "height_m": 60.0}],
}


@pytest.fixture
def tree() -> dict[str, Any]:
    """A fresh deep copy of the valid base tree."""
    return copy.deepcopy(BASE)


@pytest.fixture
def write_toml(tmp_path: Path) -> Callable[..., Path]:
    """write_toml(tree_or_text, name="s.toml") -> path of the written file."""

    def _write(content: dict[str, Any] | str, name: str = "s.toml") -> Path:
        p = tmp_path / name
        p.write_text(content if isinstance(content, str) else to_toml(content), encoding="utf-8")
        return p

    return _write
