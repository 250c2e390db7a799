"""Scenario schema: the planning problem as frozen dataclasses, validated on construction.

Frame: local ENU metres about ``origin`` (x east, y north, z up above ``origin.alt_m``); speeds
m/s; angles in degrees (``*_deg``, with ``*_rad`` properties).  The paper's "cells" are
``cell_size_m`` metres each (the paper scenarios use 10 m cells on a 1000 x 1000 cell map).

The TOML format is documented key by key in ``docs/scenarios.md``.  :func:`load_scenario` takes
an embedded name (package data ``gcs_planner/scenario/embedded/NAME.toml``) or a path to a ``.toml``
(:mod:`~gcs_planner.scenario.embedded`); the tree reader is :mod:`~gcs_planner.scenario.reader`, the
writer :mod:`~gcs_planner.scenario.writer`.
Every problem is a :class:`~gcs_planner.errors.ConfigError` naming the source and the dotted key.

Timestamp reading (paper section 2.2): D intermediate nodes give **D + 1 segments**, all UAVs
share one segment duration t_s, so the common arrival time is (D + 1) t_s after take-off.  UAV m
flies the horizontal straight distance l_m (start slot -> goal slot) along its local x axis at
l_m / ((D + 1) t_s), which must lie in [V_min, V_max]; hence
t_s in the intersection over m of [l_m / (V_max (D + 1)), l_m / (V_min (D + 1))]
(:meth:`Scenario.timestamp_range_s`).  The paper's formula writes D where it has D + 1 segments;
we use D + 1 so the last segment (onto the goal) is flown at the same along-track speed.

Only the loaders read files (TOML, terrain grids / DEMs); the dataclasses here are pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.scenario.formation import FormationKind, heading_deg_between, min_pairwise_distance_m, slots_enu
from gcs_planner.plan import GeoOrigin, NoFlyZoneM
from gcs_planner.scenario.terrain import Terrain

__all__ = [
    "DEFAULT_COORD_PENALTY",
    "DEFAULT_SCENARIO",
    "Bounds",
    "CostWeights",
    "Formation",
    "FormationKind",
    "GeoOrigin",
    "NoFlyZone",
    "Scenario",
    "VehicleLimits",
]

DEFAULT_SCENARIO = "paper-5uav-v-11nfz"

#: default coordination penalty Q (eq. 17) per pair of UAVs closer than the safety distance at a
#: shared timestamp; it is weighted by ``coord`` like the other terms.
DEFAULT_COORD_PENALTY = 1.0e4
MAX_WAYPOINTS = 65_000  # D nodes become D + a few mission items; MISSION_COUNT.count is a uint16
MAX_UAV = 254  # vehicle i flies as MAVLink sysid i + 1, and sysids are 1..254 (255 is the GCS)


# --------------------------------------------------------------------------- small helpers


def _finite(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"must be a number, got {type(value).__name__} {value!r}", field=name)
    try:
        v = float(value)
    except OverflowError:
        raise ConfigError(f"must be finite, got an integer of {len(str(abs(value)))} digits", field=name) from None
    if not math.isfinite(v):
        raise ConfigError(f"must be finite, got {value!r}", field=name)
    return v


def _positive(value: Any, name: str) -> float:
    v = _finite(value, name)
    if v <= 0:
        raise ConfigError(f"must be > 0, got {value!r}", field=name)
    return v


def _non_negative(value: Any, name: str) -> float:
    v = _finite(value, name)
    if v < 0:
        raise ConfigError(f"must be >= 0, got {value!r}", field=name)
    return v


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def _raw_message(err: ConfigError) -> str:
    """The message of ``err`` without its ``source: field:`` prefix."""
    text = str(err)
    if err.source and text.startswith(f"{err.source}: "):
        text = text[len(err.source) + 2:]
    if err.field and text.startswith(f"{err.field}: "):
        text = text[len(err.field) + 2:]
    return text


def _rewrap(err: ConfigError, prefix: str | None, source: str | None) -> ConfigError:
    """``err`` re-raised under ``prefix`` (a section's dotted key) and ``source``."""
    fld = err.field
    if prefix:
        fld = f"{prefix}.{fld}" if fld else prefix
    return ConfigError(_raw_message(err), source=source if source is not None else err.source, field=fld)


# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True, slots=True, kw_only=True)
class NoFlyZone:
    """A vertical cylinder: forbidden horizontally within ``radius_m`` of the axis, below ``height_m``."""

    x_m: float  # centre east [m]
    y_m: float  # centre north [m]
    radius_m: float  # [m], > 0
    height_m: float  # top of the cylinder [m, frame z]

    def __post_init__(self) -> None:
        _set(self, "x_m", _finite(self.x_m, "x_m"))
        _set(self, "y_m", _finite(self.y_m, "y_m"))
        _set(self, "radius_m", _positive(self.radius_m, "radius_m"))
        _set(self, "height_m", _finite(self.height_m, "height_m"))

    def to_plan(self) -> NoFlyZoneM:
        """The same zone as the :class:`~gcs_planner.plan.NoFlyZoneM` a Plan carries."""
        return NoFlyZoneM(x_m=self.x_m, y_m=self.y_m, radius_m=self.radius_m, height_m=self.height_m)


@dataclass(frozen=True, slots=True, kw_only=True)
class Formation:
    """Formation shape and size; slots come from :mod:`gcs_planner.scenario.formation`."""

    kind: FormationKind  # V, echelon or diamond (paper Fig. 3)
    n_uav: int  # number of vehicles M, >= 1
    spacing_m: float  # nearest-neighbour distance between slots [m], > 0
    heading_deg: float | None = None  # direction of travel [deg clockwise from north];
    # None -> from the start centre to the goal centre
    goal_heading_deg: float | None = None  # heading of the formation at the goal [deg];
    # None -> same as at the start (then every UAV flies the same straight distance l_m)

    def __post_init__(self) -> None:
        if isinstance(self.kind, str):
            try:
                _set(self, "kind", FormationKind(self.kind.lower()))
            except ValueError:
                raise ConfigError(
                    f"unknown formation {self.kind!r} (use one of {[k.value for k in FormationKind]})",
                    field="kind",
                ) from None
        if not isinstance(self.kind, FormationKind):
            raise ConfigError(f"must be a FormationKind, got {self.kind!r}", field="kind")
        if isinstance(self.n_uav, bool) or not isinstance(self.n_uav, (int, np.integer)):
            raise ConfigError(f"must be an integer, got {self.n_uav!r}", field="n_uav")
        if self.n_uav < 1:
            raise ConfigError(f"must be >= 1, got {self.n_uav}", field="n_uav")
        if self.n_uav > MAX_UAV:
            raise ConfigError(f"must be <= {MAX_UAV} (one MAVLink sysid each)", field="n_uav")
        _set(self, "n_uav", int(self.n_uav))
        _set(self, "spacing_m", _positive(self.spacing_m, "spacing_m"))
        for name in ("heading_deg", "goal_heading_deg"):
            if getattr(self, name) is not None:
                _set(self, name, _finite(getattr(self, name), name))

    @property
    def heading_rad(self) -> float | None:
        return None if self.heading_deg is None else math.radians(self.heading_deg)


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleLimits:
    """Kinematic and safety limits shared by all vehicles (paper Table A1)."""

    speed_min_mps: float  # V_min airspeed [m/s], > 0
    speed_max_mps: float  # V_max airspeed [m/s], >= speed_min_mps
    yaw_max_deg: float  # psi_max: max yaw change per node [deg], in (0, 90)
    pitch_max_deg: float  # phi_max: max climb / descent angle [deg], in (0, 90)
    alt_max_m: float  # z_max in the frame [m]
    clearance_m: float  # delta h: minimum height above terrain [m], >= 0
    safety_distance_m: float  # delta_uav: minimum separation between UAVs [m], >= 0

    def __post_init__(self) -> None:
        _set(self, "speed_min_mps", _positive(self.speed_min_mps, "speed_min_mps"))
        _set(self, "speed_max_mps", _positive(self.speed_max_mps, "speed_max_mps"))
        if self.speed_min_mps > self.speed_max_mps:
            raise ConfigError(
                f"speed_min_mps {self.speed_min_mps} exceeds speed_max_mps {self.speed_max_mps}",
                field="speed_min_mps",
            )
        for name in ("yaw_max_deg", "pitch_max_deg"):
            v = _positive(getattr(self, name), name)
            if v >= 90.0:
                raise ConfigError(f"must be in (0, 90) deg, got {v}", field=name)
            _set(self, name, v)
        _set(self, "alt_max_m", _finite(self.alt_max_m, "alt_max_m"))
        _set(self, "clearance_m", _non_negative(self.clearance_m, "clearance_m"))
        _set(self, "safety_distance_m", _non_negative(self.safety_distance_m, "safety_distance_m"))

    @property
    def yaw_max_rad(self) -> float:
        return math.radians(self.yaw_max_deg)

    @property
    def pitch_max_rad(self) -> float:
        return math.radians(self.pitch_max_deg)


@dataclass(frozen=True, slots=True, kw_only=True)
class CostWeights:
    """Fitness weights of eq. 18 (paper Table A1) and the coordination penalty Q of eq. 17."""

    length: float = 0.05  # w1, path length
    threat: float = 0.15  # w2, no-fly-zone threat
    chara: float = 0.70  # w3, flight characteristics (yaw, pitch, height)
    coord: float = 0.10  # w4, coordination
    coord_penalty: float = DEFAULT_COORD_PENALTY  # Q, per pair and timestamp closer than delta_uav

    def __post_init__(self) -> None:
        for name in ("length", "threat", "chara", "coord", "coord_penalty"):
            _set(self, name, _non_negative(getattr(self, name), name))
        if self.length + self.threat + self.chara + self.coord <= 0:
            raise ConfigError("at least one weight must be > 0", field="length")

    def as_tuple(self) -> tuple[float, float, float, float]:
        """(w1, w2, w3, w4)."""
        return (self.length, self.threat, self.chara, self.coord)


@dataclass(frozen=True, slots=True, kw_only=True)
class Bounds:
    """Horizontal planning area [m]."""

    x_min_m: float  # [m]
    x_max_m: float  # [m], > x_min_m
    y_min_m: float  # [m]
    y_max_m: float  # [m], > y_min_m

    def __post_init__(self) -> None:
        for name in ("x_min_m", "x_max_m", "y_min_m", "y_max_m"):
            _set(self, name, _finite(getattr(self, name), name))
        if self.x_max_m <= self.x_min_m:
            raise ConfigError(f"x_max_m {self.x_max_m} must exceed x_min_m {self.x_min_m}", field="x_max_m")
        if self.y_max_m <= self.y_min_m:
            raise ConfigError(f"y_max_m {self.y_max_m} must exceed y_min_m {self.y_min_m}", field="y_max_m")

    def contains(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Boolean mask, same shape as the inputs: inside the closed box."""
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        return (x >= self.x_min_m) & (x <= self.x_max_m) & (y >= self.y_min_m) & (y <= self.y_max_m)


def _xyz(value: Any, name: str) -> tuple[float, float, float]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise ConfigError(f"must be [x_m, y_m, z_m], got {value!r}", field=name)
    return tuple(_finite(v, name) for v in value)  # type: ignore[return-value]


@dataclass(frozen=True, slots=True, kw_only=True)
class Scenario:
    """One planning problem: area, terrain, no-fly zones, formation, start/goal, limits, weights.

    ``source`` names where it came from (a path or ``<embedded:NAME>``) for error messages; it
    does not take part in equality.
    """

    name: str
    description: str
    bounds: Bounds
    terrain: Terrain
    nfz: tuple[NoFlyZone, ...]
    formation: Formation
    start_m: tuple[float, float, float]  # start centre (formation centroid) (x, y, z) [m]
    goal_m: tuple[float, float, float]  # goal centre (formation centroid) (x, y, z) [m]
    limits: VehicleLimits
    n_waypoints: int  # D intermediate nodes per UAV (D + 1 segments), >= 1
    weights: CostWeights = field(default_factory=CostWeights)
    origin: GeoOrigin
    cell_size_m: float = 1.0  # size of one paper "cell" [m] (for reports comparing with the paper)
    source: str = field(default="<dict>", compare=False)

    def __post_init__(self) -> None:
        src = self.source
        try:
            self._validate_types()
        except ConfigError as err:
            raise _rewrap(err, None, src) from None
        self._validate_geometry()

    # ------------------------------------------------------------------ validation

    def _validate_types(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"must be a non-empty string, got {self.name!r}", field="name")
        if not isinstance(self.description, str):
            raise ConfigError(f"must be a string, got {self.description!r}", field="description")
        for name, cls in (("bounds", Bounds), ("formation", Formation), ("limits", VehicleLimits),
                          ("weights", CostWeights), ("origin", GeoOrigin)):
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"must be a {cls.__name__}, got {type(getattr(self, name)).__name__}",
                                  field=name)
        if not callable(getattr(self.terrain, "height_m", None)):
            raise ConfigError("must provide height_m(x_m, y_m)", field="terrain")
        nfz = tuple(self.nfz)
        for i, z in enumerate(nfz):
            if not isinstance(z, NoFlyZone):
                raise ConfigError(f"must be a NoFlyZone, got {type(z).__name__}", field=f"nfz[{i}]")
        _set(self, "nfz", nfz)
        _set(self, "start_m", _xyz(self.start_m, "start_m"))
        _set(self, "goal_m", _xyz(self.goal_m, "goal_m"))
        if isinstance(self.n_waypoints, bool) or not isinstance(self.n_waypoints, (int, np.integer)):
            raise ConfigError(f"must be an integer, got {self.n_waypoints!r}", field="n_waypoints")
        if self.n_waypoints < 1:
            raise ConfigError(f"must be >= 1 (D intermediate nodes), got {self.n_waypoints}",
                              field="n_waypoints")
        if self.n_waypoints > MAX_WAYPOINTS:
            raise ConfigError(f"must be <= {MAX_WAYPOINTS} (a mission holds at most 65535 items)", field="n_waypoints")
        _set(self, "n_waypoints", int(self.n_waypoints))
        _set(self, "cell_size_m", _positive(self.cell_size_m, "cell_size_m"))
        o = self.origin
        if not (-90.0 <= o.lat_deg <= 90.0) or not (-180.0 <= o.lon_deg <= 180.0) or not math.isfinite(o.alt_m):
            raise ConfigError(f"lat_deg in [-90, 90], lon_deg in [-180, 180], finite alt_m; got {o}",
                              field="origin")

    def _validate_geometry(self) -> None:
        src = self.source
        lim = self.limits
        if math.hypot(self.goal_m[0] - self.start_m[0], self.goal_m[1] - self.start_m[1]) <= 0:
            raise ConfigError("goal centre coincides horizontally with the start centre", source=src,
                              field="goal_m")
        for which in ("start_m", "goal_m"):
            slots = self._slots(which)
            d = min_pairwise_distance_m(slots[:, :2])
            if d < lim.safety_distance_m:
                raise ConfigError(
                    f"formation slots are {d:.1f} m apart, closer than limits.safety_distance_m "
                    f"{lim.safety_distance_m} m (raise formation.spacing_m)",
                    source=src, field="formation.spacing_m",
                )
            inside = self.bounds.contains(slots[:, 0], slots[:, 1])
            if not inside.all():
                k = int(np.argmin(inside))
                raise ConfigError(
                    f"slot {k} (sysid {k + 1}) at ({slots[k, 0]:.1f}, {slots[k, 1]:.1f}) m is outside the bounds",
                    source=src, field=which,
                )
            ground = np.asarray(self.terrain.height_m(slots[:, 0], slots[:, 1]), dtype=float)
            low = slots[:, 2] < ground + lim.clearance_m
            if low.any():
                k = int(np.argmax(low))
                raise ConfigError(
                    f"slot {k} (sysid {k + 1}) at z = {slots[k, 2]:.1f} m is below terrain "
                    f"{ground[k]:.1f} m + clearance {lim.clearance_m} m",
                    source=src, field=which,
                )
            if np.any(slots[:, 2] > lim.alt_max_m):
                raise ConfigError(
                    f"z = {slots[0, 2]:.1f} m is above limits.alt_max_m {lim.alt_max_m} m",
                    source=src, field=which,
                )
            for i, z in enumerate(self.nfz):
                r = np.hypot(slots[:, 0] - z.x_m, slots[:, 1] - z.y_m)
                hit = (r < z.radius_m) & (slots[:, 2] < z.height_m)
                if hit.any():
                    k = int(np.argmax(hit))
                    raise ConfigError(
                        f"slot {k} (sysid {k + 1}) at ({slots[k, 0]:.1f}, {slots[k, 1]:.1f}) m is inside "
                        f"no-fly zone nfz[{i}] (centre ({z.x_m}, {z.y_m}) m, radius {z.radius_m} m)",
                        source=src, field=which,
                    )
        t_min, t_max = self._timestamp_bounds()
        if not t_min <= t_max:
            raise ConfigError(
                f"empty common timestamp range: the UAVs' straight distances "
                f"{self.straight_lengths_m().min():.1f}..{self.straight_lengths_m().max():.1f} m cannot all be "
                f"flown in {self.n_waypoints + 1} equal-time segments within "
                f"[{lim.speed_min_mps}, {lim.speed_max_mps}] m/s (t_s would need to lie in "
                f"[{t_min:.3f}, {t_max:.3f}] s); widen the speed range or make the formation keep its shape",
                source=src, field="limits.speed_min_mps",
            )

    # ------------------------------------------------------------------ geometry

    @property
    def n_uav(self) -> int:
        """M, the number of vehicles."""
        return self.formation.n_uav

    @property
    def heading_deg(self) -> float:
        """The formation heading in use [deg clockwise from north]."""
        if self.formation.heading_deg is not None:
            return self.formation.heading_deg
        return heading_deg_between(np.asarray(self.start_m), np.asarray(self.goal_m))

    @property
    def goal_heading_deg(self) -> float:
        """The formation heading at the goal [deg clockwise from north]."""
        g = self.formation.goal_heading_deg
        return self.heading_deg if g is None else g

    def _slots(self, which: str) -> np.ndarray:
        f = self.formation
        heading = self.heading_deg if which == "start_m" else self.goal_heading_deg
        return slots_enu(f.kind, f.n_uav, f.spacing_m, heading, getattr(self, which))

    def starts_m(self) -> np.ndarray:
        """(M, 3) start positions [m]: formation slots around ``start_m`` (same z); row i = sysid i + 1."""
        return self._slots("start_m")

    def goals_m(self) -> np.ndarray:
        """(M, 3) goal positions [m]: formation slots around ``goal_m`` (same z)."""
        return self._slots("goal_m")

    def nfz_array(self) -> np.ndarray:
        """(Z, 4) no-fly zones: x_m, y_m, radius_m, height_m."""
        return np.array([[z.x_m, z.y_m, z.radius_m, z.height_m] for z in self.nfz], dtype=float).reshape(-1, 4)

    def plan_nfz(self) -> tuple[NoFlyZoneM, ...]:
        """The no-fly zones as :class:`~gcs_planner.plan.NoFlyZoneM` (what a Plan carries)."""
        return tuple(z.to_plan() for z in self.nfz)

    def straight_lengths_m(self) -> np.ndarray:
        """(M,) horizontal straight distance l_m from each UAV's start slot to its goal slot [m]."""
        d = self.goals_m()[:, :2] - self.starts_m()[:, :2]
        return np.linalg.norm(d, axis=1)

    def _timestamp_bounds(self) -> tuple[float, float]:
        seg = self.n_waypoints + 1
        lm = self.straight_lengths_m()
        t_min = float(np.max(lm / (self.limits.speed_max_mps * seg)))
        t_max = float(np.min(lm / (self.limits.speed_min_mps * seg)))
        return t_min, t_max

    def timestamp_range_s(self) -> tuple[float, float]:
        """Common [t_min, t_max] for the segment duration t_s [s] (see the module docstring).

        The intersection over UAVs of [l_m / (V_max (D + 1)), l_m / (V_min (D + 1))]; arrival is at
        (D + 1) t_s.  Non-empty for every valid scenario.
        """
        return self._timestamp_bounds()

    def arrival_time_range_s(self) -> tuple[float, float]:
        """Common arrival-time range [(D + 1) t_min, (D + 1) t_max] [s]."""
        t0, t1 = self._timestamp_bounds()
        return (self.n_waypoints + 1) * t0, (self.n_waypoints + 1) * t1

    def z_floor_m(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Lowest allowed height terrain + clearance [m, frame z], same shape as the inputs."""
        return np.asarray(self.terrain.height_m(x_m, y_m), dtype=float) + self.limits.clearance_m

    # ------------------------------------------------------------------ plain data

    def to_dict(self) -> dict[str, Any]:
        """The scenario as a plain TOML-like tree (JSON-safe: dicts, lists, str, float, int)."""
        f = self.formation
        formation: dict[str, Any] = {"kind": f.kind.value, "n_uav": f.n_uav, "spacing_m": f.spacing_m}
        if f.heading_deg is not None:
            formation["heading_deg"] = f.heading_deg
        if f.goal_heading_deg is not None:
            formation["goal_heading_deg"] = f.goal_heading_deg
        lim = self.limits
        w = self.weights
        b = self.bounds
        return {
            "name": self.name,
            "description": self.description,
            "n_waypoints": self.n_waypoints,
            "cell_size_m": self.cell_size_m,
            "start_m": list(self.start_m),
            "goal_m": list(self.goal_m),
            "origin": {"lat_deg": self.origin.lat_deg, "lon_deg": self.origin.lon_deg, "alt_m": self.origin.alt_m},
            "bounds": {"x_min_m": b.x_min_m, "x_max_m": b.x_max_m, "y_min_m": b.y_min_m, "y_max_m": b.y_max_m},
            "formation": formation,
            "limits": {
                "speed_min_mps": lim.speed_min_mps,
                "speed_max_mps": lim.speed_max_mps,
                "yaw_max_deg": lim.yaw_max_deg,
                "pitch_max_deg": lim.pitch_max_deg,
                "alt_max_m": lim.alt_max_m,
                "clearance_m": lim.clearance_m,
                "safety_distance_m": lim.safety_distance_m,
            },
            "weights": {
                "length": w.length,
                "threat": w.threat,
                "chara": w.chara,
                "coord": w.coord,
                "coord_penalty": w.coord_penalty,
            },
            "terrain": self.terrain.to_dict(),
            "nfz": [{"x_m": z.x_m, "y_m": z.y_m, "radius_m": z.radius_m, "height_m": z.height_m} for z in self.nfz],
        }

    @classmethod
    def from_dict(cls, tree: Mapping[str, Any], source: str | Path = "<dict>", *,
                  base_dir: str | Path | None = None) -> "Scenario":
        """Build and validate a scenario from a TOML-like tree.

        ``source`` is used in error messages; relative terrain file paths resolve against
        ``base_dir`` (default: the folder of ``source`` if it is a file path, else the cwd).
        The same as :func:`gcs_planner.scenario.reader.scenario_from_dict`, which does the work:
        the schema does not import its reader, the reader registers itself here when it is
        imported (the package ``__init__`` imports it, so it always has been).
        """
        if _TREE_BUILDER is None:  # pragma: no cover - gcs_planner.scenario/__init__ imports the reader
            raise RuntimeError("gcs_planner.scenario.reader is not imported")
        return _TREE_BUILDER(tree, source, base_dir=base_dir)


#: ``scenario_from_dict`` of :mod:`gcs_planner.scenario.reader`, set by :func:`register_tree_builder`.
_TREE_BUILDER: Callable[..., Scenario] | None = None


def register_tree_builder(builder: Callable[..., Scenario]) -> None:
    """Install the function behind :meth:`Scenario.from_dict` (the reader calls this at import)."""
    global _TREE_BUILDER
    _TREE_BUILDER = builder
