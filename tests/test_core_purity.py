"""The planning core imports no MAVLink, CLI or plotting library.

The core is every module of the packages and joint modules listed in ``CORE`` (found by walking
the packages, so a module added to them is covered without editing this list).
"""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the pure layers of docs/architecture.md: the joints and the core packages
CORE_PACKAGES = ["scenario", "model", "optimize", "dwa"]
CORE_MODULES = ["planner", "plan", "plan_file", "geo", "errors"]
FORBIDDEN = ["pymavlink", "mavsdk", "typer", "matplotlib"]


def core_modules() -> list[str]:
    mods = list(CORE_MODULES)
    for pkg in CORE_PACKAGES:
        mods.append(pkg)
        path = ROOT / "gcs_planner" / pkg
        mods += [f"{pkg}.{m.name}" for m in pkgutil.walk_packages([str(path)])]
    return mods


def test_the_core_list_covers_the_new_packages():
    mods = core_modules()
    for m in ("scenario.schema", "scenario.reader", "scenario.embedded", "scenario.writer", "scenario.terrain",
              "scenario.formation", "dwa.control", "dwa.kernel", "dwa.traffic", "dwa.vehicle_model",
              "dwa.simulate", "model.kernels", "optimize.hunt"):
        assert m in mods


def test_core_imports_none_of_the_outer_libraries():
    mods = core_modules()
    code = (
        "import importlib, json, sys\n"
        f"mods = {mods!r}\n"
        "done = []\n"
        "for m in mods:\n"
        "    importlib.import_module('gcs_planner.' + m); done.append(m)\n"
        f"bad = sorted({{k.split('.')[0] for k in sys.modules}} & set({FORBIDDEN!r}))\n"
        "print(json.dumps({'done': done, 'bad': bad}))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["done"] == mods
    assert out["bad"] == []


def test_planning_a_scenario_pulls_in_none_of_them():
    code = (
        "import sys, json\n"
        "from gcs_planner.scenario import load_scenario\n"
        "from gcs_planner.planner import plan_mission\n"
        "plan_mission(load_scenario('copter-3uav-v'), n_agents=8, n_iter=2, seed=0)\n"
        f"print(json.dumps(sorted({{k.split('.')[0] for k in sys.modules}} & set({FORBIDDEN!r}))))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=90, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout.strip().splitlines()[-1]) == []
