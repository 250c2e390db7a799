"""export_fleet: all-or-nothing writing, the manifest's reader, loading a waypoints-only export."""

import json

import pytest

import mission_io.export as export_mod
from gcs_planner.errors import MissionFormatError, PlanFileError
from mission_io.convert import ConvertOptions, convert_plan
from mission_io.export import export_fleet, parse_formats
from mission_io.fleet import load_fleet_missions, read_fleet
from mission_io.mission import same_items
from mio_plans import make_plan


def test_validation_failure_writes_nothing(tmp_path, monkeypatch):
    calls = []

    def failing(text, path=None):
        calls.append(path)
        if len(calls) == 2:  # the second vehicle's .plan
            raise MissionFormatError("broken on purpose", path=path, key="mission")
        return None

    monkeypatch.setattr(export_mod, "validate_plan_text", failing)
    monkeypatch.setattr(export_mod, "validate_wpl_text", lambda text, path=None: None)
    out = tmp_path / "m"
    with pytest.raises(MissionFormatError, match="uav2.plan: mission: broken on purpose"):
        export_fleet(make_plan(), out, formats=("plan",))
    assert not out.exists() or not any(out.iterdir())


def test_waypoints_only_export_loads_back_through_the_manifest(tmp_path):
    p = make_plan()
    export_fleet(p, tmp_path, formats="waypoints", flavour="ardupilot")
    manifest, missions = load_fleet_missions(tmp_path)
    assert [v.files for v in manifest.vehicles][0] == {"waypoints": "uav1.waypoints", "fence": "uav1.fence.waypoints"}
    want = convert_plan(p, ConvertOptions(flavour="ardupilot"))
    for m, ve in zip(missions, want):
        assert m.sysid == ve.mission.sysid and m.flavour == ve.mission.flavour
        assert same_items(m.items, ve.mission.items, nan_is_zero=True)
        assert same_items(m.fence_items, ve.mission.fence_items)
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]  # no temp files left


@pytest.mark.parametrize("mutate, key", [
    (lambda t: t.__setitem__("format", "x"), "format"),
    (lambda t: t["vehicles"][0].pop("sysid"), "vehicles[0].sysid"),
    (lambda t: t["vehicles"][0]["legs"][1].__setitem__("end_s", "late"), "vehicles[0].legs[1].end_s"),
    (lambda t: t["vehicles"][0]["files"].__setitem__("plan", "../../etc/passwd"), "vehicles[0].files"),
    (lambda t: t["vehicles"][1]["home"].__setitem__("lat_deg", 123.0), "vehicles[1].home"),
])
def test_fleet_reader_names_the_bad_key(tmp_path, mutate, key):
    export_fleet(make_plan(), tmp_path)
    tree = json.loads((tmp_path / "fleet.json").read_text())
    mutate(tree)
    (tmp_path / "fleet.json").write_text(json.dumps(tree))
    with pytest.raises(PlanFileError) as exc:
        read_fleet(tmp_path)
    assert exc.value.key == key


def test_parse_formats():
    assert parse_formats("plan, WPL,plan") == ("plan", "waypoints")
    with pytest.raises(Exception, match="unknown format 'kml'"):
        parse_formats("kml")
