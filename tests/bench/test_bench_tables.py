"""Tables from a small synthetic CSV: the paper's layout, statistics, bold best, rankings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_planner.bench import paper
from gcs_planner.figures.bench import mean_convergence
from gcs_planner.bench.runner import CSV_FIELDS, row_key
from gcs_planner.bench.tables import (
    cell_stats, fill_generated, generated_blocks, paper_layout_table, paper_table, params_table, ranking_table,
    render_report, spearman,
)

LENGTH = {"abc": 1400.0, "pso": 1300.0, "gwo": 1200.0, "mp-gwo": 1100.0, "ni-gwo": 1000.0}


def _row(exp, sc, algo, run, fitness, *, crossings=0, conflicts=0, pop=245, iters=60, mode="plain"):
    r = {k: 0 for k in CSV_FIELDS}
    r.update(experiment=exp, scenario=sc, algorithm=algo, mode=mode, n_agents=pop, n_iter=iters, seed=run,
             run=run, fitness=float(fitness), nfz_crossings=crossings, conflicts=conflicts,
             feasible=crossings == 0 and conflicts == 0, path_length_mean_cells=LENGTH[algo] + run,
             runtime_s=0.5, nfev=pop * (iters + 1))
    return r


def _rows():
    rows = []
    for sc in ("paper-3uav-v-11nfz", "paper-5uav-v-11nfz", "paper-7uav-v-11nfz"):
        for k, algo in enumerate(paper.ALGOS):
            for run in range(4):
                rows.append(_row("uav-count", sc, algo, run, 100.0 * (5 - k) + run,
                                 crossings=int(algo == "abc" and run < 2), conflicts=int(algo == "pso" and run == 0)))
    return rows


def test_cell_statistics():
    st = cell_stats([_row("e", "s", "gwo", i, f) for i, f in enumerate((3.0, 1.0, 2.0))])
    assert (st.n, st.fitness_best, st.fitness_mean) == (3, 1.0, 2.0)
    assert st.fitness_std == pytest.approx(1.0)  # ddof 1
    assert st.path_length_cells == pytest.approx(1201.0) and st.feasible_share == 1.0


def test_paper_layout_table():
    md = paper_layout_table(_rows(), "uav-count")
    lines = md.splitlines()
    assert lines[0] == "| | | ABC | PSO | GWO | MP-GWO | NI-GWO |"
    assert sum(1 for ln in lines if "Average path length (cells)" in ln) == 3
    first = next(ln for ln in lines if ln.startswith("| 3 UAVs | Average path length"))
    assert first.endswith("| 1401.50 | 1301.50 | 1201.50 | 1101.50 | **1001.50** |")
    cross = next(ln for ln in lines if "no-fly zone crossings" in ln)
    assert "| 0.50 |" in cross and cross.count("**") == 8  # four algorithms tie at 0.00
    feas = next(ln for ln in lines if "Feasible runs" in ln)
    assert "| 50% | 75% | **100%** |" in feas
    assert "Rows evaluated per run (runs) | 14945 (4) |" in md
    assert "no `staged` runs" in paper_layout_table(_rows(), "uav-count", "staged")


def test_paper_numbers_are_as_printed():
    assert paper.TABLE2[0]["values"]["runtime_s"]["gwo"] == 316.16  # printed so, though suspicious
    assert paper.TABLE2[1]["values"]["path_length"]["ni-gwo"] == 1018.34
    assert paper.TABLE3[2]["values"]["collisions"]["abc"] == 0.68
    assert [g["printed_label"] for g in paper.TABLE2] == ["11", "15", "19"]
    assert [g["label"] for g in paper.TABLE2] == ["3 UAVs", "5 UAVs", "7 UAVs"]
    md = paper_table("nfz-count")
    assert "| 19 | 19 NFZ | Average path length | 1471.56 | 1450.09 | 1444.32 | 1499.66 | **1352.49** |" in md


def test_ranking_against_the_paper():
    md = ranking_table(_rows(), "uav-count")
    row = next(ln for ln in md.splitlines() if ln.startswith("| 3 UAVs | Average path length"))
    assert "| NI-GWO < MP-GWO < GWO < PSO < ABC | NI-GWO < MP-GWO < GWO < PSO < ABC | yes | +1.00 |" in row
    assert spearman([1, 2, 3], [3, 2, 1]) == pytest.approx(-1.0)
    assert spearman([0, 0, 1], [0, 0, 2]) == pytest.approx(1.0)
    assert math.isnan(spearman([1, 1, 1], [1, 2, 3]))


def test_params_table_and_report():
    rows = [_row("params", "paper-5uav-v-11nfz", "ni-gwo", r, 1000.0 / p * i / 30 + r, pop=p, iters=i)
            for p in (50, 100) for i in (30, 60) for r in range(2)]
    md = params_table(rows)
    assert "| 100 | **10.5 (100%)** | 20.5 (100%) |" in md
    rep = render_report(rows + _rows())
    assert "Table 2, as printed" in rep and "params: NI-GWO parameter study" in rep


def test_fill_generated_keeps_the_prose():
    doc = ("# Results\nprose\n<!-- BEGIN GENERATED:uav-count.plain -->\nold\n<!-- END GENERATED:uav-count.plain -->\n"
           "more prose\n<!-- BEGIN GENERATED:unknown -->\nkeep\n<!-- END GENERATED:unknown -->\n")
    out = fill_generated(doc, generated_blocks(_rows()))
    assert "old" not in out and "| 3 UAVs | Average path length" in out
    assert out.startswith("# Results\nprose\n") and "more prose" in out and "\nkeep\n" in out
    assert fill_generated(out, generated_blocks(_rows())) == out  # idempotent


def test_mean_convergence_cuts_to_the_shortest():
    rows = [_row("e", "s", "gwo", i, 1.0) for i in range(2)]
    side = {row_key(rows[0]): {"best": [4.0, 2.0, 1.0]}, row_key(rows[1]): {"best": [2.0, 2.0]}}
    assert np.array_equal(mean_convergence(rows, side), [3.0, 2.0])
    assert mean_convergence(rows, {}) is None


def test_significance_of_the_fitness_differences():
    from gcs_planner.bench.tables import significance_table

    md = significance_table(_rows(), "uav-count")
    row = next(ln for ln in md.splitlines() if ln.startswith("| 3 UAVs |"))
    # synthetic fitness: NI-GWO 100..103, GWO 300..303 -> median ratio 101.5 / 301.5, fully separated
    assert "| 0.34 (p=0.029) |" in row and row.count("(p=0.029)") == 4
