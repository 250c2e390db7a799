"""Fixtures for the sitl_mock tests.  Ports: this helper's range 20000-20999."""

import os

os.environ.setdefault("MAVLINK20", "1")

from sitl_mock.testing import mock_fleet_factory  # noqa: E402,F401
