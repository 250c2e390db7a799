"""MavConn's udpin socket is safe to send on while its receiver thread learns new peers.

pymavlink's ``mavudp`` (udpin) keeps every address it hears from in ``conn.clients`` and ``write``
iterates over it; our receiver thread adds to it while another thread sends.  A new peer's first
packet arriving mid-send raised "Set changed size during iteration" in the sender (seen in
tests/fuzz/test_fuzz_packets.py under load).  Deterministic here: the set grows inside the
iteration, which a plain set refuses.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import pytest  # noqa: E402

from mission_io.mavconn import MavConn, _SnapshotSet  # noqa: E402

PORT = 27390  # tests/mission_io: 27390-27399 for this file


def _grow_while_iterating(clients: set) -> None:
    for i, _ in enumerate(clients):
        if i > 50:
            break
        clients.add(("127.0.0.1", 40000 + i))


def test_a_plain_set_refuses_growing_while_iterated():
    with pytest.raises(RuntimeError, match="changed size"):
        _grow_while_iterating({("127.0.0.1", 1)})


def test_the_open_udpin_connection_iterates_a_snapshot():
    conn = MavConn(f"udpin://127.0.0.1:{PORT}").open()
    try:
        clients = conn._conn.clients
        assert isinstance(clients, _SnapshotSet)
        clients.add(("127.0.0.1", 1))
        _grow_while_iterating(clients)  # a peer learnt while write() walks the set: no error
        assert len(clients) == 2  # the walk saw the one-element snapshot; its add is kept
        conn._conn.write(b"\xfd")  # pymavlink's own write over the guarded set
    finally:
        conn.close()
