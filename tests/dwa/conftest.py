"""Fixtures for the DWA / simulation tests (the synthetic plan lives in dwa_synth.py)."""

from __future__ import annotations

import pytest

from dwa_synth import v_plan
from gcs_planner.plan import Plan


@pytest.fixture
def plan3() -> Plan:
    return v_plan()
