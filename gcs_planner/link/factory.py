"""The :func:`open_link` factory: a :class:`~gcs_planner.link.base.Link` for a connection string.

It sits above both backends (``pymavlink_link``, ``mavsdk_link``), which only know
:mod:`gcs_planner.link.base`; each backend is imported when it is asked for, so a pymavlink user
never loads MAVSDK.  Import it as ``from gcs_planner.link import open_link``.
"""

from __future__ import annotations

from typing import Any

from gcs_planner.errors import ConfigError
from gcs_planner.link.base import MAVSDK_NO_SIGNING, Link
from gcs_planner.link.url import parse_url

BACKENDS: tuple[str, ...] = ("pymavlink", "mavsdk")


def open_link(url: str, backend: str = "pymavlink", *, gcs_sysid: int = 255, signing: Any = None) -> Link:
    """A :class:`Link` for ``url`` (any form ``gcs_planner.link.url`` accepts).

    ``backend`` is ``"pymavlink"`` or ``"mavsdk"``.  The link is not opened yet.  ``signing``: a
    :class:`gcs_planner.link.signing.SigningConfig` (MAVLink 2 signing), pymavlink only: MAVSDK's
    Python binding has no signing (ConfigError).
    """
    parsed = parse_url(url)
    if signing is not None and backend == "mavsdk":
        raise ConfigError(MAVSDK_NO_SIGNING, field="signing-key")
    if backend == "pymavlink":
        from gcs_planner.link.pymavlink_link import PymavlinkLink

        return PymavlinkLink(parsed, gcs_sysid=gcs_sysid, signing=signing)
    if backend == "mavsdk":
        from gcs_planner.link.mavsdk_link import MavsdkLink

        return MavsdkLink(parsed, gcs_sysid=gcs_sysid)
    raise ConfigError(f"unknown backend {backend!r} ({', '.join(BACKENDS)})", field="backend")
