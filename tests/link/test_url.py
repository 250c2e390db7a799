import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.link.url import Transport, parse_url


@pytest.mark.parametrize(
    "text, mavsdk, pym",
    [
        ("udpin://0.0.0.0:14540", "udpin://0.0.0.0:14540", "udpin:0.0.0.0:14540"),
        ("udpin:0.0.0.0:14550", "udpin://0.0.0.0:14550", "udpin:0.0.0.0:14550"),
        ("udpout://127.0.0.1:14550", "udpout://127.0.0.1:14550", "udpout:127.0.0.1:14550"),
        ("tcp:127.0.0.1:5760", "tcpout://127.0.0.1:5760", "tcp:127.0.0.1:5760"),
        ("tcpin://0.0.0.0:5760", "tcpin://0.0.0.0:5760", "tcpin:0.0.0.0:5760"),
        ("serial:///dev/ttyACM0:57600", "serial:///dev/ttyACM0:57600", "/dev/ttyACM0"),
    ],
)
def test_one_parser_two_renderings(text, mavsdk, pym):
    u = parse_url(text)
    assert u.mavsdk() == mavsdk and u.pymavlink() == pym
    assert parse_url(u.mavsdk()) == u


def test_serial_keeps_baud():
    u = parse_url("/dev/ttyUSB0:921600")
    assert u.transport is Transport.SERIAL and u.baud == 921600


@pytest.mark.parametrize("text", ["udp://:14540", "udpout://0.0.0.0:14550", "foo://x:1", "udpin://h:99999", "udpin://h:x"])
def test_bad_urls_are_config_errors(text):
    with pytest.raises(ConfigError):
        parse_url(text)
