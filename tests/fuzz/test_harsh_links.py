"""Harsher links: the mock's seeded reordering, and the short version of
``benchmarks/bench_harsh_links.py`` (40 % loss each way + reordering + duplication: verified or a
clear failure, never a false success).  Real UDP over 127.0.0.1; ports 26480-26499."""

from __future__ import annotations

import os
import socket
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

from benchmarks.bench_harsh_links import bench, parser  # noqa: E402
from sitl_mock.faults import Faults  # noqa: E402
from sitl_mock.fleet import MockFleet  # noqa: E402


def _sequence_numbers(port: int, reorder: float, seconds: float = 1.5) -> list[int]:
    """``time_boot_ms`` of the ATTITUDE messages the mock sends to a listener on ``port``, in
    arrival order (the mock stamps them in sending order)."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", port))
    rx.settimeout(0.2)
    parser_ = mavlink2.MAVLink(None)
    seqs: list[int] = []
    try:
        with MockFleet(n_vehicles=1, flavour="px4", base_port=port, seed=5, relay_peers=False) as fleet:
            fleet.vehicle(1).faults.set_link(reorder=reorder, hold_s=0.3)  # > the 50 ms between ATTITUDEs
            deadline = time.monotonic() + seconds
            while time.monotonic() < deadline:
                try:
                    data, _ = rx.recvfrom(65536)
                except socket.timeout:
                    continue
                for m in parser_.parse_buffer(data) or []:
                    if m.get_type() == "ATTITUDE":
                        seqs.append(m.time_boot_ms)
    finally:
        rx.close()
    return seqs


def _backwards(stamps: list[int]) -> int:
    """Steps where the timestamp went back."""
    return sum(1 for a, b in zip(stamps, stamps[1:]) if b < a)


def test_reorder_holds_packets_back_so_later_ones_overtake():
    plain = _sequence_numbers(26480, reorder=0.0)
    mixed = _sequence_numbers(26481, reorder=0.3)
    assert len(plain) > 20 and len(mixed) > 20
    assert _backwards(plain) == 0
    assert _backwards(mixed) > 0


def test_set_link_checks_probabilities():
    f = Faults()
    f.set_link(loss=0.4, dup=0.1, reorder=0.3, hold_s=0.03)
    assert (f.loss_in, f.loss_out, f.dup_in, f.dup_out, f.reorder_in, f.reorder_out) == (0.4, 0.4, 0.1, 0.1, 0.3, 0.3)
    with pytest.raises(ValueError, match="loss"):
        f.set_link(loss=1.5)
    with pytest.raises(ValueError, match="hold_s"):
        f.set_link(hold_s=0.0)
    f.clear()
    assert f.reorder_in == f.reorder_out == 0.0


def test_short_harsh_link_bench_never_false_success():
    args = parser().parse_args(["--runs", "3", "--vehicles", "1", "--items", "8", "--base-port", "26490"])
    up, down = bench(args, echo=lambda _line: None)
    assert up.n == 3 and down.n == 3
    assert up.false_success == 0 and down.false_success == 0, up.notes + down.notes
    assert up.unclear == 0 and down.unclear == 0, up.notes + down.notes
