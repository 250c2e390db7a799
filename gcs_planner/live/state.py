"""Per-vehicle state machine of the live loop: explicit states, explicit legal transitions.

::

    INIT -> CONNECTED -> HEALTHY -> ARMED -> AIRBORNE -> OFFBOARD -> FOLLOWING -> ARRIVED -> DONE
                                                            ^   \\        ^  |
                                                            |    v       |  v
                                                            +--- FAILSAFE ---+
    any state -> DONE (stopped: hold / land issued)  and  any state -> ABORTED (an error)

``FAILSAFE`` carries a :class:`FailsafeReason`; while in it the loop sends zero-velocity setpoints
(the vehicle stops and holds) if the link is alive, and the autopilot's own failsafe acts if not.
When the reason clears the vehicle goes back to FOLLOWING (the loop first switches it back to
offboard when the autopilot left it during a gap of the vehicle's own link).  Leaving offboard
while its own link is fine (a pilot or an autopilot failsafe took over) is recorded as
``LEFT_OFFBOARD`` and takes the vehicle out of the loop (ABORTED): the loop does not fight it.
Pure: no clock (callers pass ``now_s``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

from gcs_planner.errors import FlightError


class VehicleState(Enum):
    INIT = "init"
    CONNECTED = "connected"  # heartbeat heard
    HEALTHY = "healthy"  # position and home ok, onboard-avoidance parameters checked
    ARMED = "armed"
    AIRBORNE = "airborne"  # at take-off altitude
    OFFBOARD = "offboard"  # setpoint stream running, PX4 OFFBOARD / ArduPilot GUIDED
    FOLLOWING = "following"  # DWA setpoints along the plan
    ARRIVED = "arrived"  # within tolerance of the goal
    FAILSAFE = "failsafe"  # stale telemetry / lost link / left offboard: stop and hold
    DONE = "done"  # hold or land issued at the end (or on Ctrl-C)
    ABORTED = "aborted"  # a step failed (error recorded)


class FailsafeReason(Enum):
    STALE_OWN = "own telemetry stale"
    STALE_OBSTACLE = "obstacle telemetry stale"
    LINK_LOST = "link lost"
    LEFT_OFFBOARD = "autopilot left offboard"


_NEXT: dict[VehicleState, frozenset[VehicleState]] = {
    VehicleState.INIT: frozenset({VehicleState.CONNECTED}),
    VehicleState.CONNECTED: frozenset({VehicleState.HEALTHY}),
    VehicleState.HEALTHY: frozenset({VehicleState.ARMED}),
    VehicleState.ARMED: frozenset({VehicleState.AIRBORNE}),
    VehicleState.AIRBORNE: frozenset({VehicleState.OFFBOARD}),
    VehicleState.OFFBOARD: frozenset({VehicleState.FOLLOWING, VehicleState.FAILSAFE}),
    VehicleState.FOLLOWING: frozenset({VehicleState.ARRIVED, VehicleState.FAILSAFE}),
    VehicleState.FAILSAFE: frozenset({VehicleState.FOLLOWING, VehicleState.OFFBOARD, VehicleState.FAILSAFE}),
    VehicleState.ARRIVED: frozenset(),
    VehicleState.DONE: frozenset(),
    VehicleState.ABORTED: frozenset(),
}
_ALWAYS = frozenset({VehicleState.DONE, VehicleState.ABORTED})
AIRBORNE_STATES = frozenset({VehicleState.AIRBORNE, VehicleState.OFFBOARD, VehicleState.FOLLOWING,
                             VehicleState.FAILSAFE, VehicleState.ARRIVED})


@dataclass(slots=True)
class VehicleStateMachine:
    """State of one vehicle plus its history ``[(now_s, state, reason-or-None), ...]``."""

    sysid: int
    state: VehicleState = VehicleState.INIT
    reason: FailsafeReason | None = None
    error: str = ""
    since_s: float = 0.0
    history: list[tuple[float, VehicleState, FailsafeReason | None]] = field(default_factory=list)

    def can(self, new: VehicleState) -> bool:
        if self.state in (VehicleState.DONE, VehicleState.ABORTED):
            return False
        return new in _ALWAYS or new in _NEXT[self.state]

    def to(self, new: VehicleState, now_s: float, *, reason: FailsafeReason | None = None, error: str = "") -> None:
        """Move to ``new``; FlightError on an illegal transition.  FAILSAFE needs a reason."""
        if not self.can(new):
            raise FlightError(f"vehicle sysid {self.sysid}: illegal state change {self.state.value} -> {new.value}")
        if (new is VehicleState.FAILSAFE) != (reason is not None):
            raise FlightError(f"vehicle sysid {self.sysid}: FAILSAFE (and only FAILSAFE) carries a reason")
        if new is self.state and reason is self.reason:
            return
        self.state, self.reason, self.since_s = new, reason, now_s
        if error:
            self.error = error
        self.history.append((now_s, new, reason))

    def visited(self, state: VehicleState) -> bool:
        return any(s is state for _, s, _ in self.history)
