"""Probes: what a vehicle keeps of a polygon fence, and how much fence it takes.

``fence.polygons``: one fence upload holding an inclusion polygon sent clockwise in frame 3 with an
altitude (z 12.5), a concave exclusion polygon (a U, counter-clockwise) in frame 0 with z -7.25,
autocontinue 1 and a param2, and an exclusion circle; then the read-back, item by item (vertex
order, lat/lon, param1 = the vertex count, frame, z, the other params).  Then the store's size:
fences of 64 and 65 vertices, one polygon of 69 and 70, four of 17, 67 and 68 vertices beside a
circle, 42 and 43 circles, each upload's MISSION_ACK result (ArduCopter's store is in bytes, PX4's
in items; a fence 2 bytes over ArduCopter's budget crashed its SITL: none of these is).

On the real autopilot the client's storage model (:mod:`mission_io.storage`: ``held_mismatch``
for the items, ``fence_storage_problem`` for the sizes) must predict what it saw; the mock must
see the same.
"""

from __future__ import annotations

import math
from dataclasses import replace

from gcs_planner.geo import enu_to_geodetic
from gcs_planner.plan import GeoOrigin
from mission_io.items import Cmd, MissionItem, MissionType
from tests.conformance.framework import item_obs, probe

INCL, EXCL = int(Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION), int(Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
CIRC = int(Cmd.NAV_FENCE_CIRCLE_EXCLUSION)
FENCE = int(MissionType.FENCE)
U_M = [(30, 20), (60, 20), (60, 50), (52, 50), (52, 28), (38, 28), (38, 50), (30, 50)]  # counter-clockwise
BOX_M = [(-80, -80), (-80, 120), (120, 120), (120, -80)]  # clockwise


def _ll(home, pts):
    o = GeoOrigin(lat_deg=home[0], lon_deg=home[1], alt_m=home[2])
    g = enu_to_geodetic([[e, n, 0.0] for e, n in pts], o).reshape(-1, 3)
    return [(round(float(a) * 1e7), round(float(b) * 1e7)) for a, b, _ in g]


def _vertices(cmd, latlon, **kw) -> list[MissionItem]:
    return [MissionItem(seq=0, frame=kw.get("frame", 0), command=cmd, autocontinue=kw.get("autocontinue", 0),
                        param1=float(len(latlon)), param2=kw.get("param2", 0.0), x=x, y=y, z=kw.get("z", 0.0),
                        mission_type=FENCE) for x, y in latlon]


def polygon_fence(home) -> list[tuple[str, MissionItem]]:
    """The probe's fence, each item named."""
    rows = [(f"inclusion_cw_frame3_z[{k}]", it) for k, it in
            enumerate(_vertices(INCL, _ll(home, BOX_M), frame=3, z=12.5))]
    rows += [(f"exclusion_u_frame0[{k}]", it) for k, it in
             enumerate(_vertices(EXCL, _ll(home, U_M), z=-7.25, autocontinue=1, param2=3.0))]
    (cx, cy), = _ll(home, [(-40, 60)])
    rows.append(("exclusion_circle", MissionItem(seq=0, frame=0, command=CIRC, param1=25.5, x=cx, y=cy,
                                                 mission_type=FENCE)))
    return [(label, replace(it, seq=k)) for k, (label, it) in enumerate(rows)]


def _ring(home, n: int, north_m: float = 0.0, r_m: float = 60.0) -> list[tuple[float, float]]:
    return [(r_m * math.cos(2 * math.pi * k / n), north_m + r_m * math.sin(2 * math.pi * k / n)) for k in range(n)]


def size_cases(home) -> dict[str, list[MissionItem]]:
    """Fences of growing size, by name (vertices on circles about the home; circles 30 m)."""

    def polys(*counts):
        out = []
        for j, n in enumerate(counts):
            out += _vertices(EXCL, _ll(home, _ring(home, n, north_m=150.0 * j)))
        return out

    def circles(n):
        return [MissionItem(seq=0, frame=0, command=CIRC, param1=30.0, x=x, y=y, mission_type=FENCE)
                for x, y in _ll(home, [(-200.0, 10.0 * k) for k in range(n)])]

    cases = {"64_vertices": polys(64), "65_vertices": polys(65), "69_vertices": polys(69), "70_vertices": polys(70),
             "4_polygons_of_17": polys(17, 17, 17, 17), "67_vertices_and_a_circle": polys(67) + circles(1),
             "68_vertices_and_a_circle": polys(68) + circles(1), "42_circles": circles(42), "43_circles": circles(43)}
    return {k: [replace(it, seq=s) for s, it in enumerate(v)] for k, v in cases.items()}


@probe("fence.polygons", links=("primary",), timeout_s=300.0)
def fence_polygons(t):
    """Upload a polygon fence, read it back item by item; then fences of growing size."""
    rows = polygon_fence(t.home)
    items = [it for _l, it in rows]
    obs: dict = {}
    with t.client() as c:
        up = c.upload(items, FENCE)
        held = c.download(FENCE) if up["ack"] == 0 else []
        obs["fence"] = {"ack": up["ack"], "n_held": len(held),
                        "items": [{"item": label, "sent": item_obs(it),
                                   "held": item_obs(held[k]) if k < len(held) else None}
                                  for k, (label, it) in enumerate(rows)]}
        sizes = {}
        for name, case in size_cases(t.home).items():
            r = c.upload(case, FENCE, timeout_s=30.0)
            sizes[name] = {"items": len(case), "ack": r["ack"], "n_held": c.count(FENCE) if r["ack"] == 0 else None}
        obs["sizes"] = sizes
        c.clear(FENCE)
    return obs


@fence_polygons.must_hold
def _real(obs: dict, flavour: str) -> None:
    from mission_io.storage import fence_storage_problem, held_mismatch

    ap = 3 if flavour == "ardupilot" else 12
    f = obs["fence"]
    assert f["ack"] == 0 and f["n_held"] == len(f["items"]), f"fence upload answered {f['ack']}, held {f['n_held']}"
    problems = []
    for k, e in enumerate(f["items"]):
        why = held_mismatch(_item(e["sent"], k), _item(e["held"], k), ap)
        if why:
            problems.append(f"{e['item']}: {why}")
    assert not problems, "the storage model (mission_io.storage) does not predict: " + "; ".join(problems)
    home = (47.397742, 8.545594, 488.0)  # the sizes do not depend on where the vertices are
    for name, case in size_cases(home).items():
        fits = fence_storage_problem(case, ap) is None
        got = obs["sizes"][name]
        assert (got["ack"] == 0) == fits, f"{name}: the vehicle answered {got['ack']}, the model says fits={fits}"
        if fits:
            assert got["n_held"] == got["items"], f"{name}: holds {got['n_held']} of {got['items']}"


def _item(d: dict, seq: int) -> MissionItem:
    p = [float(v) if v is not None else math.nan for v in d["params"]]
    return MissionItem(seq=seq, frame=d["frame"], command=d["command"], autocontinue=d["autocontinue"],
                       param1=p[0], param2=p[1], param3=p[2], param4=p[3], x=d["x"], y=d["y"], z=d["z"],
                       mission_type=FENCE)
