"""Mutational fuzzer over the golden files: every input loads or fails with one clean line.

    python benchmarks/fuzz_files.py [--n 10000] [--seed 0] [--show 5]

Corpus (the golden files the tests keep and the embedded scenarios): ``.plan``, mission
``.waypoints``, fence and rally ``.waypoints``, ``fleet.json`` (read with its sibling mission
files, as ``upload`` does), ``result.json``, scenario TOML, traffic TOML, and the zone files of
``gcs-planner scenario`` (``tests/scenario/data``: GeoJSON, KML, a QGC ``.plan`` read for its
geoFence).  Each input is one
golden file with one to three mutations drawn by a seeded :class:`random.Random`:

- bytes: bit flips, random bytes, truncation, deleted / duplicated / inserted chunks;
- structure (JSON, TOML re-serialised, WPL tokens): a value swapped for another type
  (number <-> string <-> list <-> table <-> null <-> bool), huge and non-finite numbers
  (1e308, -1e308, inf, -inf, nan, -0.0, 10**400, 2**64, 1e-320), deep nesting (up to 100,000
  levels), deleted keys, emptied or repeated lists; WPL: tokens swapped, columns dropped or
  added, rows duplicated, shuffled or deleted; KML: coordinate tokens swapped, lines duplicated or
  deleted, element names changed.

Each input is written to a file and given to the reader the CLI uses for that kind
(:data:`READERS`).  Outcomes: *loaded*; *clean error* (a ``GcsPlannerError`` whose one-line
message names the file); *unnamed* (a ``GcsPlannerError`` that does not name the file, or spans
lines); *traceback* (any other exception: what the user would see as a traceback); inputs over
1 s.  Prints the counts and the first ``--show`` tracebacks / unnamed errors with the mutation
that made them.  Deterministic for a given ``--n`` and ``--seed``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import shutil
import signal
import sys
import tempfile
import time
import tomllib
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

os.environ.setdefault("MAVLINK20", "1")
ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from gcs_planner.errors import GcsPlannerError  # noqa: E402

GOLDEN = ROOT / "tests" / "mission_io" / "data" / "golden"
SLOW_S = 1.0  # an input slower than this counts as "over 1 s"
HANG_S = 10.0  # an input still running after this is interrupted (counted as a traceback)
WEIRD_NUMBERS: tuple[Any, ...] = (1e308, -1e308, math.inf, -math.inf, math.nan, -0.0, 10 ** 400, 2 ** 64,
                                  -2 ** 63 - 1, 1e-320, 0, -1, 255, 65536, 4294967296)
WEIRD_TOKENS = ("nan", "NaN", "inf", "-inf", "1e308", "-1e308", "1e400", "-0", "0x10", "abc", "", "1,5",
                "99999999999999999999999", "-99999999999999999999", "4294967296", "1e-320", "+-1", "١")


@dataclass(frozen=True, slots=True)
class Golden:
    """One corpus file: ``kind`` picks the reader; ``path`` is the golden file."""

    kind: str  # plan | waypoints | fence | rally | fleet | result | scenario | traffic | geojson | kml | planfence
    path: Path


def corpus() -> list[Golden]:
    """Every golden file the fuzzer mutates (sorted, so a seed means the same inputs)."""
    out: list[Golden] = []
    for d in (GOLDEN, GOLDEN / "ardupilot"):
        for p in sorted(d.iterdir()):
            if p.name == "fleet.json":
                out.append(Golden("fleet", p))
            elif p.name.endswith(".fence.waypoints"):
                out.append(Golden("fence", p))
            elif p.name.endswith(".rally.waypoints"):
                out.append(Golden("rally", p))
            elif p.suffix == ".waypoints":
                out.append(Golden("waypoints", p))
            elif p.suffix == ".plan":
                out.append(Golden("plan", p))
    data = ROOT / "tests" / "mission_io" / "data"
    out += [Golden("plan", p) for p in sorted(data.glob("*.plan"))]
    out += [Golden("fence" if "fence" in p.name else "waypoints", p) for p in sorted(data.glob("*.waypoints"))]
    out += [Golden("result", p) for p in sorted((ROOT / "tests" / "dwa" / "data").glob("*.result.json"))]
    out += [Golden("traffic", ROOT / "tests" / "dwa" / "data" / "traffic.toml")]
    emb = ROOT / "gcs_planner" / "scenario" / "embedded"
    out += [Golden("scenario", p) for p in sorted(emb.glob("*.toml"))]
    zones = ROOT / "tests" / "scenario" / "data"
    out += [Golden("geojson", p) for p in sorted(zones.glob("*.geojson"))]
    out += [Golden("kml", p) for p in sorted(zones.glob("*.kml"))]
    out += [Golden("planfence", p) for p in sorted(zones.glob("*.plan"))]
    return out


# ------------------------------------------------------------------ readers (as the CLI calls them)
def _read_plan_mission(p: Path) -> Any:
    from mission_io.plan_json import read_plan_file

    return read_plan_file(p)


def _read_wpl_mission(p: Path) -> Any:
    from mission_io.wpl import read_wpl_mission

    return read_wpl_mission(p)


def _read_with_mission(role: str) -> Callable[[Path], Any]:
    def read(p: Path) -> Any:
        from mission_io.wpl import read_wpl_mission

        mission = GOLDEN / "ardupilot" / "uav1.waypoints"
        return read_wpl_mission(mission, flavour="ardupilot", **{f"{role}_path": p})
    return read


def _read_fleet(p: Path) -> Any:
    from mission_io.fleet import load_fleet_missions

    return load_fleet_missions(p)


def _read_result(p: Path) -> Any:
    from gcs_planner.plan_file import read_plan

    return read_plan(p)


def _read_scenario(p: Path) -> Any:
    from gcs_planner.scenario import load_scenario

    return load_scenario(p)


def _read_traffic(p: Path) -> Any:
    from gcs_planner.dwa.traffic import load_traffic
    from gcs_planner.plan import GeoOrigin

    return load_traffic(p, origin=GeoOrigin(lat_deg=47.3978, lon_deg=8.5457, alt_m=490.0))


def _read_zones(p: Path) -> Any:
    from mission_io.fence_zones import read_zone_file

    return read_zone_file(p)  # by the suffix, as `gcs-planner scenario --zones` does


READERS: dict[str, Callable[[Path], Any]] = {
    "plan": _read_plan_mission, "waypoints": _read_wpl_mission, "fence": _read_with_mission("fence"),
    "rally": _read_with_mission("rally"), "fleet": _read_fleet, "result": _read_result,
    "scenario": _read_scenario, "traffic": _read_traffic,
    "geojson": _read_zones, "kml": _read_zones, "planfence": _read_zones,
}


# ------------------------------------------------------------------ mutations
_DEEP = "\x00DEEP\x00"  # placeholder replaced by a deeply nested text after serialising


def _weird_value(rng: random.Random, old: Any) -> Any:
    r = rng.random()
    if r < 0.35:
        return rng.choice(WEIRD_NUMBERS)
    if r < 0.45:
        return _DEEP
    swaps: list[Any] = [None, True, "x", str(old)[:20], [], [old], {}, {"k": old}, 0, 1.5, -7, "nan", "1e308"]
    return rng.choice(swaps)


def _nodes(tree: Any, path: tuple = ()) -> list[tuple]:
    """Every (container path, key) in a JSON/TOML tree."""
    out = []
    if isinstance(tree, dict):
        for k, v in tree.items():
            out.append(path + (k,))
            out += _nodes(v, path + (k,))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out.append(path + (i,))
            out += _nodes(v, path + (i,))
    return out


def _mutate_tree(rng: random.Random, tree: Any) -> tuple[Any, str]:
    nodes = _nodes(tree)
    if not nodes:
        return _weird_value(rng, tree), "root replaced"
    where = rng.choice(nodes)
    parent = tree
    for k in where[:-1]:
        parent = parent[k]
    key = where[-1]
    r = rng.random()
    if r < 0.15 and isinstance(parent, dict):
        del parent[key]
        return tree, f"deleted {where}"
    if r < 0.22 and isinstance(parent[key], list):
        parent[key] = [] if rng.random() < 0.5 else parent[key] * rng.choice((2, 50))
        return tree, f"resized list {where}"
    if r < 0.27 and isinstance(parent, dict):
        parent[f"extra{rng.randrange(9)}"] = _weird_value(rng, None)
        return tree, f"extra key at {where[:-1]}"
    new = _weird_value(rng, parent[key])
    parent[key] = new
    return tree, f"{where} = {'<deep>' if new is _DEEP else repr(new)[:40]}"


def _deep_text(rng: random.Random, toml: bool) -> str:
    depth = rng.choice((50, 500, 1000, 5000, 100_000))
    if toml or rng.random() < 0.5:
        return "[" * depth + "1" + "]" * depth
    return '{"a": ' * depth + "1" + "}" * depth


def _toml_key(k: Any) -> str:
    k = str(k)
    return k if k and all(c.isalnum() or c in "-_" for c in k) else json.dumps(k)


def _toml_value(v: Any) -> str:
    """A TOML value (inline tables for nested ones; TOML has inf / nan; None becomes a string)."""
    if v is _DEEP:
        return _DEEP
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if v is None:
        return '""'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    return json.dumps(str(v))


def to_toml(tree: Any) -> str:
    if not isinstance(tree, dict):
        return f"value = {_toml_value(tree)}\n"
    return "".join(f"{_toml_key(k)} = {_toml_value(v)}\n" for k, v in tree.items())


def _mutate_structured(rng: random.Random, text: str, kind: str) -> tuple[str, str]:
    toml = kind in ("scenario", "traffic")
    try:
        tree = tomllib.loads(text) if toml else json.loads(text)
    except (ValueError, RecursionError):
        return _mutate_bytes_text(rng, text)
    tree, what = _mutate_tree(rng, tree)
    if toml:
        out = to_toml(tree)
    else:
        out = json.dumps(tree, indent=1, default=str)
        out = out.replace(json.dumps(_DEEP), _DEEP)
        # json.dumps writes 10**400 as a 400-digit int, inf as Infinity, nan as NaN (Python reads them)
    if _DEEP in out:
        out = out.replace(_DEEP, _deep_text(rng, toml), 1).replace(_DEEP, "0")
    return out, what


def _mutate_wpl(rng: random.Random, text: str) -> tuple[str, str]:
    lines = text.split("\n")
    r = rng.random()
    body = [i for i, ln in enumerate(lines) if ln.strip()]
    if not body:
        return _mutate_bytes_text(rng, text)
    i = rng.choice(body)
    toks = lines[i].split("\t")
    if r < 0.5:
        j = rng.randrange(len(toks))
        toks[j] = rng.choice(WEIRD_TOKENS)
        lines[i] = "\t".join(toks)
        return "\n".join(lines), f"line {i + 1} col {j} = {toks[j]!r}"
    if r < 0.6:
        del toks[rng.randrange(len(toks))]
        lines[i] = "\t".join(toks)
        return "\n".join(lines), f"line {i + 1} column dropped"
    if r < 0.7:
        toks.append(rng.choice(WEIRD_TOKENS))
        lines[i] = "\t".join(toks)
        return "\n".join(lines), f"line {i + 1} column added"
    if r < 0.8:
        lines.insert(i, lines[i])
        return "\n".join(lines), f"line {i + 1} duplicated"
    if r < 0.9:
        del lines[i]
        return "\n".join(lines), f"line {i + 1} deleted"
    head, rest = lines[:1], lines[1:]
    rng.shuffle(rest)
    return "\n".join(head + rest), "rows shuffled"


_KML_TAGS = ("Polygon", "Point", "LineString", "MultiGeometry", "outerBoundaryIs", "innerBoundaryIs", "LinearRing",
             "coordinates", "altitudeMode", "Placemark", "ExtendedData", "Data", "SimpleData", "value", "name")


def _mutate_kml(rng: random.Random, text: str) -> tuple[str, str]:
    import re

    r = rng.random()
    if r < 0.45:
        nums = list(re.finditer(r"-?\d+(\.\d+)?", text))
        if nums:
            m = rng.choice(nums)
            tok = rng.choice(WEIRD_TOKENS + ("180.5", "-90", "90", "1e9", ",", ",,"))
            return text[:m.start()] + tok + text[m.end():], f"number at {m.start()} = {tok!r}"
    lines = text.split("\n")
    i = rng.randrange(len(lines))
    if r < 0.6:
        lines.insert(i, lines[i])
        return "\n".join(lines), f"line {i + 1} duplicated"
    if r < 0.75:
        del lines[i]
        return "\n".join(lines), f"line {i + 1} deleted"
    if r < 0.9:
        a, b = rng.choice(_KML_TAGS), rng.choice(_KML_TAGS)
        return text.replace(f"<{a}>", f"<{b}>", 1), f"<{a}> -> <{b}>"
    mode = rng.choice(("absolute", "relativeToGround", "clampToSeaFloor", "sideways", ""))
    return re.sub(r"<altitudeMode>[^<]*", f"<altitudeMode>{mode}", text, count=1), f"altitudeMode {mode!r}"


def _mutate_bytes_text(rng: random.Random, text: str) -> tuple[str, str]:
    data, what = mutate_bytes(rng, text.encode("utf-8"))
    return data.decode("utf-8", "replace"), what


def mutate_bytes(rng: random.Random, data: bytes) -> tuple[bytes, str]:
    b = bytearray(data)
    if not b:
        return bytes(rng.randrange(256) for _ in range(8)), "random bytes"
    r = rng.random()
    if r < 0.3:
        k = rng.choice((1, 1, 2, 8))
        for _ in range(k):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
        return bytes(b), f"{k} bit flips"
    if r < 0.45:
        i = rng.randrange(len(b))
        b[i] = rng.randrange(256)
        return bytes(b), f"byte {i} replaced"
    if r < 0.65:
        n = rng.randrange(len(b))
        return bytes(b[:n]), f"truncated at {n}"
    if r < 0.75:
        i = rng.randrange(len(b))
        del b[i:i + rng.randrange(1, 64)]
        return bytes(b), f"chunk at {i} deleted"
    if r < 0.85:
        i, j = sorted(rng.randrange(len(b)) for _ in range(2))
        b[j:j] = b[i:j][:4096]
        return bytes(b), f"chunk {i}:{j} duplicated"
    i = rng.randrange(len(b))
    junk = rng.choice((b"\x00", b"\xff\xfe", b"\"", b"{", b"]", b"\n\n", b"\t", b"=", b"'''", b"\xe2\x80\xa8",
                       bytes(rng.randrange(256) for _ in range(16))))
    b[i:i] = junk
    return bytes(b), f"inserted {junk[:16]!r} at {i}"


def mutate(rng: random.Random, g: Golden, data: bytes) -> tuple[bytes, list[str]]:
    """One to three mutations of ``data`` (the bytes of golden file ``g``)."""
    whats = []
    for _ in range(rng.choice((1, 1, 1, 2, 3))):
        if rng.random() < 0.35:
            data, what = mutate_bytes(rng, data)
        else:
            text = data.decode("utf-8", "replace")
            if g.kind in ("waypoints", "fence", "rally"):
                text, what = _mutate_wpl(rng, text)
            elif g.kind == "kml":
                text, what = _mutate_kml(rng, text)
            else:
                text, what = _mutate_structured(rng, text, g.kind)
            data = text.encode("utf-8", "surrogatepass")
        whats.append(what)
    return data, whats


# ------------------------------------------------------------------ running
@dataclass
class Finding:
    golden: str
    mutations: list[str]
    outcome: str  # traceback | unnamed | slow
    detail: str
    input_path: Path | None = None


@dataclass
class Counts:
    inputs: int = 0
    loaded: int = 0
    clean_errors: int = 0
    unnamed_errors: int = 0
    tracebacks: int = 0
    over_1s: int = 0
    max_time_s: float = 0.0
    slowest: str = ""  # the golden file and mutations of the slowest input
    findings: list[Finding] = field(default_factory=list)

    def line(self) -> str:
        return (f"inputs {self.inputs}  loaded {self.loaded}  clean errors {self.clean_errors}  "
                f"unnamed errors {self.unnamed_errors}  tracebacks {self.tracebacks}  "
                f"over 1 s {self.over_1s}  max time {self.max_time_s:.3f} s")


class _Hang(Exception):
    pass


def _alarm(_sig, _frame):
    raise _Hang(f"still running after {HANG_S:.0f} s")


def classify(reader: Callable[[Path], Any], path: Path) -> tuple[str, str, float]:
    """Run ``reader(path)``: (outcome, detail, seconds); outcome loaded | clean | unnamed | traceback."""
    use_alarm = hasattr(signal, "setitimer") and threading_main()
    if use_alarm:
        old = signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, HANG_S)
    t0 = time.perf_counter()
    try:
        reader(path)
        outcome, detail = "loaded", ""
    except GcsPlannerError as exc:
        msg = str(exc)
        # a fleet.json names the mission file it could not read (a sibling in its folder)
        named = path.name in msg or (path.name == "fleet.json" and str(path.parent) in msg)
        ok = named and "\n" not in msg and msg.strip() != ""
        outcome, detail = ("clean" if ok else "unnamed"), f"{type(exc).__name__}: {msg[:300]}"
    except BaseException as exc:  # noqa: BLE001 - every other exception is a finding
        if isinstance(exc, KeyboardInterrupt):
            raise
        tb = traceback.extract_tb(exc.__traceback__)
        where = tb[-1] if tb else None
        at = f" at {Path(where.filename).name}:{where.lineno}" if where else ""
        outcome, detail = "traceback", f"{type(exc).__name__}{at}: {str(exc)[:200]}"
    finally:
        dt = time.perf_counter() - t0
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
    return outcome, detail, dt


def threading_main() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _workdir(tmp: Path, g: Golden) -> Path:
    """A folder holding the input next to copies of its golden siblings (fleet.json reads them)."""
    d = tmp / str(g.path.parent.relative_to(ROOT)).replace(os.sep, "_")
    if not d.exists():
        d.mkdir(parents=True)
        for p in g.path.parent.iterdir():
            if p.is_file():
                shutil.copyfile(p, d / p.name)
    return d


def run(n: int, seed: int, *, keep: Path | None = None, max_findings: int = 50) -> Counts:
    """Fuzz ``n`` inputs with ``seed``; ``keep``: a folder to save each finding's input in."""
    rng = random.Random(seed)
    files = corpus()
    blobs = {g.path: g.path.read_bytes() for g in files}
    counts = Counts()
    with tempfile.TemporaryDirectory(prefix="gcs-fuzz-") as tmpd:
        tmp = Path(tmpd)
        for i in range(n):
            g = files[rng.randrange(len(files))]
            data, whats = mutate(rng, g, blobs[g.path])
            d = _workdir(tmp, g)
            target = d / g.path.name
            target.write_bytes(data)
            try:
                outcome, detail, dt = classify(READERS[g.kind], target)
            finally:
                target.write_bytes(blobs[g.path])  # the sibling copy stays golden for the next input
            counts.inputs += 1
            if dt > counts.max_time_s:
                counts.max_time_s, counts.slowest = dt, f"{g.path.name} [{'; '.join(whats)}] -> {outcome}"
            if dt > SLOW_S:
                counts.over_1s += 1
            if outcome == "loaded":
                counts.loaded += 1
            elif outcome == "clean":
                counts.clean_errors += 1
            elif outcome == "unnamed":
                counts.unnamed_errors += 1
            else:
                counts.tracebacks += 1
            if (outcome in ("traceback", "unnamed") or dt > SLOW_S) and len(counts.findings) < max_findings:
                saved = None
                if keep is not None:
                    keep.mkdir(parents=True, exist_ok=True)
                    saved = keep / f"{i:05d}-{g.path.name}"
                    saved.write_bytes(data)
                counts.findings.append(Finding(
                    golden=str(g.path.relative_to(ROOT)), mutations=whats,
                    outcome=outcome if outcome != "loaded" and outcome != "clean" else f"slow ({dt:.2f} s)",
                    detail=detail, input_path=saved))
    return counts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000, help="number of inputs")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--show", type=int, default=5, help="print this many findings")
    ap.add_argument("--keep", type=Path, default=None, help="save each finding's input in this folder")
    args = ap.parse_args()
    import logging

    logging.disable(logging.WARNING)
    t0 = time.monotonic()
    c = run(args.n, args.seed, keep=args.keep)
    print(f"seed {args.seed}: " + c.line() + f"  ({time.monotonic() - t0:.0f} s wall, {len(corpus())} golden files)")
    print(f"  slowest: {c.slowest[:300]}")
    for f in c.findings[:args.show]:
        print(f"  {f.outcome}: {f.golden} [{'; '.join(f.mutations)}] -> {f.detail}"
              + (f" (saved {f.input_path})" if f.input_path else ""))
    sys.exit(1 if c.tracebacks or c.unnamed_errors or c.over_1s else 0)


if __name__ == "__main__":
    main()
