"""Every conformance probe against the mock (default run) and against the real rigs (``sitl``).

See tests/conformance/framework.py: ``test_mock`` compares the mock with the facts recorded on the
real autopilots (``real_facts.json``, ``python -m tests.conformance.record /path/to/shared/sitl``);
``test_real`` runs the probe on vehicle 1 of the rig, writes what it saw to
``<tmp_path>/observed.json`` and asserts what must hold there.
"""

from __future__ import annotations

import json

import pytest

from tests.conformance.framework import RECORD_CMD, all_probes, assert_same, load_facts, mock_target, real_target
from tests.sitl.rigs import plan_homes

PROBES = all_probes()
CASES = [(name, f) for name, p in PROBES.items() for f in p.flavours]
IDS = [f"{n}-{f}" for n, f in CASES]
FACTS = load_facts()


@pytest.mark.parametrize(("name", "flavour"), CASES, ids=IDS)
def test_mock(name, flavour):
    p = PROBES[name]
    real = FACTS.get("probes", {}).get(name, {}).get(flavour)
    if real is None:
        pytest.fail(f"no real facts recorded for {name} [{flavour}]: run `{RECORD_CMD} --only {name}`", pytrace=False)
    with mock_target(flavour, plan_homes(1)[0], **p.mock_fleet) as t:
        mock = p.run(t)
    if p.compare is not None:
        p.compare(mock, real, flavour)
    else:
        assert_same(mock, real)


@pytest.mark.sitl
@pytest.mark.parametrize(("name", "flavour"), CASES, ids=IDS)
def test_real(name, flavour, sitl_fleet, tmp_path):
    p = PROBES[name]
    fleet = sitl_fleet(flavour, at_home=p.needs_home)
    if p.dirty:
        fleet.mark_dirty()
    t = real_target(flavour, fleet.urls, fleet.homes[0] if fleet.homes else None, fleet.rig)
    obs = p.run(t)
    (tmp_path / "observed.json").write_text(json.dumps(obs, indent=1))
    print(f"{name} [{flavour}] observed: {json.dumps(obs)}")
    if p.check_real is not None:
        p.check_real(obs, flavour)
