"""Tests against real autopilots running as software-in-the-loop (``@pytest.mark.sitl``).

Name them by environment variable, one comma-separated list of link URLs per flavour, one URL
per vehicle (its sysid is found from its heartbeat)::

    GCS_SITL_ARDUPILOT=tcp://127.0.0.1:5760,tcp://127.0.0.1:5770,tcp://127.0.0.1:5780
    GCS_SITL_PX4=udpin://127.0.0.1:14540,udpin://127.0.0.1:14541

The ``sitl_autopilots`` fixture gives ``[(flavour, url), ...]`` over every variable that is set
("ardupilot" / "px4"); a test that needs one flavour takes ``sitl_urls(flavour)``.  With none set
every test here is skipped (CI sets none).  Docs: docs/transfer.md "Against a real autopilot".
"""

from __future__ import annotations

import os

import pytest

SITL_ENV = {"ardupilot": "GCS_SITL_ARDUPILOT", "px4": "GCS_SITL_PX4"}


def _urls(env: str) -> list[str]:
    return [u.strip() for u in os.environ.get(env, "").split(",") if u.strip()]


@pytest.fixture
def sitl_autopilots() -> list[tuple[str, str]]:
    """Every autopilot named in the environment as (flavour, url); skips the test if none is."""
    out = [(flavour, url) for flavour, env in SITL_ENV.items() for url in _urls(env)]
    if not out:
        pytest.skip("no autopilot named: set " + " or ".join(SITL_ENV.values()))
    return out


@pytest.fixture
def sitl_urls():
    """``sitl_urls(flavour) -> [url, ...]``; skips the test if that flavour's variable is not set."""

    def get(flavour: str) -> list[str]:
        urls = _urls(SITL_ENV[flavour])
        if not urls:
            pytest.skip(f"{SITL_ENV[flavour]} not set")
        return urls

    return get
