"""The sitl fixtures (``sitl_autopilots``, ``sitl_urls``, ``sitl_fleet``, ``readme_flow``), shared by
``tests/sitl`` and ``tests/conformance`` through their conftests; documented in tests/sitl/conftest.py."""


from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.sitl.rigs import FLAVOURS, URL_ENV, Rig, RigError, plan_homes, vehicles_dirty

SITL_ENV = URL_ENV


def _urls(env: str) -> list[str]:
    return [u.strip() for u in os.environ.get(env, "").split(",") if u.strip()]


@dataclass
class SitlFleet:
    """One flavour's vehicles for a test: vehicle i (sysid i + 1) on ``urls[i]``."""

    flavour: str
    urls: list[str]
    homes: list[tuple[float, float, float]] | None  # known for the rigs (the plan's start slots)
    rig: Rig | None  # None: SITL named by URL
    dirty: bool = False  # the test says it changed stored state (keys, params): restart afterwards

    def mark_dirty(self) -> None:
        self.dirty = True


def _get(flavour: str, rigs) -> SitlFleet:
    if rigs is not None and not rigs.available(flavour):
        try:
            rig = rigs.rig(flavour)
        except RigError as exc:
            pytest.fail(f"{flavour} SITL rig did not start: {exc}", pytrace=False)
        return SitlFleet(flavour=flavour, urls=rig.urls(), homes=list(rig.homes), rig=rig)
    urls = _urls(SITL_ENV[flavour])
    if not urls:
        why = rigs.available(flavour) if rigs is not None else "no rigs (GCS_SITL_RIGS)"
        pytest.skip(f"{SITL_ENV[flavour]} not set and {why}")
    return SitlFleet(flavour=flavour, urls=urls, homes=None, rig=None)


@pytest.fixture
def sitl_autopilots(sitl_rigs) -> list[tuple[str, str]]:
    """Every autopilot available as (flavour, url); skips the test if there is none."""
    out = []
    for flavour in FLAVOURS:
        if sitl_rigs is not None and not sitl_rigs.available(flavour):
            out += [(flavour, u) for u in _get(flavour, sitl_rigs).urls]
        else:
            out += [(flavour, u) for u in _urls(SITL_ENV[flavour])]
    if not out:
        pytest.skip("no autopilot named: set GCS_SITL_RIGS, " + " or ".join(SITL_ENV.values()))
    return out


@pytest.fixture
def sitl_urls(sitl_rigs):
    """``sitl_urls(flavour) -> [url, ...]``; skips the test if that flavour is not available."""
    return lambda flavour: _get(flavour, sitl_rigs).urls


@pytest.fixture
def sitl_fleet(sitl_rigs):
    """``sitl_fleet(flavour) -> SitlFleet``; afterwards its vehicles are put back as found."""
    got: list[SitlFleet] = []

    def get(flavour: str, *, at_home: bool = False) -> SitlFleet:
        """``at_home``: the vehicles must stand on their homes (the plan's start slots): a rig whose
        vehicles an earlier flight left elsewhere restarts first."""
        f = _get(flavour, sitl_rigs)
        if at_home and f.rig is not None:
            f.rig.at_home()
        got.append(f)
        return f

    yield get
    problems = []
    for f in got:
        if f.rig is not None:
            if f.dirty:
                f.rig.restart()
            else:
                f.rig.reset()
        else:
            why = vehicles_dirty(f.flavour, f.urls, f.homes)
            if why:
                problems.append(f"{f.flavour}: {why} (your own SITL: restart it)")
    if problems:
        pytest.fail("the test left the vehicles changed: " + "; ".join(problems), pytrace=False)


class ReadmeFlow:
    """The README's tour, typed in one folder: ``plan copter-3uav-v --seed 1 --out out/ --export
    missions/`` (PX4 flavour), then ``export out/result.json --dir missions-<flavour>-<end>/ --flavour
    <flavour> --end-action <end>`` on demand (:meth:`export`)."""

    def __init__(self, root: Path):
        self.root = root
        self._exports: dict[tuple[str, str], Path] = {}

    def run(self, *args: str, timeout_s: float = 600.0, check: bool = True) -> subprocess.CompletedProcess:
        """``gcs-planner ARGS`` in the flow's folder (this checkout's code), output captured."""
        proc = subprocess.run([sys.executable, "-m", "gcs_planner", *args], cwd=self.root, capture_output=True,
                              text=True, timeout=timeout_s, env=dict(os.environ, MAVLINK20="1"))
        if check and proc.returncode != 0:
            raise AssertionError(f"gcs-planner {' '.join(args)} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}")
        return proc

    def export(self, flavour: str, end_action: str = "land") -> str:
        """The folder (relative to :attr:`root`) of the plan's export for ``flavour`` / ``end_action``."""
        key = (flavour, end_action)
        if key not in self._exports:
            if key == ("px4", "land"):
                name = "missions"  # the README's own (plan --export)
            else:
                name = f"missions-{flavour}-{end_action}"
                self.run("export", "out/result.json", "--format", "plan,waypoints", "--dir", name + "/",
                         "--flavour", flavour, "--end-action", end_action)
            self._exports[key] = Path(name)
        return str(self._exports[key])


@pytest.fixture(scope="session")
def readme_flow(tmp_path_factory) -> ReadmeFlow:
    """The README's plan and export, once per session (the planner's output is this checkout's)."""
    flow = ReadmeFlow(tmp_path_factory.mktemp("readme"))
    flow.run("plan", "copter-3uav-v", "--seed", "1", "--out", "out/", "--export", "missions/")
    return flow


__all__ = ["ReadmeFlow", "SitlFleet", "plan_homes"]
