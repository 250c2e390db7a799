"""The same runs on a local process pool and on a real dask.distributed LocalCluster (scheduler and
workers on 127.0.0.1) give the same CSV rows as inline execution, with the real planner."""

from __future__ import annotations

import pytest

from gcs_planner.bench.experiments import Mode, Overrides, expand
from gcs_planner.bench.runner import CSV_NAME, comparable, load_rows, load_sidecar, row_key, run_bench

distributed = pytest.importorskip("distributed")


def _specs():
    ov = Overrides(runs=2, algorithms=("ni-gwo", "pso"), n_agents=6, n_iter=2,
                   scenarios=("paper-3uav-v-11nfz", "paper-5uav-v-15nfz"), modes=(Mode.PLAIN, Mode.STAGED))
    return expand(["uav-count"], ov)


def test_pool_and_dask_equal_inline(tmp_path):
    specs = _specs()
    run_bench(specs, tmp_path / "inline", workers=1)
    ref = load_rows(tmp_path / "inline" / CSV_NAME)
    assert len(ref) == 16 and len({r["fitness"] for r in ref}) > 8  # real, distinct runs

    run_bench(specs[::-1], tmp_path / "pool", workers=2)  # other order, other executor
    assert comparable(load_rows(tmp_path / "pool" / CSV_NAME)) == comparable(ref)

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  scheduler_port=0, dashboard_address=None) as cluster:
        s = run_bench(specs, tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert s.done == 16
    rows = load_rows(tmp_path / "dask" / CSV_NAME)
    assert comparable(rows) == comparable(ref)
    a, b = load_sidecar(tmp_path / "inline"), load_sidecar(tmp_path / "dask")
    assert all(a[row_key(r)]["best"] == b[row_key(r)]["best"] for r in ref)


def test_a_scheduler_without_workers_is_a_config_error(tmp_path):
    from gcs_planner.errors import ConfigError
    from gcs_planner.bench.runner import iter_results

    with distributed.LocalCluster(n_workers=0, processes=True, host="127.0.0.1", scheduler_port=0,
                                  dashboard_address=None) as cluster:
        with pytest.raises(ConfigError, match="has no workers"):
            list(iter_results(_specs()[:1], scheduler=cluster.scheduler_address, connect_timeout_s=1.0))
    with pytest.raises(ConfigError, match="cannot reach the Dask scheduler"):
        list(iter_results(_specs()[:1], scheduler="tcp://127.0.0.1:24999", connect_timeout_s=1.0))
