"""Which real autopilots the ``sitl`` tests may use, from the environment.

``GCS_SITL_ARDUPILOT=tcp://127.0.0.1:5760,tcp://127.0.0.1:5770,...`` and
``GCS_SITL_PX4=udpin://127.0.0.1:14540,udpin://127.0.0.1:14541,...``: one connection per vehicle
(or one shared link), comma-separated.  Unset or empty: the tests needing them skip.  The suite's
``sitl`` gate (tests/conftest.py) also wants ``GCS_SITL=1``.
"""

from __future__ import annotations

import os

import pytest

VARS = {"ardupilot": "GCS_SITL_ARDUPILOT", "px4": "GCS_SITL_PX4"}


def urls(flavour: str) -> list[str]:
    """The connection URLs named for ``flavour`` ("ardupilot" / "px4"); [] when unset."""
    raw = os.environ.get(VARS[flavour], "")
    return [u.strip() for u in raw.split(",") if u.strip()]


def require(flavour: str) -> list[str]:
    """:func:`urls`, or skip the test cleanly when none are named."""
    got = urls(flavour)
    if not got:
        pytest.skip(f"no {flavour} autopilot: set {VARS[flavour]}=URL[,URL...] (and GCS_SITL=1)")
    return got
