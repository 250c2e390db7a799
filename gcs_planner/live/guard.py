"""The last check before a setpoint leaves: never NaN, never outside the limits.

:func:`guard_setpoint` takes the controller's ENU velocity command and returns the NED velocity and
the absolute yaw actually sent.  Non-finite input becomes a stop (zero velocity) and is flagged;
the horizontal speed is clipped to ``speed_max_mps`` (direction kept), the vertical to
``vz_max_mps``.  Yaw is the course (``atan2(v_e, v_n)``) when moving faster than
``yaw_min_speed_mps``, else the previous yaw (a hovering vehicle does not spin).  Pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True, kw_only=True)
class SetpointLimits:
    speed_max_mps: float = 12.0  # horizontal speed limit [m/s]
    vz_max_mps: float = 3.0  # vertical speed limit [m/s]
    yaw_min_speed_mps: float = 0.5  # below this the yaw is kept, not the course [m/s]

    def __post_init__(self) -> None:
        for name in ("speed_max_mps", "vz_max_mps", "yaw_min_speed_mps"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SetpointLimits.{name} must be finite and > 0, got {v}")


@dataclass(frozen=True, slots=True, kw_only=True)
class Setpoint:
    vel_ned_mps: tuple[float, float, float]  # north, east, down [m/s]
    yaw_rad: float  # absolute yaw, 0 = north, clockwise positive [rad], in (-pi, pi]
    clipped: bool  # the command was out of limits and was clipped
    rejected: bool  # the command was not finite and was replaced by a stop


def guard_setpoint(cmd_enu_mps: np.ndarray | tuple[float, float, float], lim: SetpointLimits,
                   prev_yaw_rad: float = 0.0) -> Setpoint:
    """(3,) ENU velocity command [m/s] -> a :class:`Setpoint` that is safe to send."""
    yaw_prev = float(prev_yaw_rad) if math.isfinite(prev_yaw_rad) else 0.0
    c = np.asarray(cmd_enu_mps, dtype=float).reshape(-1)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        return Setpoint(vel_ned_mps=(0.0, 0.0, 0.0), yaw_rad=_wrap(yaw_prev), clipped=False, rejected=True)
    ve, vn, vu = float(c[0]), float(c[1]), float(c[2])
    clipped = False
    h = math.hypot(ve, vn)
    if h > lim.speed_max_mps:
        s = lim.speed_max_mps / h
        ve, vn, h = ve * s, vn * s, lim.speed_max_mps
        clipped = True
    if abs(vu) > lim.vz_max_mps:
        vu = math.copysign(lim.vz_max_mps, vu)
        clipped = True
    yaw = math.atan2(ve, vn) if h >= lim.yaw_min_speed_mps else yaw_prev
    return Setpoint(vel_ned_mps=(vn, ve, -vu), yaw_rad=_wrap(yaw), clipped=clipped, rejected=False)


STOP = Setpoint(vel_ned_mps=(0.0, 0.0, 0.0), yaw_rad=0.0, clipped=False, rejected=False)


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))
