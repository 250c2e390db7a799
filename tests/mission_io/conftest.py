"""Fixtures for the mission_io tests (MAVLINK20 before any pymavlink import)."""

import os

os.environ.setdefault("MAVLINK20", "1")

import pytest

from gcs_planner.plan import Plan
from mio_plans import make_plan


@pytest.fixture
def plan() -> Plan:
    return make_plan()
