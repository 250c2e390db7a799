"""What the live loop is told: :class:`LiveConfig` and its choices (arrival, onboard avoidance, flavour)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from gcs_planner.errors import ConfigError
from gcs_planner.link.base import Flavour


class ArrivalAction(Enum):
    HOLD = "hold"
    LAND = "land"


class OnboardAvoidance(Enum):
    KEEP = "keep"  # leave AVD_ENABLE / NAV_TRAFF_AVOID as they are (warn if on)
    DISABLE = "disable"  # set them to 0 so the autopilot does not fight the DWA


class FlavourChoice(Enum):
    AUTO = "auto"
    PX4 = "px4"
    ARDUPILOT = "ardupilot"


AVOIDANCE_PARAM = {Flavour.PX4: "NAV_TRAFF_AVOID", Flavour.ARDUPILOT: "AVD_ENABLE"}


@dataclass(frozen=True, slots=True, kw_only=True)
class LiveConfig:
    """Everything the live loop needs besides the plan and the links."""

    rate_hz: float = 15.0  # setpoint rate per vehicle [Hz] (>= 10)
    decide_hz: float = 10.0  # controller decisions per vehicle per second (the sender repeats the latest) [Hz]
    on_arrival: ArrivalAction = ArrivalAction.HOLD
    on_stop: ArrivalAction = ArrivalAction.HOLD  # Ctrl-C / abort action
    onboard_avoidance: OnboardAvoidance = OnboardAvoidance.KEEP
    flavour: FlavourChoice = FlavourChoice.AUTO
    arrive_tol_m: float = 2.0  # goal reached within this 3-D distance [m]
    airborne_start_tol_m: float = 10.0  # a vehicle already flying continues from the air this close to its start [m]
    airborne_min_alt_m: float = 2.0  # ... and at least this high above home [m]
    stale_s: float = 1.0  # own / other fleet vehicle's telemetry older than this -> stop and hold [s]
    link_lost_s: float = 3.0  # no heartbeat for this long -> link lost [s]
    # traffic (ADS-B) has its own rule: ~1 report/s, each tslc (1-2 s) old on arrival, 2-3 s gaps normal
    traffic_stale_s: float = 5.0  # a traffic track older than this (tslc 2 + gap 3) is "silent" [s]
    traffic_drop_s: float = 10.0  # a traffic track older than this is forgotten [s]
    traffic_growth_mps: float = 1.5  # a traffic track's radius grows this much per second of age [m/s]
    traffic_horizon_s: float = 0.0  # a silent track stops a vehicle only if it can reach it within [s]; 0 -> DWA horizon
    traffic_link_silent_s: float = 10.0  # a traffic-only link with no ADSB_VEHICLE this long -> a warning [s]
    stale_relevance_m: float = 60.0  # a stale fleet track farther than this (after its drift) is ignored [m]
    cmd_max_age_s: float = 0.5  # a controller decision older than this is replaced by a stop [s]
    own_gap_memory_s: float = 5.0  # leaving offboard this soon after an own-link gap is re-entered [s]
    fleet_radius_m: float = 0.0  # radius of another fleet vehicle as an obstacle [m]; 0 -> safety - 2
    traffic_radius_m: float = 0.0  # radius given to an ADS-B track [m]; 0 -> safety distance
    speed_max_mps: float = 0.0  # horizontal setpoint limit [m/s]; 0 -> plan speed_max (or 12)
    vz_max_mps: float = 3.0  # vertical setpoint limit [m/s]
    heartbeat_timeout_s: float = 15.0  # [s]
    health_timeout_s: float = 30.0  # [s]
    param_timeout_s: float = 1.5  # [s]
    command_timeout_s: float = 3.0  # one command's ACK [s]
    arm_timeout_s: float = 60.0  # keep retrying a refused arm this long (ArduPilot EKF settling) [s]
    arm_retry_s: float = 1.0  # pause between arm attempts [s]
    takeoff_timeout_s: float = 60.0  # reach the take-off altitude within [s]
    mode_timeout_s: float = 5.0  # a mode change shows in the heartbeat within [s]
    flight_timeout_s: float = 0.0  # whole flight after the synchronized start [s]; 0 -> 2 x plan + 60
    status_period_s: float = 0.25  # status callback period [s]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 10.0 <= self.rate_hz <= 100.0):
            raise ConfigError(f"setpoint rate {self.rate_hz} Hz must be within 10 .. 100", field="rate_hz")
        for name in ("decide_hz", "own_gap_memory_s", "arrive_tol_m", "stale_s", "link_lost_s", "traffic_stale_s", "traffic_drop_s", "traffic_link_silent_s", "cmd_max_age_s", "vz_max_mps",
                     "heartbeat_timeout_s", "health_timeout_s", "param_timeout_s", "command_timeout_s",
                     "arm_timeout_s", "arm_retry_s", "takeoff_timeout_s", "mode_timeout_s", "status_period_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"must be finite and > 0, got {v}", field=name)
        for name in ("airborne_start_tol_m", "airborne_min_alt_m", "fleet_radius_m", "traffic_radius_m", "speed_max_mps", "flight_timeout_s", "stale_relevance_m",
                     "traffic_growth_mps", "traffic_horizon_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"must be finite and >= 0, got {v}", field=name)
        if self.traffic_stale_s >= self.traffic_drop_s:
            raise ConfigError(f"traffic_stale_s {self.traffic_stale_s:g} must be below traffic_drop_s "
                              f"{self.traffic_drop_s:g}", field="traffic_stale_s")
