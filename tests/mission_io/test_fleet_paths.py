"""``fleet.json``'s ``source.path``: written relative to the manifest's folder, read back from
anywhere, and old manifests (relative to where the export ran) still found (issue 20, finding 6)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from mission_io.fleet import read_fleet, source_path_for, source_plan_path
from mission_io.export import export_fleet
from gcs_planner.plan_file import read_plan

DATA = Path(__file__).resolve().parents[1] / "dwa" / "data" / "copter-3uav-v-seed1.result.json"


def test_source_path_is_relative_to_the_manifest_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert source_path_for("out/result.json", "missions") == "../out/result.json"
    assert source_path_for("out/result.json", "out/missions") == "../result.json"
    assert source_path_for(tmp_path / "r.json", "m") == "../r.json"


def test_the_readme_flow_finds_its_plan_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()
    shutil.copy(DATA, "out/result.json")
    export_fleet(read_plan("out/result.json"), "missions", formats="plan", source_path="out/result.json")
    m = read_fleet("missions")
    assert m.source["path"] == "../out/result.json"
    elsewhere = tmp_path / "else"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert source_plan_path(m, tmp_path / "missions" / "fleet.json").resolve() == (tmp_path / "out" / "result.json")
    # the folders moved together: still found
    shutil.move(str(tmp_path / "out"), str(elsewhere / "out"))
    shutil.move(str(tmp_path / "missions"), str(elsewhere / "missions"))
    assert source_plan_path(m, elsewhere / "missions" / "fleet.json").resolve() == elsewhere / "out" / "result.json"


def test_an_old_manifest_relative_to_the_working_directory_is_read(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()
    shutil.copy(DATA, "out/result.json")
    export_fleet(read_plan("out/result.json"), "missions", formats="plan", source_path="out/result.json")
    tree = json.loads(Path("missions/fleet.json").read_text())
    tree["source"]["path"] = "out/result.json"  # as exports wrote it before
    Path("missions/fleet.json").write_text(json.dumps(tree))
    m = read_fleet("missions")
    assert source_plan_path(m, Path("missions/fleet.json")).resolve() == tmp_path / "out" / "result.json"
    tree["source"]["path"] = None
    Path("missions/fleet.json").write_text(json.dumps(tree))
    assert source_plan_path(read_fleet("missions"), Path("missions/fleet.json")) is None
