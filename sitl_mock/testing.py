"""Reusable pytest helpers for tests that need a mock fleet.

    from sitl_mock.testing import mock_fleet
    def test_x():
        with mock_fleet(n_vehicles=1, flavour="px4", base_port=20540) as fleet: ...

or, as a fixture factory in a conftest::

    from sitl_mock.testing import mock_fleet_factory as mock_fleet_factory  # noqa: F401

which gives tests a ``mock_fleet_factory(**kwargs)`` fixture whose fleets are closed at teardown
and which fails the test if the mock raised while handling a message.
"""

from __future__ import annotations

import contextlib
import os
from typing import Any, Iterator

os.environ.setdefault("MAVLINK20", "1")

from sitl_mock.fleet import MockFleet  # noqa: E402


@contextlib.contextmanager
def mock_fleet(**kwargs: Any) -> Iterator[MockFleet]:
    """A started :class:`MockFleet`; on exit closes it and re-raises the first handler error."""
    fleet = MockFleet(**kwargs)
    with fleet:
        yield fleet
    if fleet.errors:
        raise AssertionError(f"sitl_mock raised while handling messages: {fleet.errors[0]!r}") \
            from fleet.errors[0]
    if fleet.loop_error is not None:
        raise AssertionError(f"sitl_mock loop died: {fleet.loop_error!r}") from fleet.loop_error


try:  # the fixture exists only where pytest is installed
    import pytest

    @pytest.fixture
    def mock_fleet_factory():
        """``mock_fleet_factory(**MockFleet kwargs) -> MockFleet`` (started; closed at teardown)."""
        stack = contextlib.ExitStack()

        def make(**kwargs: Any) -> MockFleet:
            return stack.enter_context(mock_fleet(**kwargs))

        with stack:
            yield make
except ImportError:  # pragma: no cover
    pass


def wait_mission_store_ready(fleet: MockFleet) -> None:
    """Sleep until every vehicle of ``fleet`` takes mission uploads: a mock ArduCopter refuses them
    with MAV_MISSION_NO_SPACE for ``missions.refuse_uploads_s`` after boot, as a real one does in
    its first second (``sitl_mock.mission_server``).  Bounded by that window; PX4: no wait."""
    import time

    for v in fleet.vehicles:
        left = v.missions.refuse_uploads_s - v.uptime_s() if v.flavour.value == "ardupilot" else 0.0
        if left > 0:
            time.sleep(fleet.clock.wall_s(left) + 0.05)


class PymavlinkClient:
    """A minimal, deadline-bounded pymavlink ground station for tests against the mock.

    ``PymavlinkClient(url)`` listens (``udpin``) like a GCS on the vehicle's port;
    every wait has a timeout and drains older messages.  As the tool's own links do
    (``gcs_planner.link.streams``), it asks each vehicle it hears to switch off the fast streams
    nothing here reads (a mock PX4 sends its real rates, about 405 messages a second per vehicle,
    which a test that does not read for a few seconds would lose its answers under), unless
    ``quiet=False``; its socket buffer is 1 MB.
    """

    def __init__(self, url: str, *, source_system: int = 255, source_component: int = 190,
                 quiet: bool = True):
        from pymavlink import mavutil

        from gcs_planner.link.url import parse_url

        self.conn = mavutil.mavlink_connection(parse_url(url).pymavlink(),
                                               source_system=source_system,
                                               source_component=source_component,
                                               autoreconnect=False)
        self.mav = self.conn.mav
        import socket

        sock = getattr(self.conn, "port", None)
        if isinstance(sock, socket.socket):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.quiet = quiet
        self._quieted: set[int] = set()
        self.target = (1, 1)
        self.statustexts: list[tuple[int, int, str]] = []  # (sysid, severity, text) seen so far

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> "PymavlinkClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def wait(self, msg_type: str | tuple[str, ...], pred=None, timeout_s: float = 3.0,
             sysid: int | None = None):
        """The next message of ``msg_type`` (from ``sysid`` if given) satisfying ``pred``."""
        import time

        types = (msg_type,) if isinstance(msg_type, str) else tuple(msg_type)
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no {types} within {timeout_s} s")
            m = self.conn.recv_match(blocking=True, timeout=min(left, 0.1))
            if m is None:
                continue
            self._seen(m)
            if m.get_type() not in types:
                continue
            if sysid is not None and m.get_srcSystem() != sysid:
                continue
            if pred is None or pred(m):
                return m

    def _seen(self, m) -> None:
        """Every received message: keep STATUSTEXTs; the first HEARTBEAT of a PX4 (ArduPilot sends
        nothing unasked): its unread fast streams off."""
        t = m.get_type()
        if t == "STATUSTEXT":
            self.statustexts.append((m.get_srcSystem(), m.severity, m.text))
        elif t == "HEARTBEAT" and self.quiet and m.get_srcComponent() == 1 and m.autopilot == 12 \
                and m.get_srcSystem() not in self._quieted:
            from gcs_planner.link import streams

            self._quieted.add(m.get_srcSystem())
            for st in streams.QUIET:
                self.mav.command_long_send(m.get_srcSystem(), 1, 511, 0, st.msg_id, -1, 0, 0, 0, 0, 0)

    def heartbeat(self, timeout_s: float = 3.0, sysid: int | None = None):
        hb = self.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1, timeout_s, sysid)
        self.target = (hb.get_srcSystem(), hb.get_srcComponent())
        return hb

    def send_heartbeat(self) -> None:
        self.mav.heartbeat_send(6, 8, 0, 0, 0)  # GCS, INVALID autopilot

    def command(self, command: int, *params: float, timeout_s: float = 2.0, sysid: int | None = None):
        """COMMAND_LONG (params padded with 0) -> the matching COMMAND_ACK's result."""
        p = list(params) + [0.0] * (7 - len(params))
        tgt = sysid if sysid is not None else self.target[0]
        self.mav.command_long_send(tgt, 1, command, 0, *p)
        ack = self.wait("COMMAND_ACK", lambda m: m.command == command, timeout_s, sysid=tgt)
        return ack.result

    def upload(self, items, mission_type: int = 0, timeout_s: float = 10.0, *,
               resend_s: float = 0.5, sysid: int | None = None) -> int:
        """Upload ``items`` (mission_io MissionItem) answering MISSION_REQUEST[_INT]; returns the
        MISSION_ACK result.  Resends MISSION_COUNT while no request arrives (lossy links)."""
        import time

        tgt = sysid if sysid is not None else self.target[0]
        n = len(items)
        self.mav.mission_count_send(tgt, 1, n, mission_type)
        deadline = time.monotonic() + timeout_s
        last = time.monotonic()
        got_request = False
        while time.monotonic() < deadline:
            try:
                m = self.wait(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"),
                              lambda m: getattr(m, "mission_type", 0) == mission_type,
                              timeout_s=resend_s, sysid=tgt)
            except TimeoutError:
                if not got_request or time.monotonic() - last > resend_s:
                    self.mav.mission_count_send(tgt, 1, n, mission_type)
                    last = time.monotonic()
                continue
            if m.get_type() == "MISSION_ACK":
                return m.type
            got_request = True
            last = time.monotonic()
            if 0 <= m.seq < n:
                it = items[m.seq]
                self.mav.mission_item_int_send(tgt, 1, m.seq, it.frame, it.command, it.current,
                                               it.autocontinue, it.param1, it.param2, it.param3,
                                               it.param4, it.x, it.y, it.z, mission_type)
        raise TimeoutError(f"mission upload of {n} items not acknowledged within {timeout_s} s")

    def download(self, mission_type: int = 0, timeout_s: float = 10.0, sysid: int | None = None):
        """MISSION_REQUEST_LIST -> COUNT -> REQUEST_INT per item -> ACK; returns the items."""
        import time

        from mission_io.items import MissionItem

        tgt = sysid if sysid is not None else self.target[0]
        deadline = time.monotonic() + timeout_s
        count = None
        while count is None:
            if time.monotonic() > deadline:
                raise TimeoutError("no MISSION_COUNT")
            self.mav.mission_request_list_send(tgt, 1, mission_type)
            try:
                count = self.wait("MISSION_COUNT", lambda m: m.mission_type == mission_type,
                                  0.5, sysid=tgt).count
            except TimeoutError:
                pass
        out = []
        for seq in range(count):
            while True:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"no item {seq}")
                self.mav.mission_request_int_send(tgt, 1, seq, mission_type)
                try:
                    m = self.wait(("MISSION_ITEM_INT", "MISSION_ACK"), None, 0.5, sysid=tgt)
                except TimeoutError:
                    continue
                if m.get_type() == "MISSION_ACK":
                    raise RuntimeError(f"download aborted with MISSION_ACK {m.type} at item {seq}")
                if m.seq != seq:
                    continue
                out.append(MissionItem(seq=m.seq, frame=m.frame, command=m.command,
                                       current=m.current, autocontinue=m.autocontinue,
                                       param1=m.param1, param2=m.param2, param3=m.param3,
                                       param4=m.param4, x=m.x, y=m.y, z=m.z,
                                       mission_type=m.mission_type))
                break
        self.mav.mission_ack_send(tgt, 1, 0, mission_type)
        return out

    def velocity(self, vn: float, ve: float, vd: float, yaw_rad: float | None = None,
                 sysid: int | None = None) -> None:
        """One SET_POSITION_TARGET_LOCAL_NED velocity setpoint (type_mask 3527 / 2503 with yaw)."""
        tgt = sysid if sysid is not None else self.target[0]
        mask = 3527 if yaw_rad is None else 2503
        self.mav.set_position_target_local_ned_send(0, tgt, 1, 1, mask, 0, 0, 0, vn, ve, vd,
                                                    0, 0, 0, yaw_rad or 0.0, 0)

    def stream_velocity(self, seconds: float, vn: float, ve: float, vd: float = 0.0,
                        rate_hz: float = 20.0, sysid: int | None = None) -> None:
        """Send velocity setpoints at ``rate_hz`` for ``seconds`` (draining input meanwhile)."""
        import time

        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.velocity(vn, ve, vd, sysid=sysid)
            self.drain()
            time.sleep(1.0 / rate_hz)

    def collect(self) -> list:
        """Everything already received (oldest first), without waiting."""
        out = []
        while (m := self.conn.recv_match(blocking=False)) is not None:
            out.append(m)
            self._seen(m)
        return out

    def drain(self) -> int:
        """Discard everything already received; returns how many messages."""
        n = 0
        while (m := self.conn.recv_match(blocking=False)) is not None:
            n += 1
            self._seen(m)
        return n
