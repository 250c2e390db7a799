"""Each backend binds a vehicle to the link and system that carries its autopilot's HEARTBEAT.

The mock relays every vehicle's GLOBAL_POSITION_INT onto the other vehicles' links (as a router
that forwards several vehicles onto one port does in the field).  MAVSDK then makes a system for
the relayed sysid on the wrong link; neither backend may bind a vehicle to it.  Real packets over
127.0.0.1; ports 27500-27599; every wait bounded.
"""

from __future__ import annotations

import asyncio
import os

os.environ.setdefault("MAVLINK20", "1")

import pytest

from gcs_planner.link import open_link
from gcs_planner.link.base import Flavour
from gcs_planner.live.loop import assign_links
from sitl_mock.fleet import MockFleet

FLAVOUR = {"px4": Flavour.PX4, "ardupilot": Flavour.ARDUPILOT}


async def _bind(links, sysids, settle_s: float):
    for lk in set(links):
        await lk.open(timeout_s=5.0)
    try:
        await asyncio.sleep(settle_s)  # long enough for relayed positions to make phantom systems
        mapping = await assign_links(list(links), sysids, 5.0)
        flavours = {s: await mapping[s].wait_heartbeat(s, 5.0) for s in sysids}
        heard = {lk.url: lk.vehicles() for lk in links}
        made = {lk.url: set(lk._records) | set(getattr(lk, "_candidates", {})) for lk in links}  # phantoms too
        return mapping, flavours, heard, made
    finally:
        for lk in set(links):
            await lk.close()


@pytest.mark.parametrize("flavour, backend, port", [
    ("px4", "mavsdk", 27500), ("ardupilot", "mavsdk", 27510),
    ("px4", "pymavlink", 27520), ("ardupilot", "pymavlink", 27530),
])
def test_one_link_per_vehicle_with_relayed_positions(flavour, backend, port):
    with MockFleet(n_vehicles=3, flavour=flavour, base_port=port, relay_peers=True) as fleet:
        links = [open_link(fleet.url(s), backend) for s in (1, 2, 3)]
        mapping, flavours, heard, made = asyncio.run(_bind(links, (1, 2, 3), settle_s=2.5))
        if backend == "mavsdk":  # the relayed positions did make MAVSDK systems for the other sysids
            assert made[links[0].url] >= {2, 3}
        for i, s in enumerate((1, 2, 3)):
            assert mapping[s] is links[i], f"sysid {s} bound to {mapping[s].url}, its heartbeat is on {links[i].url}"
            assert flavours[s] is FLAVOUR[flavour]
            assert heard[links[i].url] == (s,)


@pytest.mark.parametrize("backend, port", [("mavsdk", 27540), ("pymavlink", 27550)])
def test_one_shared_link_carries_every_vehicle(backend, port):
    with MockFleet(n_vehicles=3, flavour="px4", base_port=port, gcs_port=port + 9, relay_peers=True) as fleet:
        link = open_link(fleet.gcs_url(), backend)
        mapping, flavours, heard, _ = asyncio.run(_bind([link], (1, 2, 3), settle_s=1.0))
        assert all(mapping[s] is link for s in (1, 2, 3))
        assert all(f is Flavour.PX4 for f in flavours.values())
        assert heard[link.url] == (1, 2, 3)
