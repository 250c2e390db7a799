from __future__ import annotations

import pytest

from _model_scenarios import FakeScenario, make_scenario


@pytest.fixture
def scenario() -> FakeScenario:
    return make_scenario()
