"""Suite-wide: the ``slow`` and ``sitl`` markers run only when GCS_SLOW=1 / GCS_SITL=1."""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")  # before anything imports pymavlink

import pytest

_GATES = {"slow": "GCS_SLOW", "sitl": "GCS_SITL"}


def pytest_collection_modifyitems(config, items):
    for name, env in _GATES.items():
        if os.environ.get(env) == "1":
            continue
        skip = pytest.mark.skip(reason=f"{name} test: set {env}=1 to run it")
        for item in items:
            if name in item.keywords:
                item.add_marker(skip)
