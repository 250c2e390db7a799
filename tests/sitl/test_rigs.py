"""The SITL harness without SITL (default run): the PX4 rig fix-up and the plan's homes."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pytest

from sitl_mock.placement import placement_from_file
from tests.sitl.rigs import Rigs, fixed_rig, flattened_links, plan_homes

DATA = Path(__file__).resolve().parents[1] / "dwa" / "data" / "copter-3uav-v-seed1.result.json"


def _tree(root: Path) -> None:
    (root / "bin").mkdir(parents=True)
    (root / "etc" / "init.d").mkdir(parents=True)
    (root / "bin" / "px4").write_bytes(b"\x7fELF" + bytes(600))
    for name in ("px4-commander", "px4-param"):
        (root / "bin" / name).write_text("px4")  # flattened: 3 bytes naming bin/px4
    (root / "bin" / "px4-alias.sh").write_text("alias a=b\nalias c=d\n")  # a script, not a link
    (root / "etc" / "rcS").write_text("init.d/rc.missing\n")  # names a path that does not exist
    (root / "etc" / "init.d" / "rc.sensors").write_text("echo sensors\n")  # one line, names nothing
    (root / "etc" / "up").write_text("../bin/px4\n")  # a link one folder up, newline-terminated
    (root / "etc" / "abs").write_text("/bin/sh")  # absolute: never restored
    (root / "etc" / "self").write_text("self")  # names itself: not a link
    (root / "etc" / "two").write_text("rcS\nrcS\n")  # two lines
    (root / "etc" / "big").write_text("rcS" + " " * 300)  # too big
    (root / "start.sh").write_text("#!/bin/bash\n")
    os.symlink("px4", root / "bin" / "px4-ok")  # a real symlink stays one


def test_flattened_links_are_found_generically(tmp_path):
    rig = tmp_path / "px4"
    _tree(rig)
    (rig / "etc" / "rcS").write_text("init.d/rc.sensors\n")  # now names an existing file
    found = {str(p.relative_to(rig)): t for p, t in flattened_links(rig)}
    assert found == {"bin/px4-commander": "px4", "bin/px4-param": "px4", "etc/up": "../bin/px4",
                     "etc/rcS": "init.d/rc.sensors"}


def test_fixed_rig_restores_symlinks_in_a_copy_of_a_read_only_rig(tmp_path):
    rig = tmp_path / "shipped" / "px4"
    _tree(rig)
    for dirpath, _dirs, files in os.walk(rig):  # shipped read-only
        for f in files:
            p = Path(dirpath) / f
            if not p.is_symlink():
                os.chmod(p, 0o444)
        os.chmod(dirpath, 0o555)
    try:
        root, n = fixed_rig(rig, tmp_path / "scratch")
        assert n == 3 and root == tmp_path / "scratch" / "px4"
        for name in ("bin/px4-commander", "bin/px4-param", "etc/up"):
            p = root / name
            assert p.is_symlink() and p.resolve() == (root / "bin" / "px4").resolve(), name
        assert not (root / "etc" / "abs").is_symlink() and (root / "etc" / "abs").read_text() == "/bin/sh"
        assert (root / "bin" / "px4-ok").is_symlink()
        assert not (rig / "bin" / "px4-commander").is_symlink()  # the shipped rig is not touched
        assert stat.S_IMODE((rig / "bin").stat().st_mode) == 0o555
    finally:
        for dirpath, _dirs, _files in os.walk(tmp_path):
            os.chmod(dirpath, 0o755)


def test_a_rig_without_flattened_links_runs_as_shipped(tmp_path):
    rig = tmp_path / "ardupilot"
    (rig / "bin").mkdir(parents=True)
    (rig / "bin" / "arducopter").write_bytes(bytes(1000))
    assert fixed_rig(rig, tmp_path / "scratch") == (rig, 0)


def test_plan_homes_are_the_exported_start_slots():
    """The rigs' homes are where `mock --plan` (and `export`) put the plan's vehicles."""
    want = np.array(placement_from_file(DATA).homes)
    got = np.array(plan_homes())
    assert got.shape == (3, 3)
    np.testing.assert_allclose(got[:, :2], want[:, :2], atol=1e-9)
    np.testing.assert_allclose(got[:, 2], want[:, 2], atol=1e-6)


def test_a_missing_rig_is_named(tmp_path):
    (tmp_path / "px4").mkdir()
    rigs = Rigs(tmp_path, run_root=tmp_path / "run")
    try:
        assert "no ardupilot rig" in rigs.available("ardupilot")
        assert "no px4 rig" in rigs.available("px4") and "start.sh" in rigs.available("px4")
        with pytest.raises(Exception, match="no px4 rig"):
            rigs.rig("px4")
    finally:
        rigs.stop_all()
