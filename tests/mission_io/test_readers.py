"""Readers accept what QGC, Mission Planner and MAVProxy write; malformed files are rejected with
a MissionFormatError naming the file and the line or key; the validator enforces QGC's rules."""

import copy
import json
from pathlib import Path

import pytest

from gcs_planner.errors import MissionFormatError
from mission_io.convert import ConvertOptions, convert_plan
from mission_io.items import Autopilot, MissionType
from mission_io.plan_json import mission_to_tree, read_plan_file
from mission_io.validate import validate_plan_text, validate_plan_tree, validate_wpl_text
from mission_io.wpl import mission_to_wpl, parse_wpl, read_wpl, read_wpl_mission

DATA = Path(__file__).parent / "data"


def test_reads_qgc_written_plan():
    m = read_plan_file(DATA / "qgc_written.plan")
    assert m.flavour is Autopilot.PX4 and m.home.alt_amsl_m == 488.1
    assert [it.command for it in m.items] == [22, 178, 16, 16, 20]
    assert m.items[2].frame == 0 and m.items[2].z == 548.5 and m.items[1].param2 == 7.5
    assert m.items[0].x == 473977420 and m.items[0].param4 != m.items[0].param4  # null -> NaN
    # polygons first, then circles (the order MAVSDK's importer gives too)
    assert [f.command for f in m.fence_items] == [5001] * 4 + [5004]
    assert all(f.param1 == 4.0 for f in m.fence_items[:4]) and m.fence_items[4].param1 == 20.0
    (r,) = m.rally_items
    assert (r.command, r.frame, r.z, r.mission_type) == (5100, 3, 30.0, 2)
    assert (m.cruise_speed_mps, m.hover_speed_mps) == (15.0, 5.0)
    # and read as ArduPilot: the planned home becomes item 0
    a = read_plan_file(DATA / "qgc_written.plan", flavour="ardupilot")
    assert a.items[0].command == 16 and a.items[0].z == 488.1 and len(a.items) == 6


def test_reads_mission_planner_crlf_file():
    m = read_wpl_mission(DATA / "mission_planner.waypoints", flavour="ardupilot")
    assert m.home.lat_deg == 47.397742 and m.home.alt_amsl_m == 488.1
    assert [it.command for it in m.items] == [16, 22, 16, 178, 16, 21]
    assert m.items[2].param2 == 2.0 and m.items[2].x == 473987000


def test_reads_mavproxy_file_with_comment_and_nan():
    w = read_wpl(DATA / "mavproxy.waypoints")
    assert w.mission_type is MissionType.MISSION and w.home.alt_amsl_m == 488.1
    assert [it.command for it in w.items] == [22, 16, 20]
    assert w.items[0].param4 != w.items[0].param4 and w.items[1].y == 85466000
    m = read_wpl_mission(DATA / "mavproxy.waypoints", fence_path=DATA / "mavproxy_fence.waypoints")
    assert [it.seq for it in m.items] == [0, 1, 2]  # PX4: no home item
    assert [(f.command, f.param1, f.mission_type) for f in m.fence_items] == [(5004, 20.0, 1), (5003, 500.0, 1)]


def test_fence_file_is_classified_by_its_commands():
    w = read_wpl(DATA / "mavproxy_fence.waypoints")
    assert w.mission_type is MissionType.FENCE and w.home is None and len(w.items) == 2


LINE = "1\t0\t3\t16\t0\t0\t0\t0\t47.39774200\t8.54559400\t50.0\t1"


@pytest.mark.parametrize(
    "text, line, match",
    [
        ("QGC WPL 100\n", 1, "unsupported WPL version"),
        ("QGC WPL 110x\n", 1, "bad header"),
        ("", 1, "empty file"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.1\t8.1\t488\n", 2, "wrong field count: 11"),
        ("QGC WPL 110\n0\t1\t0\t16.0\t0\t0\t0\t0\t47.1\t8.1\t488\t1\n", 2, r"command\): non-integer '16.0'"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\tx\t47.1\t8.1\t488\t1\n", 2, r"param4\): not a number"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t95.0\t8.1\t488\t1\n", 2, "out of range"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.1\t8.1\t488\t1\n2\t0\t3\t16\t0\t0\t0\t0\t47.1\t8.1\t5\t1\n",
         3, "seq 2 out of order"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.1\t8.1\tinf\t1\n", 2, "not a finite number"),
    ],
)
def test_reader_rejects_malformed_wpl(tmp_path, text, line, match):
    p = tmp_path / "bad.waypoints"
    p.write_text(text)
    with pytest.raises(MissionFormatError, match=match) as exc:
        read_wpl(p)
    assert exc.value.line == line and exc.value.path == str(p)
    assert str(exc.value).startswith(f"{p}:{line}: ")


@pytest.mark.parametrize(
    "text, match",
    [
        ("QGC WPL 110\r\n" + LINE.replace("1\t0", "0\t1", 1) + "\r\n", "CR line ending"),
        ("QGC WPL 110 \n", "bad header"),
        ("QGC WPL 110\n" + LINE.replace("1\t0", "0\t1", 1) + "\t\n", "wrong field count: 13"),
        ("QGC WPL 110\n\n", "blank or comment"),
        ("QGC WPL 110\n# x\n", "blank or comment"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\tnan\t47.39774200\t8.54559400\t50\t1\n", "not a finite number"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.54559400\t50\t1\n", "fewer than 8 decimals"),
        ("QGC WPL 110\n" + LINE + "\n", "first seq is 1"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.39774200\t8.54559400\t50\t1", "does not end with LF"),
    ],
)
def test_validator_enforces_qgc_wpl_rules(text, match):
    with pytest.raises(MissionFormatError, match=match):
        validate_wpl_text(text, "x.waypoints")


def _good_tree(plan):
    return mission_to_tree(convert_plan(plan, ConvertOptions(rally_at_goal=True))[0].mission)


BREAKS = [
    (lambda t: t.__setitem__("fileType", "Mission"), "fileType", "unknown fileType"),
    (lambda t: t.__setitem__("version", 2), "version", "not supported"),
    (lambda t: t.pop("rallyPoints"), "rallyPoints", "missing key"),
    (lambda t: t.pop("geoFence"), "geoFence", "missing key"),
    (lambda t: t["mission"].__setitem__("version", 1), "mission.version", "not supported"),
    (lambda t: t["geoFence"].__setitem__("version", 1), "geoFence.version", "not supported"),
    (lambda t: t["geoFence"].pop("circles"), "geoFence.circles", "missing key"),
    (lambda t: t["geoFence"]["circles"][0].pop("version"), "geoFence.circles[0].version", "missing"),
    (lambda t: t["geoFence"]["circles"][0]["circle"].__setitem__("center", [47.0, 8.0, 0.0]),
     "geoFence.circles[0].circle.center", "exactly 2 numbers"),
    (lambda t: t["geoFence"]["circles"][0]["circle"].__setitem__("radius", -1), "circle.radius", "> 0"),
    (lambda t: t["geoFence"]["circles"][0].__setitem__("inclusion", 0), "inclusion", "boolean"),
    (lambda t: t["rallyPoints"].__setitem__("version", 1), "rallyPoints.version", "not supported"),
    (lambda t: t["rallyPoints"]["points"][0].pop(), "rallyPoints.points[0]", "exactly 3 numbers"),
    (lambda t: t["mission"].__setitem__("plannedHomePosition", [47.0, 8.0]), "plannedHomePosition", "exactly 3"),
    (lambda t: t["mission"].pop("firmwareType"), "mission.firmwareType", "missing key"),
    (lambda t: t["mission"].__setitem__("cruiseSpeed", "fast"), "mission.cruiseSpeed", "finite number"),
    (lambda t: t["mission"]["items"][0].__setitem__("autoContinue", 1), "items[0].autoContinue", "boolean"),
    (lambda t: t["mission"]["items"][0]["params"].pop(), "items[0].params", "exactly 7 entries"),
    (lambda t: t["mission"]["items"][0]["params"].__setitem__(0, "0"), "items[0].params[0]", "number or null"),
    (lambda t: t["mission"]["items"][0].pop("Altitude"), "items[0].Altitude", "all three or none"),
    (lambda t: t["mission"]["items"][0].__setitem__("AltitudeMode", 2), "items[0].AltitudeMode",
     "does not go with frame 3"),
    (lambda t: t["mission"]["items"][1].__setitem__("doJumpId", 7), "items[1].doJumpId", "want 2"),
    (lambda t: t["mission"]["items"][1].__setitem__("type", "ComplexItem"), "items[1].type", "not supported"),
    (lambda t: t["mission"]["items"][1].__setitem__("command", 16.0), "items[1].command", "integer"),
    (lambda t: t["mission"]["items"][1].pop("frame"), "items[1].frame", "missing key"),
]


@pytest.mark.parametrize("mutate, key, match", BREAKS, ids=[b[1] for b in BREAKS])
def test_validator_rejects_each_broken_plan_rule(plan, mutate, key, match):
    tree = _good_tree(plan)
    validate_plan_tree(copy.deepcopy(tree), "ok.plan")
    mutate(tree)
    with pytest.raises(MissionFormatError, match=match) as exc:
        validate_plan_tree(tree, "u.plan")
    assert exc.value.key.endswith(key) and str(exc.value).startswith("u.plan: ")


def test_plan_text_with_nan_or_bad_json_is_rejected(tmp_path, plan):
    tree = _good_tree(plan)
    text = json.dumps(tree).replace("null", "NaN", 1)
    with pytest.raises(MissionFormatError, match="NaN is not a JSON value"):
        validate_plan_text(text, "n.plan")
    p = tmp_path / "b.plan"
    p.write_text('{"fileType": "Plan",\n "version": 1,,}')
    with pytest.raises(MissionFormatError, match="invalid JSON") as exc:
        read_plan_file(p)
    assert exc.value.line == 2
    with pytest.raises(MissionFormatError, match="no such file"):
        read_plan_file(tmp_path / "none.plan")


def test_reader_is_lenient_where_qgc_is(plan):
    tree = _good_tree(plan)
    for it in tree["mission"]["items"]:
        it.pop("doJumpId")
    tree.pop("groundStation")
    validate_plan_tree(tree, strict=False)
    with pytest.raises(MissionFormatError, match="missing key"):
        validate_plan_tree(tree, strict=True)


def test_reader_accepts_crlf_and_trailing_whitespace_of_our_own_file(plan):
    text = mission_to_wpl(convert_plan(plan)[0].mission)
    messy = text.replace("\n", "  \r\n")
    assert parse_wpl(messy) == parse_wpl(text)
