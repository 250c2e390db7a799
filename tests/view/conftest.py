"""Fixtures for the view tests: the default scenario planned briefly, its export, and headless
Chromium driven by Playwright (skipped where no Chromium or Playwright is installed)."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest

from gcs_planner.plan import Plan

CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def chromium_path() -> str | None:
    """The system Chromium (Debian's package) or None; GCS_CHROMIUM names another one (empty: none)."""
    cands = ([os.environ["GCS_CHROMIUM"]] if "GCS_CHROMIUM" in os.environ
             else ["/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser")])
    for cand in cands:
        if cand and os.path.isfile(cand) and os.access(cand, os.X_OK):
            return cand
    return None


@pytest.fixture(scope="session")
def default_result(tmp_path_factory) -> tuple[Plan, Path]:
    """The default scenario planned with a short run (the view does not need a good plan)."""
    from gcs_planner.plan_file import write_plan
    from gcs_planner.planner import plan_mission
    from gcs_planner.scenario import load_scenario

    plan = plan_mission(load_scenario(), n_agents=20, n_iter=4, seed=7, polish=False)
    path = tmp_path_factory.mktemp("view") / "result.json"
    write_plan(plan, path)
    return plan, path


@pytest.fixture(scope="session")
def default_export(default_result, tmp_path_factory) -> Path:
    from mission_io.export import export_fleet

    plan, path = default_result
    out = tmp_path_factory.mktemp("export") / "missions"
    export_fleet(plan, out, over_zone_policy="include", source_path=path)
    return out


@pytest.fixture(scope="module")
def browser_context():
    """One headless Chromium (new empty user-data-dir) per test module, offline: every request that
    is not a local file is refused and recorded in ``context.remote_requests``.  Module scope, not
    session: Playwright's sync API keeps an asyncio loop running in this thread while it is open, and
    every later ``asyncio.run`` in the same process (a worker of ``pytest -n``) would refuse to start."""
    exe = chromium_path()
    if exe is None:
        pytest.skip("no Chromium installed (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright not installed (pip install playwright)")
    with tempfile.TemporaryDirectory(prefix="gcs-view-chromium-") as profile, sync_api.sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(profile, executable_path=exe, args=CHROMIUM_ARGS, headless=True,
                                                    viewport={"width": 1520, "height": 900})
        ctx.remote_requests = []

        def refuse(route):
            ctx.remote_requests.append(route.request.url)
            route.abort()

        ctx.route(lambda url: not url.startswith(("file:", "data:", "blob:")), refuse)
        try:
            yield ctx
        finally:
            ctx.close()


class LoadedPage:
    """A page with a view loaded from disk, its console errors and page errors collected."""

    def __init__(self, ctx, html: Path):
        self.page = ctx.new_page()
        self.path = html
        self.errors: list[str] = []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.set_default_timeout(240_000)  # the machine is shared: generous, never a pass/fail timing
        self.page.goto(html.resolve().as_uri(), wait_until="load")
        self.page.wait_for_function("() => { const g = document.querySelector('.js-plotly-plot');"
                                    " return g && g.data && g._fullLayout && g._transitionData; }")
        # the page's own clock (ms since navigation start): unpacked, drawn (first draw done), framed
        self.page.wait_for_function("() => window.gcsView && (window.gcsView.framed || window.gcsView.error)")
        self.timing_ms = self.page.evaluate("() => window.gcsView")

    def report_timing(self, capsys, what: str) -> None:
        """Print (past pytest's capture) when the page was unpacked, first drawn and had its frames:
        measured, never asserted (the machine is shared)."""
        t = self.timing_ms
        with capsys.disabled():
            print(f"\n[view timing] {what}: {self.path.stat().st_size / 1e6:.2f} MB, plotly.js + figure unpacked "
                  f"{t['unpacked'] / 1e3:.2f} s, first draw done {t['drawn'] / 1e3:.2f} s, frames added "
                  f"{t['framed'] / 1e3:.2f} s after opening (load {' '.join(f'{v:.1f}' for v in os.getloadavg())})")

    def roles(self) -> list:
        return self.page.evaluate("() => document.querySelector('.js-plotly-plot').data"
                                  ".map(d => d.meta ? d.meta.role : null)")

    def trace(self, role: str) -> dict:
        """x, y, z (plain arrays, typed arrays decoded by plotly) and meta of the first trace of ``role``."""
        return self.page.evaluate(
            """(role) => { const g = document.querySelector('.js-plotly-plot');
                 const i = g.data.findIndex(d => d.meta && d.meta.role === role);
                 if (i < 0) return null;
                 const f = g._fullData[i];
                 const arr = a => a == null ? null : Array.from(a, v => (v === null || v === undefined) ? null : Number(v));
                 return {x: arr(f.x), y: arr(f.y), z: arr(f.z), meta: g.data[i].meta}; }""", role)

    def step_slider(self, k: int) -> str:
        """Animate to the frame slider step ``k`` names (as a click on the slider does); its name."""
        return self.page.evaluate(
            """async (k) => { const g = document.querySelector('.js-plotly-plot');
                 const name = g.layout.sliders[0].steps[k].args[0][0];
                 await Plotly.animate(g, [name], {mode: 'immediate', frame: {duration: 0, redraw: true},
                                                  transition: {duration: 0}});
                 return name; }""", k)
