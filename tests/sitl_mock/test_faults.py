"""Faults on demand and mission-protocol validation / failure modes (QGC MockLink's list)."""

import time

import pytest

from mission_io.items import MissionItem
from sitl_mock import MissionFailure
from sitl_mock.testing import PymavlinkClient, wait_mission_store_ready

ACCEPTED, ERROR, UNSUPPORTED_FRAME, UNSUPPORTED, NO_SPACE = 0, 1, 2, 3, 4
INVALID_PARAM1, INVALID_SEQUENCE = 6, 13


def waypoints(home, n, *, ardupilot=False, frame=3):
    lat, lon, _ = home
    items = [MissionItem(seq=0, frame=0, command=16)] if ardupilot else []
    for i in range(n):
        items.append(MissionItem(seq=len(items), frame=frame, command=16,
                                 x=round((lat + 1e-5 * (i + 1)) * 1e7), y=round(lon * 1e7),
                                 z=10.0 + i))
    return items


def test_lossy_link_upload_completes_with_retries(mock_fleet_factory):
    with PymavlinkClient("udpin://127.0.0.1:20400") as c:
        fleet = mock_fleet_factory(n_vehicles=1, flavour="px4", base_port=20400, seed=3)
        v = fleet.vehicle(1)
        c.heartbeat()
        v.faults.loss_in = v.faults.loss_out = 0.2
        v.faults.dup_out = 0.2
        items = waypoints(v.home, 12)
        assert c.upload(items, timeout_s=25.0, resend_s=0.3) == ACCEPTED
        held = v.mission()
        assert len(held) == 12 and all(a.same_as(b) for a, b in zip(held, items))
        n_req = len([1 for m in v.received_of("MISSION_ITEM_INT")])
        assert n_req >= 12  # every item arrived at least once
        v.faults.clear()
        assert [it.seq for it in c.download()] == list(range(12))


@pytest.mark.parametrize("flavour, port", [("px4", 20410), ("ardupilot", 20420)])
def test_reject_item_gives_error_ack_at_that_seq(mock_fleet_factory, flavour, port):
    ap = flavour == "ardupilot"
    with PymavlinkClient(f"udpin://127.0.0.1:{port}") as c:
        fleet = mock_fleet_factory(n_vehicles=1, flavour=flavour, base_port=port, arm_delay_s=0)
        v = fleet.vehicle(1)
        c.heartbeat()
        old = waypoints(v.home, 5, ardupilot=ap)
        wait_mission_store_ready(fleet)  # a mock ArduCopter refuses uploads in its first second
        assert c.upload(old) == ACCEPTED
        v.faults.reject_item(2, 0, INVALID_PARAM1)
        new = waypoints((v.home[0] + 1e-3, v.home[1], 0), 5, ardupilot=ap)
        assert c.upload(new) == INVALID_PARAM1
        requested = [m.seq for m in v.received_of("MISSION_ITEM_INT")][-3:]
        assert requested == [0, 1, 2]  # the error came at item 2
        held = v.mission()
        if ap:  # not atomic: overwritten item by item up to the failure -> a mix
            assert len(held) == 6 and held[1].same_as(new[1]) and held[2].same_as(old[2])
        else:  # atomic: the old mission survives
            assert len(held) == 5 and all(a.same_as(b) for a, b in zip(held, old))


def test_validation_results(mock_fleet_factory):
    with PymavlinkClient("udpin://127.0.0.1:20430") as c:
        fleet = mock_fleet_factory(n_vehicles=1, flavour="px4", base_port=20430)
        v = fleet.vehicle(1)
        c.heartbeat()
        assert c.upload(waypoints(v.home, 2, frame=10)) == UNSUPPORTED_FRAME  # PX4: no terrain
        bad = [MissionItem(seq=0, frame=3, command=31337, x=1, y=1)]
        assert c.upload(bad) == UNSUPPORTED
        assert c.upload([MissionItem(seq=0, frame=0, command=5004, param1=0.0, mission_type=1,
                                     x=round(v.home[0] * 1e7), y=round(v.home[1] * 1e7))],
                        mission_type=1) == ACCEPTED  # PX4 v1.16 takes a circle without radius (measured)
        assert c.upload([MissionItem(seq=0, frame=0, command=16, mission_type=1)],
                        mission_type=1) == UNSUPPORTED  # not a fence item
        c.mav.mission_count_send(1, 1, 60_000, 0)
        assert c.wait("MISSION_ACK").type == NO_SPACE
        # an item out of sequence: PX4 answers INVALID_SEQUENCE and ends the transfer
        c.mav.mission_count_send(1, 1, 3, 0)
        c.wait("MISSION_REQUEST_INT", lambda m: m.seq == 0)
        c.mav.mission_item_int_send(1, 1, 2, 3, 16, 0, 1, 0, 0, 0, 0, 1, 1, 5.0, 0)
        assert c.wait("MISSION_ACK").type == INVALID_SEQUENCE
        assert v.mission() == []
        # rally points and clear all
        rally = [MissionItem(seq=0, frame=3, command=5100, mission_type=2,
                             x=round(v.home[0] * 1e7), y=round(v.home[1] * 1e7), z=20.0)]
        assert c.upload(rally, mission_type=2) == ACCEPTED
        assert c.upload(waypoints(v.home, 2)) == ACCEPTED
        assert [len(v.mission(t)) for t in (0, 1, 2)] == [2, 1, 1]  # the zero-radius circle above was taken
        c.mav.mission_clear_all_send(1, 1, 255)
        assert c.wait("MISSION_ACK").type == ACCEPTED
        assert [len(v.mission(t)) for t in (0, 1, 2)] == [0, 0, 0]


def test_mocklink_failure_modes(mock_fleet_factory):
    with PymavlinkClient("udpin://127.0.0.1:20440") as c:
        fleet = mock_fleet_factory(n_vehicles=1, flavour="px4", base_port=20440)
        v = fleet.vehicle(1)
        f = v.faults
        c.heartbeat()
        items = waypoints(v.home, 4)
        f.set_mission_failure(MissionFailure.WRITE_REQUEST_ERROR_ACK, seq=1)
        assert c.upload(items) == ERROR
        assert [m.seq for m in v.received_of("MISSION_ITEM_INT")] == [0]
        f.set_mission_failure(MissionFailure.WRITE_FINAL_ACK_MISSING_REQUESTS, seq=2)
        n0 = len(v.received_of("MISSION_ITEM_INT"))
        assert c.upload(items) == ACCEPTED  # ... though items 2, 3 were never asked for
        assert [m.seq for m in v.received_of("MISSION_ITEM_INT")[n0:]] == [0, 1]
        f.set_mission_failure(MissionFailure.WRITE_COUNT_NO_RESPONSE)
        c.mav.mission_count_send(1, 1, 4, 0)
        with pytest.raises(TimeoutError):
            c.wait(("MISSION_REQUEST_INT", "MISSION_ACK"), timeout_s=0.6)
        f.set_mission_failure(MissionFailure.WRITE_REQUEST_WRONG_SEQUENCE, seq=0)
        c.mav.mission_count_send(1, 1, 4, 0)
        assert c.wait("MISSION_REQUEST_INT").seq == 1  # asked for 1 when 0 was due
        f.set_mission_failure(MissionFailure.WRITE_FINAL_ACK_NO_RESPONSE)
        with pytest.raises(TimeoutError):
            c.upload(items, timeout_s=1.5, resend_s=2.0)
        assert len(v.mission()) == 4  # stored: only the ACK was withheld
        f.set_mission_failure(MissionFailure.READ_REQUEST_ERROR_ACK, seq=1)
        with pytest.raises(RuntimeError, match="MISSION_ACK 1 at item 1"):
            c.download()
        f.set_mission_failure(MissionFailure.READ_REQUEST_WRONG_SEQUENCE, seq=0)
        c.mav.mission_request_int_send(1, 1, 0, 0)
        assert c.wait("MISSION_ITEM_INT").seq == 1
        f.set_mission_failure(MissionFailure.READ_REQUEST_LIST_NO_RESPONSE)
        with pytest.raises(TimeoutError):
            c.download(timeout_s=1.0)
        f.set_mission_failure(None)
        assert len(c.download()) == 4


def test_link_faults_outage_duplication_latency_refuse_arm(mock_fleet_factory):
    with PymavlinkClient("udpin://127.0.0.1:20450") as c:
        fleet = mock_fleet_factory(n_vehicles=1, flavour="px4", base_port=20450, rate_hz=10)
        v = fleet.vehicle(1)
        c.heartbeat()
        # refuse_arm
        v.faults.refuse_arm = True
        assert c.command(400, 1) == 1  # TEMPORARILY_REJECTED
        c.drain()
        assert any("Arming denied" in t for _, _, t in c.statustexts) and not v.armed
        v.faults.refuse_arm = False
        # outage: nothing arrives for its duration, then the stream resumes
        c.drain()
        v.faults.outage(0.8)
        t0 = time.monotonic()
        m = c.wait("GLOBAL_POSITION_INT", timeout_s=3.0)
        assert time.monotonic() - t0 >= 0.7 and m is not None
        # duplication: every packet sent twice (same MAVLink sequence number)
        v.faults.dup_out = 1.0
        c.drain()
        got = [m for m in (c.wait("GLOBAL_POSITION_INT") for _ in range(4))]
        seqs = [m.get_seq() for m in got]
        assert seqs[0] == seqs[1] and seqs[2] == seqs[3]
        v.faults.dup_out = 0.0
        # latency both ways: a command's ACK takes at least twice the one-way delay
        v.faults.latency_s = 0.25
        t0 = time.monotonic()
        assert c.command(511, 30, 100_000) == 0
        assert time.monotonic() - t0 >= 0.5
        v.faults.clear()
