"""The interactive view of a plan, an export or a flight record: one self-contained HTML page.

Built with plotly (the JavaScript library is embedded in the page, gzip'ed, with the figure: no
CDN, no tile server, it works offline; :func:`view_html`): a 3-D scene (terrain surface, no-fly cylinders, planned paths, start and goal slots), a
top view and an altitude-over-time panel, and a time slider with a play button on the plan's clock
(plotly frames) that moves every vehicle and writes the pairwise separations at that instant and
each vehicle's nearest vehicle and zone into the box at the top left.  For an export folder the
mission items are markers with their commands and the fences are drawn in the top view; for a
flight record the flown tracks sit beside the planned ones, with the traffic, the events on the
time axis and each vehicle's lag behind the plan.

Every trace carries ``meta = {"role": ...}`` (``terrain``, ``zone``, ``path``, ``start``, ``goal``,
``now``, ...; animated ones also ``"t_s"``) so a page can be checked by reading the figure back.
Frame: the plan's local ENU [m] (x east, y north, z up above the origin's altitude).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import plotly.graph_objects as go

from gcs_planner.figures.view_input import ViewInput, node_lags_s
from gcs_planner.plan import Plan

PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf",
           "#bcbd22", "#7f7f7f")
ZONE_COLOUR = "#c0392b"
TRAFFIC_COLOUR = "#444444"
MAX_INFO_ROWS = 12  # vehicles listed in the instant box (the closest first beyond that)

# subplot domains in paper coordinates
SCENE_X, SCENE_Y = (0.08, 0.58), (0.0, 1.0)
TOP_X, TOP_Y = (0.62, 1.0), (0.47, 1.0)
ALT_X, ALT_Y = (0.62, 1.0), (0.10, 0.37)


def _colour(i: int) -> str:
    return PALETTE[i % len(PALETTE)]


def zone_distances_m(p_m: np.ndarray, plan: Plan) -> np.ndarray:
    """(M, Z + P) distance [m] from each position (M, 3) to each no-fly cylinder, then each
    polygon prism (0 inside; over or under a prism counts the height to its ceiling / floor)."""
    cols = [np.zeros((len(p_m), 0))]
    if plan.nfz:
        c = np.array([[z.x_m, z.y_m, z.radius_m, z.height_m] for z in plan.nfz])
        dh = np.maximum(np.hypot(p_m[:, None, 0] - c[None, :, 0], p_m[:, None, 1] - c[None, :, 1]) - c[None, :, 2], 0.0)
        dv = np.maximum(p_m[:, None, 2] - c[None, :, 3], 0.0)
        cols.append(np.hypot(dh, dv))
    if plan.polygons and len(p_m):
        from gcs_planner.model.polygons import polygon_set, signed_distance_m

        ps = polygon_set(plan.polygons)
        dh = np.maximum(signed_distance_m(p_m[:, :2], ps), 0.0)
        dv = np.maximum(np.maximum(p_m[:, None, 2] - ps.ceiling, ps.floor - p_m[:, None, 2]), 0.0)
        cols.append(np.hypot(dh, dv))
    elif plan.polygons:
        cols.append(np.zeros((0, len(plan.polygons))))
    return np.concatenate(cols, axis=1)


def zone_names(plan: Plan) -> list[str]:
    """The labels of :func:`zone_distances_m`'s columns: ``Z<k>`` for the cylinders, the name or
    ``P<k>`` for the polygon prisms."""
    return [f"Z{k + 1}" for k in range(len(plan.nfz))] + [z.name or f"P{k + 1}" for k, z in enumerate(plan.polygons)]


def separations_m(p_m: np.ndarray) -> np.ndarray:
    """(M, M) pairwise 3-D separations [m] of positions (M, 3); inf on the diagonal."""
    d = np.linalg.norm(p_m[:, None, :] - p_m[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    return d


def instant_text(plan: Plan, t_s: float, p_m: np.ndarray, names: list[str], *, what: str = "planned",
                 lags_s: np.ndarray | None = None) -> str:
    """The instant box: time, the closest pair against the safety distance, and per vehicle its
    nearest vehicle and zone (rows with NaN positions, i.e. not flying, are left out)."""
    ok = np.all(np.isfinite(p_m), axis=1)
    idx = np.flatnonzero(ok)
    lines = [f"<b>t = {t_s:6.1f} s</b> ({what} positions)"]
    if len(idx) >= 2:
        d = separations_m(p_m[idx])
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        flag = " <b>below</b>" if d[i, j] < plan.safety_distance_m else ""
        lines.append(f"min separation {d[i, j]:.0f} m ({names[idx[i]]}-{names[idx[j]]}), "
                     f"safety {plan.safety_distance_m:.0f} m{flag}")
    zd = zone_distances_m(p_m[idx], plan) if len(idx) else np.zeros((0, 0))
    znames = zone_names(plan)
    nearest = np.min(d, axis=1) if len(idx) >= 2 else np.full(len(idx), np.inf)
    order = np.argsort(nearest, kind="stable")[:MAX_INFO_ROWS] if len(idx) > MAX_INFO_ROWS else range(len(idx))
    for r in order:
        parts = [f"{names[idx[r]]:>5}"]
        if len(idx) >= 2:
            parts.append(f"nearest {names[idx[int(np.argmin(d[r]))]]} {nearest[r]:5.0f} m")
        if zd.shape[1]:
            k = int(np.argmin(zd[r]))
            parts.append(f"zone {znames[k]} {zd[r, k]:5.0f} m")
        if lags_s is not None and np.isfinite(lags_s[idx[r]]):
            parts.append(f"lag {lags_s[idx[r]]:+.1f} s")
        lines.append(" · ".join(parts))
    if len(idx) > MAX_INFO_ROWS:
        lines.append(f"... {len(idx) - MAX_INFO_ROWS} more (closest shown)")
    return "<br>".join(lines)


def _extent(vi: ViewInput) -> tuple[float, float, float, float]:
    plan = vi.plan
    b = plan.scenario.get("bounds") if plan and isinstance(plan.scenario, dict) else None
    if isinstance(b, dict) and all(k in b for k in ("x_min_m", "x_max_m", "y_min_m", "y_max_m")):
        return float(b["x_min_m"]), float(b["x_max_m"]), float(b["y_min_m"]), float(b["y_max_m"])
    pts = [np.zeros((0, 2))]
    if plan:
        pts.append(plan.waypoints_m[..., :2].reshape(-1, 2))
        pts += [np.array([[z.x_m - z.radius_m, z.y_m - z.radius_m], [z.x_m + z.radius_m, z.y_m + z.radius_m]])
                for z in plan.nfz]
        pts += [np.asarray(z.outer_m, dtype=float) for z in plan.polygons]
        if plan.area_m:
            pts.append(np.asarray(plan.area_m, dtype=float))
    pts += [m.xyz_m[:, :2] for m in vi.missions] + [t.xyz_m[:, :2] for t in vi.tracks]
    p = np.vstack(pts)
    if len(p) == 0:
        return -100.0, 100.0, -100.0, 100.0
    pad = 0.05 * float(np.ptp(p, axis=0).max() or 100.0)
    return float(p[:, 0].min() - pad), float(p[:, 0].max() + pad), float(p[:, 1].min() - pad), float(p[:, 1].max() + pad)


def _terrain(vi: ViewInput):
    if vi.plan is None:
        return None
    from mission_io.convert import plan_terrain

    return plan_terrain(vi.plan)


def _ground(terrain, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    if terrain is None:
        return np.zeros(np.shape(x))
    return np.asarray(terrain.height_m(x, y), dtype=float).reshape(np.shape(x))


def _xyz_hover(label: str) -> str:
    return (f"{label}<br>x %{{x:.0f}} m E, y %{{y:.0f}} m N<br>z %{{z:.0f}} m above origin"
            "<br>%{customdata}<extra></extra>")


class _Builder:
    """Collects the traces (3-D scene, top view ``x/y``, altitude panel ``x2/y2``) and the frames."""

    def __init__(self, vi: ViewInput, n_frames: int):
        self.vi, self.plan = vi, vi.plan
        self.fig = go.Figure()
        self.terrain = _terrain(vi)
        self.extent = _extent(vi)
        self.n_frames = n_frames
        self.names = ([f"UAV{s}" for s in self.plan.vehicle_sysids] if self.plan
                      else [m.name.upper() for m in vi.missions])
        self.origin_alt_m = vi.origin.alt_m

    def add(self, trace: Any, role: str, **meta: Any) -> int:
        trace.meta = {"role": role, **meta}
        self.fig.add_trace(trace)
        return len(self.fig.data) - 1

    # -- static layers ------------------------------------------------------------------------

    def terrain_layers(self) -> None:
        x0, x1, y0, y1 = self.extent
        gx, gy = np.meshgrid(np.linspace(x0, x1, 70), np.linspace(y0, y1, 70))
        gz = _ground(self.terrain, gx, gy)
        amsl = gz + self.origin_alt_m
        scale = [[0, "#e8f0d8"], [0.5, "#c9b98f"], [1, "#8c7a5b"]]
        self.add(go.Surface(x=gx, y=gy, z=gz, colorscale=scale, showscale=False, opacity=0.9, name="terrain",
                            customdata=amsl, hovertemplate="terrain<br>x %{x:.0f} m E, y %{y:.0f} m N<br>"
                            "ground %{z:.0f} m above origin (%{customdata:.0f} m AMSL)<extra></extra>",
                            lighting={"ambient": 0.75, "diffuse": 0.5}, showlegend=False), "terrain")
        self.add(go.Contour(x=gx[0], y=gy[:, 0], z=gz, colorscale=scale, showscale=False, opacity=0.75,
                            contours={"coloring": "fill", "showlines": True}, line={"width": 0.5, "color": "#9c8c6c"},
                            hovertemplate="ground %{z:.0f} m above origin<extra></extra>", name="terrain",
                            showlegend=False, xaxis="x", yaxis="y"), "terrain_top")

    def zones(self) -> None:
        if not self.plan:
            return
        th = np.linspace(0, 2 * np.pi, 48)
        z_floor = float(np.min(_ground(self.terrain, *np.meshgrid(np.linspace(self.extent[0], self.extent[1], 20),
                                                                   np.linspace(self.extent[2], self.extent[3], 20)))))
        for k, z in enumerate(self.plan.nfz):
            text = (f"no-fly zone Z{k + 1}<br>centre ({z.x_m:.0f}, {z.y_m:.0f}) m<br>radius {z.radius_m:.0f} m,"
                    f" top {z.height_m:.0f} m above origin")
            cx, cy = z.x_m + z.radius_m * np.cos(th), z.y_m + z.radius_m * np.sin(th)
            self.add(go.Surface(x=np.vstack([cx, cx]), y=np.vstack([cy, cy]),
                                z=np.vstack([np.full_like(th, z_floor), np.full_like(th, z.height_m)]),
                                colorscale=[[0, ZONE_COLOUR], [1, ZONE_COLOUR]], showscale=False, opacity=0.28,
                                hovertemplate=text + "<extra></extra>", name="no-fly zones", showlegend=k == 0,
                                legendgroup="zones", legendgrouptitle_text=None), "zone", index=k)
            self.add(go.Scatter(x=cx, y=cy, fill="toself", fillcolor="rgba(192,57,43,0.25)", mode="lines",
                                line={"color": ZONE_COLOUR, "width": 1}, hoveron="fills", text=text,
                                hovertemplate="%{text}<extra></extra>", name=f"Z{k + 1}", showlegend=False,
                                legendgroup="zones", xaxis="x", yaxis="y"), "zone_top", index=k)
            self.fig.add_annotation(x=z.x_m, y=z.y_m, text=f"Z{k + 1}", showarrow=False, xref="x", yref="y",
                                    font={"size": 10, "color": "#7b241c"})
        self.polygon_zones(z_floor)

    def polygon_zones(self, z_floor: float) -> None:
        """The polygon prisms: a wall surface per ring (outer and holes) from the floor (or the
        lowest ground) to the ceiling; in the top view one filled path whose holes stay open
        (outer counter-clockwise, holes clockwise: the non-zero fill rule leaves them out); the
        operating area as a dashed loop in both."""
        for k, z in enumerate(self.plan.polygons):
            name = z.name or f"P{k + 1}"
            lo = z_floor if z.floor_m is None else z.floor_m
            text = (f"no-fly zone {name} (polygon, {len(z.outer_m)} vertices, {len(z.holes_m)} holes)<br>"
                    f"floor {'ground' if z.floor_m is None else f'{z.floor_m:.0f} m'}, ceiling {z.ceiling_m:.0f} m"
                    " above origin")
            tx, ty = [], []
            for ring in z.rings():
                r = np.asarray(ring + ring[:1], dtype=float)
                self.add(go.Surface(x=np.vstack([r[:, 0], r[:, 0]]), y=np.vstack([r[:, 1], r[:, 1]]),
                                    z=np.vstack([np.full(len(r), lo), np.full(len(r), z.ceiling_m)]),
                                    colorscale=[[0, ZONE_COLOUR], [1, ZONE_COLOUR]], showscale=False, opacity=0.28,
                                    hovertemplate=text + "<extra></extra>", name="no-fly zones",
                                    showlegend=not self.plan.nfz and k == 0 and ring is z.outer_m,
                                    legendgroup="zones"), "polygon_zone", index=k)
                tx += [*r[:, 0], None]
                ty += [*r[:, 1], None]
            self.add(go.Scatter(x=tx, y=ty, fill="toself", fillcolor="rgba(192,57,43,0.25)", mode="lines",
                                line={"color": ZONE_COLOUR, "width": 1}, hoveron="fills", text=text,
                                hovertemplate="%{text}<extra></extra>", name=name, showlegend=False,
                                legendgroup="zones", xaxis="x", yaxis="y"), "polygon_zone_top", index=k)
            c = np.asarray(z.outer_m, dtype=float).mean(axis=0)
            self.fig.add_annotation(x=float(c[0]), y=float(c[1]), text=name, showarrow=False, xref="x", yref="y",
                                    font={"size": 10, "color": "#7b241c"})
        if self.plan.area_m:
            a = np.asarray(self.plan.area_m + self.plan.area_m[:1], dtype=float)
            line = {"color": "#2e8b57", "width": 2, "dash": "dash"}
            self.add(go.Scatter3d(x=a[:, 0], y=a[:, 1], z=np.full(len(a), z_floor), mode="lines", line=line,
                                  name="operating area", hovertemplate="operating area<extra></extra>"), "area")
            self.add(go.Scatter(x=a[:, 0], y=a[:, 1], mode="lines", line=line, name="operating area",
                                showlegend=False, hovertemplate="operating area<extra></extra>", xaxis="x", yaxis="y"),
                     "area_top")

    def paths(self) -> None:
        plan = self.plan
        if not plan:
            return
        dash = "dash" if self.vi.kind == "record" else "solid"
        for i, name in enumerate(self.names):
            wp, c = plan.waypoints_m[i], _colour(i)
            g = _ground(self.terrain, wp[:, 0], wp[:, 1])
            info = [f"node {k}, plan t {t:.1f} s, {z - gz:.0f} m above ground" for k, (t, z, gz)
                    in enumerate(zip(plan.times_s, wp[:, 2], g))]
            lg = f"v{i}"
            self.add(go.Scatter3d(x=wp[:, 0], y=wp[:, 1], z=wp[:, 2], mode="lines+markers", name=f"{name} plan",
                                  line={"color": c, "width": 5, "dash": dash}, marker={"size": 2.5, "color": c},
                                  customdata=info, hovertemplate=_xyz_hover(f"{name} planned"), legendgroup=lg),
                     "path", vehicle=i)
            self.add(go.Scatter(x=wp[:, 0], y=wp[:, 1], mode="lines+markers", line={"color": c, "width": 2, "dash": dash},
                                marker={"size": 4, "color": c}, customdata=info, showlegend=False, legendgroup=lg,
                                hovertemplate=f"{name} planned<br>x %{{x:.0f}} m E, y %{{y:.0f}} m N<br>"
                                "%{customdata}<extra></extra>", xaxis="x", yaxis="y"), "path_top", vehicle=i)
            tt = np.linspace(plan.times_s[0], plan.times_s[-1], 150)
            p = plan.position_at(tt)[i]
            self.add(go.Scatter(x=plan.times_s, y=wp[:, 2], mode="lines+markers", line={"color": c, "width": 2, "dash": dash},
                                marker={"size": 4}, showlegend=False, legendgroup=lg, xaxis="x2", yaxis="y2",
                                hovertemplate=f"{name} planned<br>plan t %{{x:.1f}} s<br>z %{{y:.0f}} m above origin"
                                "<extra></extra>"), "altitude", vehicle=i)
            self.add(go.Scatter(x=tt, y=_ground(self.terrain, p[:, 0], p[:, 1]), mode="lines",
                                line={"color": c, "width": 1, "dash": "dot"}, showlegend=False, legendgroup=lg,
                                xaxis="x2", yaxis="y2", opacity=0.7,
                                hovertemplate=f"ground under {name}<br>plan t %{{x:.1f}} s<br>%{{y:.0f}} m above origin"
                                "<extra></extra>"), "ground_profile", vehicle=i)
        for role, k, symbol in (("start", 0, "diamond"), ("goal", -1, "square")):
            p = plan.waypoints_m[:, k]
            info = [f"{role} slot of {n}" for n in self.names]
            self.add(go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="markers", name=f"{role} slots",
                                  marker={"size": 5, "symbol": symbol, "color": [_colour(i) for i in range(len(p))],
                                          "line": {"color": "black", "width": 1}},
                                  customdata=info, hovertemplate=_xyz_hover(role)), role)
            self.add(go.Scatter(x=p[:, 0], y=p[:, 1], mode="markers", showlegend=False, customdata=info,
                                marker={"size": 9, "symbol": symbol, "color": [_colour(i) for i in range(len(p))],
                                        "line": {"color": "black", "width": 1}}, xaxis="x", yaxis="y",
                                hovertemplate="%{customdata}<br>x %{x:.0f} m E, y %{y:.0f} m N<extra></extra>"),
                     f"{role}_top")

    def missions(self) -> None:
        for m in self.vi.missions:
            i = next((k for k, s in enumerate(self.plan.vehicle_sysids) if s == m.sysid), m.sysid - 1) \
                if self.plan else m.sysid - 1
            c, p = _colour(i), m.xyz_m
            self.add(go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="markers", name=f"{m.name} mission items",
                                  marker={"size": 4, "symbol": "circle-open", "color": c}, customdata=list(m.labels),
                                  hovertemplate=_xyz_hover(f"{m.name} (sysid {m.sysid})")), "mission_items", sysid=m.sysid)
            self.add(go.Scatter(x=p[:, 0], y=p[:, 1], mode="markers", showlegend=False, customdata=list(m.labels),
                                marker={"size": 8, "symbol": "circle-open", "color": c, "line": {"width": 2}},
                                hovertemplate=f"{m.name} (sysid {m.sysid})<br>x %{{x:.0f}} m E, y %{{y:.0f}} m N"
                                "<br>%{customdata}<extra></extra>", xaxis="x", yaxis="y"), "mission_items_top",
                     sysid=m.sysid)
        th = np.linspace(0, 2 * np.pi, 64)
        for f in self.vi.fences:
            if f.kind == "circle":
                x, y = f.xy_m[0, 0] + f.radius_m * np.cos(th), f.xy_m[0, 1] + f.radius_m * np.sin(th)
                what = f"fence circle, radius {f.radius_m:.0f} m"
            else:
                x, y = np.append(f.xy_m[:, 0], f.xy_m[0, 0]), np.append(f.xy_m[:, 1], f.xy_m[0, 1])
                what = f"fence polygon, {len(f.xy_m)} vertices"
            kind = "exclusion (keep out)" if f.exclusion else "inclusion (keep in)"
            owners = ", ".join(f"sysid {s}" for s in f.sysids)
            self.add(go.Scatter(x=x, y=y, mode="lines", line={"color": "#6c3483" if f.exclusion else "#1e8449",
                                                              "width": 1.5, "dash": "dot"},
                                showlegend=False, text=[f"{what}, {kind}<br>on {owners}"] * len(x),
                                hovertemplate="%{text}<extra></extra>", xaxis="x", yaxis="y"), "fence")

    def record(self) -> None:
        plan, vi = self.plan, self.vi
        for tr in vi.tracks:
            i = self._vehicle_index(tr.sysid)
            c, p = _colour(i), tr.xyz_m
            name = self.names[i] if i < len(self.names) else f"UAV{tr.sysid}"
            info = [f"plan t {a:.1f} s, record t {b:.1f} s" for a, b in zip(tr.plan_t_s, tr.t_s)]
            self.add(go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="lines", name=f"{name} flown",
                                  line={"color": c, "width": 3}, customdata=info,
                                  hovertemplate=_xyz_hover(f"{name} flown")), "flown", sysid=tr.sysid)
            self.add(go.Scatter(x=p[:, 0], y=p[:, 1], mode="lines", line={"color": c, "width": 2.5}, showlegend=False,
                                customdata=info, xaxis="x", yaxis="y", hovertemplate=f"{name} flown<br>x %{{x:.0f}} m E,"
                                " y %{y:.0f} m N<br>%{customdata}<extra></extra>"), "flown_top", sysid=tr.sysid)
            self.add(go.Scatter(x=tr.plan_t_s, y=p[:, 2], mode="lines", line={"color": c, "width": 2.5},
                                showlegend=False, xaxis="x2", yaxis="y2", hovertemplate=f"{name} flown<br>plan t "
                                "%{x:.1f} s<br>z %{y:.0f} m above origin<extra></extra>"), "flown_altitude", sysid=tr.sysid)
            if i < plan.n_vehicles:
                lag = node_lags_s(plan, tr, i)
                wp = plan.waypoints_m[i]
                self.add(go.Scatter3d(x=wp[:, 0], y=wp[:, 1], z=wp[:, 2], mode="markers", showlegend=False,
                                      marker={"size": 4, "color": c, "symbol": "x"},
                                      customdata=[f"node {k}: lag behind the plan {v:+.1f} s" for k, v in enumerate(lag)],
                                      hovertemplate=_xyz_hover(f"{name}")), "node_lag", sysid=tr.sysid,
                         lag_s=[None if not np.isfinite(v) else float(v) for v in lag])
        for tt in vi.traffic:
            p = tt.xyz_m
            info = [f"plan t {a:.1f} s" for a in tt.plan_t_s]
            self.add(go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="lines", name=f"traffic {tt.ident}",
                                  line={"color": TRAFFIC_COLOUR, "width": 2, "dash": "dot"}, customdata=info,
                                  hovertemplate=_xyz_hover(f"traffic {tt.ident}")), "traffic", ident=tt.ident)
            self.add(go.Scatter(x=p[:, 0], y=p[:, 1], mode="lines", line={"color": TRAFFIC_COLOUR, "width": 1.5,
                                                                            "dash": "dot"},
                                showlegend=False, customdata=info, xaxis="x", yaxis="y",
                                hovertemplate=f"traffic {tt.ident}<br>x %{{x:.0f}} m E, y %{{y:.0f}} m N<br>"
                                "%{customdata}<extra></extra>"), "traffic_top", ident=tt.ident)
        if vi.events:
            top = float(np.nanmax(plan.waypoints_m[..., 2])) * 1.05
            ev = vi.events
            colours = ["#c0392b" if "fail" in e.kind.lower() else "#8e44ad" if "replan" in e.kind.lower() else "#555"
                       for e in ev]
            self.add(go.Scatter(x=[e.plan_t_s for e in ev], y=[top] * len(ev), mode="markers+text",
                                marker={"symbol": "triangle-down", "size": 11, "color": colours},
                                text=[e.kind for e in ev], textposition="top center", textfont={"size": 9},
                                customdata=[f"{e.kind}{'' if e.sysid is None else f' sysid {e.sysid}'}: {e.text}"
                                            for e in ev], showlegend=False, xaxis="x2", yaxis="y2",
                                hovertemplate="plan t %{x:.1f} s<br>%{customdata}<extra></extra>"), "events",
                     kinds=[e.kind for e in ev])

    def _vehicle_index(self, sysid: int) -> int:
        sysids = self.plan.vehicle_sysids
        return sysids.index(sysid) if sysid in sysids else len(sysids) + sysid

    # -- the animated layer ------------------------------------------------------------------

    def _flown_at(self, t_s: float) -> np.ndarray:
        """(M, 3) flown positions at plan time ``t_s`` (NaN where a vehicle has no sample then)."""
        out = np.full((self.plan.n_vehicles, 3), np.nan)
        for tr in self.vi.tracks:
            i = self._vehicle_index(tr.sysid)
            if i < len(out) and len(tr.plan_t_s) and tr.plan_t_s[0] <= t_s <= tr.plan_t_s[-1]:
                out[i] = [np.interp(t_s, tr.plan_t_s, tr.xyz_m[:, a]) for a in range(3)]
        return out

    def _lag_now(self, t_s: float, flown: np.ndarray) -> np.ndarray:
        """(M,) lag [s]: plan time now minus the plan time whose planned position is nearest the flown one."""
        grid = np.linspace(self.plan.times_s[0], self.plan.times_s[-1], 1500)
        planned = self.plan.position_at(grid)  # (M, G, 3)
        d = np.linalg.norm(planned - flown[:, None, :], axis=2)
        lag = t_s - grid[np.argmin(np.where(np.isfinite(d), d, np.inf), axis=1)]
        return np.where(np.all(np.isfinite(flown), axis=1), lag, np.nan)

    def animated(self) -> tuple[list[int], list[go.Frame], np.ndarray]:
        plan = self.plan
        t_end = max([plan.arrival_time_s] + [float(tr.plan_t_s[-1]) for tr in self.vi.tracks if len(tr.plan_t_s)])
        times = np.linspace(0.0, t_end, self.n_frames)
        colours = [_colour(i) for i in range(plan.n_vehicles)]
        z_top = float(np.nanmax(plan.waypoints_m[..., 2])) * 1.1
        z_bot = float(np.nanmin(_ground(self.terrain, plan.waypoints_m[..., 0], plan.waypoints_m[..., 1])))

        def layer(t: float) -> list[Any]:
            p = plan.position_at(t)
            info = [f"{n} planned at plan t {t:.1f} s" for n in self.names]
            traces = [
                go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="markers+text", text=self.names,
                             textposition="top center", textfont={"size": 10},
                             marker={"size": 7, "color": colours, "line": {"color": "black", "width": 1.5}},
                             customdata=info, hovertemplate=_xyz_hover("%{text}"), name="vehicles now",
                             meta={"role": "now", "t_s": float(t)}),
                go.Scatter(x=p[:, 0], y=p[:, 1], mode="markers", marker={"size": 11, "color": colours,
                                                                         "line": {"color": "black", "width": 1.5}},
                           text=self.names, xaxis="x", yaxis="y", showlegend=False, meta={"role": "now_top", "t_s": float(t)},
                           hovertemplate="%{text} at plan t " + f"{t:.1f}" + " s<br>x %{x:.0f} m E, y %{y:.0f} m N"
                           "<extra></extra>"),
                go.Scatter(x=[t] * len(p), y=p[:, 2], mode="markers", marker={"size": 9, "color": colours,
                                                                              "line": {"color": "black", "width": 1}},
                           text=self.names, xaxis="x2", yaxis="y2", showlegend=False,
                           meta={"role": "now_altitude", "t_s": float(t)},
                           hovertemplate="%{text}<br>plan t %{x:.1f} s<br>z %{y:.0f} m above origin<extra></extra>"),
                go.Scatter(x=[t, t], y=[z_bot, z_top], mode="lines", line={"color": "black", "width": 1},
                           xaxis="x2", yaxis="y2", showlegend=False, hoverinfo="skip", meta={"role": "cursor", "t_s": float(t)}),
            ]
            if self.vi.kind == "record":
                f = self._flown_at(t)
                traces += [
                    go.Scatter3d(x=f[:, 0], y=f[:, 1], z=f[:, 2], mode="markers", name="flown now",
                                 marker={"size": 6, "color": colours, "symbol": "diamond-open"},
                                 text=self.names, hovertemplate="%{text} flown<br>x %{x:.0f} m E, y %{y:.0f} m N<br>"
                                 "z %{z:.0f} m above origin<extra></extra>", meta={"role": "flown_now", "t_s": float(t)}),
                    go.Scatter(x=f[:, 0], y=f[:, 1], mode="markers", xaxis="x", yaxis="y", showlegend=False,
                               marker={"size": 10, "color": colours, "symbol": "diamond-open", "line": {"width": 2}},
                               text=self.names, hovertemplate="%{text} flown<br>x %{x:.0f} m E, y %{y:.0f} m N"
                               "<extra></extra>", meta={"role": "flown_now_top", "t_s": float(t)}),
                ]
                q = np.array([[np.interp(t, tt.plan_t_s, tt.xyz_m[:, a]) for a in range(3)]
                              if len(tt.plan_t_s) and tt.plan_t_s[0] <= t <= tt.plan_t_s[-1] else [np.nan] * 3
                              for tt in self.vi.traffic]).reshape(-1, 3)
                ids = [tt.ident for tt in self.vi.traffic]
                traces += [
                    go.Scatter3d(x=q[:, 0], y=q[:, 1], z=q[:, 2], mode="markers", name="traffic now", text=ids,
                                 marker={"size": 5, "color": TRAFFIC_COLOUR, "symbol": "cross"},
                                 hovertemplate="traffic %{text}<br>x %{x:.0f} m E, y %{y:.0f} m N<br>z %{z:.0f} m"
                                 " above origin<extra></extra>", meta={"role": "traffic_now", "t_s": float(t)}),
                    go.Scatter(x=q[:, 0], y=q[:, 1], mode="markers", xaxis="x", yaxis="y", showlegend=False, text=ids,
                               marker={"size": 9, "color": TRAFFIC_COLOUR, "symbol": "x"},
                               hovertemplate="traffic %{text}<br>x %{x:.0f} m E, y %{y:.0f} m N<extra></extra>",
                               meta={"role": "traffic_now_top", "t_s": float(t)}),
                ]
            return traces

        def box(t: float) -> str:
            if self.vi.kind == "record" and self.vi.tracks:
                f = self._flown_at(t)
                return instant_text(plan, t, f, self.names, what="flown", lags_s=self._lag_now(t, f))
            return instant_text(plan, t, plan.position_at(t), self.names)

        first = layer(times[0])
        idx = [len(self.fig.data) + k for k in range(len(first))]
        for tr in first:
            self.fig.add_trace(tr)
        self.boxes = [box(t) for t in times]
        frames = [go.Frame(name=f"{t:.2f}", data=layer(t), traces=idx,
                           layout={"annotations": self._annotations(b)}) for t, b in zip(times, self.boxes)]
        return idx, frames, times

    def _annotations(self, box_text: str) -> list[dict]:
        return [dict(a) for a in self.static_annotations] + [{
            "text": box_text, "x": 0.005, "y": 0.995, "xref": "paper", "yref": "paper", "xanchor": "left",
            "yanchor": "top", "showarrow": False, "align": "left", "bgcolor": "rgba(255,255,255,0.85)",
            "bordercolor": "#888", "borderwidth": 1, "font": {"family": "monospace", "size": 11},
            "name": "instant"}]


def build_view_figure(vi: ViewInput, *, n_frames: int = 121) -> go.Figure:
    """The whole page's figure of ``vi`` with ``n_frames`` slider steps over the plan's clock."""
    b = _Builder(vi, n_frames)
    b.terrain_layers()
    b.zones()
    b.paths()
    b.missions()
    if vi.kind == "record":
        b.record()
    x0, x1, y0, y1 = b.extent
    fig = b.fig
    title = {"result": "plan", "export": "export", "record": "flight record"}[vi.kind]
    subtitle = (f"{vi.plan.scenario_name}: {vi.plan.n_vehicles} vehicles, "
                f"{len(vi.plan.nfz) + len(vi.plan.polygons)} no-fly zones, "
                f"arrival {vi.plan.arrival_time_s:.1f} s, safety distance {vi.plan.safety_distance_m:.0f} m"
                if vi.plan else f"{len(vi.missions)} missions")
    fig.update_layout(
        title={"text": f"gcs-planner {title}: {vi.path.name}<br><sup>{subtitle}</sup>", "x": 0.5, "y": 0.985},
        width=1500, height=880, margin={"l": 10, "r": 20, "t": 70, "b": 20}, paper_bgcolor="white",
        hoverlabel={"font_size": 11}, legend={"x": 0.005, "y": 0.02, "bgcolor": "rgba(255,255,255,0.7)",
                                               "font": {"size": 10}, "itemsizing": "constant"},
        scene={"domain": {"x": list(SCENE_X), "y": list(SCENE_Y)}, "aspectmode": "manual",
               "aspectratio": {"x": 1, "y": (y1 - y0) / max(x1 - x0, 1e-9), "z": 0.35},
               "xaxis": {"title": "x east [m]", "range": [x0, x1]},
               "yaxis": {"title": "y north [m]", "range": [y0, y1]}, "zaxis": {"title": "z [m]"},
               "camera": {"eye": {"x": -1.05, "y": -1.25, "z": 0.75}}},
        xaxis={"domain": list(TOP_X), "anchor": "y", "range": [x0, x1], "title": {"text": "x east [m]", "standoff": 2},
               "constrain": "domain"},
        yaxis={"domain": list(TOP_Y), "anchor": "x", "range": [y0, y1], "title": "y north [m]",
               "scaleanchor": "x", "constrain": "domain"},
        xaxis2={"domain": list(ALT_X), "anchor": "y2", "title": {"text": "plan time [s]", "standoff": 2}},
        yaxis2={"domain": list(ALT_Y), "anchor": "x2", "title": "z above origin [m]"},
    )
    b.static_annotations = [dict(a.to_plotly_json()) for a in fig.layout.annotations]
    for text, x, y in (("top view", TOP_X[0], TOP_Y[1]), ("altitude over the plan's clock", ALT_X[0], ALT_Y[1])):
        b.static_annotations.append({"text": f"<b>{text}</b>", "x": x, "y": y + 0.005, "xref": "paper",
                                     "yref": "paper", "xanchor": "left", "yanchor": "bottom", "showarrow": False})
    notes = list(vi.notes)
    if vi.kind == "record":
        notes.insert(0, "record read as the record format of docs/live.md; planned dashed, flown solid")
    if notes:
        b.static_annotations.append({"text": "<br>".join(notes[:6]), "x": 1.0, "y": 0.0, "xref": "paper",
                                     "yref": "paper", "xanchor": "right", "yanchor": "bottom", "showarrow": False,
                                     "align": "right", "font": {"size": 9, "color": "#555"}, "name": "notes"})
    if vi.plan is None:
        fig.update_layout(annotations=b.static_annotations)
        return fig
    _, frames, times = b.animated()
    fig.frames = frames
    fig.update_layout(annotations=b._annotations(b.boxes[0]))
    anim = {"mode": "immediate", "frame": {"duration": 0, "redraw": True}, "transition": {"duration": 0}}
    fig.update_layout(
        sliders=[{"active": 0, "x": TOP_X[0], "len": TOP_X[1] - TOP_X[0], "y": 0.0, "yanchor": "top",
                  "pad": {"t": 30, "b": 0}, "currentvalue": {"prefix": "plan time ", "suffix": " s",
                                                           "font": {"size": 12, "color": "#222"}},
                  "ticklen": 3, "font": {"size": 9, "color": "rgba(0,0,0,0)"},  # one label per step: hidden
                  "steps": [{"method": "animate", "label": f"{t:.1f}",
                             "value": f"{t:.2f}", "args": [[f"{t:.2f}"], anim]} for t in times]}],
        updatemenus=[{"type": "buttons", "direction": "left", "x": TOP_X[0] - 0.005, "y": 0.0, "xanchor": "right",
                      "yanchor": "top", "pad": {"t": 28}, "showactive": False,
                      "buttons": [
                          {"label": "▶ play", "method": "animate",
                           "args": [None, {"mode": "immediate", "fromcurrent": True, "frame": {"duration": 120,
                                                                                                  "redraw": True},
                                           "transition": {"duration": 0}}]},
                          {"label": "❚❚", "method": "animate", "args": [[None], anim]}]}],
    )
    return fig


CONFIG = {"displaylogo": False, "responsive": True, "scrollZoom": True}

# The page's loader: the only JavaScript of gcs-planner.  plotly.js and the figure travel gzip'ed
# and base64-encoded in two inert <script type="application/gzip"> elements; the browser unpacks
# them (fetch of a data: URL decodes the base64 natively, DecompressionStream inflates, both in
# parallel), runs plotly.js from a blob: URL, draws the figure and then adds the frames (as
# plotly.py's own page does).  window.gcsView records when: {unpacked, drawn, framed} in ms since
# navigation start.  Nothing is fetched from the network.
_LOADER = """(function () {
  var t = window.gcsView = {};
  function unpack(id) {
    var b64 = document.getElementById(id).textContent.trim();
    return fetch("data:application/octet-stream;base64," + b64).then(function (r) {
      return new Response(r.body.pipeThrough(new DecompressionStream("gzip"))).text();
    });
  }
  var js = unpack("gcs-plotlyjs").then(function (code) {
    return new Promise(function (ok, fail) {
      var s = document.createElement("script");
      s.onload = ok; s.onerror = fail;
      s.src = URL.createObjectURL(new Blob([code], {type: "text/javascript"}));
      document.head.appendChild(s);
    });
  });
  var fig = unpack("gcs-figure").then(JSON.parse);
  Promise.all([js, fig]).then(function (r) {
    var f = r[1];
    t.unpacked = performance.now();
    return Plotly.newPlot("%(div)s", f.data, f.layout, f.config).then(function () {
      t.drawn = performance.now();
      performance.mark("gcs-view-drawn");
      if (f.frames && f.frames.length) return Plotly.addFrames("%(div)s", f.frames);
    });
  }).then(function () { t.framed = performance.now(); }).catch(function (e) {
    t.error = String(e);
    document.getElementById("%(div)s").textContent = "gcs-planner view: this page could not be opened (" + e +
      "); it needs a browser with DecompressionStream (Chrome 80, Firefox 113, Safari 16.4 or newer).";
    console.error(e);
  });
})();"""


def _gzip_b64(data: bytes) -> str:
    import base64
    import gzip

    return base64.b64encode(gzip.compress(data, compresslevel=9, mtime=0)).decode("ascii")


_PLOTLYJS_PACKED: dict[str, str] = {}  # plotly version -> plotly.min.js gzip + base64 (packed once per process)


def _plotlyjs_packed() -> str:
    import plotly
    from plotly.offline import get_plotlyjs

    if plotly.__version__ not in _PLOTLYJS_PACKED:
        _PLOTLYJS_PACKED[plotly.__version__] = _gzip_b64(get_plotlyjs().encode("utf-8"))
    return _PLOTLYJS_PACKED[plotly.__version__]


def view_html(fig: go.Figure, *, div_id: str = "gcs-view") -> str:
    """The page of ``fig``: one self-contained HTML document, plotly.js and the figure (data,
    layout, config, frames) embedded gzip'ed + base64 and unpacked by the browser (see
    ``_LOADER``): 2.1-2.3 MB for the default plan instead of 5.8 MB as plain text."""
    import html as _html
    import json

    from plotly.io.json import to_json_plotly

    fig_dict = fig.to_dict()
    title = fig_dict.get("layout", {}).get("title", {}).get("text", "gcs-planner view")
    title = _html.escape(title.split("<br>")[0].replace("<b>", "").replace("</b>", ""))
    layout = fig_dict.get("layout", {})
    width, height = layout.get("width"), layout.get("height")
    size = (f"width:{width}px;" if width else "width:100%;") + (f"height:{height}px;" if height else "height:100%;")
    payload = ('{"data":' + to_json_plotly(fig_dict.get("data", [])) + ',"layout":' + to_json_plotly(layout)
               + ',"config":' + json.dumps(CONFIG) + ',"frames":' + to_json_plotly(fig_dict.get("frames", [])) + "}")
    return (
        "<!DOCTYPE html>\n<html>\n<head>\n<meta charset=\"utf-8\">\n"
        f"<title>{title}</title>\n"
        "<script>window.PlotlyConfig = {MathJaxConfig: 'local'};</script>\n"
        "</head>\n<body style=\"margin:0\">\n"
        f"<div id=\"{div_id}\" class=\"plotly-graph-div\" style=\"{size}\"></div>\n"
        f"<script type=\"application/gzip\" id=\"gcs-plotlyjs\">{_plotlyjs_packed()}</script>\n"
        f"<script type=\"application/gzip\" id=\"gcs-figure\">{_gzip_b64(payload.encode('utf-8'))}</script>\n"
        f"<script>\n{_LOADER % {'div': div_id}}\n</script>\n"
        "</body>\n</html>\n"
    )


def write_view_html(fig: go.Figure, path: str | Path) -> int:
    """Write ``fig`` as one self-contained HTML page (:func:`view_html`: plotly.js embedded, no
    network) atomically; returns its size [bytes]."""
    from gcs_planner.plan_file import atomic_write_text

    html = view_html(fig)
    atomic_write_text(path, html)
    return len(html.encode("utf-8"))
