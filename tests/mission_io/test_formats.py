"""Round trips (hypothesis) and writer invariants for .plan and QGC WPL 110."""

import json
import math

from hypothesis import given, settings

from mio_strategies import missions
from mission_io.items import Autopilot, MissionItem
from mission_io.mission import HomePosition, VehicleMission, same_items, same_mission
from mission_io.plan_json import mission_to_plan_text, parse_plan
from mission_io.validate import validate_plan_text, validate_wpl_text
from mission_io.wpl import items_to_wpl, mission_to_wpl, parse_wpl, wpl_to_mission

@settings(max_examples=50, deadline=None)
@given(missions())
def test_plan_round_trip_is_exact(m):
    text = mission_to_plan_text(m)
    validate_plan_text(text)
    back = parse_plan(text, sysid=m.sysid)
    assert same_mission(back, m)


@settings(max_examples=50, deadline=None)
@given(missions())
def test_wpl_round_trip_within_1e7_deg(m):
    text = mission_to_wpl(m)
    rows = validate_wpl_text(text)
    assert rows[0].item.command == 16 and rows[0].item.current == 1  # home row 0 on every flavour
    fence = parse_wpl(items_to_wpl(m.fence_items)) if m.fence_items else None
    rally = parse_wpl(items_to_wpl(m.rally_items)) if m.rally_items else None
    back = wpl_to_mission(parse_wpl(text), flavour=m.flavour, sysid=m.sysid, fence=fence, rally=rally)
    assert abs(back.home.lat_deg - m.home.lat_deg) <= 1e-7 and abs(back.home.lon_deg - m.home.lon_deg) <= 1e-7
    assert back.home.alt_amsl_m == m.home.alt_amsl_m
    # the ArduPilot home item is rebuilt from the home row (its lat/lon round to the same degE7)
    assert same_items(back.body_items, m.body_items, nan_is_zero=True)
    assert same_items(back.fence_items, m.fence_items) and same_items(back.rally_items, m.rally_items)
    if m.flavour is Autopilot.ARDUPILOTMEGA:
        h, g = back.items[0], m.items[0]
        assert (h.command, h.frame, h.z) == (g.command, g.frame, g.z) and abs(h.x - g.x) <= 1 and abs(h.y - g.y) <= 1


def test_plan_writer_follows_qgc_rules(plan):
    from mission_io.convert import ConvertOptions, convert_plan

    m = convert_plan(plan, ConvertOptions(flavour="ardupilot", rally_at_goal=True))[0].mission
    tree = json.loads(mission_to_plan_text(m))
    assert (tree["fileType"], tree["version"], tree["mission"]["version"], tree["geoFence"]["version"],
            tree["rallyPoints"]["version"]) == ("Plan", 1, 2, 2, 2)
    items = tree["mission"]["items"]
    assert len(items) == len(m.items) - 1  # the ArduPilot home is plannedHomePosition, not an item
    assert tree["mission"]["plannedHomePosition"] == [m.home.lat_deg, m.home.lon_deg, m.home.alt_amsl_m]
    assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))
    assert all(it["autoContinue"] is True and len(it["params"]) == 7 for it in items)
    for it in items:
        triple = {"AltitudeMode", "Altitude", "AMSLAltAboveTerrain"} & it.keys()
        assert triple == (set() if it["frame"] == 2 else {"AltitudeMode", "Altitude", "AMSLAltAboveTerrain"})
    (circle,) = tree["geoFence"]["circles"]
    assert circle["inclusion"] is False and circle["version"] == 1 and circle["circle"]["radius"] == 20.0
    assert len(tree["rallyPoints"]["points"][0]) == 3
    px4 = json.loads(mission_to_plan_text(convert_plan(plan)[0].mission))
    assert px4["mission"]["firmwareType"] == 12 and px4["mission"]["items"][1]["params"][3] is None  # NaN -> null


def test_wpl_writer_format(plan):
    from mission_io.convert import convert_plan

    text = mission_to_wpl(convert_plan(plan)[0].mission)
    lines = text.split("\n")
    assert lines[0] == "QGC WPL 110" and text.endswith("\n") and "\r" not in text and "nan" not in text
    for ln in lines[1:-1]:
        f = ln.split("\t")
        assert len(f) == 12 and all(f[c].lstrip("-").isdigit() for c in (0, 1, 2, 3, 11))
        assert len(f[8].split(".")[1]) >= 8 and len(f[9].split(".")[1]) >= 8
    assert lines[1].startswith("0\t1\t0\t16\t")
    assert [int(ln.split("\t")[0]) for ln in lines[1:-1]] == list(range(len(lines) - 2))


def test_nan_param_is_written_as_zero_in_wpl():
    home = HomePosition(lat_deg=1.0, lon_deg=2.0, alt_amsl_m=3.0)
    it = MissionItem(seq=0, frame=3, command=16, param4=math.nan, x=10_000_000, y=20_000_000, z=5.0)
    m = VehicleMission(sysid=1, flavour=Autopilot.PX4, home=home, items=(it,))
    row = mission_to_wpl(m).split("\n")[2].split("\t")
    assert row[7] == "0.0"
