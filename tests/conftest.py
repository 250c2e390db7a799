"""Suite-wide: the ``slow`` and ``sitl`` markers run only when GCS_SLOW=1 / GCS_SITL=1; ``sitl``
tests also run when an autopilot is named (GCS_SITL_ARDUPILOT / GCS_SITL_PX4, see tests/sitl) or
the shipped rigs are given (GCS_SITL_RIGS=/path/to/shared/sitl: tests/sitl/rigs.py starts 3
ArduCopter + 3 PX4 for the session, `.ci/run` sets it when ../shared/sitl exists).

``sitl`` tests run last (after every other test: the rigs then start, and load the machine, only
once the rest is done)."""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")  # before anything imports pymavlink

import pytest

SITL_TIMEOUT_S = 900  # per sitl test unless it says otherwise [s]
_GATES = {"slow": "GCS_SLOW", "sitl": "GCS_SITL"}
# naming an autopilot (or the rigs) opens the gate too
_NAMED = {"sitl": ("GCS_SITL_ARDUPILOT", "GCS_SITL_PX4", "GCS_SITL_RIGS")}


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


def _sitl_enabled() -> bool:
    return os.environ.get("GCS_SITL") == "1" or any(os.environ.get(e) for e in _NAMED["sitl"])


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config):
    """``-n auto`` (pyproject's addopts): GCS_TEST_WORKERS workers, default 4 (most tests wait on
    sockets and clocks, not on the CPU: 4 on 2 cores); 0 (one process, in file order, sitl tests
    last) when the sitl tests run, so the real autopilots never fly beside the rest of the suite."""
    if _sitl_enabled():
        return 0
    return int(os.environ.get("GCS_TEST_WORKERS", "4"))


def pytest_collection_modifyitems(config, items):
    for name, env in _GATES.items():
        if os.environ.get(env) == "1" or any(os.environ.get(e) for e in _NAMED.get(name, ())):
            continue
        skip = pytest.mark.skip(reason=f"{name} test: set {env}=1 to run it")
        for item in items:
            if item.get_closest_marker(name) is not None:  # (item.keywords also holds folder names)
                item.add_marker(skip)
    for item in items:  # a real flight takes minutes, and the first sitl test waits for the rigs
        if item.get_closest_marker("sitl") is not None and item.get_closest_marker("timeout") is None:
            item.add_marker(pytest.mark.timeout(SITL_TIMEOUT_S))
    items.sort(key=lambda it: it.get_closest_marker("sitl") is not None)  # stable: sitl tests last


@pytest.fixture(scope="session")
def sitl_rigs():
    """The session's :class:`tests.sitl.rigs.Rigs` when GCS_SITL_RIGS names the rigs' folder
    (started on first use, stopped at the end of the session whatever happens), else None."""
    folder = os.environ.get("GCS_SITL_RIGS", "").strip()
    if not folder:
        yield None
        return
    from tests.sitl.rigs import Rigs, install_signal_stop

    rigs = Rigs(folder)
    install_signal_stop(rigs)
    try:
        yield rigs
    finally:
        summary = rigs.summary()
        rigs.stop_all()
        if summary:
            print(f"\nsitl rigs: {summary}; stopped")
