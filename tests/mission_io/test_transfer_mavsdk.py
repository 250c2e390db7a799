"""Mission transfer client against a real vehicle-side peer: MAVSDK 4's MissionRawServer.

Real UDP packets over 127.0.0.1; MAVSDK's vehicle sends to our pymavlink ``udpin`` port, either
directly or through a seeded lossy relay.  Ports 21000-21019.
"""

from __future__ import annotations

import math
import os
import random
import select
import socket
import threading

os.environ.setdefault("MAVLINK20", "1")

import pytest  # noqa: E402
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.mission_raw_server import MissionRawServer  # noqa: E402

from gcs_planner.errors import MissionTransferError  # noqa: E402
from mission_io.items import MissionItem, MissionType  # noqa: E402
from mission_io.mavconn import MavConn  # noqa: E402
from mission_io.transfer import download, upload  # noqa: E402
from mission_io.verified import compare_items, upload_verified  # noqa: E402

VEHICLE_SYSID = 7


def _mission(n: int) -> list[MissionItem]:
    items = [MissionItem(seq=0, frame=3, command=22, param1=15.0, param4=math.nan,
                         x=473977418, y=85455939, z=20.0)]
    for i in range(1, n - 1):
        if i % 10 == 5:
            items.append(MissionItem(seq=i, frame=2, command=178, param1=1, param2=7.5, param3=-1))
        else:
            items.append(MissionItem(seq=i, frame=3, command=16, param2=2.0, param4=math.nan,
                                     x=473977418 + 137 * i, y=85455939 - 91 * i, z=20.0 + 0.25 * i))
    items.append(MissionItem(seq=n - 1, frame=2, command=20))
    return items


class _Vehicle:
    """A MAVSDK autopilot with a MissionRawServer that records every incoming mission."""

    def __init__(self, url: str):
        cfg = Configuration.create_with_component_type(ComponentType.AUTOPILOT)
        cfg.system_id = VEHICLE_SYSID
        self.mavsdk = Mavsdk(cfg)
        self.server = MissionRawServer(self.mavsdk.server_component())
        self.received: list[tuple[object, list]] = []
        self.event = threading.Event()
        self.server.subscribe_incoming_mission(self._on_mission)
        assert int(self.mavsdk.add_any_connection(url)) == 0

    def _on_mission(self, result, plan, _ud) -> None:
        self.received.append((result, list(plan.mission_items)))
        self.event.set()

    def close(self) -> None:
        # plugin first, then the instance: a plugin outliving its Mavsdk is freed later by the
        # garbage collector against a destroyed core (a native crash at teardown).
        self.server.destroy()
        self.mavsdk.destroy()


class _LossyRelay:
    """UDP relay vehicle <-> GCS dropping packets with a seeded probability in each direction."""

    def __init__(self, vehicle_port: int, gcs_port: int, loss: float, seed: int):
        self.v_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.v_sock.bind(("127.0.0.1", vehicle_port))  # the vehicle sends here
        self.g_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.g_sock.bind(("127.0.0.1", 0))
        self.gcs_addr = ("127.0.0.1", gcs_port)
        self.vehicle_addr: tuple[str, int] | None = None
        self.loss = loss
        self.rng = random.Random(seed)
        self.dropped = 0
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.v_sock, self.g_sock], [], [], 0.05)
            for s in ready:
                data, addr = s.recvfrom(65535)
                if self.rng.random() < self.loss:
                    self.dropped += 1
                    continue
                if s is self.v_sock:
                    self.vehicle_addr = addr
                    self.g_sock.sendto(data, self.gcs_addr)
                elif self.vehicle_addr is not None:
                    self.v_sock.sendto(data, self.vehicle_addr)

    def close(self) -> None:
        self._stop.set()
        self._t.join(timeout=2)
        self.v_sock.close()
        self.g_sock.close()


@pytest.fixture
def direct():
    port = 21001
    with MavConn(f"udpin://127.0.0.1:{port}") as link:
        veh = _Vehicle(f"udpout://127.0.0.1:{port}")
        try:
            yield link, veh
        finally:
            veh.close()


def test_upload_to_mavsdk_server_delivers_exactly_the_items(direct):
    link, veh = direct
    info = link.wait_autopilot(timeout_s=5.0)
    assert (info.sysid, info.compid) == (VEHICLE_SYSID, 1)  # learned from MAVSDK's heartbeat
    items = _mission(34)
    seen: list[tuple[int, int]] = []
    upload(link, info.sysid, items, MissionType.MISSION, progress=lambda d, t: seen.append((d, t)))
    assert veh.event.wait(5.0)
    result, got = veh.received[-1]
    assert result.name == "SUCCESS"
    assert len(got) == len(items)
    for sent, g in zip(items, got):
        held = MissionItem(seq=g.seq, frame=g.frame, command=g.command, current=g.current,
                           autocontinue=g.autocontinue, param1=g.param1, param2=g.param2, param3=g.param3,
                           param4=g.param4, x=g.x, y=g.y, z=g.z, mission_type=g.mission_type)
        assert sent.same_as(held), (sent, held)
    assert seen[-1] == (34, 34) and [d for d, _ in seen] == sorted(d for d, _ in seen)
    # and MAVSDK's server hands the same mission back on download
    back = download(link, info.sysid, MissionType.MISSION)
    compare_items(items, back, sysid=info.sysid, mission_type=MissionType.MISSION)


def test_upload_verified_through_10pct_lossy_relay_to_mavsdk_server():
    gcs_port, veh_port = 21002, 21003
    with MavConn(f"udpin://127.0.0.1:{gcs_port}") as link:
        relay = _LossyRelay(veh_port, gcs_port, loss=0.1, seed=4)
        veh = _Vehicle(f"udpout://127.0.0.1:{veh_port}")
        try:
            info = link.wait_autopilot(VEHICLE_SYSID, timeout_s=8.0)
            items = _mission(12)  # MAVSDK re-requests every 500 ms: keep the test short
            try:
                rep = upload_verified(link, info.sysid, items, MissionType.MISSION, attempts=4)
            except MissionTransferError as exc:  # must be a clear error if it fails
                assert exc.sysid == VEHICLE_SYSID and exc.mission_type == "mission"
                pytest.fail(f"lossy upload failed: {exc}")
            assert rep.n_items == 12 and not rep.home_skipped
            assert relay.dropped > 0
            assert veh.event.wait(2.0)
            assert len(veh.received[-1][1]) == 12
        finally:
            veh.close()
            relay.close()


def test_udpout_gcs_to_a_listening_mavsdk_vehicle():
    """The other direction (the issue's ``--connect udpout:127.0.0.1:PORT``): the vehicle listens and
    learns our address from our heartbeat."""
    port = 21004
    veh = _Vehicle(f"udpin://127.0.0.1:{port}")
    try:
        with MavConn(f"udpout:127.0.0.1:{port}") as link:
            info = link.wait_autopilot(VEHICLE_SYSID, timeout_s=5.0)
            items = _mission(31)
            rep = upload_verified(link, info.sysid, items, MissionType.MISSION, attempts=1)
            assert rep.n_items == 31
        assert veh.event.wait(2.0) and len(veh.received[-1][1]) == 31
    finally:
        veh.close()
