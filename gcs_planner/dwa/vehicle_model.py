"""Kinematic multirotor shared by the closed-loop simulation and sitl_mock.

The velocity follows the commanded velocity as a first-order lag (time constant ``tau_s``), with
the acceleration clipped to ``accel_max_mps2`` (norm, horizontal and vertical separately) and the
speed to ``speed_max_mps`` horizontally and ``vz_max_mps`` vertically.  Frame-agnostic: works in NED
or ENU as long as the caller is consistent (index 2 is the vertical axis).  Vectorized over any
leading batch shape: state arrays are (..., 3).  Pure: no I/O, no clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True, kw_only=True)
class MultirotorLimits:
    tau_s: float = 0.4  # velocity-response time constant [s]
    accel_max_mps2: float = 4.0  # horizontal acceleration limit [m/s^2]
    accel_z_max_mps2: float = 3.0  # vertical acceleration limit [m/s^2]
    speed_max_mps: float = 12.0  # horizontal speed limit [m/s]
    vz_max_mps: float = 3.0  # vertical speed limit [m/s]

    def __post_init__(self) -> None:
        for name in ("tau_s", "accel_max_mps2", "accel_z_max_mps2", "speed_max_mps", "vz_max_mps"):
            if not getattr(self, name) > 0:
                raise ValueError(f"MultirotorLimits.{name} must be > 0")


def _clip_h(v: np.ndarray, limit: float) -> np.ndarray:
    """Clip the horizontal (first two) components of (..., 3) to norm ``limit``; vertical untouched."""
    h = np.linalg.norm(v[..., :2], axis=-1, keepdims=True)
    scale = np.minimum(1.0, limit / np.maximum(h, 1e-12))
    out = v.copy()
    out[..., :2] *= scale
    return out


def clip_velocity(vel: np.ndarray, lim: MultirotorLimits) -> np.ndarray:
    """(..., 3) velocity clipped to the horizontal and vertical speed limits."""
    out = _clip_h(np.asarray(vel, dtype=float), lim.speed_max_mps)
    out[..., 2] = np.clip(out[..., 2], -lim.vz_max_mps, lim.vz_max_mps)
    return out


def step(
    pos: np.ndarray, vel: np.ndarray, cmd_vel: np.ndarray, dt_s: float, lim: MultirotorLimits
) -> tuple[np.ndarray, np.ndarray]:
    """Advance (..., 3) position [m] and velocity [m/s] by ``dt_s`` towards ``cmd_vel``.

    Returns the new (pos, vel).  The position integrates the mean of old and new velocity.
    """
    vel = np.asarray(vel, dtype=float)
    cmd = clip_velocity(np.asarray(cmd_vel, dtype=float), lim)
    acc = (cmd - vel) / max(lim.tau_s, dt_s)
    acc = _clip_h(acc, lim.accel_max_mps2)
    acc[..., 2] = np.clip(acc[..., 2], -lim.accel_z_max_mps2, lim.accel_z_max_mps2)
    new_vel = clip_velocity(vel + acc * dt_s, lim)
    new_pos = np.asarray(pos, dtype=float) + 0.5 * (vel + new_vel) * dt_s
    return new_pos, new_vel
