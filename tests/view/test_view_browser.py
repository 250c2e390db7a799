"""The view in a real browser: headless Chromium (the system package) driven by Playwright loads
the page from disk with every network request refused; skipped where no Chromium is installed."""

from __future__ import annotations

import io

import numpy as np
import pytest

from gcs_planner.figures.view import build_view_figure, write_view_html
from gcs_planner.figures.view_input import load_view_input
from conftest import LoadedPage
from record_fixture import truth_flown, write_record

pytestmark = pytest.mark.timeout(900)  # page loads on a shared 2-core machine; no timing is asserted


@pytest.fixture(scope="module")
def plan_page(default_result, browser_context, tmp_path_factory):
    from typer.testing import CliRunner

    from gcs_planner.cli.app import app

    _, path = default_result
    html = tmp_path_factory.mktemp("html") / "plan.html"
    r = CliRunner().invoke(app, ["view", str(path), "-o", str(html)])  # the bar's command, default frames
    assert r.exit_code == 0, r.output
    return LoadedPage(browser_context, html)


def test_default_scenario_loads_offline_with_5_paths_and_11_zones(plan_page, browser_context, capsys):
    plan_page.report_timing(capsys, "default plan page (121 frames)")
    assert plan_page.timing_ms["drawn"] <= plan_page.timing_ms["framed"]
    roles = plan_page.roles()
    assert roles.count("path") == 5 and roles.count("zone") == 11
    for role in ("terrain", "start", "goal", "now", "now_top", "now_altitude"):
        assert role in roles
    assert plan_page.errors == []
    assert browser_context.remote_requests == []
    n_frames = plan_page.page.evaluate("() => document.querySelector('.js-plotly-plot')._transitionData._frames.length")
    assert n_frames == 121


def test_slider_moves_the_vehicles_to_the_plans_positions(plan_page, default_result):
    plan, _ = default_result
    before = plan_page.trace("now")
    np.testing.assert_allclose(np.stack([before["x"], before["y"], before["z"]], axis=1), plan.waypoints_m[:, 0])
    for k in (37, 120):
        name = plan_page.step_slider(k)
        now, top = plan_page.trace("now"), plan_page.trace("now_top")
        t = now["meta"]["t_s"]
        assert name == f"{t:.2f}"
        want = plan.position_at(t)
        np.testing.assert_allclose(np.stack([now["x"], now["y"], now["z"]], axis=1), want, atol=1e-6)
        np.testing.assert_allclose(np.stack([top["x"], top["y"]], axis=1), want[:, :2], atol=1e-6)
        box = plan_page.page.evaluate("() => document.querySelector('.js-plotly-plot').layout.annotations"
                                      ".find(a => a.name === 'instant').text")
        assert f"t = {t:6.1f} s" in box
    assert plan_page.trace("now")["meta"]["t_s"] == pytest.approx(plan.arrival_time_s)
    assert plan_page.errors == []


def _variance_of(png: bytes) -> tuple[float, int]:
    from PIL import Image

    im = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    return float(im.std()), len(np.unique(im.reshape(-1, 3), axis=0))


def test_screenshot_is_not_blank(plan_page, tmp_path):
    plan_page.step_slider(60)
    png = plan_page.page.screenshot(path=str(tmp_path / "plan.png"))
    std, colours = _variance_of(png)
    assert std > 20 and colours > 500
    # the 3-D scene itself drew (WebGL): its canvas region is not one flat colour
    box = plan_page.page.locator(".gl-container canvas").first.bounding_box()
    assert box and box["width"] > 300
    region = plan_page.page.screenshot(clip=box)
    assert _variance_of(region)[0] > 10


def test_record_page_moves_flown_markers(default_result, browser_context, tmp_path, capsys):
    plan, path = default_result
    vi = load_view_input(write_record(plan, path, tmp_path / "rec"))
    html = tmp_path / "record.html"
    write_view_html(build_view_figure(vi, n_frames=9), html)
    page = LoadedPage(browser_context, html)
    page.report_timing(capsys, "flight record page (9 frames)")
    roles = page.roles()
    assert roles.count("flown") == 5 and roles.count("traffic") == 2 and "events" in roles
    page.step_slider(4)
    f = page.trace("flown_now")
    t = f["meta"]["t_s"]
    for i in range(5):
        want = truth_flown(plan, i, t)
        got = np.array([f["x"][i], f["y"][i], f["z"][i]], dtype=float)
        if want is None:
            assert np.all(np.isnan(got))
        else:
            np.testing.assert_allclose(got, want, atol=1e-2)
    page.page.screenshot(path=str(tmp_path / "record.png"))
    assert page.errors == [] and browser_context.remote_requests == []
