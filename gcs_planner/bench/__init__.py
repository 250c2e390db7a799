"""Benchmark harness reproducing the paper's section 4 experiments (``gcs-planner bench``).

* :mod:`~gcs_planner.bench.experiments` — experiments as data, :func:`expand` to run specs,
  deterministic per-run seeds;
* :mod:`~gcs_planner.bench.runner` — inline / process-pool / dask.distributed execution into a
  resumable ``runs.csv`` (+ ``runs.jsonl`` sidecar);
* :mod:`~gcs_planner.bench.tables` — markdown tables in the layout of the paper's Tables 2 and 3;
* :mod:`~gcs_planner.figures.bench` — Figures 9-12 and 14 (matplotlib, Agg);
* :mod:`~gcs_planner.bench.paper` — the paper's Tables 2 and 3 as printed.
"""

from gcs_planner.bench.experiments import (
    ALL,
    EXPERIMENTS,
    Experiment,
    Mode,
    Overrides,
    RunSpec,
    derive_seed,
    expand,
)
from gcs_planner.bench.runner import BenchDataError, BenchSummary, load_rows, load_sidecar, run_bench

__all__ = [
    "ALL",
    "EXPERIMENTS",
    "BenchDataError",
    "BenchSummary",
    "Experiment",
    "Mode",
    "Overrides",
    "RunSpec",
    "derive_seed",
    "expand",
    "load_rows",
    "load_sidecar",
    "run_bench",
]
