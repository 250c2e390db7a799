"""Run :class:`~gcs_planner.bench.experiments.RunSpec` rows on a local process pool or a Dask
cluster, and keep the results in a resumable CSV.

Files under the output folder (``bench/`` by default):

* ``runs.csv`` — one row per finished run, columns :data:`CSV_FIELDS`.  The run key is
  (experiment, scenario, algorithm, mode, n_agents, n_iter, seed); a run whose key is already in
  the CSV is not redone.  Rows are appended in batches with one ``write`` on an ``O_APPEND``
  descriptor followed by ``fsync``; a last line cut short by a crash (no final newline) is dropped
  and redone, any other malformed line stops the run with an error naming the line.
* ``code.json`` — the fingerprint of the planning code that made the runs (:func:`code_fingerprint`):
  a sha256 over the sources of ``gcs_planner.model``, ``gcs_planner.optimize``, the planner,
  scenario, terrain, formation and geo modules and the embedded scenarios.  Resuming into a
  folder made by other code stops with an error (the old rows would mix with new ones under the
  same keys) unless ``allow_mixed_code``; the fingerprint is then recorded as mixed.
* ``runs.jsonl`` — the sidecar: per run its key, the convergence histories (best and mean
  fitness per iteration) and the planned waypoints (for the convergence and path figures).  It is
  written before the CSV rows of the same batch; the CSV is the source of truth.

Executors: ``workers <= 1`` runs inline (no pool); otherwise a ``ProcessPoolExecutor`` (spawned
workers); with ``scheduler="tcp://host:port"`` a ``dask.distributed.Client`` on that scheduler
does the work (``client.submit`` + ``as_completed``; dask is the engine, there is no scheduler
here).  Every run is a pure function of its spec, so all three give the same rows (up to
``runtime_s``).
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import numpy as np

from gcs_planner.bench.experiments import Mode, RunSpec
from gcs_planner.errors import ConfigError, GcsPlannerError

log = logging.getLogger(__name__)

CSV_NAME = "runs.csv"
SIDECAR_NAME = "runs.jsonl"
CODE_NAME = "code.json"
#: what a run's result depends on, relative to the gcs_planner package (folders: every .py / .toml)
CODE_SOURCES = ("model", "optimize", "scenario", "planner.py", "geo.py")
KEY_FIELDS = ("experiment", "scenario", "algorithm", "mode", "n_agents", "n_iter", "seed")
CSV_FIELDS = KEY_FIELDS + (
    "run", "n_uav", "n_nfz", "cell_size_m", "budget", "nfev", "nit",
    "fitness", "cost_length", "cost_threat", "cost_chara", "cost_coord",
    "cost_yaw", "cost_pitch", "cost_height",
    "path_length_mean_m", "path_length_mean_cells", "path_length_total_m",
    "nfz_crossings", "conflicts", "feasible", "min_separation_m", "runtime_s",
)
INT_FIELDS = frozenset({"n_agents", "n_iter", "seed", "run", "n_uav", "n_nfz", "budget", "nfev", "nit",
                        "nfz_crossings", "conflicts"})
BOOL_FIELDS = frozenset({"feasible"})
STR_FIELDS = frozenset({"experiment", "scenario", "algorithm", "mode"})
#: fields that depend on the machine, not on the spec (ignored when comparing executors)
VOLATILE_FIELDS = frozenset({"runtime_s"})

PlanFn = Callable[..., Any]  # plan_fn(scenario, *, algorithm, n_agents, n_iter, seed, polish) -> Plan
ProgressFn = Callable[[int, int, dict], None]  # (done, total, row)


class BenchDataError(GcsPlannerError):
    """A bench output file (runs.csv / runs.jsonl) that cannot be read."""

    exit_code = 4


# --------------------------------------------------------------------------- one run (in a worker)

_SCENARIOS: dict[str, Any] = {}  # per worker process: scenario name -> (Scenario, Problem | None)
_WARM: set[tuple[str, str, bool]] = set()  # per worker process: (scenario, algorithm, polish) warmed up


def _scenario_and_problem(name: str, with_problem: bool) -> tuple[Any, Any]:
    from gcs_planner.scenario import load_scenario

    sc, pr = _SCENARIOS.get(name, (None, None))
    if sc is None:
        sc = load_scenario(name)
    if with_problem and pr is None:
        from gcs_planner.model.problem import build_problem

        pr = build_problem(sc)
    _SCENARIOS[name] = (sc, pr)
    return sc, pr


def _num(value: Any, default: float = float("nan")) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return default


def plan_to_row(spec: RunSpec, plan: Any, cell_size_m: float) -> tuple[dict, dict]:
    """(CSV row, sidecar record) of one finished run; ``plan`` a :class:`gcs_planner.plan.Plan`."""
    met = plan.metrics
    costs = plan.costs
    mean_m = _num(met.get("path_length_mean_m"))
    row = {
        "experiment": spec.experiment, "scenario": spec.scenario, "algorithm": spec.algorithm,
        "mode": spec.mode.value, "n_agents": spec.n_agents, "n_iter": spec.n_iter, "seed": spec.seed,
        "run": spec.run, "n_uav": int(plan.n_vehicles), "n_nfz": len(plan.nfz),
        "cell_size_m": float(cell_size_m), "budget": spec.n_agents * spec.n_iter,
        "nfev": int(plan.nfev), "nit": int(plan.n_iter), "fitness": float(plan.fitness),
        **{f"cost_{k}": _num(costs.get(k)) for k in ("length", "threat", "chara", "coord", "yaw", "pitch",
                                                       "height")},
        "path_length_mean_m": mean_m,
        "path_length_mean_cells": _num(met.get("path_length_mean_cells"), mean_m / cell_size_m),
        "path_length_total_m": _num(met.get("path_length_total_m")),
        "nfz_crossings": int(met.get("nfz_crossings", 0)), "conflicts": int(met.get("conflicts", 0)),
        "feasible": bool(met.get("feasible", plan.success)),
        "min_separation_m": _num(met.get("min_separation_m")), "runtime_s": float(plan.runtime_s),
    }
    side = {
        "key": list(spec.key),
        "best": [float(v) for v in np.asarray(plan.convergence_best, dtype=float)],
        "mean": [float(v) for v in np.asarray(plan.convergence_mean, dtype=float)],
        "waypoints_m": np.round(np.asarray(plan.waypoints_m, dtype=float), 3).tolist(),
    }
    return row, side


def run_one(spec: RunSpec, plan_fn: PlanFn | None = None) -> tuple[dict, dict]:
    """Plan one run and return (CSV row, sidecar record).  ``plan_fn`` None -> the real planner
    (:func:`gcs_planner.planner.plan_mission`, with the scenario's Problem cached per worker and one
    tiny warm-up plan per (scenario, algorithm, mode) and worker, so that JIT compilation is not
    counted in ``runtime_s``); otherwise ``plan_fn(scenario, *, algorithm, n_agents, n_iter, seed,
    polish) -> Plan``."""
    sc, problem = _scenario_and_problem(spec.scenario, with_problem=plan_fn is None)
    kwargs = dict(algorithm=spec.algorithm, n_agents=spec.n_agents, n_iter=spec.n_iter, seed=spec.seed,
                  polish=spec.mode is Mode.STAGED)
    if plan_fn is None:
        from gcs_planner.planner import plan_mission

        warm = (spec.scenario, spec.algorithm, spec.mode is Mode.STAGED)
        if warm not in _WARM:  # JIT compilation / cache loading stays out of the measured runtime
            plan_mission(sc, problem=problem, **{**kwargs, "n_agents": 8, "n_iter": 2, "seed": 0})
            _WARM.add(warm)
        plan = plan_mission(sc, problem=problem, **kwargs)
    else:
        plan = plan_fn(sc, **kwargs)
    return plan_to_row(spec, plan, float(getattr(sc, "cell_size_m", 1.0)))


# --------------------------------------------------------------------------- the CSV store

def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value)  # exact round trip
    return str(value)


def _parse(name: str, text: str) -> Any:
    if name in STR_FIELDS:
        return text
    if name in BOOL_FIELDS:
        if text not in ("0", "1"):
            raise ValueError(f"expected 0 or 1, got {text!r}")
        return text == "1"
    if name in INT_FIELDS:
        return int(text)
    return float(text)


def row_key(row: dict) -> tuple:
    """The run key of a parsed CSV row (equal to ``RunSpec.key``)."""
    return tuple(row[k] for k in KEY_FIELDS)


@dataclass(slots=True)
class LoadReport:
    """What :func:`load_rows` found besides the rows."""

    dropped_partial_line: int | None = None  # line number of a truncated last line that was dropped


def load_rows(path: str | Path, *, repair: bool = False, report: LoadReport | None = None) -> list[dict]:
    """Parse ``runs.csv``; [] if it does not exist.  Raises :class:`BenchDataError` naming the file
    and line for a wrong header or a malformed row.  A last line without its newline (a write cut
    short: every row is written with its newline) is skipped — and cut off the file when
    ``repair`` — and noted in ``report``."""
    path = Path(path)
    if not path.exists():
        return []
    raw = path.read_bytes()
    if not raw:
        return []
    text = raw.decode("utf-8", errors="replace")
    lines = text.splitlines(keepends=True)
    header = next(csv.reader([lines[0]]))
    if tuple(header) != CSV_FIELDS:
        raise BenchDataError(
            f"{path} line 1: header is not this version's ({len(header)} columns, expected "
            f"{len(CSV_FIELDS)}: {','.join(CSV_FIELDS[:4])},...); use another --out folder")
    rows: list[dict] = []
    for n, line in enumerate(lines[1:], start=2):
        if n == len(lines) and not line.endswith(("\n", "\r")):
            # every row is written with its newline: a last line without one was cut short
            log.warning("%s line %d is cut short; that run will be redone", path, n)
            if report is not None:
                report.dropped_partial_line = n
            if repair:
                with open(path, "r+b") as fh:
                    fh.truncate(len(raw) - len(line.encode("utf-8", errors="replace")))
            break
        if not line.strip():
            raise BenchDataError(f"{path} line {n}: empty line; delete it (no run is lost)")
        try:
            cells = next(csv.reader([line]))
            if len(cells) != len(CSV_FIELDS):
                raise ValueError(f"{len(cells)} fields, expected {len(CSV_FIELDS)}")
            rows.append({k: _parse(k, v) for k, v in zip(CSV_FIELDS, cells)})
        except (ValueError, csv.Error) as exc:
            raise BenchDataError(
                f"{path} line {n}: {exc}; fix or delete that line (its run will be redone)") from None
    return rows


def _append(path: Path, text: str) -> None:
    """Append ``text`` with a single write on an O_APPEND descriptor, then fsync."""
    data = text.encode("utf-8")
    fd = os.open(path, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        size = os.fstat(fd).st_size
        if size and os.pread(fd, 1, size - 1) != b"\n":  # an earlier write was cut short
            data = b"\n" + data
        view = memoryview(data)
        while view:
            k = os.write(fd, view)
            view = view[k:]
        os.fsync(fd)
    finally:
        os.close(fd)


def append_batch(out_dir: str | Path, results: list[tuple[dict, dict]]) -> None:
    """Append finished runs: sidecar records first, then the CSV rows (header if the CSV is new)."""
    if not results:
        return
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _append(out / SIDECAR_NAME, "".join(json.dumps(side, separators=(",", ":")) + "\n" for _, side in results))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    csv_path = out / CSV_NAME
    if not csv_path.exists() or csv_path.stat().st_size == 0:
        w.writerow(CSV_FIELDS)
    for row, _ in results:
        w.writerow([_fmt(row[k]) for k in CSV_FIELDS])
    _append(csv_path, buf.getvalue())


def load_sidecar(out_dir: str | Path) -> dict[tuple, dict]:
    """Sidecar records by run key (the last record of a key wins; unreadable lines are skipped
    with a warning — the sidecar only feeds figures)."""
    path = Path(out_dir) / SIDECAR_NAME
    recs: dict[tuple, dict] = {}
    if not path.exists():
        return recs
    bad = 0
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            try:
                rec = json.loads(line)
                k = rec["key"]
                recs[(k[0], k[1], k[2], k[3], int(k[4]), int(k[5]), int(k[6]))] = rec
            except (ValueError, KeyError, IndexError, TypeError):
                bad += 1
    if bad:
        log.warning("%s: %d unreadable line(s) skipped", path, bad)
    return recs


# --------------------------------------------------------------------------- executors

def _iter_inline(specs: list[RunSpec], plan_fn: PlanFn | None) -> Iterator[tuple[dict, dict]]:
    for s in specs:
        yield run_one(s, plan_fn)


def _iter_pool(specs: list[RunSpec], plan_fn: PlanFn | None, workers: int) -> Iterator[tuple[dict, dict]]:
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        futs = [pool.submit(run_one, s, plan_fn) for s in specs]
        try:
            for f in as_completed(futs):
                yield f.result()
        finally:
            for f in futs:
                f.cancel()


def _iter_dask(specs: list[RunSpec], plan_fn: PlanFn | None, scheduler: str,
               timeout_s: float) -> Iterator[tuple[dict, dict]]:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError as exc:  # pragma: no cover - dask is a dependency of the bench extra
        raise ConfigError("--scheduler needs dask.distributed (pip install 'gcs-planner[bench]')",
                          field="scheduler") from exc
    try:
        client = Client(scheduler, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ConfigError(f"cannot reach the Dask scheduler {scheduler}: {exc}", field="scheduler") from None
    try:
        try:
            client.wait_for_workers(1, timeout=timeout_s)
        except (OSError, TimeoutError):
            raise ConfigError(f"the Dask scheduler {scheduler} has no workers (waited {timeout_s:g} s)",
                              field="scheduler") from None
        futs = [client.submit(run_one, s, plan_fn, pure=False, key=f"gcs-bench-{i}-{s.seed}")
                for i, s in enumerate(specs)]
        try:
            for f in dask_completed(futs, loop=client.loop):
                yield f.result()
        finally:
            client.cancel(futs)
    finally:
        client.close()


def iter_results(specs: list[RunSpec], *, workers: int = 1, scheduler: str | None = None,
                 plan_fn: PlanFn | None = None, connect_timeout_s: float = 30.0) -> Iterator[tuple[dict, dict]]:
    """Yield (row, sidecar) for every spec, in completion order."""
    if not specs:
        return iter(())
    if scheduler:
        return _iter_dask(specs, plan_fn, scheduler, connect_timeout_s)
    if workers <= 1:
        return _iter_inline(specs, plan_fn)
    return _iter_pool(specs, plan_fn, min(workers, len(specs)))


# --------------------------------------------------------------------------- the driver

@dataclass(slots=True)
class BenchSummary:
    """What :func:`run_bench` did."""

    total: int = 0  # distinct runs asked for
    skipped: int = 0  # already in the CSV
    done: int = 0  # run now
    wall_s: float = 0.0
    dropped_partial_line: int | None = None
    csv_path: Path = field(default_factory=Path)


def code_fingerprint() -> str:
    """16 hex digits of a sha256 over :data:`CODE_SOURCES` (paths and bytes, sorted)."""
    import hashlib

    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    files: list[Path] = []
    for name in CODE_SOURCES:
        p = root / name
        files += sorted(q for q in p.rglob("*") if q.suffix in (".py", ".toml")) if p.is_dir() else [p]
    for f in files:
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def check_code(out_dir: str | Path, have_rows: bool, *, allow_mixed: bool = False) -> str:
    """Compare this code's fingerprint with the one recorded in ``out_dir/code.json``.

    Raises :class:`BenchDataError` when the folder holds runs of other (or unrecorded) code and
    ``allow_mixed`` is False.  Writes ``code.json`` (atomically) when it is missing or changes;
    returns this code's fingerprint."""
    from gcs_planner.plan_file import atomic_write_text

    out = Path(out_dir)
    path = out / CODE_NAME
    now = code_fingerprint()
    recorded: str | None = None
    if path.exists():
        try:
            recorded = str(json.loads(path.read_text(encoding="utf-8"))["code"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise BenchDataError(f"{path}: unreadable ({exc}); delete it only if the runs in "
                                 f"{out / CSV_NAME} are from this code") from None
    if have_rows and recorded != now and recorded != f"mixed:{now}":
        if not allow_mixed:
            was = f"code {recorded}" if recorded else "code not recorded (an older gcs-planner)"
            raise BenchDataError(
                f"{out / CSV_NAME} holds runs of other planning code ({was}; this is {now}); they "
                f"would mix with new runs under the same keys: use a fresh --out, or --mixed-code "
                f"to add to them anyway")
        now_rec = f"mixed:{now}"
    else:
        now_rec = recorded if recorded and have_rows else now
    if now_rec != recorded:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, json.dumps({"code": now_rec, "sources": list(CODE_SOURCES)}) + "\n")
    return now


def pending(specs: Iterable[RunSpec], rows: list[dict]) -> list[RunSpec]:
    """The specs whose key is not among ``rows`` (duplicate specs kept once)."""
    have = {row_key(r) for r in rows}
    out: dict[tuple, RunSpec] = {}
    for s in specs:
        if s.key not in have and s.key not in out:
            out[s.key] = s
    return list(out.values())


def run_bench(specs: list[RunSpec], out_dir: str | Path, *, workers: int = 1, scheduler: str | None = None,
              plan_fn: PlanFn | None = None, progress: ProgressFn | None = None,
              batch_size: int = 10, flush_s: float = 5.0, allow_mixed_code: bool = False) -> BenchSummary:
    """Run the specs not yet in ``out_dir/runs.csv`` and append their rows.

    A folder whose runs were made by other planning code is refused (:func:`check_code`) unless
    ``allow_mixed_code``.

    Finished runs are flushed every ``batch_size`` runs or ``flush_s`` seconds and on the way out
    (also after an error or Ctrl-C), so an interrupted bench resumes where it stopped.
    """
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}", field="workers")
    out = Path(out_dir)
    rep = LoadReport()
    rows = load_rows(out / CSV_NAME, repair=True, report=rep)
    distinct = {s.key for s in specs}
    todo = pending(specs, rows)
    if todo:
        check_code(out, bool(rows), allow_mixed=allow_mixed_code)
    summary = BenchSummary(total=len(distinct), skipped=len(distinct) - len(todo),
                           dropped_partial_line=rep.dropped_partial_line, csv_path=out / CSV_NAME)
    t0 = time.perf_counter()
    batch: list[tuple[dict, dict]] = []
    last_flush = time.monotonic()
    try:
        for res in iter_results(todo, workers=workers, scheduler=scheduler, plan_fn=plan_fn):
            batch.append(res)
            summary.done += 1
            if progress is not None:
                progress(summary.done, len(todo), res[0])
            if len(batch) >= batch_size or time.monotonic() - last_flush >= flush_s:
                append_batch(out, batch)
                batch = []
                last_flush = time.monotonic()
    finally:
        append_batch(out, batch)
        summary.wall_s = time.perf_counter() - t0
    return summary


def comparable(rows: list[dict]) -> list[tuple]:
    """Rows as sorted tuples without the machine-dependent fields (to compare executors)."""
    keep = [k for k in CSV_FIELDS if k not in VOLATILE_FIELDS]

    def norm(v: Any) -> Any:
        return "nan" if isinstance(v, float) and math.isnan(v) else v

    return sorted(tuple(norm(r[k]) for k in keep) for r in rows)
