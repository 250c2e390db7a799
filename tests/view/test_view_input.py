"""The view's readers and figure, without a browser: result JSON, export folder, flight record."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from gcs_planner.cli.app import app
from gcs_planner.errors import PlanFileError
from gcs_planner.figures.view import build_view_figure, instant_text, separations_m, zone_distances_m
from gcs_planner.figures.view_input import load_view_input, node_lags_s
from record_fixture import FLY_S, LAG_S, truth_flown, write_record


def _roles(fig) -> list[str]:
    return [t.meta["role"] for t in fig.data]


def test_result_figure_has_every_layer_and_frames_on_the_plan_clock(default_result):
    plan, path = default_result
    vi = load_view_input(path)
    assert vi.kind == "result" and vi.plan.n_vehicles == 5
    fig = build_view_figure(vi, n_frames=11)
    roles = _roles(fig)
    assert roles.count("path") == 5 and roles.count("zone") == 11 and roles.count("zone_top") == 11
    for role in ("terrain", "start", "goal", "now", "now_top", "now_altitude", "cursor"):
        assert role in roles
    assert len(fig.frames) == 11
    now = roles.index("now")
    for fr in fig.frames:
        tr = next(d for d in fr.data if d.meta["role"] == "now")
        p = plan.position_at(tr.meta["t_s"])
        np.testing.assert_allclose(np.stack([tr.x, tr.y, tr.z], axis=1), p)
        assert now in fr.traces
    assert fig.frames[-1].data[0].meta["t_s"] == pytest.approx(plan.arrival_time_s)
    # the instant box of each frame names the closest pair of that instant
    last = fig.frames[-1].layout.annotations[-1].text
    d = separations_m(plan.waypoints_m[:, -1])
    assert f"min separation {d.min():.0f} m" in last


def test_instant_text_nearest_zone_and_vehicle():
    from gcs_planner.plan import GeoOrigin, NoFlyZoneM, Plan

    plan = Plan(scenario_name="t", origin=GeoOrigin(lat_deg=47.0, lon_deg=8.0, alt_m=400.0),
                waypoints_m=np.zeros((3, 2, 3)) + np.arange(2)[None, :, None], times_s=np.array([0.0, 1.0]),
                nfz=(NoFlyZoneM(x_m=100.0, y_m=0.0, radius_m=30.0, height_m=50.0),
                     NoFlyZoneM(x_m=0.0, y_m=-500.0, radius_m=10.0, height_m=50.0)), safety_distance_m=100.0)
    p = np.array([[0.0, 0.0, 10.0], [0.0, 60.0, 10.0], [100.0, 0.0, 80.0]])
    zd = zone_distances_m(p, plan)
    assert zd[0, 0] == pytest.approx(70.0) and zd[2, 0] == pytest.approx(30.0)  # above the top: 30 m
    text = instant_text(plan, 3.0, p, ["A", "B", "C"])
    assert "min separation 60 m (A-B)" in text and "<b>below</b>" in text
    assert "C · nearest B" not in text and "zone Z1    30 m" in text


def test_export_folder_marks_every_item_and_fence(default_result, default_export):
    plan, _ = default_result
    vi = load_view_input(default_export)
    assert vi.kind == "export" and vi.plan is not None and len(vi.missions) == 5
    m = vi.missions[0]
    assert any("NAV_TAKEOFF (22)" in lab for lab in m.labels)
    assert any("DO_CHANGE_SPEED (178)" in lab and "m/s" in lab for lab in m.labels)
    # the waypoints sit on the plan's nodes (relative altitudes turned back into the plan frame)
    for node in plan.waypoints_m[0, 1:-1]:
        assert np.min(np.linalg.norm(m.xyz_m - node, axis=1)) < 0.5
    assert len(vi.fences) == 11 and all(f.kind == "circle" and f.exclusion for f in vi.fences)
    assert sorted(f.radius_m for f in vi.fences) == sorted(z.radius_m for z in plan.nfz)
    roles = _roles(build_view_figure(vi, n_frames=3))
    assert roles.count("mission_items") == 5 and roles.count("fence") == 11


def test_export_without_its_plan_draws_missions_only(default_export, tmp_path):
    import shutil

    folder = tmp_path / "moved"
    shutil.copytree(default_export, folder)
    tree = json.loads((folder / "fleet.json").read_text())
    tree["source"]["path"] = "nowhere/result.json"
    (folder / "fleet.json").write_text(json.dumps(tree))
    vi = load_view_input(folder)
    assert vi.plan is None and any("--plan" in n for n in vi.notes)
    fig = build_view_figure(vi)
    assert not fig.frames and _roles(fig).count("mission_items") == 5


def test_record_folder_tracks_traffic_events_and_lag(default_result, tmp_path):
    plan, path = default_result
    rec = write_record(plan, path, tmp_path / "rec")
    vi = load_view_input(rec)
    assert vi.kind == "record" and [t.sysid for t in vi.tracks] == [1, 2, 3, 4, 5]
    assert vi.tracks[0].columns["mode"][0] == "OFFBOARD"
    assert {t.ident for t in vi.traffic} == {"ABC123", "DEF456"}
    b = next(t for t in vi.traffic if t.ident == "DEF456")  # geodetic columns only -> the plan's ENU
    np.testing.assert_allclose(b.xyz_m[0], [6000.0, 8000.0, 900.0], atol=0.05)
    assert [e.kind for e in vi.events] == ["state", "failsafe", "replan"]
    assert vi.events[1].sysid == 3 and vi.events[1].text == "link lost 3.0 s" and vi.events[2].sysid is None
    assert any("events.jsonl: line 4" in n for n in vi.notes)  # the torn last line
    assert any("uav3.csv: 1 incomplete row" in n for n in vi.notes)
    # lag behind the plan: vehicle 2 flies 2 s late; nodes after the record's end are NaN
    for i, tr in enumerate(vi.tracks):
        lag = node_lags_s(plan, tr, i)
        reached = plan.times_s + LAG_S[i] <= (plan.arrival_time_s if i == 0 else FLY_S) + 1e-9
        assert np.all(np.isfinite(lag[reached]))
        np.testing.assert_allclose(lag[reached], LAG_S[i], atol=0.11)
        assert np.all(np.isnan(lag[~reached][1:]))  # the first unreached node may still be close
    fig = build_view_figure(vi, n_frames=9)
    roles = _roles(fig)
    assert roles.count("flown") == 5 and roles.count("traffic") == 2 and "events" in roles
    ev = fig.data[roles.index("events")]
    assert list(ev.x) == [5.0, 20.0, 25.0] and "failsafe sysid 3: link lost 3.0 s" in ev.customdata
    for fr in fig.frames:
        f = next(d for d in fr.data if d.meta["role"] == "flown_now")
        t = f.meta["t_s"]
        for i in range(5):
            want = truth_flown(plan, i, t)
            got = np.array([f.x[i], f.y[i], f.z[i]], dtype=float)
            if want is None:
                assert np.all(np.isnan(got))
            else:
                np.testing.assert_allclose(got, want, atol=1e-2)  # the CSV keeps mm
    assert "lag +2.0 s" in fig.frames[4].layout.annotations[-1].text


def test_record_without_a_plan_is_one_line_error(tmp_path):
    (tmp_path / "uav1.csv").write_text("t_s,plan_t_s,x_m,y_m,z_m\n0,0,0,0,0\n")
    with pytest.raises(PlanFileError, match="--plan"):
        load_view_input(tmp_path)


def test_cli_view_writes_one_offline_page(default_result, tmp_path):
    _, path = default_result
    out = tmp_path / "plan.html"
    r = CliRunner().invoke(app, ["view", str(path), "-o", str(out), "--frames", "5"])
    assert r.exit_code == 0, r.output
    assert "5 vehicles, 11 zones" in r.output
    html = out.read_text()
    import re

    assert "Plotly.newPlot" in html and "<script src=" not in html  # plotly.js inline, nothing fetched
    assert not re.search(r'<(script|link|img|iframe)[^>]+(src|href)="(https?:)?//', html)
    bad = CliRunner().invoke(app, ["view", str(tmp_path / "none.json")])
    assert bad.exit_code == 4 and "no such file" in bad.output and "Traceback" not in bad.output


def test_page_carries_plotlyjs_and_the_figure_packed(default_result, tmp_path):
    """The page embeds plotly's own bundle and the whole figure (data, layout, frames) gzip'ed +
    base64, which the page's loader unpacks: both decode back exactly, and the page is under
    half the size of plotly's plain self-contained page of the same figure."""
    import base64
    import gzip
    import re

    from plotly.offline import get_plotlyjs

    from gcs_planner.figures.view import write_view_html

    _, path = default_result
    fig = build_view_figure(load_view_input(path), n_frames=121)
    out = tmp_path / "plan.html"
    size = write_view_html(fig, out)
    html = out.read_text()
    assert size == len(html.encode("utf-8"))

    def unpack(name):
        m = re.search(rf'<script type="application/gzip" id="{name}">([A-Za-z0-9+/=]+)</script>', html)
        assert m, name
        return gzip.decompress(base64.b64decode(m.group(1))).decode("utf-8")

    assert unpack("gcs-plotlyjs") == get_plotlyjs()
    tree = json.loads(unpack("gcs-figure"))
    assert [d["meta"]["role"] for d in tree["data"]] == _roles(fig)
    assert len(tree["frames"]) == 121 and tree["frames"][-1]["name"] == fig.frames[-1].name
    assert tree["config"]["displaylogo"] is False
    plain = fig.to_html(include_plotlyjs=True, full_html=True)
    assert size < len(plain.encode("utf-8")) / 2
