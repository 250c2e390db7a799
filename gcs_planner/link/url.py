"""One parser for connection strings, two renderings (MAVSDK 4 and pymavlink).

Accepted forms (MAVSDK style is canonical; pymavlink style is accepted too)::

    udpin://0.0.0.0:14540     udpin:0.0.0.0:14540      listen on UDP
    udpout://127.0.0.1:14550  udpout:127.0.0.1:14550   send to a known UDP peer
    tcpout://127.0.0.1:5760   tcp:127.0.0.1:5760       connect to a TCP server
    tcpin://0.0.0.0:5760      tcpin:0.0.0.0:5760       be a TCP server
    serial:///dev/ttyACM0:57600   /dev/ttyACM0:57600   serial port with baud rate
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import Enum

from gcs_planner.errors import ConfigError


class Transport(Enum):
    UDP_IN = "udpin"
    UDP_OUT = "udpout"
    TCP_OUT = "tcpout"
    TCP_IN = "tcpin"
    SERIAL = "serial"


@dataclass(frozen=True, slots=True, kw_only=True)
class ConnectionUrl:
    transport: Transport
    host: str = ""  # address (udp/tcp) or device path (serial)
    port: int = 0  # UDP/TCP port, or the baud rate for serial

    def mavsdk(self) -> str:
        """MAVSDK 4 rendering, e.g. ``udpin://0.0.0.0:14540``."""
        return f"{self.transport.value}://{self.host}:{self.port}"

    def pymavlink(self) -> str:
        """pymavlink ``mavlink_connection`` device string (serial: ``/dev/ttyX`` and use ``baud``)."""
        t = self.transport
        if t is Transport.SERIAL:
            return self.host
        name = {Transport.UDP_IN: "udpin", Transport.UDP_OUT: "udpout", Transport.TCP_OUT: "tcp",
                Transport.TCP_IN: "tcpin"}[t]
        return f"{name}:{self.host}:{self.port}"

    @property
    def baud(self) -> int:
        return self.port if self.transport is Transport.SERIAL else 0

    def __str__(self) -> str:
        return self.mavsdk()


_ALIASES = {"udpin": Transport.UDP_IN, "udpout": Transport.UDP_OUT, "tcpout": Transport.TCP_OUT,
            "tcp": Transport.TCP_OUT, "tcpin": Transport.TCP_IN, "serial": Transport.SERIAL}


def parse_url(text: str) -> ConnectionUrl:
    """Parse a connection string; raises :class:`ConfigError` naming what is wrong."""
    s = text.strip()
    m = re.fullmatch(r"(?P<scheme>[a-z]+):(//)?(?P<rest>.+)", s)
    if s.startswith("/dev/") or (m is None and s.startswith("COM")):
        m = None
        scheme, rest = "serial", s
    elif m is None:
        raise ConfigError(f"cannot parse connection string {text!r} (e.g. udpin://0.0.0.0:14540)", field="connect")
    else:
        scheme, rest = m.group("scheme"), m.group("rest")
    if scheme == "udp":
        raise ConfigError(f"{text!r}: bare udp:// is ambiguous; say udpin:// (listen) or udpout:// (send)",
                          field="connect")
    if scheme not in _ALIASES:
        raise ConfigError(f"{text!r}: unknown transport {scheme!r} (udpin, udpout, tcpout, tcpin, serial)",
                          field="connect")
    transport = _ALIASES[scheme]
    host, sep, port_s = rest.rpartition(":")
    if not sep or not host:
        raise ConfigError(f"{text!r}: expected {scheme}://HOST:PORT", field="connect")
    try:
        port = int(port_s)
    except ValueError:
        raise ConfigError(f"{text!r}: port {port_s!r} is not a number", field="connect") from None
    if transport is not Transport.SERIAL and not 0 < port < 65536:
        raise ConfigError(f"{text!r}: port {port} out of range", field="connect")
    if transport in (Transport.UDP_OUT, Transport.TCP_OUT) and host == "0.0.0.0":
        raise ConfigError(f"{text!r}: 0.0.0.0 is not an address to send to", field="connect")
    return ConnectionUrl(transport=transport, host=host, port=port)
