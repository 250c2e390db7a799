"""Probes: what a vehicle keeps of each kind of item our exports write, and its home row.

``storage.items``: one upload of mission, fence and rally holding every kind of item ``export``
writes (NAV_TAKEOFF, NAV_WAYPOINT with a hold, an acceptance radius and the flavour's yaw, a
waypoint in frame GLOBAL, DO_CHANGE_SPEED in frame MISSION, each end action: NAV_LAND with param4
0 and NaN, NAV_LOITER_UNLIM, NAV_RETURN_TO_LAUNCH; an exclusion fence circle; a rally point), with
fractional altitudes, then the read-back: what was sent and what is held, item by item, the ACK of
each upload and the request message the vehicle used.  On the real autopilot the client's storage
model (:mod:`mission_io.storage`) must predict every held item (that is what ``upload`` verifies
against); the mock must hold the same.
"""

from __future__ import annotations

import math

from gcs_planner.geo import enu_to_geodetic
from gcs_planner.plan import GeoOrigin
from mission_io.items import Cmd, Frame, MissionItem, MissionType
from tests.conformance.framework import assert_same, item_obs, probe

NAN = float("nan")


def _at(home, east_m: float, north_m: float) -> tuple[int, int]:
    o = GeoOrigin(lat_deg=home[0], lon_deg=home[1], alt_m=home[2])
    lat, lon, _ = (float(v) for v in enu_to_geodetic([[east_m, north_m, 0.0]], o).reshape(3))
    return round(lat * 1e7), round(lon * 1e7)


def sent_items(flavour: str, home) -> dict[str, list[tuple[str, MissionItem]]]:
    """The probe's items per mission type, named, as ``export`` writes them for ``flavour`` (yaw
    NaN on PX4, 0 on ArduPilot; ArduPilot's item 0 is home)."""
    yaw = 0.0 if flavour == "ardupilot" else NAN
    rel, glob, mis = int(Frame.GLOBAL_RELATIVE_ALT), int(Frame.GLOBAL), int(Frame.MISSION)

    def item(cmd, frame, e, n, z, p=(0.0, 0.0, 0.0, 0.0), **kw):
        x, y = _at(home, e, n) if frame != mis else (0, 0)
        return MissionItem(seq=0, frame=frame, command=int(cmd), param1=p[0], param2=p[1], param3=p[2], param4=p[3],
                           x=x, y=y, z=z, **kw)

    mission = []
    if flavour == "ardupilot":
        mission.append(("home", item(Cmd.NAV_WAYPOINT, glob, 0.0, 0.0, round(home[2], 3))))
    mission += [
        ("takeoff", item(Cmd.NAV_TAKEOFF, rel, 0.0, 0.0, 10.851, (0.0, 0.0, 0.0, yaw))),
        ("waypoint_hold_radius", item(Cmd.NAV_WAYPOINT, rel, 20.0, 0.0, 12.6449, (2.5, 4.5962, 0.0, yaw))),
        ("waypoint_global_frame", item(Cmd.NAV_WAYPOINT, glob, 40.0, 0.0, round(home[2] + 19.8512, 4),
                                       (0.0, 0.5, 0.0, yaw))),
        ("change_speed", item(Cmd.DO_CHANGE_SPEED, mis, 0, 0, 0.0, (1.0, 6.543, -1.0, 0.0))),
        ("loiter_unlim", item(Cmd.NAV_LOITER_UNLIM, rel, 60.0, 0.0, 19.851, (0.0, 0.0, 0.0, yaw))),
        ("land_param4_0", item(Cmd.NAV_LAND, rel, 80.0, 0.0, -0.148, (0.0, 0.0, 0.0, 0.0))),
        ("land_param4_nan", item(Cmd.NAV_LAND, rel, 80.0, 10.0, 0.0591, (0.0, 0.0, 0.0, NAN))),
        ("land_export", item(Cmd.NAV_LAND, rel, 80.0, 20.0, 0.207, (0.0, 0.0, 0.0, yaw))),
        # not written by export; they pin down how the params are stored
        ("land_abort_alt_param4_negative", item(Cmd.NAV_LAND, rel, 80.0, 30.0, 0.0, (5.5, 0.0, 0.0, -2.0))),
        ("loiter_unlim_radius_ccw", item(Cmd.NAV_LOITER_UNLIM, rel, 60.0, 10.0, 19.0, (0.0, 0.0, -12.7, yaw))),
        ("takeoff_param1", item(Cmd.NAV_TAKEOFF, rel, 0.0, 10.0, 10.0, (3.7, 0.0, 0.0, yaw))),
        ("waypoint_yaw_pass_radius", item(Cmd.NAV_WAYPOINT, rel, 20.0, 10.0, 12.0, (0.0, 1.0, 3.0, -90.0))),
        ("return_to_launch", item(Cmd.NAV_RETURN_TO_LAUNCH, mis, 0, 0, 0.0)),
    ]
    fence = [("exclusion_circle", item(Cmd.NAV_FENCE_CIRCLE_EXCLUSION, glob, 60.0, 80.0, 0.0, (25.5, 0.0, 0.0, 0.0),
                                       autocontinue=0, mission_type=int(MissionType.FENCE)))]
    rally = [("rally_point", item(Cmd.NAV_RALLY_POINT, rel, 80.0, 0.0, 15.55, autocontinue=0,
                                  mission_type=int(MissionType.RALLY)))]
    out = {}
    for name, rows in (("mission", mission), ("fence", fence), ("rally", rally)):
        out[name] = [(label, _seq(it, k)) for k, (label, it) in enumerate(rows)]
    return out


def _seq(it: MissionItem, k: int) -> MissionItem:
    from dataclasses import replace

    return replace(it, seq=k)


@probe("storage.items", links=("primary",))
def storage_items(t):
    """Upload every kind of item our exports write, read it back, item by item."""
    sets = sent_items(t.flavour, t.home)
    obs: dict = {}
    with t.client() as c:
        # PX4 asks with MISSION_REQUEST until a client has used an _INT message (fresh after boot):
        # one read first, so that what is recorded does not depend on what ran before
        c.download(0)
        for name, mt in (("mission", 0), ("fence", 1), ("rally", 2)):
            rows = sets[name]
            items = [it for _l, it in rows]
            up = c.upload(items, mt)
            held = c.download(mt) if up["ack"] == 0 else []
            entries = []
            for k, (label, it) in enumerate(rows):
                e = {"item": label, "sent": item_obs(it), "held": item_obs(held[k]) if k < len(held) else None}
                if label == "home":  # the vehicle writes its own home there: keep how far from ours
                    h = held[k] if k < len(held) else None
                    e = {"item": label, "sent": None,
                         "held": None if h is None else {"frame": int(h.frame), "command": int(h.command),
                                                         "dx_e7": int(h.x) - round(t.home[0] * 1e7),
                                                         "dy_e7": int(h.y) - round(t.home[1] * 1e7),
                                                         "dz_cm": round((h.z - t.home[2]) * 100)}}
                entries.append(e)
            obs[name] = {"ack": up["ack"], "requests": up["requests"], "n_held": len(held), "items": entries}
        for mt in (0, 1, 2):
            c.clear(mt)
    return obs


@storage_items.must_hold
def _storage_real(obs: dict, flavour: str) -> None:
    from mission_io.storage import held_mismatch

    ap = 3 if flavour == "ardupilot" else 12
    problems = []
    for name, mt in (("mission", 0), ("fence", 1), ("rally", 2)):
        o = obs[name]
        assert o["ack"] == 0, f"{name} upload answered {o['ack']}"
        assert o["n_held"] == len(o["items"]), f"{name}: holds {o['n_held']} of {len(o['items'])}"
        for k, e in enumerate(o["items"]):
            if e["sent"] is None:
                continue
            sent, held = _item(e["sent"], k, mt), _item(e["held"], k, mt)
            why = held_mismatch(sent, held, ap, home_at_seq0=flavour == "ardupilot")
            if why:
                problems.append(f"{name} {e['item']}: {why}")
    assert not problems, "the client's storage model (mission_io.storage) does not predict: " + "; ".join(problems)


@storage_items.comparing
def _storage_compare(mock: dict, real: dict, flavour: str) -> None:
    for name in ("mission", "fence", "rally"):
        m, r = mock[name], real[name]
        assert_same(m["ack"], r["ack"], f"{name}.ack")
        assert_same(m["requests"], r["requests"], f"{name}.requests")
        for em, er in zip(m["items"], r["items"]):
            if er["item"] == "home":
                # the home row: the vehicle's own home (the mock's is exact; the real one's position is
                # the given home to 1 degE7 and its altitude to the cm): compare the kind of row only
                assert_same({k: em["held"][k] for k in ("frame", "command")},
                            {k: er["held"][k] for k in ("frame", "command")}, f"{name}.home")
                # ArduCopter's home comes from its (simulated) GPS: within a few degE7 (cm) of the given one
                assert abs(er["held"]["dx_e7"]) <= 50 and abs(er["held"]["dy_e7"]) <= 50, er
                assert abs(em["held"]["dx_e7"]) <= 50 and abs(em["held"]["dy_e7"]) <= 50, em
                continue
            assert_same(em["sent"], er["sent"], f"{name}.{er['item']}.sent (the probe changed: record again)")
            assert_same(em["held"], er["held"], f"{name}.{er['item']}.held", rel=1e-6)


def _item(d: dict, seq: int, mt: int) -> MissionItem:
    p = [float(v) if v is not None else math.nan for v in d["params"]]
    return MissionItem(seq=seq, frame=d["frame"], command=d["command"], autocontinue=d["autocontinue"],
                       param1=p[0], param2=p[1], param3=p[2], param4=p[3], x=d["x"], y=d["y"], z=d["z"],
                       mission_type=mt)
