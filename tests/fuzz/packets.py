"""Hostile MAVLink traffic for the packet-fuzz tests: a seeded generator of bad frames and an
injector thread that sends them over UDP to a port (a client's ``udpin`` port or a mock
vehicle's socket) while a real transfer or flight runs.

Frames (:func:`hostile_frames`): random bytes; valid frames with a flipped CRC byte, a wrong
length byte, cut short or with bytes appended; unknown message ids (a valid-looking v2 header,
id 0xFFFFFF); and valid messages with absurd values, sent as the vehicle (sysid 1) or as
sysid 0: HEARTBEATs from sysid 0, MISSION_COUNT 65535, MISSION_REQUEST_INT for seq 9999 and out of
order, MISSION_ACK ACCEPTED / errors out of the blue, MISSION_ITEM_INT with NaN params,
LOCAL_POSITION_NED / GLOBAL_POSITION_INT / ATTITUDE with NaN, inf and extreme values,
SET_POSITION_TARGET_LOCAL_NED with NaN velocities (at the mock), COMMAND_LONG arm with NaN.
"""

from __future__ import annotations

import math
import os
import random
import socket
import threading

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

NAN, INF = math.nan, math.inf


def _packer(sysid: int, compid: int = 1) -> mavlink2.MAVLink:
    return mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)


def absurd_messages(rng: random.Random, *, to_vehicle: bool) -> list[tuple[int, object]]:
    """(source sysid, message) pairs with absurd values; ``to_vehicle``: also commands and setpoints."""
    f = rng.choice((NAN, INF, -INF, 1e38, -1e38, 0.0))
    i32 = rng.choice((2 ** 31 - 1, -2 ** 31, 0))
    seq = rng.choice((0, 1, 2, 5, 9999, 65535))
    mt = rng.choice((0, 1, 2, 255))
    m = _packer(1)
    out: list[tuple[int, object]] = [
        (0, m.heartbeat_encode(2, 12, 0, 0, 4)),
        (1, m.heartbeat_encode(rng.randrange(256), rng.randrange(256), 255, 2 ** 32 - 1, 255)),
        (1, m.mission_count_encode(255, 0, 65535, mt)),
        (1, m.mission_request_int_encode(255, 0, seq, mt)),
        (1, m.mission_request_encode(255, 0, seq, mt)),
        (1, m.mission_ack_encode(255, 0, rng.choice((0, 1, 5, 13, 15)), mt)),
        (1, m.mission_item_int_encode(255, 0, seq, 3, 16, 0, 1, f, f, f, f, i32, i32, f, mt)),
        (1, m.local_position_ned_encode(1000, f, f, f, f, f, f)),
        (1, m.global_position_int_encode(1000, i32, i32, i32, i32, 32767, -32768, 0, 65535)),
        (1, m.attitude_encode(1000, f, f, f, f, f, f)),
        (1, m.command_ack_encode(400, 0)),
        (1, m.home_position_encode(i32, i32, i32, f, f, f, [f, f, f, f], f, f, f)),
    ]
    if to_vehicle:
        out += [
            (255, m.set_position_target_local_ned_encode(0, 1, 1, 1, 0b110111000111, f, f, f, f, f, f, f, f, f, f, f)),
            (255, m.set_position_target_global_int_encode(0, 1, 1, 6, 0b110111000111, i32, i32, f, f, f, f, 0, 0, 0, f, f)),
            (255, m.command_long_encode(1, 1, 400, 0, f, f, f, f, f, f, f)),
            (255, m.command_long_encode(1, 1, 176, 0, f, f, f, f, f, f, f)),
            (255, m.command_int_encode(1, 1, 6, 192, 0, 0, f, f, f, f, i32, i32, f)),
            (255, m.mission_count_encode(1, 1, 65535, mt)),
            (255, m.mission_request_list_encode(1, 1, mt)),
            (255, m.mission_request_int_encode(1, 1, seq, mt)),
            (255, m.mission_item_int_encode(1, 1, seq, 3, 16, 0, 1, f, f, f, f, i32, i32, f, mt)),
            (255, m.mission_clear_all_encode(1, 1, mt)),
            (255, m.param_set_encode(1, 1, b"COM_OF_LOSS_T", f, 9)),
            (255, m.request_data_stream_encode(1, 1, 0, 65535, 1)),
        ]
    return out


def _pack(sysid: int, msg) -> bytes:
    return msg.pack(_packer(sysid))


def hostile_frame(rng: random.Random, *, to_vehicle: bool) -> bytes:
    """One hostile datagram."""
    r = rng.random()
    if r < 0.15:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
    sysid, msg = rng.choice(absurd_messages(rng, to_vehicle=to_vehicle))
    buf = bytearray(_pack(sysid, msg))
    if r < 0.25:  # bad CRC
        buf[-1 - rng.randrange(2)] ^= 0xFF
    elif r < 0.35:  # wrong payload length byte
        buf[1] = rng.randrange(256)
    elif r < 0.42:  # cut short
        buf = buf[: rng.randrange(1, len(buf))]
    elif r < 0.48:  # bytes appended (a second, partial frame)
        buf += bytes([0xFD]) + bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
    elif r < 0.55:  # unknown message id (v2 header, id 0xFFFFFF), valid-looking length
        buf[7:10] = b"\xff\xff\xff"
    return bytes(buf)


class Injector(threading.Thread):
    """Sends hostile frames to 127.0.0.1:``port`` every ``period_s`` until :meth:`stop` (seeded)."""

    def __init__(self, port: int, *, seed: int, to_vehicle: bool, period_s: float = 0.003):
        super().__init__(daemon=True, name=f"injector-{port}")
        self.port, self.period_s, self.to_vehicle = port, period_s, to_vehicle
        self.rng = random.Random(seed)
        self.sent = 0
        self._stop_evt = threading.Event()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def run(self) -> None:
        while not self._stop_evt.wait(self.period_s):
            try:
                self.sock.sendto(hostile_frame(self.rng, to_vehicle=self.to_vehicle), ("127.0.0.1", self.port))
                self.sent += 1
            except OSError:
                pass

    def stop(self) -> None:
        self._stop_evt.set()
        self.join(timeout=5.0)
        self.sock.close()

    def __enter__(self) -> "Injector":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
