"""Markdown tables from ``runs.csv`` rows, in the layout of the paper's Tables 2 and 3.

Per (experiment, scenario, mode, algorithm): the paper's four rows — average path length [cells]
(mean over runs of the mean over UAVs), average runtime [s], average no-fly-zone crossings and
average collisions (UAV-pair conflicts), both per run — then best / mean / standard deviation
(ddof 1) of the fitness and the share of feasible runs (no crossing, no conflict).  The best value
of each row is bold, as in the paper.  ``render_report`` puts all experiments in one document;
``fill_generated`` refreshes the generated blocks of a hand-written document (``docs/results.md``)
between ``<!-- BEGIN GENERATED:name -->`` and ``<!-- END GENERATED:name -->`` markers.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from gcs_planner.bench import paper
from gcs_planner.bench.experiments import EXPERIMENTS, PAPER_ORDER
from gcs_planner.errors import ConfigError


@dataclass(frozen=True, slots=True, kw_only=True)
class CellStats:
    """Statistics of the runs of one (experiment, scenario, mode, algorithm, budget) cell."""

    n: int  # runs
    path_length_cells: float  # mean over runs of the mean path length over UAVs [cells]
    runtime_s: float  # mean wall time per run [s]
    nfz_crossings: float  # mean crossings per run
    collisions: float  # mean UAV-pair conflicts per run
    fitness_best: float
    fitness_mean: float
    fitness_std: float  # ddof 1 (0 for a single run)
    feasible_share: float  # in [0, 1]
    nfev: float  # mean rows evaluated per run


ROWS = (  # (attribute, label, format, higher is better)
    ("path_length_cells", "Average path length (cells)", "{:.2f}", False),
    ("runtime_s", "Average runtime (s)", "{:.2f}", False),
    ("nfz_crossings", "Average no-fly zone crossings", "{:.2f}", False),
    ("collisions", "Average number of collisions", "{:.2f}", False),
    ("fitness_best", "Best fitness", "{:.1f}", False),
    ("fitness_mean", "Mean fitness", "{:.1f}", False),
    ("fitness_std", "Std of fitness", "{:.1f}", False),
    ("feasible_share", "Feasible runs", "{:.0%}", True),
)
PAPER_ATTR = {"path_length": "path_length_cells", "runtime_s": "runtime_s", "nfz_crossings": "nfz_crossings",
              "collisions": "collisions"}


def cell_stats(rows: list[dict]) -> CellStats:
    """Statistics of a non-empty list of CSV rows."""
    if not rows:
        raise ConfigError("no rows for this table cell", field="rows")
    f = np.array([r["fitness"] for r in rows], dtype=float)
    mean = lambda k: float(np.mean([float(r[k]) for r in rows]))  # noqa: E731
    return CellStats(
        n=len(rows), path_length_cells=mean("path_length_mean_cells"), runtime_s=mean("runtime_s"),
        nfz_crossings=mean("nfz_crossings"), collisions=mean("conflicts"), fitness_best=float(np.min(f)),
        fitness_mean=float(np.mean(f)), fitness_std=float(np.std(f, ddof=1)) if len(f) > 1 else 0.0,
        feasible_share=mean("feasible"), nfev=mean("nfev"))


def group(rows: list[dict]) -> dict[tuple, CellStats]:
    """CellStats by (experiment, scenario, mode, algorithm, n_agents, n_iter)."""
    buckets: dict[tuple, list[dict]] = {}
    for r in rows:
        buckets.setdefault((r["experiment"], r["scenario"], r["mode"], r["algorithm"], r["n_agents"],
                            r["n_iter"]), []).append(r)
    return {k: cell_stats(v) for k, v in buckets.items()}


def _scenarios_in(rows: list[dict], experiment: str) -> list[str]:
    exp = EXPERIMENTS.get(experiment)
    seen = list(dict.fromkeys(r["scenario"] for r in rows if r["experiment"] == experiment))
    if exp is None:
        return seen
    return [s for s in exp.scenarios if s in seen] + [s for s in seen if s not in exp.scenarios]


def _label(experiment: str, scenario: str) -> str:
    exp = EXPERIMENTS.get(experiment)
    if exp and exp.labels and scenario in exp.scenarios:
        return exp.labels[exp.scenarios.index(scenario)]
    return scenario


def _bold_best(values: list[float], higher: bool) -> set[int]:
    ok = [(v, i) for i, v in enumerate(values) if not math.isnan(v)]
    if not ok:
        return set()
    best = max(v for v, _ in ok) if higher else min(v for v, _ in ok)
    won = {i for v, i in ok if math.isclose(v, best, rel_tol=1e-12, abs_tol=1e-12)}
    return set() if len(won) == len(values) else won  # nothing stands out when all tie


def _cells(values: list[float], fmt: str, higher: bool) -> list[str]:
    bold = _bold_best(values, higher)
    out = []
    for i, v in enumerate(values):
        s = "–" if math.isnan(v) else fmt.format(v)
        out.append(f"**{s}**" if i in bold and len(values) > 1 else s)
    return out


def _per_scenario(rows: list[dict], experiment: str, mode: str) -> dict[str, dict[str, CellStats]]:
    """scenario -> algorithm -> stats, one budget per algorithm (the most frequent one)."""
    stats = group([r for r in rows if r["experiment"] == experiment and r["mode"] == mode])
    out: dict[str, dict[str, CellStats]] = {}
    for (_, sc, _, algo, _, _), st in sorted(stats.items(), key=lambda kv: -kv[1].n):
        out.setdefault(sc, {}).setdefault(algo, st)
    return out


def algorithms_in(rows: list[dict]) -> list[str]:
    present = {r["algorithm"] for r in rows}
    return [a for a in PAPER_ORDER if a in present] + sorted(present - set(PAPER_ORDER))


def paper_layout_table(rows: list[dict], experiment: str, mode: str = "plain") -> str:
    """Our results of one experiment in the paper's layout (one row group per scenario)."""
    sub = [r for r in rows if r["experiment"] == experiment and r["mode"] == mode]
    if not sub:
        return f"_no `{mode}` runs of `{experiment}` in the CSV_\n"
    per = _per_scenario(rows, experiment, mode)
    algos = algorithms_in(sub)
    head = "| | | " + " | ".join(paper.ALGO_LABELS.get(a, a) for a in algos) + " |\n"
    head += "|---|---|" + "---:|" * len(algos) + "\n"
    body = []
    for sc in _scenarios_in(sub, experiment):
        nan = float("nan")
        for j, (attr, label, fmt, higher) in enumerate(ROWS):
            vals = [getattr(per[sc][a], attr) if a in per[sc] else nan for a in algos]
            first = f"{_label(experiment, sc)}" if j == 0 else ""
            body.append(f"| {first} | {label} | " + " | ".join(_cells(vals, fmt, higher)) + " |")
        info = [f"{per[sc][a].nfev:.0f} ({per[sc][a].n})" if a in per[sc] else "–" for a in algos]
        body.append("| | Rows evaluated per run (runs) | " + " | ".join(info) + " |")
    return head + "\n".join(body) + "\n"


def paper_table(experiment: str) -> str:
    """The paper's table for ``uav-count`` (Table 2) or ``nfz-count`` (Table 3), as printed, with
    the printed row label and what the group is."""
    if experiment not in paper.TABLES:
        raise ConfigError(f"the paper has no table for {experiment!r}", field="experiment")
    _, groups = paper.TABLES[experiment]
    head = "| printed | group | | " + " | ".join(paper.ALGO_LABELS[a] for a in paper.ALGOS) + " |\n"
    head += "|---|---|---|" + "---:|" * len(paper.ALGOS) + "\n"
    body = []
    for g in groups:
        for j, m in enumerate(paper.METRICS):
            vals = [g["values"][m][a] for a in paper.ALGOS]
            lead = f"| {g['printed_label']} | {g['label']} " if j == 0 else "| | "
            body.append(lead + f"| {paper.METRIC_LABELS[m]} | " + " | ".join(_cells(vals, "{:.2f}", False)) + " |")
    return head + "\n".join(body) + "\n"


def _order(values: dict[str, float]) -> str:
    """'NI-GWO < GWO = PSO < ...' (ascending; ties within 1e-9 relative)."""
    items = sorted(values.items(), key=lambda kv: (kv[1], PAPER_ORDER.index(kv[0]) if kv[0] in PAPER_ORDER else 9))
    out = ""
    for i, (a, v) in enumerate(items):
        if i:
            out += " = " if math.isclose(v, items[i - 1][1], rel_tol=1e-9, abs_tol=1e-12) else " < "
        out += paper.ALGO_LABELS.get(a, a)
    return out


def _ranks(vals: list[float]) -> np.ndarray:
    v = np.asarray(vals, dtype=float)
    order = np.argsort(v, kind="stable")
    ranks = np.empty(len(v))
    i = 0
    while i < len(v):  # average ranks over ties
        j = i
        while j + 1 < len(v) and math.isclose(v[order[j + 1]], v[order[i]], rel_tol=1e-9, abs_tol=1e-12):
            j += 1
        ranks[order[i:j + 1]] = (i + j) / 2.0
        i = j + 1
    return ranks


def spearman(a: list[float], b: list[float]) -> float:
    """Spearman rank correlation with average ranks for ties; nan when one side is all tied."""
    ra, rb = _ranks(a), _ranks(b)
    if np.std(ra) == 0 or np.std(rb) == 0:
        return float("nan")
    return float(np.corrcoef(ra, rb)[0, 1])


def ranking_table(rows: list[dict], experiment: str, mode: str = "plain") -> str:
    """Per scenario and paper metric: the algorithms ordered best-first by our means and by the
    paper's, the winner of each, and the Spearman correlation of the two rankings."""
    if experiment not in paper.TABLES:
        raise ConfigError(f"the paper has no table for {experiment!r}", field="experiment")
    per = _per_scenario(rows, experiment, mode)
    _, groups = paper.TABLES[experiment]
    lines = ["| group | metric | ours (best first) | paper (best first) | same winner | Spearman |",
             "|---|---|---|---|---|---:|"]
    for g in groups:
        ours = per.get(g["scenario"], {})
        algos = [a for a in paper.ALGOS if a in ours]
        if not algos:
            continue
        for m in paper.METRICS:
            mine = {a: getattr(ours[a], PAPER_ATTR[m]) for a in algos}
            theirs = {a: g["values"][m][a] for a in algos}
            o, t = _order(mine), _order(theirs)
            win_o = {a for a in algos if math.isclose(mine[a], min(mine.values()), rel_tol=1e-9, abs_tol=1e-12)}
            win_t = {a for a in algos if theirs[a] == min(theirs.values())}
            same = "yes" if win_t <= win_o and len(win_o) == 1 else ("tie" if win_t <= win_o else "no")
            rho = spearman([mine[a] for a in algos], [theirs[a] for a in algos])
            rho_s = "–" if math.isnan(rho) else f"{rho:+.2f}"
            lines.append(f"| {g['label']} | {paper.METRIC_LABELS[m]} | {o} | {t} | {same} | {rho_s} |")
    return "\n".join(lines) + "\n"


def fitness_order_table(rows: list[dict], experiment: str, mode: str = "plain") -> str:
    """Per scenario: algorithms ordered by mean fitness (the quantity the optimizers minimise)."""
    per = _per_scenario(rows, experiment, mode)
    sub = [r for r in rows if r["experiment"] == experiment and r["mode"] == mode]
    lines = ["| group | mean fitness, best first | feasible share, best first |", "|---|---|---|"]
    for sc in _scenarios_in(sub, experiment):
        fit = {a: per[sc][a].fitness_mean for a in per[sc]}
        feas = {a: -per[sc][a].feasible_share for a in per[sc]}
        lines.append(f"| {_label(experiment, sc)} | {_order(fit)} | {_order(feas)} |")
    return "\n".join(lines) + "\n"


def significance_table(rows: list[dict], experiment: str, mode: str = "plain", ref: str = "ni-gwo") -> str:
    """Per scenario: ``ref``'s median fitness over each other algorithm's, and the two-sided
    Mann-Whitney U p-value of the two fitness samples (is the difference more than run-to-run noise?)."""
    from scipy.stats import mannwhitneyu

    sub = [r for r in rows if r["experiment"] == experiment and r["mode"] == mode]
    algos = [a for a in algorithms_in(sub) if a != ref]
    if not sub or not algos:
        return f"_no `{mode}` runs of `{experiment}` to compare_\n"
    name = paper.ALGO_LABELS.get(ref, ref)
    lines = [f"| group | " + " | ".join(f"{name} / {paper.ALGO_LABELS.get(a, a)}" for a in algos) + " |",
             "|---|" + "---:|" * len(algos)]
    for sc in _scenarios_in(sub, experiment):
        mine = [r["fitness"] for r in sub if r["scenario"] == sc and r["algorithm"] == ref]
        cells = []
        for a in algos:
            other = [r["fitness"] for r in sub if r["scenario"] == sc and r["algorithm"] == a]
            if len(mine) < 2 or len(other) < 2:
                cells.append("–")
                continue
            ratio = float(np.median(mine) / np.median(other))
            pval = float(mannwhitneyu(mine, other, alternative="two-sided").pvalue)
            cells.append(f"{ratio:.2f} (p={pval:.2g})")
        lines.append(f"| {_label(experiment, sc)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + (f"\n\nCells: median fitness of {name} divided by the other's (below 1: {name} "
                               "better), and the two-sided Mann-Whitney U p-value over the runs.\n")


def params_table(rows: list[dict], mode: str = "plain", experiment: str = "params") -> str:
    """Figure 11 as a table: mean fitness of NI-GWO by N_pop (rows) x N_iter (columns)."""
    stats = group([r for r in rows if r["experiment"] == experiment and r["mode"] == mode])
    if not stats:
        return f"_no `{mode}` runs of `{experiment}` in the CSV_\n"
    pops = sorted({k[4] for k in stats})
    iters = sorted({k[5] for k in stats})
    grid = {(k[4], k[5]): v for k, v in stats.items()}
    lines = ["| N_pop \\ N_iter | " + " | ".join(map(str, iters)) + " |", "|---:|" + "---:|" * len(iters)]
    flat = [grid[(p, i)].fitness_mean for p in pops for i in iters if (p, i) in grid]
    best = min(flat)
    for p in pops:
        cells = []
        for i in iters:
            st = grid.get((p, i))
            if st is None:
                cells.append("–")
                continue
            s = f"{st.fitness_mean:.1f} ({st.feasible_share:.0%})"
            cells.append(f"**{s}**" if st.fitness_mean == best else s)
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n\nCells: mean fitness over the runs (share of feasible runs).\n"


def render_report(rows: list[dict]) -> str:
    """Every experiment and mode found in ``rows``, as one markdown document."""
    parts = ["# gcs-planner bench report\n", f"{len(rows)} runs.\n"]
    modes = list(dict.fromkeys(r["mode"] for r in rows))
    for name in list(EXPERIMENTS) + sorted({r["experiment"] for r in rows} - set(EXPERIMENTS)):
        if not any(r["experiment"] == name for r in rows):
            continue
        exp = EXPERIMENTS.get(name)
        title = f"{name}: {exp.title} ({exp.paper_ref})" if exp else name
        for mode in modes:
            if not any(r["experiment"] == name and r["mode"] == mode for r in rows):
                continue
            parts.append(f"## {title}, mode `{mode}`\n")
            if name == "params":
                parts.append(params_table(rows, mode))
                continue
            parts.append(paper_layout_table(rows, name, mode))
            if name in paper.TABLES:
                parts.append(f"\nThe paper's {paper.TABLES[name][0]}, as printed:\n")
                parts.append(paper_table(name))
                parts.append("\nRanking of the algorithms, ours against the paper's:\n")
                parts.append(ranking_table(rows, name, mode))
                parts.append("\n" + fitness_order_table(rows, name, mode))
                parts.append("\n" + significance_table(rows, name, mode))
    return "\n".join(parts)


_BLOCK = re.compile(r"(<!-- BEGIN GENERATED:([\w.-]+) -->\n)(.*?)(<!-- END GENERATED:\2 -->)", re.S)


def generated_blocks(rows: list[dict]) -> dict[str, str]:
    """The named blocks ``docs/results.md`` can include (``<name>.<mode>``)."""
    blocks: dict[str, str] = {}
    for mode in dict.fromkeys(r["mode"] for r in rows):
        for name in ("uav-count", "nfz-count"):
            blocks[f"{name}.{mode}"] = paper_layout_table(rows, name, mode)
            blocks[f"{name}-ranking.{mode}"] = ranking_table(rows, name, mode) + "\n" + fitness_order_table(
                rows, name, mode)
            blocks[f"{name}-significance.{mode}"] = significance_table(rows, name, mode)
        blocks[f"params.{mode}"] = params_table(rows, mode)
        blocks[f"formations.{mode}"] = paper_layout_table(rows, "formations", mode)
    for name in paper.TABLES:
        blocks[f"paper-{name}"] = paper_table(name)
    return blocks


def fill_generated(template: str, blocks: dict[str, str]) -> str:
    """Replace the body of every marked block whose name is in ``blocks``; others stay as they are."""

    def sub(m: re.Match) -> str:
        body = blocks.get(m.group(2))
        return m.group(0) if body is None else m.group(1) + body.rstrip("\n") + "\n" + m.group(4)

    return _BLOCK.sub(sub, template)
