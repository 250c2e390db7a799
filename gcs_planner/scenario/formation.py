"""Formation slots: V-shaped, echelon and diamond (paper Figure 3), for any number of UAVs.

Body frame: x forward (direction of travel), y right, metres.  ``spacing_m`` is the distance
between nearest neighbours along the formation's arms, so every formation with ``n >= 2`` has a
minimum pairwise slot distance of exactly ``spacing_m``.  Slot order is deterministic:
slot 0 is the leader (MAVLink sysid 1), slot ``k`` is flown by sysid ``k + 1``.

- **V**: leader at the apex; slot ``2r - 1`` is the r-th vehicle back on the right arm, slot
  ``2r`` the r-th on the left arm; arms at 45 deg either side of straight back.
- **echelon**: a single line stretching back to the right at 45 deg (echelon right).
- **diamond**: rows of width 1-2-1-2-1-... going back, each row ``spacing_m / sqrt(2)`` behind the
  previous, the 2-wide rows at ``+-spacing_m / sqrt(2)`` laterally.  n = 4 is the classic diamond
  (leader, two wings, tail); n = 7 is two diamonds sharing a vertex, n = 10 three, and so on.
  A partially filled 2-wide last row takes its right slot first.  (Our documented generalisation:
  the paper only draws five vehicles.)

Placement: :func:`slots_enu` centres the formation so that its **centroid** (mean of all slots)
sits at the given centre point, and rotates the body frame by the heading (degrees clockwise from
north): forward = (east, north) = (sin h, cos h), right = (cos h, -sin h).

Pure functions, no I/O.
"""

from __future__ import annotations

import math
from enum import Enum

import numpy as np

_D = 1.0 / math.sqrt(2.0)


class FormationKind(Enum):
    """The formation shapes of paper Figure 3."""

    V = "v"
    ECHELON = "echelon"
    DIAMOND = "diamond"


def body_offsets(kind: FormationKind, n_uav: int, spacing_m: float) -> np.ndarray:
    """(n_uav, 2) slot offsets in the body frame (x forward, y right) [m]; slot 0 = leader at (0, 0)."""
    if n_uav < 1:
        raise ValueError(f"n_uav must be >= 1, got {n_uav}")
    k = np.arange(n_uav, dtype=float)
    if kind is FormationKind.V:
        rank = np.ceil(k / 2.0)  # 0, 1, 1, 2, 2, ...
        side = np.where(k % 2 == 1, 1.0, -1.0)  # odd slots right, even slots left
        side[0] = 0.0
        off = np.stack([-rank * _D, side * rank * _D], axis=1)
    elif kind is FormationKind.ECHELON:
        off = np.stack([-k * _D, k * _D], axis=1)
    elif kind is FormationKind.DIAMOND:
        # rows of width 1, 2, 1, 2, ...: every 3 slots fill one (2-wide row, 1-wide row) pair
        idx = np.arange(n_uav)
        block = np.maximum(idx - 1, 0) // 3  # which (2, 1) pair after the leader
        pos = np.maximum(idx - 1, 0) % 3  # 0 right wing, 1 left wing, 2 tail
        row = np.where(idx == 0, 0, 2 * block + np.where(pos == 2, 2, 1))
        lateral = np.where(idx == 0, 0.0, np.select([pos == 0, pos == 1], [_D, -_D], 0.0))
        off = np.stack([-row * _D, lateral], axis=1)
    else:  # pragma: no cover - Enum is closed
        raise ValueError(f"unknown formation kind {kind!r}")
    return np.asarray(off, dtype=float) * float(spacing_m)


def heading_deg_between(start_xy: np.ndarray, goal_xy: np.ndarray) -> float:
    """Heading [deg clockwise from north, in [0, 360)] of the horizontal vector start -> goal."""
    d = np.asarray(goal_xy, dtype=float)[:2] - np.asarray(start_xy, dtype=float)[:2]
    return float(math.degrees(math.atan2(d[0], d[1])) % 360.0)


def rotate_body_to_enu(offsets_body: np.ndarray, heading_deg: float) -> np.ndarray:
    """(n, 2) body offsets (forward, right) -> (n, 2) ENU offsets (east, north) [m]."""
    h = math.radians(heading_deg)
    fwd = np.array([math.sin(h), math.cos(h)])
    right = np.array([math.cos(h), -math.sin(h)])
    b = np.asarray(offsets_body, dtype=float)
    return b[:, :1] * fwd[None, :] + b[:, 1:2] * right[None, :]


def slots_enu(
    kind: FormationKind,
    n_uav: int,
    spacing_m: float,
    heading_deg: float,
    centre_m: tuple[float, float, float] | np.ndarray,
) -> np.ndarray:
    """(n_uav, 3) ENU slot positions [m]: centroid at ``centre_m``, all at the centre's z."""
    off = body_offsets(kind, n_uav, spacing_m)
    off = off - off.mean(axis=0, keepdims=True)
    enu = rotate_body_to_enu(off, heading_deg)
    c = np.asarray(centre_m, dtype=float)
    out = np.empty((n_uav, 3))
    out[:, :2] = c[None, :2] + enu
    out[:, 2] = c[2]
    return out


def min_pairwise_distance_m(points: np.ndarray) -> float:
    """Smallest distance between any two rows of ``points`` (n, k); inf for n < 2."""
    p = np.asarray(points, dtype=float)
    if p.shape[0] < 2:
        return math.inf
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    iu = np.triu_indices(p.shape[0], k=1)
    return float(d[iu].min())
