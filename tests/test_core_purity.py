"""The planning core imports no MAVLink, CLI or plotting library."""

from __future__ import annotations

import json
import subprocess
import sys

CORE = ["scenario", "terrain", "formation", "model", "model.encoding", "model.costs", "model.kernels",
        "model.metrics", "model.problem", "optimize", "planner", "plan", "plan_file", "geo", "vehicle_model",
        "dwa", "simulate"]
FORBIDDEN = ["pymavlink", "mavsdk", "typer", "matplotlib"]


def test_core_imports_none_of_the_outer_libraries():
    code = (
        "import importlib, importlib.util, json, sys\n"
        f"mods = {CORE!r}\n"
        "done = []\n"
        "for m in mods:\n"
        "    name = 'gcs_planner.' + m\n"
        "    if importlib.util.find_spec(name) is None:\n"
        "        continue\n"
        "    importlib.import_module(name); done.append(m)\n"
        f"bad = sorted({{k.split('.')[0] for k in sys.modules}} & set({FORBIDDEN!r}))\n"
        "print(json.dumps({'done': done, 'bad': bad}))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert {"scenario", "model", "optimize", "planner", "plan", "geo"} <= set(out["done"])
    assert out["bad"] == []


def test_planning_a_scenario_pulls_in_none_of_them():
    code = (
        "import sys, json\n"
        "from gcs_planner.scenario import load_scenario\n"
        "from gcs_planner.planner import plan_mission\n"
        "plan_mission(load_scenario('copter-3uav-v'), n_agents=8, n_iter=2, seed=0)\n"
        f"print(json.dumps(sorted({{k.split('.')[0] for k in sys.modules}} & set({FORBIDDEN!r}))))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=90)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout.strip().splitlines()[-1]) == []
