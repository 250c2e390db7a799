"""The sitl fixtures for ``test_real`` (tests/sitl/conftest.py says what they do)."""

from tests.sitl.fixtures import sitl_fleet  # noqa: F401
