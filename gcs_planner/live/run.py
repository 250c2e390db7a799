"""What the live loop keeps per vehicle while it flies (:class:`VehicleRun`) and reports after (:class:`FlightReport`)."""

from __future__ import annotations

import asyncio
import math
from collections import deque
from dataclasses import dataclass, field
import numpy as np
from gcs_planner.clock import REAL_CLOCK, Clock
from gcs_planner.link.base import Flavour, FlightMode, Link
from gcs_planner.live.guard import Setpoint
from gcs_planner.live.state import VehicleState, VehicleStateMachine


@dataclass(slots=True)
class VehicleRun:
    """Mutable runtime record of one vehicle (read by the status table and the report)."""

    index: int
    sysid: int
    link: Link
    sm: VehicleStateMachine
    goal_m: np.ndarray  # (3,) ENU [m]
    flavour: Flavour = Flavour.UNKNOWN
    streaming: bool = False
    setpoint: Setpoint = field(default_factory=lambda: Setpoint(vel_ned_mps=(0.0, 0.0, 0.0), yaw_rad=0.0,
                                                                clipped=False, rejected=False))
    t_cmd_s: float = 0.0  # time of the last decision (the flight's clock) [s]
    control_mode: str = ""
    min_ttc_s: float = math.inf
    pos_m: np.ndarray | None = None  # (3,) ENU [m]
    vel_mps: np.ndarray | None = None  # (3,) ENU [m/s]
    mode: FlightMode = FlightMode.UNKNOWN
    dist_goal_m: float = math.inf
    nearest_m: float = math.inf  # centre distance to the nearest obstacle track [m]
    nearest_id: str = ""
    min_sep_traffic_m: float = math.inf  # smallest centre distance to any ADS-B track, while following [m]
    min_sep_fleet_m: float = math.inf  # smallest centre distance to another vehicle, while following [m]
    sent_s: deque = field(default_factory=lambda: deque(maxlen=400))  # send times (the flight's clock) [s]
    n_sent: int = 0
    n_rejected: int = 0  # non-finite commands replaced by a stop
    n_clipped: int = 0
    arm_refusals: list[str] = field(default_factory=list)  # refusal messages before arming succeeded
    t_own_gap_s: float = -math.inf  # last time the vehicle's own telemetry had a gap (the flight's clock) [s]
    reentry: asyncio.Task | None = None
    ending: asyncio.Task | None = None
    warnings: list[str] = field(default_factory=list)
    failsafes: list[tuple[float, str]] = field(default_factory=list)  # (plan time [s], reason)
    clock: Clock = REAL_CLOCK  # the flight's time base (gcs_planner.clock): every step's waits and stamps
    airborne_at_start: str = ""  # already flying when the flow began: its state then (steps.describe_state)
    max_position_age_s: float = 0.0  # the oldest its own position got while following [s] (a telemetry gap)

    def rate_hz(self, now_s: float, window_s: float = 2.0) -> float:
        """Setpoints sent per second over the last ``window_s``."""
        n = sum(1 for t in self.sent_s if now_s - t <= window_s)
        return n / window_s


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleReport:
    sysid: int
    state: VehicleState
    reached_goal: bool
    dist_goal_m: float  # final distance to the goal [m]
    min_sep_traffic_m: float  # [m]
    min_sep_fleet_m: float  # [m]
    setpoints_sent: int
    setpoints_rejected: int  # non-finite commands replaced by a stop
    arm_refusals: tuple[str, ...]  # refused arm attempts (with the autopilot's reason) before it armed
    failsafes: tuple[tuple[float, str], ...]  # (plan time [s], reason)
    warnings: tuple[str, ...]
    error: str
    max_position_age_s: float = 0.0  # the oldest its own position got while following [s]


@dataclass(frozen=True, slots=True, kw_only=True)
class FlightReport:
    vehicles: tuple[VehicleReport, ...]
    duration_s: float  # plan time flown [s]
    interrupted: bool  # stopped by request (Ctrl-C)
    warnings: tuple[str, ...] = ()  # the fleet's (no one vehicle's): a silent traffic link, telemetry lost
    link_stats: tuple[tuple[str, dict], ...] = ()  # (link URL, Link.stats()) per link
    max_tick_gap_s: float = 0.0  # the longest interval between two setpoint rounds after the start [s]

    @property
    def all_arrived(self) -> bool:
        return all(v.reached_goal for v in self.vehicles)
