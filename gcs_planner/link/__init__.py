"""MAVLink links: connection strings, the Link interface and its pymavlink / mavsdk backends.

Only this package (and mission_io.transfer, sitl_mock) speaks MAVLink; the planning core never
imports it.  Modules, bottom up (none imports one above it): ``url`` (connection strings),
``signing`` (MAVLink 2 signing), ``base`` (the :class:`~gcs_planner.link.base.Link` interface and
its snapshots), ``pymavlink_link`` / ``mavsdk_link`` (the backends), ``factory``
(:func:`open_link`, which picks a backend).

>>> from gcs_planner.link import open_link   # doctest: +SKIP
"""

from gcs_planner.link.factory import open_link

__all__ = ["open_link"]
