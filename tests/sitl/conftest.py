"""Tests against real autopilots running as software-in-the-loop (``@pytest.mark.sitl``).

Two ways to name them:

* ``GCS_SITL_RIGS=/path/to/shared/sitl``: the session starts the shipped rigs itself
  (:mod:`tests.sitl.rigs`: 3 ArduCopter on TCP 5760 + 10 i, 3 PX4 on UDP 14540 + i, homes at the
  ``copter-3uav-v`` plan's start slots, armable before the first test gets them) and stops them at
  the end; ``.ci/run`` sets it when ``../shared/sitl`` exists next to the checkout.
* your own SITL, one comma-separated list of link URLs per flavour, one URL per vehicle (its sysid
  is found from its heartbeat)::

    GCS_SITL_ARDUPILOT=tcp://127.0.0.1:5760,tcp://127.0.0.1:5770,tcp://127.0.0.1:5780
    GCS_SITL_PX4=udpin://127.0.0.1:14540,udpin://127.0.0.1:14541

Fixtures: ``sitl_autopilots`` gives ``[(flavour, url), ...]`` over every flavour available;
``sitl_urls(flavour)`` one flavour's URLs; ``sitl_fleet(flavour)`` a :class:`SitlFleet` (URLs,
homes, the rig) whose vehicles are put back as the test found them afterwards (disarmed on their
home spots, nothing stored: else the rig is restarted with ``--wipe``; with your own SITL a test
that leaves them otherwise fails its teardown with what is wrong).  A flavour that is not
available skips the test; a rig that is there but cannot start fails it with the rig's reason.
Docs: docs/transfer.md and docs/live.md, "Against a real autopilot".
"""

from tests.sitl.fixtures import (ReadmeFlow, SitlFleet, readme_flow, sitl_autopilots, sitl_fleet,  # noqa: F401
                                 sitl_urls)
