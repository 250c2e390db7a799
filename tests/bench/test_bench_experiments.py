"""Experiments as data: expansion, and run seeds that depend only on the run itself."""

from __future__ import annotations

import subprocess
import sys

import pytest

from gcs_planner.bench.experiments import (
    EXPERIMENTS, PAPER_ORDER, TABLE_A2, Mode, Overrides, derive_seed, expand, stable_int,
)
from gcs_planner.errors import ConfigError
from gcs_planner.optimize import ALGORITHMS, DEFAULT_BUDGETS


def test_table_a2_is_the_optimizers_default():
    assert TABLE_A2 == dict(DEFAULT_BUDGETS)
    assert set(PAPER_ORDER) == set(ALGORITHMS)


def test_both_tables_are_600_distinct_runs_at_table_a2_budgets():
    specs = expand(["uav-count", "nfz-count"])
    assert len(specs) == 5 * 6 * 20
    assert len({s.key for s in specs}) == len(specs)
    assert {(s.algorithm, (s.n_agents, s.n_iter)) for s in specs} == set(TABLE_A2.items())
    assert {s.mode for s in specs} == {Mode.PLAIN}
    # the 5-UAV / 11-zone scenario is in both tables: independent samples, as in the paper
    a = {s.seed for s in specs if s.experiment == "uav-count" and s.scenario == "paper-5uav-v-11nfz"}
    b = {s.seed for s in specs if s.experiment == "nfz-count" and s.scenario == "paper-5uav-v-11nfz"}
    assert len(a) == len(b) == 100 and not a & b


def test_all_and_the_parameter_grid():
    specs = expand(["all"], Overrides(runs=1))
    params = [s for s in specs if s.experiment == "params"]
    assert sorted({(s.n_agents, s.n_iter) for s in params}) == [
        (p, i) for p in (50, 100, 150, 200, 250, 300) for i in (30, 60, 90, 120)]
    # common random numbers across budgets: the seed does not depend on the budget
    assert len({s.seed for s in params}) == 1
    assert {s.algorithm for s in specs if s.experiment == "formations"} == {"ni-gwo"}


def test_seeds_do_not_depend_on_order_subset_or_count():
    full = {s.key: s for s in expand(["uav-count", "nfz-count"], Overrides(runs=5))}
    rev = {s.key: s for s in expand(["nfz-count", "uav-count", "uav-count"], Overrides(runs=5))}
    assert full == rev
    few = expand(["nfz-count"], Overrides(runs=2, algorithms=("pso", "ni-gwo")))
    assert all(s.key in full and full[s.key] == s for s in few)
    assert [s.algorithm for s in few[:4]] == ["pso", "pso", "ni-gwo", "ni-gwo"]  # experiment's order kept


def test_seed_is_stable_across_processes_and_inputs_matter():
    seed = derive_seed(7, "uav-count", "paper-3uav-v-11nfz", "ni-gwo", 3)
    code = ("from gcs_planner.bench.experiments import derive_seed;"
            "print(derive_seed(7, 'uav-count', 'paper-3uav-v-11nfz', 'ni-gwo', 3))")
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60)
    assert int(other.stdout) == seed  # no salted hash() involved
    assert 0 <= seed < 2**63
    variants = {derive_seed(8, "uav-count", "paper-3uav-v-11nfz", "ni-gwo", 3),
                derive_seed(7, "nfz-count", "paper-3uav-v-11nfz", "ni-gwo", 3),
                derive_seed(7, "uav-count", "paper-5uav-v-11nfz", "ni-gwo", 3),
                derive_seed(7, "uav-count", "paper-3uav-v-11nfz", "gwo", 3),
                derive_seed(7, "uav-count", "paper-3uav-v-11nfz", "ni-gwo", 4)}
    assert seed not in variants and len(variants) == 5
    assert stable_int("ni-gwo") == stable_int("ni-gwo") != stable_int("gwo")


def test_budget_overrides():
    s = expand(["uav-count"], Overrides(runs=1, budget_scale=0.1))
    assert {(x.algorithm, x.n_agents, x.n_iter) for x in s} >= {("abc", 30, 10), ("ni-gwo", 24, 6)}
    s = expand(["uav-count"], Overrides(runs=1, n_agents=10, n_iter=3, modes=(Mode.PLAIN, Mode.STAGED)))
    assert {(x.n_agents, x.n_iter) for x in s} == {(10, 3)} and len(s) == 3 * 5 * 2


@pytest.mark.parametrize("kwargs", [dict(names=["nope"]), dict(names=["uav-count"], ov=Overrides(algorithms=("sa",)))])
def test_unknown_names_are_config_errors(kwargs):
    with pytest.raises(ConfigError):
        expand(kwargs["names"], kwargs.get("ov"))


def test_experiment_labels_match_scenarios():
    for exp in EXPERIMENTS.values():
        assert len(exp.labels) == len(exp.scenarios)
    with pytest.raises(ConfigError):
        Overrides(runs=0)
