"""MAVLink 2 signing: key files, the tools (upload, download, fly, key install) and sitl_mock, over
real UDP on 127.0.0.1.  Ports 28000-28099 (this file's range).

What is shown: a signed upload and fly pass; the same without the key, with the wrong key, and a
replayed captured command fail (one line, exit 5 at the tool) or are ignored (the mock), and the
mock's per-vehicle counters prove every rejection.
"""

from __future__ import annotations

import re

import os
import socket
import stat

os.environ.setdefault("MAVLINK20", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from pymavlink import mavutil  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from gcs_planner.cli.app import app  # noqa: E402
from gcs_planner.errors import ConfigError  # noqa: E402
from gcs_planner.link import signing as sg  # noqa: E402
from gcs_planner.link import open_link  # noqa: E402
from gcs_planner.plan import GeoOrigin, Plan  # noqa: E402
from gcs_planner.plan_file import write_plan  # noqa: E402
from mission_io.export import export_fleet  # noqa: E402
from mission_io.fleet import load_fleet_missions  # noqa: E402
from mission_io.verified import compare_items  # noqa: E402
from gcs_planner.clock import ScaledClock  # noqa: E402
from sitl_mock.fleet import MockFleet  # noqa: E402

runner = CliRunner()
ORIGIN = GeoOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
mav = mavutil.mavlink


def _plan(n: int = 1, length_m: float = 24.0, speed_mps: float = 6.0) -> Plan:
    """``n`` parallel lanes east, 12 m apart, 3 m up."""
    wp = np.zeros((n, 3, 3))
    wp[:, :, 0] = [0.0, length_m / 2, length_m]
    wp[:, :, 1] = (np.arange(n) * 12.0)[:, None]
    wp[:, :, 2] = 3.0
    t_end = length_m / speed_mps
    return Plan(scenario_name="signing", origin=ORIGIN, waypoints_m=wp, times_s=np.array([0.0, t_end / 2, t_end]),
                safety_distance_m=4.0, speed_min_mps=0.0, speed_max_mps=speed_mps * 1.5)


def _homes(plan: Plan) -> list[tuple[float, float, float]]:
    from gcs_planner.geo import enu_to_geodetic

    enu = plan.waypoints_m[:, 0, :].copy()
    enu[:, 2] = 0.0
    return [tuple(float(c) for c in g) for g in enu_to_geodetic(enu, plan.origin).reshape(-1, 3)]


@pytest.fixture
def keys(tmp_path):
    """(good key file, its bytes, another key file)."""
    good, other = tmp_path / "fleet.key", tmp_path / "other.key"
    assert runner.invoke(app, ["key", "new", str(good)]).exit_code == 0
    assert runner.invoke(app, ["key", "new", str(other)]).exit_code == 0
    return good, sg.load_key(good), other


def _missions(tmp_path, plan: Plan, flavour: str = "px4"):
    out = tmp_path / "missions"
    export_fleet(plan, out, formats="plan", flavour=flavour)
    return out, load_fleet_missions(out)[1]


def _one_line_error(r) -> str:
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in r.output + r.stderr, r.output + r.stderr
    return lines[0]


# ------------------------------------------------------------------------------------- key files
def test_key_new_writes_a_0600_hex_file_and_refuses_to_overwrite(tmp_path):
    path = tmp_path / "k.key"
    r = runner.invoke(app, ["key", "new", str(path)])
    assert r.exit_code == 0, r.output
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    text = path.read_text()
    assert len(text) == 65 and text.endswith("\n") and bytes.fromhex(text.strip()) == sg.load_key(path)
    r = runner.invoke(app, ["key", "new", str(path)])
    assert r.exit_code == 3 and "exists; pass --force" in _one_line_error(r) and path.read_text() == text
    r = runner.invoke(app, ["key", "new", str(path), "--force"])
    assert r.exit_code == 0 and path.read_text() != text and stat.S_IMODE(path.stat().st_mode) == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k.key"]  # no temp file left behind


def test_key_file_forms_and_refusals(tmp_path):
    key = bytes(range(1, 33))
    raw, hexnl, hexbare = tmp_path / "raw", tmp_path / "hexnl", tmp_path / "hex"
    raw.write_bytes(key)
    hexnl.write_text(key.hex() + "\n")
    hexbare.write_text(key.hex().upper())
    for p in (raw, hexnl, hexbare):
        p.chmod(0o600)
        assert sg.load_key(p) == key
    hexnl.chmod(0o640)  # group may read: refused, naming the file and the fix
    with pytest.raises(ConfigError, match=rf"{hexnl}: .*group/others \(mode 0640\): chmod 600 {hexnl}"):
        sg.load_key(hexnl)
    raw.chmod(0o602)  # others may write: refused too
    with pytest.raises(ConfigError, match="chmod 600"):
        sg.load_key(raw)
    for name, data, what in (("short", b"abc\n", "expected 32 raw bytes or 64 hex digits, got 4 bytes"),
                             ("nothex", b"zz" * 32, "expected 32 raw bytes or 64 hex digits"),
                             ("zero", bytes(32), "all zeros")):
        p = tmp_path / name
        p.write_bytes(data)
        p.chmod(0o600)
        with pytest.raises(ConfigError, match=what):
            sg.load_key(p)
    with pytest.raises(ConfigError, match="cannot read the signing key"):
        sg.load_key(tmp_path / "missing")
    # at the CLI: one line, exit 3, before any link is opened
    r = runner.invoke(app, ["upload", str(tmp_path), "-c", "udpin://127.0.0.1:28099", "--signing-key", str(hexnl)])
    assert r.exit_code == 3 and f"chmod 600 {hexnl}" in _one_line_error(r)
    r = runner.invoke(app, ["upload", str(tmp_path), "-c", "udpin://127.0.0.1:28099", "--allow-unsigned"])
    assert r.exit_code == 3 and "--allow-unsigned needs --signing-key" in _one_line_error(r)


def test_mavsdk_backend_with_a_key_is_refused_in_one_line(tmp_path, keys):
    good, key, _ = keys
    result = write_plan(_plan(), tmp_path / "result.json")
    r = runner.invoke(app, ["fly", str(result), "-c", "udpin://127.0.0.1:28098", "--backend", "mavsdk",
                            "--signing-key", str(good), "--quiet"])
    assert r.exit_code == 3
    assert "mavsdk backend cannot sign" in _one_line_error(r) and "--backend pymavlink" in r.stderr
    with pytest.raises(ConfigError, match="mavsdk backend cannot sign"):
        open_link("udpin://127.0.0.1:28098", "mavsdk", signing=sg.SigningConfig(key=key))


def test_verifier_checks_signature_before_the_stream_timestamp():
    """A frame signed with another key and a far-future timestamp must not lock the stream (pymavlink's
    own check records the timestamp first); a good frame older than the stream's is a replay; a new
    stream more than 60 s behind is refused."""
    key, other = bytes(range(1, 33)), bytes(range(2, 34))
    tx = mavutil.mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    rx = mavutil.mavlink.MAVLink(None)  # parses without a key; the Verifier checks
    ver = sg.Verifier(key)
    now = sg.signing_timestamp()

    def frame(k: bytes, ts: int):
        sg.sign_outgoing(tx, None, 0)
        sg.sign_outgoing(tx, k, 7)
        tx.signing.timestamp = ts
        return rx.parse_char(tx.heartbeat_encode(6, 8, 0, 0, 4).pack(tx))

    assert ver.verdict(frame(other, now + 10**9)) == "bad_signature"
    assert ver.verdict(frame(key, now)) == "signed_ok"
    assert ver.verdict(frame(key, now)) == "replayed"  # same timestamp again
    assert ver.verdict(frame(key, now + 1)) == "signed_ok"
    tx.srcSystem = 254  # a new stream, 61 s old
    assert ver.verdict(frame(key, now - 61 * 100_000)) == "replayed"
    assert ver.verdict(rx.parse_char(mavutil.mavlink.MAVLink(None, 3, 1).heartbeat_encode(2, 12, 0, 0, 4)
                                     .pack(mavutil.mavlink.MAVLink(None, 3, 1)))) == "unsigned_dropped"
    assert ver.counts() == sg.SigningCounts(signed_ok=2, bad_signature=1, replayed=2, unsigned_dropped=1)
    assert ver.problem(3) and "does not sign" in ver.problem(3) and ver.problem(255) is None


# ------------------------------------------------------------------------------------- upload
def test_signed_upload_passes_unsigned_and_wrong_key_fail_in_one_line(tmp_path, keys):
    good, key, other = keys
    out, missions = _missions(tmp_path, _plan(2))
    with MockFleet(n_vehicles=2, flavour="px4", base_port=28000, signing_key=key) as fleet:
        urls = ["-c", fleet.url(1), "-c", fleet.url(2)]
        r = runner.invoke(app, ["upload", str(out), *urls, "--timeout", "5", "--signing-key", str(good)])
        assert r.exit_code == 0, r.output + r.stderr
        assert r.stdout.count(" ok ") == 2 and "signing:" not in r.stderr  # nothing dropped: no counts line
        for vm in missions:
            compare_items(vm.items, fleet.vehicle(vm.sysid).mission(0), sysid=vm.sysid, mission_type=0)
        signed = [fleet.signing_counts(s) for s in (1, 2)]
        assert all(c.signed_ok > 10 and c.dropped == 0 for c in signed)

        r = runner.invoke(app, ["upload", str(out), *urls, "--timeout", "5"])  # no key
        assert r.exit_code == 5
        # the first of the two vehicles heard names itself: either may come first
        assert re.fullmatch(r"error: vehicle [12] signs its messages: pass --signing-key", _one_line_error(r))
        r = runner.invoke(app, ["upload", str(out), *urls, "--timeout", "5", "--signing-key", str(other)])
        assert r.exit_code == 5
        assert re.search(r"vehicle [12] signs its messages with a different key: check --signing-key",
                         _one_line_error(r))
        assert "bad signature dropped" in r.stderr  # the tool's own counters
        # the tools stopped at the vehicles' first heartbeat: nothing of theirs was acted on (what the
        # mock drops is shown message by message in the mock test below)
        after = [fleet.signing_counts(s) for s in (1, 2)]
        assert all(a.signed_ok == b.signed_ok for a, b in zip(after, signed))
        r = runner.invoke(app, ["download", "-c", fleet.url(1), "-o", str(tmp_path / "back.plan"),
                                "--signing-key", str(good)])
        assert r.exit_code == 0, r.output + r.stderr


def test_key_from_the_environment_and_unsigned_vehicle_with_allow_unsigned(tmp_path, keys):
    good, key, _ = keys
    out, _ = _missions(tmp_path, _plan(1))
    with MockFleet(n_vehicles=1, flavour="px4", base_port=28010) as fleet:  # the vehicle does not sign
        args = ["upload", str(out), "-c", fleet.url(1), "--timeout", "5"]
        r = runner.invoke(app, args, env={sg.SIGNING_KEY_ENV: str(good)})
        assert r.exit_code == 5
        assert "vehicle 1 does not sign its messages: install the key" in _one_line_error(r)
        r = runner.invoke(app, [*args, "--allow-unsigned"], env={sg.SIGNING_KEY_ENV: str(good)})
        assert r.exit_code == 0, r.output + r.stderr
        assert "unsigned accepted" in r.stderr  # counted, in the summary
    with MockFleet(n_vehicles=1, flavour="px4", base_port=28015, signing_key=key) as fleet:
        r = runner.invoke(app, ["upload", str(out), "-c", fleet.url(1), "--timeout", "5"],
                          env={sg.SIGNING_KEY_ENV: str(good)})
        assert r.exit_code == 0, r.output + r.stderr


# ------------------------------------------------------------------------------------- the mock
def _raw(port: int, key: bytes | None):
    """A plain pymavlink GCS on udpin port ``port``, signing with ``key`` (None: unsigned)."""
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    if key is not None:
        sg.sign_outgoing(conn.mav, key, 9)
        conn.mav.signing.allow_unsigned_callback = lambda *_: True  # read everything: the test looks
        conn.mav.check_signature = lambda *_: True
    return conn


def _wait_msg(conn, fleet, kind: str, timeout_s: float = 5.0):
    return fleet.wait_until(lambda: conn.recv_match(type=kind, blocking=True, timeout=0.1), timeout_s, what=kind)


def test_mock_drops_unsigned_wrongly_signed_and_replayed_commands_writes_and_setpoints(keys):
    _good, key, other = keys
    with MockFleet(n_vehicles=1, flavour="px4", base_port=28020, signing_key=key) as fleet:
        v = fleet.vehicle(1)
        for k, counter in ((None, "unsigned_dropped"), (sg.load_key(other), "bad_signature")):
            conn = _raw(28020, k)
            try:
                _wait_msg(conn, fleet, "HEARTBEAT")  # the mock's reply address is our socket now
                before = getattr(fleet.signing_counts(1), counter)
                conn.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                conn.mav.mission_count_send(1, 1, 3, 0)  # a mission write
                for _ in range(5):  # velocity setpoints
                    conn.mav.set_position_target_local_ned_send(0, 1, 1, 1, 2503, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0)
                fleet.wait_until(lambda: getattr(fleet.signing_counts(1), counter) >= before + 7, 5.0,
                                 what=f"7 more {counter}")
            finally:
                conn.close()
        assert not v.armed and v.received_of("COMMAND_LONG") == [] and v.received_of("MISSION_COUNT") == []
        assert v.received_of("SET_POSITION_TARGET_LOCAL_NED") == [] and v.setpoint_rate_hz(30.0) == 0.0

        # the right key: arm is acted on; its exact bytes, sent again later, are a replay
        conn = _raw(28020, key)
        try:
            hb = _wait_msg(conn, fleet, "HEARTBEAT")
            assert sg.is_signed_frame(hb)  # the mock signs what it sends
            arm = conn.mav.command_long_encode(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            conn.mav.send(arm)
            captured = bytes(arm.get_msgbuf())
            fleet.wait_until(lambda: v.armed, 5.0, what="armed by the signed command")
            conn.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
            fleet.wait_until(lambda: not v.armed, 5.0, what="disarmed")
            replayed = fleet.signing_counts(1).replayed
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:  # another program, same bytes
                attacker.sendto(captured, ("127.0.0.1", v.links[0].local_port))
                fleet.wait_until(lambda: fleet.signing_counts(1).replayed == replayed + 1, 5.0, what="replay dropped")
            assert not v.armed and len(v.received_of("COMMAND_LONG")) == 2  # the arm and the disarm only
        finally:
            conn.close()


def test_key_install_sets_the_mocks_key_then_only_signed_tools_pass(tmp_path, keys):
    """On the ArduPilot flavour: PX4 v1.16 has no signing (it ignores SETUP_SIGNING, as the mock does)."""
    good, key, other = keys
    out, _ = _missions(tmp_path, _plan(1), "ardupilot")
    with MockFleet(n_vehicles=1, flavour="ardupilot", base_port=28030, arm_delay_s=0.0) as fleet:
        fleet.vehicle(1).missions.refuse_uploads_s = 0.0
        assert fleet.signing_counts(1) is None
        r = runner.invoke(app, ["key", "install", str(good), "-c", fleet.url(1), "--timeout", "5"])
        assert r.exit_code == 0, r.output + r.stderr
        assert f"vehicle 1 signs with {good} now" in r.stdout
        assert fleet.vehicle(1).signing.key == key
        r = runner.invoke(app, ["upload", str(out), "-c", fleet.url(1), "--timeout", "5"])
        assert r.exit_code == 5 and "vehicle 1 signs its messages: pass --signing-key" in _one_line_error(r)
        # installing another key needs the current one: unsigned, the vehicle ignores it
        r = runner.invoke(app, ["key", "install", str(other), "-c", fleet.url(1), "--timeout", "3"])
        assert r.exit_code == 5 and "pass --signing-key" in _one_line_error(r)
        r = runner.invoke(app, ["key", "install", str(other), "-c", fleet.url(1), "--timeout", "5",
                                "--signing-key", str(good)])
        assert r.exit_code == 0, r.output + r.stderr
        r = runner.invoke(app, ["upload", str(out), "-c", fleet.url(1), "--timeout", "5", "--signing-key", str(other)])
        assert r.exit_code == 0, r.output + r.stderr


# ------------------------------------------------------------------------------------- fly
def test_signed_fly_passes_unsigned_and_wrong_key_fail_in_one_line(tmp_path, keys):
    good, key, other = keys
    plan = _plan(1)
    result = write_plan(plan, tmp_path / "result.json")
    fast = ScaledClock(3.0)  # the flight is not about time: the mock and fly on one 3x clock
    with MockFleet(n_vehicles=1, flavour="px4", base_port=28040, homes=_homes(plan), signing_key=key,
                   clock=fast) as fleet:
        args = ["fly", str(result), "-c", fleet.url(1), "--backend", "pymavlink", "--quiet", "--connect-timeout", "5",
                "--clock-rate", str(fast.rate)]
        for k, text in ((None, "vehicle 1 signs its messages: pass --signing-key"),
                        (other, "vehicle 1 signs its messages with a different key: check --signing-key")):
            r = runner.invoke(app, args + (["--signing-key", str(k)] if k else []))
            assert r.exit_code == 5 and text in _one_line_error(r)
        assert not fleet.vehicle(1).armed and fleet.vehicle(1).received_of("COMMAND_LONG") == []
        assert fleet.signing_counts(1).signed_ok == 0
        r = runner.invoke(app, args + ["--signing-key", str(good)])
        assert r.exit_code == 0, r.output + r.stderr
        assert "goal reached" in r.stdout
        assert len(fleet.vehicle(1).received_of("SET_POSITION_TARGET_LOCAL_NED")) > 20


def test_the_bar_mock_cli_with_a_key_then_upload_with_and_without_it(tmp_path, keys):
    """`gcs-planner mock --signing-key K` (a subprocess) with `upload --signing-key K`: ok; without: exit 5."""
    import subprocess
    import sys

    good, _key, _ = keys
    out, _ = _missions(tmp_path, _plan(2))
    cmd = [sys.executable, "-m", "gcs_planner", "mock", "-n", "2", "--base-port", "28050", "--signing-key", str(good),
           "--duration", "60"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, MAVLINK20="1"))
    try:
        assert "signing: every vehicle signs with" in _read_until(proc, "running for")
        urls = ["-c", "udpin://127.0.0.1:28050", "-c", "udpin://127.0.0.1:28051", "--timeout", "10"]
        r = runner.invoke(app, ["upload", str(out), *urls, "--signing-key", str(good)])
        assert r.exit_code == 0 and r.stdout.count(" ok ") == 2, r.output + r.stderr
        r = runner.invoke(app, ["upload", str(out), *urls])
        assert r.exit_code == 5 and r.stdout == ""
        assert re.fullmatch(r"error: vehicle [12] signs its messages: pass --signing-key\n", r.stderr)
    finally:
        proc.terminate()
        proc.communicate(timeout=10)


def _read_until(proc, marker: str, timeout_s: float = 30.0) -> str:
    """The mock's stdout up to the line containing ``marker``; fails after ``timeout_s``."""
    import select
    import time

    text, deadline = "", time.monotonic() + timeout_s
    while marker not in text:
        left = deadline - time.monotonic()
        assert left > 0, f"mock printed no {marker!r} within {timeout_s} s: {text}"
        if select.select([proc.stdout], [], [], left)[0]:
            chunk = os.read(proc.stdout.fileno(), 4096).decode()  # unbuffered: select sees every byte
            assert chunk, f"mock exited: {text}"
            text += chunk
    return text


# ------------------------------------------------------------------------------------- key install, per vehicle
def test_key_install_installs_on_every_link_and_names_each_vehicle(keys):
    """Issue 20, finding 5: every --connect gets the key (it took the last one only), one line per
    vehicle, the SERIAL0 warning for ArduCopter; an armed vehicle is refused by name before anything
    is sent; PX4 (no signing in v1.16) fails saying so."""
    good, key, _other = keys
    with MockFleet(n_vehicles=3, flavour="ardupilot", base_port=28050, arm_delay_s=0.0) as fleet:
        from sitl_mock.testing import PymavlinkClient

        with PymavlinkClient(fleet.url(3)) as c:  # vehicle 3 armed (GUIDED, on the ground)
            c.send_heartbeat()
            c.heartbeat(sysid=3)
            assert c.command(176, 1, 4, sysid=3) == 0 and c.command(400, 1, sysid=3) == 0
            r = runner.invoke(app, ["key", "install", str(good), "-c", fleet.url(1), "-c", fleet.url(2),
                                    "-c", fleet.url(3), "--timeout", "5"])
            assert fleet.vehicle(3).armed
        assert r.exit_code == 5, r.output + r.stderr
        assert f"vehicle 1 signs with {good} now" in r.stdout and f"vehicle 2 signs with {good} now" in r.stdout
        assert "vehicle 3 is armed: ArduPilot refuses SETUP_SIGNING while armed; disarm first" in r.stdout
        assert r.stdout.count("warning: vehicle ") == 2 and "first serial port (SERIAL0" in r.stdout
        assert "installed on 2 of 3 vehicles; not on 3" in _one_line_error(r)
        assert fleet.vehicle(1).signing.key == key and fleet.vehicle(2).signing.key == key
        assert fleet.vehicle(3).signing is None  # nothing was sent to it
    with MockFleet(n_vehicles=1, flavour="px4", base_port=28060) as fleet:
        r = runner.invoke(app, ["key", "install", str(good), "-c", fleet.url(1), "--timeout", "3"])
        assert r.exit_code == 5 and "PX4 (v1.16) has no MAVLink signing" in r.stdout, r.output + r.stderr
        assert fleet.vehicle(1).signing is None


def test_the_mock_arducopter_acts_on_unsigned_messages_on_its_first_serial_port_only(keys):
    """As the real one (conformance probe signing.links): with a key, its own link (SERIAL0) answers
    an unsigned MISSION_REQUEST_LIST, its other link (the shared GCS link: SERIAL1) does not."""
    from sitl_mock.testing import PymavlinkClient

    _good, key, _other = keys
    with MockFleet(n_vehicles=1, flavour="ardupilot", base_port=28070, gcs_port=28075, signing_key=key) as fleet:
        for url, answered in ((fleet.url(1), True), (fleet.gcs_url(), False)):
            with PymavlinkClient(url) as c:
                c.send_heartbeat()
                c.heartbeat(sysid=1)
                c.mav.mission_request_list_send(1, 1, 0)
                try:
                    c.wait("MISSION_COUNT", timeout_s=1.5, sysid=1)
                    got = True
                except TimeoutError:
                    got = False
                assert got is answered, url
        assert fleet.signing_counts(1).unsigned_dropped >= 1  # counted on the GCS link only
