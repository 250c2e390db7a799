"""Suite-wide: the ``slow`` and ``sitl`` markers run only when GCS_SLOW=1 / GCS_SITL=1; ``sitl``
tests also run when an autopilot is named (GCS_SITL_ARDUPILOT / GCS_SITL_PX4, see tests/sitl)."""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")  # before anything imports pymavlink

import pytest

_GATES = {"slow": "GCS_SLOW", "sitl": "GCS_SITL"}
_NAMED = {"sitl": ("GCS_SITL_ARDUPILOT", "GCS_SITL_PX4")}  # naming an autopilot opens the gate too


def pytest_sessionstart(session):
    """Build the planner's ahead-of-time kernel module (``optimize/aot.py``) once, before any test:
    on a fresh machine or after a kernel change it takes 20-80 s, which must not land inside the
    first test that plans (under its own timeout)."""
    from gcs_planner.optimize import aot

    if aot.will_build():
        import time

        t0 = time.perf_counter()
        aot.aot_table()
        print(f"gcs-planner: built the planner's kernels in {time.perf_counter() - t0:.0f} s (once per machine "
              f"and kernel source, {aot.aot_dir()})")


def pytest_collection_modifyitems(config, items):
    for name, env in _GATES.items():
        if os.environ.get(env) == "1" or any(os.environ.get(e) for e in _NAMED.get(name, ())):
            continue
        skip = pytest.mark.skip(reason=f"{name} test: set {env}=1 to run it")
        for item in items:
            if name in item.keywords:
                item.add_marker(skip)
