"""Resumable CSV: nothing is redone, gaps are filled, damaged lines are handled or reported."""

from __future__ import annotations

import json

import pytest

from gcs_planner.bench.experiments import Overrides, expand
from gcs_planner.bench.runner import (
    CSV_FIELDS, CSV_NAME, SIDECAR_NAME, BenchDataError, comparable, load_rows, load_sidecar, row_key, run_bench,
)


def _specs(runs=3):
    return expand(["nfz-count"], Overrides(runs=runs, algorithms=("gwo", "ni-gwo"), n_agents=8, n_iter=4))


def test_rows_hold_every_field_and_the_sidecar_every_history(tmp_path, standin):
    specs = _specs()
    s = run_bench(specs, tmp_path, plan_fn=standin, batch_size=4)
    assert (s.total, s.skipped, s.done) == (18, 0, 18)
    rows = load_rows(tmp_path / CSV_NAME)
    assert [row_key(r) for r in rows] == [sp.key for sp in specs]  # inline: in order
    assert set(rows[0]) == set(CSV_FIELDS)
    side = load_sidecar(tmp_path)
    assert set(side) == {sp.key for sp in specs}
    for r in rows:
        rec = side[row_key(r)]
        assert len(rec["best"]) == r["n_iter"] == 4 and rec["best"][-1] == r["fitness"]
        assert r["budget"] == 32 and r["feasible"] == (r["nfz_crossings"] == 0 and r["conflicts"] == 0)


def test_progress_counts_every_run_once(tmp_path, standin):
    seen = []
    s = run_bench(_specs(2), tmp_path, plan_fn=standin, progress=lambda d, n, row: seen.append((d, n, row["seed"])))
    assert [(d, n) for d, n, _ in seen] == [(i, 12) for i in range(1, 13)] and s.done == 12
    assert sorted(x for _, _, x in seen) == sorted(sp.seed for sp in _specs(2))


def test_second_run_does_nothing(tmp_path, standin):
    run_bench(_specs(), tmp_path, plan_fn=standin)
    before = (tmp_path / CSV_NAME).read_bytes()
    calls = []

    def counting(*a, **k):
        calls.append(k)
        return standin(*a, **k)

    s = run_bench(_specs(), tmp_path, plan_fn=counting)
    assert (s.skipped, s.done, calls) == (18, 0, [])
    assert (tmp_path / CSV_NAME).read_bytes() == before


def test_partial_csv_is_completed_to_the_same_rows(tmp_path, standin):
    ref = tmp_path / "ref"
    run_bench(_specs(4), ref, plan_fn=standin)
    part = tmp_path / "part"
    run_bench(_specs(2), part, plan_fn=standin)
    s = run_bench(_specs(4), part, plan_fn=standin)
    assert (s.skipped, s.done) == (12, 12)
    assert comparable(load_rows(part / CSV_NAME)) == comparable(load_rows(ref / CSV_NAME))


def test_a_crash_keeps_the_finished_runs(tmp_path, standin):
    specs = _specs()
    bad_seed = specs[7].seed

    def failing(*a, **k):
        if k["seed"] == bad_seed:
            raise RuntimeError("planner bug")
        return standin(*a, **k)

    with pytest.raises(RuntimeError):
        run_bench(specs, tmp_path, plan_fn=failing, batch_size=100)
    assert [row_key(r) for r in load_rows(tmp_path / CSV_NAME)] == [sp.key for sp in specs[:7]]
    s = run_bench(specs, tmp_path, plan_fn=standin)
    assert (s.skipped, s.done) == (7, 11)


def test_a_cut_short_last_line_is_dropped_and_redone(tmp_path, standin):
    ref = tmp_path / "ref"
    run_bench(_specs(), ref, plan_fn=standin)
    run_bench(_specs(), tmp_path, plan_fn=standin)
    path = tmp_path / CSV_NAME
    data = path.read_bytes()
    path.write_bytes(data[:-25])  # a write cut short mid-line (its number may still parse)
    (tmp_path / SIDECAR_NAME).write_bytes((tmp_path / SIDECAR_NAME).read_bytes()[:-40])
    s = run_bench(_specs(), tmp_path, plan_fn=standin)
    assert (s.done, s.dropped_partial_line) == (1, 19)
    assert comparable(load_rows(path)) == comparable(load_rows(ref / CSV_NAME))
    assert set(load_sidecar(tmp_path)) == {sp.key for sp in _specs()}


def test_a_corrupt_line_is_reported_with_its_number(tmp_path, standin):
    run_bench(_specs(), tmp_path, plan_fn=standin)
    path = tmp_path / CSV_NAME
    lines = path.read_text().splitlines(keepends=True)
    lines[4] = lines[4].replace(",", ";", 3)
    path.write_text("".join(lines))
    with pytest.raises(BenchDataError, match=r"runs\.csv line 5: .*fields"):
        run_bench(_specs(), tmp_path, plan_fn=standin)
    lines[4] = ",".join(["x"] * len(CSV_FIELDS)) + "\n"
    path.write_text("".join(lines))
    with pytest.raises(BenchDataError, match=r"line 5: invalid literal"):
        load_rows(path)
    path.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(BenchDataError, match=r"line 1: header"):
        load_rows(path)
    assert BenchDataError("x").exit_code == 4


def test_code_fingerprint_is_recorded_and_guards_a_resume(tmp_path, standin):
    from gcs_planner.bench.runner import CODE_NAME, code_fingerprint

    fp = code_fingerprint()
    assert len(fp) == 16 and int(fp, 16) >= 0 and fp == code_fingerprint()
    run_bench(_specs(2), tmp_path, plan_fn=standin)
    assert json.loads((tmp_path / CODE_NAME).read_text())["code"] == fp
    s = run_bench(_specs(4), tmp_path, plan_fn=standin)  # same code: resumes
    assert (s.skipped, s.done) == (12, 12)
    # runs of other code: refused, naming the CSV and the way out; nothing is written
    (tmp_path / CODE_NAME).write_text(json.dumps({"code": "0123456789abcdef"}))
    before = (tmp_path / CSV_NAME).read_bytes()
    with pytest.raises(BenchDataError, match=r"runs\.csv holds runs of other planning code "
                                             r"\(code 0123456789abcdef.*--out.*--mixed-code"):
        run_bench(_specs(6), tmp_path, plan_fn=standin)
    assert (tmp_path / CSV_NAME).read_bytes() == before
    # asked for: added, and the folder says so from then on
    s = run_bench(_specs(6), tmp_path, plan_fn=standin, allow_mixed_code=True)
    assert s.done > 0
    assert json.loads((tmp_path / CODE_NAME).read_text())["code"] == f"mixed:{fp}"
    run_bench(_specs(7), tmp_path, plan_fn=standin)  # mixed with this code: no new refusal
    # a folder of an older gcs-planner (rows, no code.json) is refused too
    (tmp_path / CODE_NAME).unlink()
    with pytest.raises(BenchDataError, match="not recorded"):
        run_bench(_specs(8), tmp_path, plan_fn=standin)
    # nothing to run: no check, no error (reports from an old folder still work)
    run_bench(_specs(2), tmp_path, plan_fn=standin)
