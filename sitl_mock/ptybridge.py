"""A mock vehicle behind a serial device: a pseudo-terminal bridged to its UDP link.

``PtyBridge(port)`` binds ``127.0.0.1:port`` where a :class:`~sitl_mock.fleet.MockFleet` vehicle
sends (the port a ``udpin`` client would listen on) and exposes ``device``, the slave side of a
pseudo-terminal (``/dev/pts/N``).  A client that opens ``device`` as a serial port (pymavlink
through pyserial, MAVSDK's ``serial://``) talks MAVLink over a real tty: the bytes it writes go
to the vehicle as datagrams, the vehicle's datagrams come out of the tty as a byte stream, and
the tty's baud rate is accepted and ignored.  What a client reads late is lost like on a serial
line with nobody listening (the master side is non-blocking; a full tty buffer drops data).

    with MockFleet(n_vehicles=1, base_port=20600) as fleet, PtyBridge(20600) as bridge:
        link = MavConn(f"serial://{bridge.device}:57600").open()

POSIX only (``os.openpty``).
"""

from __future__ import annotations

import errno
import os
import select
import socket
import threading
import tty


class PtyBridge:
    """Pseudo-terminal <-> UDP bridge for one mock vehicle link (see the module docstring)."""

    def __init__(self, port: int, host: str = "127.0.0.1") -> None:
        self.addr = (host, int(port))
        self.device = ""  # slave path, set by start()
        self.to_vehicle_bytes = 0  # [bytes] written by the client, forwarded
        self.to_client_bytes = 0  # [bytes] from the vehicle written into the tty
        self.dropped_bytes = 0  # [bytes] the tty buffer had no room for
        self._master = self._slave = -1
        self._sock: socket.socket | None = None
        self._peer: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> "PtyBridge":
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line editing: bytes as they are
        os.set_blocking(self._master, False)
        self.device = os.ttyname(self._slave)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(self.addr)
        self._sock.setblocking(False)
        self._thread = threading.Thread(target=self._run, name=f"ptybridge-{self.addr[1]}", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._sock is not None:
            self._sock.close()
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1

    def __enter__(self) -> "PtyBridge":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run(self) -> None:
        assert self._sock is not None
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master, self._sock], [], [], 0.05)
            if self._sock in ready:
                for _ in range(64):
                    try:
                        data, self._peer = self._sock.recvfrom(65536)
                    except (BlockingIOError, InterruptedError):
                        break
                    except OSError:  # ICMP errors of earlier sends
                        break
                    try:
                        n = os.write(self._master, data)
                    except BlockingIOError:
                        n = 0
                    except OSError as exc:  # pragma: no cover - tty gone
                        if exc.errno == errno.EIO:
                            n = 0
                        else:
                            raise
                    self.to_client_bytes += n
                    self.dropped_bytes += len(data) - n
            if self._master in ready:
                try:
                    data = os.read(self._master, 65536)
                except (BlockingIOError, InterruptedError):
                    data = b""
                except OSError as exc:  # EIO: no client has the slave open (we keep ours)
                    if exc.errno != errno.EIO:
                        raise
                    data = b""
                if data and self._peer is not None:
                    try:
                        self._sock.sendto(data, self._peer)
                        self.to_vehicle_bytes += len(data)
                    except OSError:
                        pass
