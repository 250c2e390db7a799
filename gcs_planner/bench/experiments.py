"""The paper's section 4 experiments as data, and the deterministic seed of every run.

An :class:`Experiment` is scenarios x algorithms x budgets x runs; :func:`expand` turns it into
:class:`RunSpec` rows.  Each run's seed comes from :func:`derive_seed` — a
``np.random.SeedSequence`` keyed by the base seed and stable integers of (experiment, scenario,
algorithm, run) — so a run's result depends on nothing else: not on the number of workers, the
executor, the order of execution or which other runs were asked for.  The budget is deliberately
*not* part of the seed: the parameter study (Figure 11) compares budgets with common random numbers.

Experiments of the paper (section 4, Table A2 budgets):

========== ====================================================== ====================== ========
name       scenarios                                              algorithms             paper
========== ====================================================== ====================== ========
uav-count  paper-{3,5,7}uav-v-11nfz                               all five               Table 2, Fig. 9
nfz-count  paper-5uav-v-{11,15,19}nfz                             all five               Table 3, Fig. 10
formations paper-7uav-{v,echelon,diamond}-11nfz                   NI-GWO                 Fig. 12
params     paper-5uav-v-11nfz, N_pop 50..300 x N_iter 30..120     NI-GWO                 Fig. 11
========== ====================================================== ====================== ========

Pure module: no I/O.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from enum import Enum

import numpy as np

from gcs_planner.errors import ConfigError

#: the five algorithms in the column order of the paper's Tables 2 and 3
PAPER_ORDER = ("abc", "pso", "gwo", "mp-gwo", "ni-gwo")
#: Table A2: (N_pop, N_iter) per algorithm (a copy of gcs_planner.optimize.DEFAULT_BUDGETS, checked in tests)
TABLE_A2 = {"abc": (300, 100), "pso": (300, 100), "gwo": (245, 60), "mp-gwo": (245, 60), "ni-gwo": (245, 60)}
#: Figure 11 grid
PARAM_POPS = (50, 100, 150, 200, 250, 300)
PARAM_ITERS = (30, 60, 90, 120)
DEFAULT_BASE_SEED = 20241106  # any fixed integer; the paper's publication date


class Mode(Enum):
    """How each run calls the planner: ``plain`` is the paper's method as is (uniformly random
    initial population, best row is the plan); ``staged`` is gcs-planner's default (detour-seeded
    initialisation + polish, see :mod:`gcs_planner.planner`)."""

    PLAIN = "plain"
    STAGED = "staged"


@dataclass(frozen=True, slots=True, kw_only=True)
class Experiment:
    """One experiment of the paper.

    ``budgets`` None -> Table A2 per algorithm; otherwise a tuple of (n_agents, n_iter) used for
    every algorithm (the parameter study).
    """

    name: str
    title: str  # what the paper calls it
    paper_ref: str  # "Table 2, Figure 9"
    scenarios: tuple[str, ...]
    algorithms: tuple[str, ...] = PAPER_ORDER
    budgets: tuple[tuple[int, int], ...] | None = None
    labels: tuple[str, ...] = ()  # row label per scenario as the paper prints it ("3 UAVs")

    def __post_init__(self) -> None:
        if not self.scenarios:
            raise ConfigError(f"experiment {self.name!r} has no scenarios", field="scenarios")
        if self.labels and len(self.labels) != len(self.scenarios):
            raise ConfigError(f"experiment {self.name!r}: one label per scenario", field="labels")


EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment(
            name="uav-count", title="different numbers of UAVs (11 no-fly zones, V formation)",
            paper_ref="Table 2, Figure 9",
            scenarios=("paper-3uav-v-11nfz", "paper-5uav-v-11nfz", "paper-7uav-v-11nfz"),
            labels=("3 UAVs", "5 UAVs", "7 UAVs")),
        Experiment(
            name="nfz-count", title="different numbers of no-fly zones (5 UAVs, V formation)",
            paper_ref="Table 3, Figure 10",
            scenarios=("paper-5uav-v-11nfz", "paper-5uav-v-15nfz", "paper-5uav-v-19nfz"),
            labels=("11 NFZ", "15 NFZ", "19 NFZ")),
        Experiment(
            name="formations", title="formation generalization (7 UAVs, 11 no-fly zones)",
            paper_ref="Figure 12",
            scenarios=("paper-7uav-v-11nfz", "paper-7uav-echelon-11nfz", "paper-7uav-diamond-11nfz"),
            algorithms=("ni-gwo",), labels=("V", "echelon", "diamond")),
        Experiment(
            name="params", title="NI-GWO parameter study (N_pop x N_iter)", paper_ref="Figure 11",
            scenarios=("paper-5uav-v-11nfz",), algorithms=("ni-gwo",),
            budgets=tuple((p, i) for p in PARAM_POPS for i in PARAM_ITERS), labels=("5 UAVs",)),
    )
}
#: what ``--experiment all`` means
ALL = ("uav-count", "nfz-count", "formations", "params")


@dataclass(frozen=True, slots=True, kw_only=True)
class RunSpec:
    """One planner run: everything that determines its result."""

    experiment: str
    scenario: str  # embedded scenario name or .toml path
    algorithm: str
    mode: Mode
    n_agents: int  # population size N_pop
    n_iter: int  # iterations N_iter
    run: int  # 0-based repetition index
    seed: int  # derived by derive_seed, in [0, 2**63)

    def __post_init__(self) -> None:
        if self.n_agents < 1 or self.n_iter < 1 or self.run < 0:
            raise ConfigError(f"bad run {self}", field="budget")

    @property
    def key(self) -> tuple[str, str, str, str, int, int, int]:
        """The resumability key (same fields, same types as a parsed CSV row)."""
        return (self.experiment, self.scenario, self.algorithm, self.mode.value, self.n_agents,
                self.n_iter, self.seed)


def stable_int(text: str) -> int:
    """A 32-bit integer of ``text`` that is the same in every process and Python version
    (``hash()`` is salted per process)."""
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:4], "little")


def derive_seed(base: int, experiment: str, scenario: str, algorithm: str, run: int) -> int:
    """The seed of one run: ``SeedSequence(base, spawn_key=(experiment, scenario, algorithm, run))``
    reduced to one int in [0, 2**63)."""
    if base < 0 or run < 0:
        raise ConfigError(f"seed and run must be >= 0, got {base}, {run}", field="seed")
    ss = np.random.SeedSequence(
        entropy=int(base),
        spawn_key=(stable_int(experiment), stable_int(scenario), stable_int(algorithm), int(run)))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


@dataclass(frozen=True, slots=True, kw_only=True)
class Overrides:
    """Command-line changes to the paper's protocol (tests and quick looks)."""

    runs: int = 20  # repetitions per cell (the paper: 20)
    base_seed: int = DEFAULT_BASE_SEED
    algorithms: tuple[str, ...] | None = None  # restrict to these (kept in the experiment's order)
    scenarios: tuple[str, ...] | None = None  # replace the experiment's scenarios
    n_agents: int | None = None  # force N_pop
    n_iter: int | None = None  # force N_iter
    budget_scale: float = 1.0  # multiply N_pop and N_iter (rounded, N_pop >= 4, N_iter >= 1)
    modes: tuple[Mode, ...] = (Mode.PLAIN,)

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise ConfigError(f"--runs must be >= 1, got {self.runs}", field="runs")
        if not self.budget_scale > 0:
            raise ConfigError(f"--budget-scale must be > 0, got {self.budget_scale}", field="budget_scale")
        if not self.modes:
            raise ConfigError("need at least one mode", field="mode")


def _budget(pop: int, iters: int, ov: Overrides) -> tuple[int, int]:
    pop = ov.n_agents if ov.n_agents is not None else pop
    iters = ov.n_iter if ov.n_iter is not None else iters
    return max(4, int(round(pop * ov.budget_scale))), max(1, int(round(iters * ov.budget_scale)))


def expand(names: tuple[str, ...] | list[str], ov: Overrides | None = None) -> list[RunSpec]:
    """All runs of the named experiments, in a canonical order (experiment, scenario, algorithm,
    budget, mode, run).  Duplicate names are ignored; ``"all"`` means :data:`ALL`."""
    from gcs_planner.optimize import ALGORITHMS

    ov = ov or Overrides()
    wanted: list[str] = []
    for n in names:
        for m in (ALL if n == "all" else (n,)):
            if m not in EXPERIMENTS:
                raise ConfigError(f"unknown experiment {m!r}; choose from {', '.join(EXPERIMENTS)} or all",
                                  field="experiment")
            if m not in wanted:
                wanted.append(m)
    if ov.algorithms is not None:
        bad = [a for a in ov.algorithms if a not in ALGORITHMS]
        if bad:
            raise ConfigError(f"unknown algorithm(s) {', '.join(bad)}; choose from {', '.join(ALGORITHMS)}",
                              field="algorithms")
    specs: list[RunSpec] = []
    for name in wanted:
        exp = EXPERIMENTS[name]
        algos = [a for a in exp.algorithms if ov.algorithms is None or a in ov.algorithms]
        for sc in ov.scenarios or exp.scenarios:
            for algo in algos:
                budgets = exp.budgets or (TABLE_A2[algo],)
                for pop, iters in dict.fromkeys(_budget(p, i, ov) for p, i in budgets):
                    for mode in ov.modes:
                        for run in range(ov.runs):
                            specs.append(RunSpec(
                                experiment=name, scenario=sc, algorithm=algo, mode=mode, n_agents=pop,
                                n_iter=iters, run=run, seed=derive_seed(ov.base_seed, name, sc, algo, run)))
    return specs
