"""Fuzzed files: every mutated golden file loads or fails with the one-line error naming the file.

A seeded short run of ``benchmarks/fuzz_files.py`` (the 10,000-input run is the benchmark, see
docs/formats.md "Fuzzing the readers"), and one regression test per reader bug it found, each
with the minimal input.
"""

from __future__ import annotations

import json
import random
import re
import tomllib
from pathlib import Path

import pytest

from benchmarks.fuzz_files import GOLDEN, READERS, ROOT, corpus, mutate, run
from gcs_planner.errors import ConfigError, GcsPlannerError, MissionFormatError, PlanFileError

RESULT = ROOT / "tests" / "dwa" / "data" / "copter-3uav-v-seed1.result.json"
SCENARIO = ROOT / "gcs_planner" / "scenario" / "embedded" / "copter-3uav-v.toml"
TRAFFIC = ROOT / "tests" / "dwa" / "data" / "traffic.toml"
DEEP_LIST = "[" * 100_000 + "1" + "]" * 100_000


def test_seeded_short_run_has_no_traceback_and_names_every_file():
    c = run(300, seed=15)
    assert c.inputs == 300
    assert c.tracebacks == 0, [f.detail for f in c.findings]
    assert c.unnamed_errors == 0, [f.detail for f in c.findings]
    assert c.loaded + c.clean_errors == 300
    assert c.loaded > 0 and c.clean_errors > 0  # the mutations neither all break nor all miss


def test_the_run_is_deterministic_for_a_seed():
    files = corpus()
    g = files[3]
    a = [mutate(random.Random(9), g, g.path.read_bytes()) for _ in range(2)]
    assert a[0] == a[1]
    c1, c2 = run(40, seed=3), run(40, seed=3)
    assert (c1.loaded, c1.clean_errors) == (c2.loaded, c2.clean_errors)


def test_corpus_covers_every_kind():
    assert {g.kind for g in corpus()} == set(READERS)


# ------------------------------------------------------------------ regressions (minimal inputs)
def _fails_cleanly(kind: str, path: Path, cls: type[GcsPlannerError], *, must_say: str = "") -> str:
    with pytest.raises(cls) as ei:
        READERS[kind](path)
    msg = str(ei.value)
    assert path.name in msg and "\n" not in msg, msg
    assert must_say in msg, msg
    return msg


def _golden_json(src: Path, tmp_path: Path, edit) -> Path:
    tree = json.loads(src.read_text())
    edit(tree)
    out = tmp_path / src.name
    out.write_text(json.dumps(tree))
    return out


def _golden_text(src: Path, tmp_path: Path, old: str, new: str) -> Path:
    text = src.read_text()
    assert old in text
    out = tmp_path / src.name
    out.write_text(text.replace(old, new, 1))
    return out


def test_plan_nested_too_deeply(tmp_path):
    p = tmp_path / "deep.plan"
    p.write_text(DEEP_LIST)
    _fails_cleanly("plan", p, MissionFormatError, must_say="nested too deeply")


def test_plan_integer_beyond_float_range(tmp_path):
    def edit(t):
        t["mission"]["items"][1]["params"][6] = 10 ** 400
    p = _golden_json(GOLDEN / "uav1.plan", tmp_path, edit)
    _fails_cleanly("plan", p, MissionFormatError)


def test_plan_integer_beyond_python_digit_limit(tmp_path):
    p = tmp_path / "digits.plan"
    p.write_text('{"fileType": ' + "9" * 5000 + "}")
    _fails_cleanly("plan", p, MissionFormatError, must_say="digit")


def test_result_nested_too_deeply(tmp_path):
    p = tmp_path / "result.json"
    p.write_text('{"a": ' * 100_000 + "1" + "}" * 100_000)
    _fails_cleanly("result", p, PlanFileError, must_say="nested too deeply")


def test_result_integer_beyond_float_range(tmp_path):
    def edit(t):
        t["plan"]["convergence_best"][0] = 10 ** 400
    _fails_cleanly("result", _golden_json(RESULT, tmp_path, edit), PlanFileError)


def test_result_non_finite_waypoint_names_the_file(tmp_path):
    text = RESULT.read_text()
    tree = json.loads(text)
    tree["vehicles"][1]["waypoints_m"][4][2] = float("-inf")
    p = tmp_path / RESULT.name
    p.write_text(json.dumps(tree))  # writes -Infinity, which Python's json reads
    _fails_cleanly("result", p, PlanFileError, must_say="finite")


def test_scenario_nested_too_deeply(tmp_path):
    p = _golden_text(SCENARIO, tmp_path, "start_m = [0.0, 0.0, 20.0]", "start_m = " + DEEP_LIST)
    _fails_cleanly("scenario", p, ConfigError, must_say="nested too deeply")


@pytest.mark.parametrize("old, new, key", [
    ("start_m = [0.0, 0.0, 20.0]", "start_m = [0.0, 0.0, " + "1" * 400 + "]", "start_m"),
    ("n_uav = 3", "n_uav = 18446744073709551616", "n_uav"),
    ("n_waypoints = 7", "n_waypoints = 1" + "0" * 39, "n_waypoints"),
])
def test_scenario_huge_integers(tmp_path, old, new, key):
    text = SCENARIO.read_text()
    if old not in text:
        pytest.fail(f"golden scenario changed: {old!r} not in it")
    p = _golden_text(SCENARIO, tmp_path, old, new)
    msg = _fails_cleanly("scenario", p, ConfigError)
    assert key in msg, msg


def test_scenario_huge_integer_in_a_table_and_in_terrain(tmp_path):
    tree = tomllib.loads(SCENARIO.read_text())
    nfz_line = re.search(r"^x_m = .*$", SCENARIO.read_text(), re.M).group(0)
    p = _golden_text(SCENARIO, tmp_path, nfz_line, "x_m = " + "1" * 400)
    _fails_cleanly("scenario", p, ConfigError, must_say="x_m")
    assert tree["terrain"]["hills"], "golden scenario has hills"
    hills = re.search(r"^hills = \[.*?\n\s*\[([^,\]]+)", SCENARIO.read_text(), re.M | re.S)
    text = SCENARIO.read_text()
    i = hills.start(1)
    p.write_text(text[:i] + "1" * 400 + text[hills.end(1):])
    _fails_cleanly("scenario", p, ConfigError, must_say="hills")


def test_traffic_nested_too_deeply(tmp_path):
    p = _golden_text(TRAFFIC, tmp_path, "radius_m = 3.0", "radius_m = " + DEEP_LIST)
    _fails_cleanly("traffic", p, ConfigError, must_say="nested too deeply")


@pytest.mark.parametrize("old, new", [
    ("points_m = [[0, 0, 20]", "points_m = [[1e308, 0, 20]"),  # track beyond the float range
    ("start_m = [0.0, -100.0, 30.0]", "start_m = [0.0, 1e308, 30.0]"),  # start + velocity overflows
    ("velocity_mps = [0.0, 8.0, 0.0]", "velocity_mps = [1e308, 8.0, 0.0]"),
    ("radius_m = 3.0", "radius_m = " + "1" * 400),
])
def test_traffic_numbers_beyond_the_float_range(tmp_path, old, new):
    p = _golden_text(TRAFFIC, tmp_path, old, new)
    _fails_cleanly("traffic", p, ConfigError, must_say="obstacle[")


def _fleet_dir(tmp_path: Path) -> Path:
    for f in (GOLDEN / "ardupilot").iterdir():
        (tmp_path / f.name).write_bytes(f.read_bytes())
    return tmp_path / "fleet.json"


@pytest.mark.parametrize("edit, key", [
    (lambda t: t["vehicles"][1].__setitem__("files", {}), "vehicles[1].files"),
    (lambda t: t["vehicles"][1].__setitem__("sysid", 4294967296), "vehicles[1].sysid"),
    (lambda t: t["vehicles"][0].__setitem__("sysid", 10 ** 40), "vehicles[0].sysid"),
    (lambda t: t["times_s"].__setitem__(0, {"k": 0.0}), "times_s[0]"),
    (lambda t: t["vehicles"][0]["home"].__setitem__("alt_amsl_m", 10 ** 400), "vehicles[0].home.alt_amsl_m"),
])
def test_fleet_manifest_bad_values_name_file_and_key(tmp_path, edit, key):
    p = _fleet_dir(tmp_path)
    tree = json.loads(p.read_text())
    edit(tree)
    p.write_text(json.dumps(tree))
    _fails_cleanly("fleet", p, PlanFileError, must_say=key)
