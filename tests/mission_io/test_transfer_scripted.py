"""Mission transfer client against a scripted pymavlink vehicle: the protocol corner cases
(out-of-order and deprecated requests, ArduPilot's spurious INVALID_SEQUENCE, error ACKs,
capabilities, a float MISSION_ITEM download, silence).  Real UDP over 127.0.0.1, ports 21020-21059.
"""

from __future__ import annotations

import math
import os
import threading
import time

os.environ.setdefault("MAVLINK20", "1")

import pytest  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from gcs_planner.errors import LinkTimeout, MissionTransferError  # noqa: E402
from mission_io.items import MissionItem, MissionType  # noqa: E402
from mission_io.mavconn import MavConn  # noqa: E402
from mission_io.transfer import (Timeouts, autopilot_capabilities, clear, download, require_capability,  # noqa: E402
                                 result_text, upload)
from mission_io.verified import upload_verified  # noqa: E402

m = mavutil.mavlink
FENCE_CAP = m.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
RALLY_CAP = m.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
INT_CAP = m.MAV_PROTOCOL_CAPABILITY_MISSION_INT


class ScriptedVehicle:
    """A minimal vehicle: heartbeats, AUTOPILOT_VERSION, upload / download / clear with knobs.

    ``order``: the seqs to request on upload, in that order (default 0..n-1);
    ``deprecated``: ask with MISSION_REQUEST and answer downloads with float MISSION_ITEM;
    ``spurious_after``: send MISSION_ACK(INVALID_SEQUENCE) after receiving that seq, then go on;
    ``reject``: (seq, result) answer that item with an error ACK and stop;
    ``mute_after``: stop answering after receiving that seq (an outage).
    """

    def __init__(self, port: int, *, sysid: int = 3, autopilot: int = m.MAV_AUTOPILOT_PX4,
                 capabilities: int = INT_CAP | FENCE_CAP | RALLY_CAP):
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=sysid, source_component=1)
        self.sysid, self.autopilot, self.capabilities = sysid, autopilot, capabilities
        self.store: dict[int, list[MissionItem]] = {0: [], 1: [], 2: []}
        self.order: list[int] | None = None
        self.deprecated = False
        self.spurious_after: int | None = None
        self.reject: tuple[int, int] | None = None
        self.mute_after: int | None = None
        self.answer_capabilities = "512"  # "512" (REQUEST_MESSAGE), "520" (old command only) or "none"
        self.answer_downloads = True
        self.mangle_seq: int | None = None  # store this item with z + 5 m (a vehicle that alters it)
        self.no_space: float = 0  # answer this many MISSION_COUNTs with NO_SPACE (a store not ready)
        self.no_space_text: str | None = None  # and say this in a STATUSTEXT first
        self.counts = 0  # MISSION_COUNTs received
        self._up: dict | None = None
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def close(self) -> None:
        self._stop.set()
        self._t.join(timeout=2)
        self.conn.close()

    def _send(self, msg) -> None:
        self.conn.mav.send(msg)

    def _request(self, seq: int, mt: int) -> None:
        if self.deprecated:
            self._send(self.conn.mav.mission_request_encode(255, 190, seq, mt))
        else:
            self._send(self.conn.mav.mission_request_int_encode(255, 190, seq, mt))

    def _run(self) -> None:
        next_hb = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                self._send(self.conn.mav.heartbeat_encode(m.MAV_TYPE_QUADROTOR, self.autopilot, 1, 0, 3))
                next_hb = now + 0.2
            up = self._up
            if up and not up["muted"] and now - up["t"] > 0.25:  # re-request what we wait for
                self._request(up["order"][up["k"]], up["mt"])
                up["t"] = now
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is not None and msg.get_type() != "BAD_DATA":
                self._handle(msg, time.monotonic())

    def _handle(self, msg, now: float) -> None:
        t = msg.get_type()
        if t == "COMMAND_LONG" and msg.command == m.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == 148:
            if self.answer_capabilities == "512":
                self._send(self.conn.mav.command_ack_encode(msg.command, m.MAV_RESULT_ACCEPTED))
                self._send(self.conn.mav.autopilot_version_encode(self.capabilities, 0, 0, 0, 0, [0] * 8,
                                                                  [0] * 8, [0] * 8, 0, 0, 0))
            elif self.answer_capabilities == "520":  # an older autopilot: only the old command
                self._send(self.conn.mav.command_ack_encode(msg.command, m.MAV_RESULT_UNSUPPORTED))
        elif (t == "COMMAND_LONG" and msg.command == m.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
              and self.answer_capabilities == "520"):
            self._send(self.conn.mav.autopilot_version_encode(self.capabilities, 0, 0, 0, 0, [0] * 8,
                                                              [0] * 8, [0] * 8, 0, 0, 0))
        elif t == "MISSION_COUNT" and self.counts < self.no_space:
            self.counts += 1
            if self.no_space_text:
                self._send(self.conn.mav.statustext_encode(m.MAV_SEVERITY_WARNING, self.no_space_text.encode()))
            self._send(self.conn.mav.mission_ack_encode(255, 190, m.MAV_MISSION_NO_SPACE, msg.mission_type))
        elif t == "MISSION_COUNT":
            self.counts += 1
            order = list(self.order) if self.order is not None else list(range(msg.count))
            self._up = {"mt": msg.mission_type, "n": msg.count, "order": order, "k": 0, "got": {}, "t": now,
                        "muted": False}
            if msg.count == 0:
                self.store[msg.mission_type] = []
                self._up = None
                self._send(self.conn.mav.mission_ack_encode(255, 190, m.MAV_MISSION_ACCEPTED, msg.mission_type))
            else:
                self._request(order[0], msg.mission_type)
        elif t == "MISSION_ITEM_INT" and self._up and msg.mission_type == self._up["mt"]:
            up = self._up
            if up["muted"] or msg.seq != up["order"][up["k"]]:
                return
            if self.reject and msg.seq == self.reject[0]:
                self._send(self.conn.mav.mission_ack_encode(255, 190, self.reject[1], up["mt"]))
                self._up = None
                return
            up["got"][msg.seq] = MissionItem(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                                             autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2,
                                             param3=msg.param3, param4=msg.param4, x=msg.x, y=msg.y, z=msg.z,
                                             mission_type=msg.mission_type)
            if self.mangle_seq == msg.seq:
                up["got"][msg.seq] = MissionItem(**{**{k: getattr(up["got"][msg.seq], k) for k in MissionItem.__slots__},
                                                    "z": msg.z + 5.0})
            if self.mute_after is not None and msg.seq == self.mute_after:
                up["muted"] = True
                return
            if self.spurious_after is not None and msg.seq == self.spurious_after:
                self._send(self.conn.mav.mission_ack_encode(255, 190, m.MAV_MISSION_INVALID_SEQUENCE, up["mt"]))
            up["k"] += 1
            up["t"] = now
            if up["k"] == up["n"]:
                self.store[up["mt"]] = [up["got"][i] for i in range(up["n"])]
                self._up = None
                self._send(self.conn.mav.mission_ack_encode(255, 190, m.MAV_MISSION_ACCEPTED, msg.mission_type))
            else:
                self._request(up["order"][up["k"]], up["mt"])
        elif t in ("MISSION_REQUEST_LIST", "MISSION_REQUEST_INT") and not self.answer_downloads:
            return
        elif t == "MISSION_REQUEST_LIST":
            self._send(self.conn.mav.mission_count_encode(255, 190, len(self.store[msg.mission_type]),
                                                          msg.mission_type))
        elif t == "MISSION_REQUEST_INT":
            items = self.store[msg.mission_type]
            if 0 <= msg.seq < len(items):
                it = items[msg.seq]
                if self.deprecated:
                    self._send(self.conn.mav.mission_item_encode(
                        255, 190, it.seq, it.frame, it.command, it.current, it.autocontinue, it.param1, it.param2,
                        it.param3, it.param4, it.x / 1e7, it.y / 1e7, it.z, it.mission_type))
                else:
                    self._send(self.conn.mav.mission_item_int_encode(
                        255, 190, it.seq, it.frame, it.command, it.current, it.autocontinue, it.param1, it.param2,
                        it.param3, it.param4, it.x, it.y, it.z, it.mission_type))
        elif t == "MISSION_CLEAR_ALL":
            self.store[msg.mission_type] = []
            self._send(self.conn.mav.mission_ack_encode(255, 190, m.MAV_MISSION_ACCEPTED, msg.mission_type))


def _items(n: int, mt: MissionType = MissionType.MISSION) -> list[MissionItem]:
    if mt is MissionType.FENCE:
        return [MissionItem(seq=i, frame=0, command=5004, param1=30.0 + i, x=473977418 + 1000 * i, y=85455939,
                            mission_type=1) for i in range(n)]
    return [MissionItem(seq=i, frame=3, command=16, param4=math.nan, x=473977418 + 11 * i, y=85455939 - 7 * i,
                        z=10.0 + i, mission_type=int(mt)) for i in range(n)]


FAST = Timeouts(count_s=0.5, item_s=0.1, retries=3, heartbeat_s=3.0)


@pytest.fixture
def pair(request):
    port = request.param
    with MavConn(f"udpin://127.0.0.1:{port}") as link:
        veh = ScriptedVehicle(port)
        try:
            link.wait_autopilot(3, timeout_s=3.0)
            yield link, veh
        finally:
            veh.close()


@pytest.mark.parametrize("pair", [21020], indirect=True)
def test_out_of_order_deprecated_requests_and_float_download(pair):
    link, veh = pair
    veh.order = [0, 2, 1, 3, 4, 5, 6, 7, 8, 9]
    veh.deprecated = True
    items = _items(10)
    upload(link, 3, items, timeouts=FAST)
    assert [it.seq for it in veh.store[0]] == list(range(10))
    assert all(a.same_as(b) for a, b in zip(items, veh.store[0]))
    back = download(link, 3, timeouts=FAST)  # answered with float MISSION_ITEM
    # float32 degrees resolve ~4e-6 deg (38 degE7) at 47 deg: the deprecated message loses that
    assert len(back) == 10 and all(a.same_as(b, xy_tol_e7=40) for a, b in zip(items, back))
    assert not all(a.same_as(b) for a, b in zip(items, back))


@pytest.mark.parametrize("pair", [21021], indirect=True)
def test_spurious_invalid_sequence_does_not_abort(pair):
    link, veh = pair
    veh.spurious_after = 4
    rep = upload_verified(link, 3, _items(8), timeouts=FAST, attempts=1)
    assert rep.n_items == 8 and rep.attempts == 1
    assert len(veh.store[0]) == 8


@pytest.mark.parametrize("pair", [21022], indirect=True)
def test_error_ack_names_vehicle_item_and_meaning_and_what_is_held(pair):
    link, veh = pair
    veh.store[0] = _items(3)  # an old mission stays (as PX4 keeps it on a failed upload)
    veh.reject = (6, m.MAV_MISSION_INVALID_PARAM1)
    with pytest.raises(MissionTransferError) as ei:
        upload_verified(link, 3, _items(9), timeouts=FAST, attempts=3)
    e = ei.value
    assert (e.sysid, e.mission_type, e.seq) == (3, "mission", 6)
    assert e.result == "MAV_MISSION_INVALID_PARAM1 (param1 has an invalid value)"
    msg = str(e)
    assert msg.startswith("vehicle sysid 3, mission, item 6: ")
    assert "MAV_MISSION_INVALID_PARAM1" in msg and "(gave up after 1 attempt)" in msg  # content errors are not retried
    assert "the vehicle now holds 3 mission items (sent 9)" in msg


@pytest.mark.parametrize("pair", [21023], indirect=True)
def test_silence_mid_upload_fails_naming_the_item(pair):
    link, veh = pair
    veh.mute_after = 4
    t0 = time.monotonic()
    with pytest.raises(MissionTransferError) as ei:
        upload(link, 3, _items(10), timeouts=FAST)
    assert ei.value.seq == 5 and ei.value.sysid == 3
    assert "item 5 never requested" in str(ei.value)
    assert time.monotonic() - t0 < 5.0  # bounded by the retries


@pytest.mark.parametrize("pair", [21024], indirect=True)
def test_capability_check_refuses_fence_without_the_bit(pair):
    link, veh = pair
    veh.capabilities = INT_CAP | RALLY_CAP
    assert autopilot_capabilities(link, 3, timeouts=FAST) == INT_CAP | RALLY_CAP
    with pytest.raises(MissionTransferError, match="MAV_PROTOCOL_CAPABILITY_MISSION_FENCE"):
        require_capability(link, 3, MissionType.FENCE, timeouts=FAST)
    require_capability(link, 3, MissionType.RALLY, timeouts=FAST)  # no error
    # fence and rally round trip on a vehicle that has them, then clear
    upload(link, 3, _items(4, MissionType.FENCE), MissionType.FENCE, timeouts=FAST)
    assert [it.command for it in download(link, 3, MissionType.FENCE, timeouts=FAST)] == [5004] * 4
    clear(link, 3, MissionType.FENCE, timeouts=FAST)
    assert download(link, 3, MissionType.FENCE, timeouts=FAST) == []


def test_no_heartbeat_is_a_link_timeout():
    with MavConn("udpin://127.0.0.1:21025") as link:
        with pytest.raises(LinkTimeout, match="no heartbeat from sysid 9"):
            upload(link, 9, _items(2), timeouts=Timeouts(heartbeat_s=0.3))


def test_result_text_covers_every_mission_result():
    assert result_text(4) == "MAV_MISSION_NO_SPACE (Mission items exceed storage space)"
    assert result_text(13).startswith("MAV_MISSION_INVALID_SEQUENCE")
    assert result_text(99) == "unknown MAV_MISSION_RESULT 99"


def test_tcp_peer_that_closes_is_a_link_error_not_a_print_loop(capsys):
    import socket

    from gcs_planner.errors import LinkError

    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind(("127.0.0.1", 21026))
    srv.listen(1)
    try:
        with MavConn("tcpout://127.0.0.1:21026") as link:
            peer, _ = srv.accept()
            peer.close()  # the vehicle goes away
            t0 = time.monotonic()
            with pytest.raises(LinkError, match="TCP connection (was reset|closed)|closed the TCP connection"):
                link.wait_autopilot(1, timeout_s=5.0)
            assert time.monotonic() - t0 < 2.0
    finally:
        srv.close()
    assert capsys.readouterr().out.count("EOF on TCP socket") == 0


@pytest.mark.parametrize("pair", [21027], indirect=True)
def test_a_vehicle_holding_something_else_is_never_reported_as_success(pair):
    link, veh = pair
    veh.mangle_seq = 5
    with pytest.raises(MissionTransferError) as ei:
        upload_verified(link, 3, _items(9), timeouts=FAST, attempts=3)
    e = ei.value
    assert (e.sysid, e.seq) == (3, 5) and "vehicle holds a different item" in str(e)
    assert "z 15)" in str(e) and "z 20)" in str(e)  # sent vs held, in the message
    assert "(gave up after 1 attempt)" in str(e)  # a mismatch is not a loss: not retried
    assert "the vehicle now holds 9 mission items (sent 9)" in str(e)


@pytest.mark.parametrize("pair", [21028], indirect=True)
def test_an_unverifiable_upload_fails_and_says_the_read_back_failed(pair):
    link, veh = pair
    veh.answer_downloads = False
    with pytest.raises(MissionTransferError) as ei:
        upload_verified(link, 3, _items(4), timeouts=Timeouts(count_s=0.2, item_s=0.1, retries=2), attempts=2)
    msg = str(ei.value)
    assert msg.startswith("vehicle sysid 3, mission: read-back after the upload (the vehicle ACKed the upload) "
                          "failed: download: no MISSION_COUNT")
    assert "(gave up after 2 attempts)" in msg and "what the vehicle holds now is unknown" in msg
    assert len(veh.store[0]) == 4  # it does hold it, but we could not check: not a success


@pytest.mark.parametrize("pair", [21029], indirect=True)
def test_capabilities_fall_back_to_520_and_silence_refuses_the_fence(pair):
    link, veh = pair
    veh.answer_capabilities = "520"
    assert autopilot_capabilities(link, 3, timeouts=FAST) & FENCE_CAP
    link.cache.clear()
    veh.answer_capabilities = "none"
    t0 = time.monotonic()
    with pytest.raises(MissionTransferError, match="cannot confirm fence support"):
        require_capability(link, 3, MissionType.FENCE, timeouts=FAST)
    with pytest.raises(MissionTransferError, match="cannot confirm rally support"):
        require_capability(link, 3, MissionType.RALLY, timeouts=FAST)  # remembered: no second wait
    assert time.monotonic() - t0 < 4 * FAST.count_s + 1.0
    assert veh.store[1] == []


@pytest.mark.parametrize("pair", [21030], indirect=True)
def test_no_space_right_after_boot_is_retried_with_backoff(pair):
    link, veh = pair
    veh.no_space = 3  # a store that is not ready for the first three counts
    items = _items(6)
    upload(link, 3, items, timeouts=FAST)
    assert veh.counts == 4 and len(veh.store[0]) == 6
    assert all(a.same_as(b) for a, b in zip(veh.store[0], items))


@pytest.mark.parametrize("pair", [21031], indirect=True)
def test_no_space_that_persists_is_reported_in_the_vehicles_words(pair):
    link, veh = pair
    veh.no_space = math.inf
    veh.no_space_text = "Mission storage not ready"
    t = Timeouts(count_s=0.5, item_s=0.1, retries=3, heartbeat_s=3.0, boot_retry_s=1.0)
    with pytest.raises(MissionTransferError) as ei:
        upload(link, 3, _items(6), timeouts=t)
    text = str(ei.value)
    assert text.startswith("vehicle sysid 3, mission: vehicle refused the upload of 6 items ")
    assert "MAV_MISSION_NO_SPACE" in text and "the vehicle said: 'Mission storage not ready'" in text
    assert 2 <= veh.counts <= 4  # 0.25 + 0.5 s of backoff inside the 1 s window: retried, bounded


@pytest.mark.parametrize("pair", [21032], indirect=True)
def test_no_space_for_a_big_mission_is_not_retried(pair):
    link, veh = pair
    veh.no_space = math.inf
    with pytest.raises(MissionTransferError, match="at MISSION_COUNT: MAV_MISSION_NO_SPACE"):
        upload(link, 3, _items(150), timeouts=FAST)
    assert veh.counts == 1
