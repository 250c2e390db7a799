"""`gcs-planner view` pages: size and time to first draw in headless Chromium, packed vs plain.

    python benchmarks/bench_view.py [--runs 3] [--chromium /usr/bin/chromium]

Writes, for the default scenario planned with seed 1 (NI-GWO 245 x 60):

* the **plan page** (121 frames) and a **flight-record page** (the synthetic record of
  ``tests/view/record_fixture.py``, 121 frames), each twice: as ``gcs-planner view`` writes it
  (plotly.js and the figure gzip'ed + base64, unpacked by the browser) and as plotly's plain
  self-contained page of the same figure (``fig.to_html(include_plotlyjs=True)``: the page before);

then opens each ``--runs`` times, alternating, in one headless Chromium (offline: every request
that is not a local file refused) and prints the size and, in ms after opening (the page's own
``performance.now()``): plotly.js + figure unpacked, first draw done, frames added.  The plain
page has no loader: its time is when ``Plotly.newPlot(...).then(addFrames)`` finished (a
``post_script``), so its "drawn" includes the frames.  Measures and prints; never passes or
fails.  Note the load it prints: a busy 2-core machine multiplies these times.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
PLAIN_MARK = "window.gcsView = {drawn: performance.now(), framed: performance.now()};"


def _load() -> str:
    return "%.2f %.2f %.2f" % os.getloadavg()


def pages(folder: Path) -> dict[str, Path]:
    from gcs_planner.figures.view import build_view_figure, write_view_html
    from gcs_planner.figures.view_input import load_view_input
    from gcs_planner.plan_file import write_plan
    from gcs_planner.planner import plan_mission
    from gcs_planner.scenario import load_scenario

    sys.path.insert(0, str(ROOT / "tests" / "view"))
    from record_fixture import write_record

    plan = plan_mission(load_scenario(), seed=1)
    result = folder / "result.json"
    write_plan(plan, result)
    out = {}
    for what, source in (("plan", result), ("record", write_record(plan, result, folder / "rec"))):
        fig = build_view_figure(load_view_input(source), n_frames=121)
        out[f"{what} packed"] = folder / f"{what}.html"
        write_view_html(fig, out[f"{what} packed"])
        out[f"{what} plain"] = folder / f"{what}-plain.html"
        out[f"{what} plain"].write_text(fig.to_html(include_plotlyjs=True, full_html=True, auto_play=False,
                                                    post_script=PLAIN_MARK, div_id="gcs-view"), encoding="utf-8")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    a = ap.parse_args()
    from playwright.sync_api import sync_playwright

    print(f"# bench_view: {a.runs} runs, load at start {_load()}", flush=True)
    with tempfile.TemporaryDirectory(prefix="bench-view-") as tmp:
        files = pages(Path(tmp))
        res: dict[str, list[dict]] = {k: [] for k in files}
        remote: list[str] = []
        with tempfile.TemporaryDirectory() as profile, sync_playwright() as pw:
            ctx = pw.chromium.launch_persistent_context(profile, executable_path=a.chromium, args=ARGS, headless=True,
                                                        viewport={"width": 1520, "height": 900})
            ctx.route(lambda url: not url.startswith(("file:", "data:", "blob:")),
                      lambda route: (remote.append(route.request.url), route.abort()))
            for _ in range(a.runs):
                for name, path in files.items():
                    page = ctx.new_page()
                    page.set_default_timeout(900_000)
                    t0 = time.perf_counter()
                    page.goto(path.resolve().as_uri(), wait_until="load")
                    page.wait_for_function("() => window.gcsView && (window.gcsView.framed || window.gcsView.error)",
                                           polling=50)
                    t = page.evaluate("() => window.gcsView")
                    t["wall"] = (time.perf_counter() - t0) * 1e3
                    res[name].append(t)
                    print(f"  {name:15s} " + ", ".join(f"{k} {v:.0f}" for k, v in t.items() if isinstance(v, float)),
                          flush=True)
                    page.close()
            ctx.close()
        print(f"# load at end {_load()}; remote requests: {len(remote)}\n")
        print("| page | size MB | unpacked s | first draw done s | frames added s | runs |")
        print("|---|---|---|---|---|---|")
        for name, rs in res.items():
            med = {k: statistics.median(r[k] for r in rs) / 1e3 if all(k in r for r in rs) else None
                   for k in ("unpacked", "drawn", "framed")}
            cells = [name, f"{files[name].stat().st_size / 1e6:.2f}",
                     *("" if v is None else f"{v:.2f}" for v in med.values()), str(len(rs))]
            print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
