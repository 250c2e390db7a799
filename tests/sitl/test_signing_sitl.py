"""MAVLink 2 signing on real autopilots (issue 20, finding 5).

ArduCopter: ``key install`` with three ``--connect`` installs on every vehicle and says so per
vehicle (with the SERIAL0 warning); a signed upload passes; ``upload`` without the key stops at the
first heartbeat with exit 5; ``key install`` to an armed vehicle is refused naming it, before
anything is sent.  PX4 (v1.16: no signing): ``key install`` fails clearly (exit 5, why).
At the end signing is turned off again (an all-zero key, signed) and DISARM_DELAY restored; if that
fails the reset sees the vehicles sign and restarts the rig.
"""

from __future__ import annotations

import time

import pytest

from gcs_planner.link.signing import load_key
from tests.conformance.framework import ProbeClient
from tests.conformance.probes_signing import _setup_signing
from tests.conformance.probes_vehicle import _armed, _disarm, set_mode

pytestmark = pytest.mark.sitl


def _connects(urls):
    return [a for u in urls for a in ("--connect", u)]


def test_key_install_on_every_arducopter_then_only_signed_tools_pass(sitl_fleet, readme_flow):
    fleet = sitl_fleet("ardupilot")
    key = "fleet-sitl.key"
    (readme_flow.root / key).unlink(missing_ok=True)
    readme_flow.run("key", "new", key)
    # an armed vehicle is refused by name, before anything is sent (ArduPilot would refuse it too)
    serial1 = fleet.urls[1].replace(":5770", ":5772")  # SITL's TCP port serves one client: arm over SERIAL1
    with ProbeClient(serial1) as c:
        c.heartbeat(10.0)
        # no auto-disarm on the ground (DISARM_DELAY 10 s) while the command starts: the rig restarts after
        c.mav.param_set_send(c.target, 1, b"DISARM_DELAY", 0.0, 2)
        assert c.wait("PARAM_VALUE", lambda m: m.param_id == "DISARM_DELAY", 5.0) is not None
        set_mode(c, "ardupilot", "offboard")
        assert c.command(400, 1) == 0 and _armed(c)
        r = readme_flow.run("key", "install", key, "--connect", fleet.urls[1], "--timeout", "20", check=False)
        _disarm(c)
        set_mode(c, "ardupilot", "stabilize")
        c.mav.param_set_send(c.target, 1, b"DISARM_DELAY", 10.0, 2)  # as it was
    assert r.returncode == 5, r.stdout + r.stderr
    assert "vehicle 2 is armed: ArduPilot refuses SETUP_SIGNING while armed; disarm first" in r.stdout, r.stdout
    assert "Traceback" not in r.stderr
    # every --connect gets the key, one line per vehicle
    r = readme_flow.run("key", "install", key, *_connects(fleet.urls), "--timeout", "20", check=False)
    assert r.returncode == 0, r.stdout + r.stderr
    for s in (1, 2, 3):
        assert f"vehicle {s} signs with {key} now" in r.stdout, r.stdout
        assert f"warning: vehicle {s}: ArduCopter still acts on unsigned" in r.stdout, r.stdout
    folder = readme_flow.export("ardupilot", "land")
    r = readme_flow.run("upload", folder, *_connects(fleet.urls), "--timeout", "30", check=False)
    assert r.returncode == 5 and "signs its messages: pass --signing-key" in r.stderr, r.stdout + r.stderr
    r = readme_flow.run("upload", folder, *_connects(fleet.urls), "--timeout", "60", "--signing-key", key, check=False)
    assert r.returncode == 0 and r.stdout.count(" ok ") == 3, r.stdout + r.stderr
    # SERIAL1 (TCP 5762 + 10 i) does not act on unsigned requests, SERIAL0 does (measured, docs/live.md)
    with ProbeClient(fleet.urls[0].replace(":5760", ":5762")) as c:
        c.heartbeat(10.0)
        assert c.count(0, timeout_s=3.0) is None
    with ProbeClient(fleet.urls[0]) as c:
        c.heartbeat(10.0)
        assert c.count(0, timeout_s=3.0) is not None
    secret = load_key(readme_flow.root / key)
    for url in fleet.urls:  # signing off again (all zeros, signed with the key)
        with ProbeClient(url, signing_key=secret) as c:
            c.heartbeat(10.0)
            _setup_signing(c, bytes(32), 0)


def test_key_install_on_px4_says_it_has_no_signing(sitl_fleet, readme_flow):
    fleet = sitl_fleet("px4")
    key = "px4-sitl.key"
    (readme_flow.root / key).unlink(missing_ok=True)
    readme_flow.run("key", "new", key)
    t0 = time.monotonic()
    r = readme_flow.run("key", "install", key, "--connect", fleet.urls[0], "--timeout", "5", check=False)
    assert r.returncode == 5, r.stdout + r.stderr
    assert "PX4 (v1.16) has no MAVLink signing: it ignores SETUP_SIGNING" in r.stdout, r.stdout
    assert "Traceback" not in r.stderr and time.monotonic() - t0 < 60
