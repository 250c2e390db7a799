"""Golden files: the export of a small fixed plan, byte for byte (.plan, .waypoints, fence) and
structurally (fleet.json).  Regenerate after an intended format change with

    GCS_REGEN_GOLDEN=1 python -m pytest tests/mission_io/test_golden.py
"""

import json
import math
import os
import shutil
from pathlib import Path

import pytest

from mission_io.export import export_fleet
from mio_plans import make_plan

GOLDEN = Path(__file__).parent / "data" / "golden"
FILES = ("uav1.plan", "uav1.waypoints", "uav1.fence.waypoints", "uav2.plan", "uav2.waypoints",
         "uav2.fence.waypoints", "ardupilot/uav1.plan", "ardupilot/uav1.waypoints")


def _export(d: Path) -> None:
    """Both exports of one result ``d/out/result.json`` (fleet.json records it relative to itself)."""
    export_fleet(make_plan(), d, source_path=d / "out" / "result.json")
    export_fleet(make_plan(), d / "ardupilot", flavour="ardupilot", end_action="rtl", rally_at_goal=True,
                 source_path=d / "out" / "result.json")


def _approx_equal(a, b, path="") -> None:
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for k in a:
            _approx_equal(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (u, v) in enumerate(zip(a, b)):
            _approx_equal(u, v, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, (int, float)):
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9), path
    else:
        assert a == b, path


def test_export_matches_golden_files(tmp_path):
    _export(tmp_path)
    if os.environ.get("GCS_REGEN_GOLDEN") == "1":
        shutil.rmtree(GOLDEN, ignore_errors=True)
        shutil.copytree(tmp_path, GOLDEN)
        pytest.skip("golden files regenerated")
    for name in FILES:
        assert (tmp_path / name).read_bytes() == (GOLDEN / name).read_bytes(), name
    for name in ("fleet.json", "ardupilot/fleet.json"):
        _approx_equal(json.loads((tmp_path / name).read_text()), json.loads((GOLDEN / name).read_text()), name)
