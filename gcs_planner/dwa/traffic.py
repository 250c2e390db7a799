"""Moving obstacles ("traffic"): the TOML format and their positions / velocities over time.

Frame: local ENU in metres about the scenario origin (x east, y north, z up above the origin's
altitude), like :class:`gcs_planner.plan.Plan`.  Times are seconds from take-off (the plan's
``times_s`` clock).

File format (``moving.toml``)::

    # optional: the geodetic anchor of this file's ENU points (and required for ``points_geo``)
    [origin]
    lat_deg = 47.397742
    lon_deg = 8.545594
    alt_m = 488.0

    [[obstacle]]                   # a straight line at constant velocity (extrapolated both ways)
    icao = 0xABC001                # ICAO 24-bit address (int, or a hex string "ABC001")
    callsign = "INTRUDR1"          # optional, <= 8 chars (ADSB_VEHICLE.callsign)
    radius_m = 3.0                 # obstacle radius [m]
    start_m = [0.0, -100.0, 30.0]  # position at t = start_s [m, ENU]
    velocity_mps = [0.0, 8.0, 0.0] # constant velocity [m/s, ENU]
    start_s = 0.0                  # optional, default 0 [s]

    [[obstacle]]                   # a waypoint track flown at speed(s)
    icao = 0xABC002
    radius_m = 2.0
    points_m = [[0, 0, 20], [100, 0, 20], [100, 100, 30]]     # or points_geo = [[lat, lon, alt_amsl], ...]
    speed_mps = 6.0                # one speed, or speeds_mps = [one per leg]
    start_s = 5.0                  # time at the first point [s]
    ends = "hold"                  # "hold" (sit at the end points, velocity 0) or "continue"
    t_end_s = 40.0                 # optional (any obstacle): its reports end at this time [s]

Every obstacle exists at every time: a straight line is extrapolated before ``start_s`` and
after; a track holds its first point before ``start_s`` and its last point after the end (or
extrapolates its first / last leg with ``ends = "continue"``).  ``t_end_s`` ends the obstacle's
*reports*, not its motion: an aircraft that leaves the receiver's coverage keeps flying, but no
ADSB_VEHICLE about it arrives any more (:meth:`Traffic.reported`; the mock's receiver honours it).

:func:`load_traffic` reads the file; :meth:`Traffic.from_dict` is pure.  Errors are
:class:`~gcs_planner.errors.ConfigError` naming the file and the dotted key
(``obstacle[2].speed_mps``).  Geodetic points and files with their own ``[origin]`` are converted to
ENU about the target origin (``origin=`` argument, normally ``plan.origin``) through pymap3d.
"""

from __future__ import annotations

import enum
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.plan import GeoOrigin

__all__ = ["EndMode", "Obstacle", "Traffic", "load_traffic", "straight_obstacle"]


class EndMode(enum.Enum):
    """What a track does outside its time span."""

    HOLD = "hold"  # sit at the first / last point, velocity 0
    CONTINUE = "continue"  # extrapolate the first / last leg at its velocity


@dataclass(frozen=True, slots=True, kw_only=True)
class Obstacle:
    """One moving obstacle as a timed polyline (a straight line is two points + CONTINUE)."""

    icao: int  # ICAO 24-bit address, 0 .. 0xFFFFFF
    radius_m: float  # [m]
    points_m: np.ndarray  # (P, 3) ENU vertices [m], P >= 2 (or P == 1: static)
    times_s: np.ndarray  # (P,) time at each vertex [s], strictly increasing
    ends: EndMode = EndMode.HOLD
    callsign: str = ""  # <= 8 characters
    t_end_s: float = float("inf")  # reports end at this time [s] (the aircraft leaves coverage); inf = never

    def __post_init__(self) -> None:
        p = np.asarray(self.points_m, dtype=float).reshape(-1, 3)
        t = np.asarray(self.times_s, dtype=float).reshape(-1)
        if p.shape[0] == 1:  # static: duplicate the point one second later
            p = np.vstack([p, p])
            t = np.array([t[0], t[0] + 1.0])
        if t.shape[0] != p.shape[0]:
            raise ValueError("Obstacle: one time per point")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(t))):
            raise ValueError("Obstacle: points and times must be finite")
        if np.any(np.diff(t) <= 0):
            raise ValueError("Obstacle: times must increase strictly")
        if not (0 <= int(self.icao) <= 0xFFFFFF):
            raise ValueError("Obstacle: icao must be a 24-bit address")
        if not self.radius_m > 0:
            raise ValueError("Obstacle: radius_m must be > 0")
        if len(self.callsign) > 8:
            raise ValueError("Obstacle: callsign is at most 8 characters")
        if np.isnan(self.t_end_s):
            raise ValueError("Obstacle: t_end_s must be a number (inf = reported forever)")
        object.__setattr__(self, "points_m", p)
        object.__setattr__(self, "times_s", t)


def straight_obstacle(
    *, icao: int, radius_m: float, start_m: np.ndarray, velocity_mps: np.ndarray, start_s: float = 0.0,
    callsign: str = "", t_end_s: float = float("inf"),
) -> Obstacle:
    """A constant-velocity obstacle at ``start_m`` [m] at ``start_s`` [s], extrapolated both ways
    (reported until ``t_end_s`` [s])."""
    p0 = np.asarray(start_m, dtype=float)
    v = np.asarray(velocity_mps, dtype=float)
    return Obstacle(
        icao=icao, radius_m=radius_m, points_m=np.stack([p0, p0 + v]),
        times_s=np.array([start_s, start_s + 1.0]), ends=EndMode.CONTINUE, callsign=callsign, t_end_s=t_end_s,
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class Traffic:
    """K moving obstacles, evaluated vectorized over obstacles (and optionally times).

    The tracks are padded to a common vertex count so no Python loop runs per obstacle.
    """

    obstacles: tuple[Obstacle, ...] = ()
    origin: GeoOrigin | None = None  # geodetic anchor of the ENU frame, if known
    source: str = "<dict>"  # file the traffic came from
    # padded tracks, filled in __post_init__: (K, P, 3) vertices, (K, P) times, (K,) counts, (K,) ends
    _pts: np.ndarray = field(init=False, repr=False, compare=False)
    _tms: np.ndarray = field(init=False, repr=False, compare=False)
    _n: np.ndarray = field(init=False, repr=False, compare=False)
    _cont: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        k = len(self.obstacles)
        p_max = max((o.points_m.shape[0] for o in self.obstacles), default=2)
        pts = np.zeros((k, p_max, 3))
        tms = np.zeros((k, p_max))
        n_pts = np.zeros(k, dtype=np.int64)
        for i, o in enumerate(self.obstacles):  # construction only, once
            n = o.points_m.shape[0]
            pts[i, :n], pts[i, n:] = o.points_m, o.points_m[-1]
            tms[i, :n] = o.times_s
            tms[i, n:] = o.times_s[-1] + np.arange(1, p_max - n + 1)  # padding: zero-length legs
            n_pts[i] = n
        object.__setattr__(self, "_pts", pts)
        object.__setattr__(self, "_tms", tms)
        object.__setattr__(self, "_n", n_pts)
        cont = np.array([o.ends is EndMode.CONTINUE for o in self.obstacles], dtype=bool)
        object.__setattr__(self, "_cont", cont)

    @property
    def n_obstacles(self) -> int:
        return len(self.obstacles)

    @property
    def radii_m(self) -> np.ndarray:
        """(K,) obstacle radii [m]."""
        return np.array([o.radius_m for o in self.obstacles], dtype=float)

    @property
    def ids(self) -> tuple[int, ...]:
        """ICAO addresses, one per obstacle."""
        return tuple(int(o.icao) for o in self.obstacles)

    @property
    def callsigns(self) -> tuple[str, ...]:
        return tuple(o.callsign for o in self.obstacles)

    def reported(self, t_s: float) -> np.ndarray:
        """(K,) bool: which obstacles are still reported at time ``t_s`` [s] (``t_s < t_end_s``)."""
        return np.array([t_s < o.t_end_s for o in self.obstacles], dtype=bool)

    def _eval(self, t_s: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        t = np.asarray(t_s, dtype=float)
        scalar = t.ndim == 0
        t = np.atleast_1d(t).reshape(-1)  # (T,)
        k = self.n_obstacles
        if k == 0:
            z = np.zeros((t.shape[0], 0, 3))
            return z, z.copy(), scalar
        n_last = self._n - 1  # (K,) index of each track's last real vertex
        tms = self._tms  # (K, P)
        # leg index per (T, K): last vertex with time <= t, restricted to real legs [0, n-2]
        leg = (tms[None, :, :] <= t[:, None, None]).sum(axis=2) - 1  # (T, K)
        leg = np.clip(leg, 0, (n_last - 1)[None, :])
        kk = np.broadcast_to(np.arange(k)[None, :], leg.shape)
        p0, p1 = self._pts[kk, leg], self._pts[kk, leg + 1]  # (T, K, 3)
        t0, t1 = tms[kk, leg], tms[kk, leg + 1]  # (T, K)
        vel = (p1 - p0) / (t1 - t0)[..., None]
        t_first = tms[:, 0][None, :]
        t_end = tms[np.arange(k), n_last][None, :]
        outside = (t[:, None] < t_first) | (t[:, None] > t_end)  # (T, K)
        hold = outside & ~self._cont[None, :]
        tc = np.where(hold, np.clip(t[:, None], t_first, t_end), t[:, None])
        pos = p0 + vel * (tc - t0)[..., None]
        vel = np.where(hold[..., None], 0.0, vel)
        return pos, vel, scalar

    def positions_m(self, t_s: float | np.ndarray) -> np.ndarray:
        """Obstacle positions [m, ENU]: (K, 3) for a scalar time, (T, K, 3) for a (T,) array."""
        pos, _, scalar = self._eval(t_s)
        return pos[0] if scalar else pos

    def velocities_mps(self, t_s: float | np.ndarray) -> np.ndarray:
        """Obstacle velocities [m/s, ENU]: (K, 3) for a scalar time, (T, K, 3) for a (T,) array."""
        _, vel, scalar = self._eval(t_s)
        return vel[0] if scalar else vel

    # ------------------------------------------------------------------ TOML tree
    def to_dict(self) -> dict[str, Any]:
        """Plain TOML-like tree (ENU tracks); ``Traffic.from_dict(t.to_dict())`` reproduces the tracks."""
        tree: dict[str, Any] = {}
        if self.origin is not None:
            tree["origin"] = {"lat_deg": self.origin.lat_deg, "lon_deg": self.origin.lon_deg,
                              "alt_m": self.origin.alt_m}
        obs = []
        for o in self.obstacles:
            d: dict[str, Any] = {"icao": int(o.icao), "radius_m": float(o.radius_m)}
            if o.callsign:
                d["callsign"] = o.callsign
            d["points_m"] = o.points_m.tolist()
            d["times_s"] = o.times_s.tolist()
            d["ends"] = o.ends.value
            if np.isfinite(o.t_end_s):
                d["t_end_s"] = float(o.t_end_s)
            obs.append(d)
        tree["obstacle"] = obs
        return tree

    @classmethod
    def from_dict(cls, tree: Any, source: str = "<dict>", *, origin: GeoOrigin | None = None) -> "Traffic":
        """Build from the TOML tree.  ``origin``: the target frame's anchor (normally the plan's);
        required when the file has ``points_geo``; when the file has its own ``[origin]`` that
        differs, its ENU points are re-expressed about ``origin``."""
        return _parse(tree, source, origin)


# ---------------------------------------------------------------------- parsing

_OBST_KEYS = {"icao", "callsign", "radius_m", "start_m", "velocity_mps", "start_s", "points_m",
              "points_geo", "speed_mps", "speeds_mps", "times_s", "ends", "t_end_s"}


def _err(msg: str, source: str, field: str | None) -> ConfigError:
    return ConfigError(msg, source=source, field=field)


def _number(v: Any, source: str, field: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _err(f"expected a number, got {type(v).__name__}", source, field)
    try:
        f = float(v)
    except OverflowError:
        raise _err("must be finite", source, field) from None
    if not np.isfinite(f):
        raise _err("must be finite", source, field)
    if positive and not f > 0:
        raise _err(f"must be > 0, got {f:g}", source, field)
    if nonneg and f < 0:
        raise _err(f"must be >= 0, got {f:g}", source, field)
    return f


def _vec3(v: Any, source: str, field: str) -> np.ndarray:
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise _err("expected [x, y, z]", source, field)
    return np.array([_number(c, source, f"{field}[{i}]") for i, c in enumerate(v)])


def _points(v: Any, source: str, field: str) -> np.ndarray:
    if not isinstance(v, (list, tuple)) or len(v) < 2:
        raise _err("expected a list of at least 2 points [x, y, z]", source, field)
    return np.stack([_vec3(p, source, f"{field}[{i}]") for i, p in enumerate(v)])


def _icao(v: Any, source: str, field: str) -> int:
    if isinstance(v, str):
        try:
            n = int(v.removeprefix("0x").removeprefix("0X"), 16)
        except ValueError:
            raise _err(f"not a hex ICAO address: {v!r}", source, field) from None
    elif isinstance(v, int) and not isinstance(v, bool):
        n = v
    else:
        raise _err(f"expected an int or hex string, got {type(v).__name__}", source, field)
    if not 0 <= n <= 0xFFFFFF:
        raise _err(f"ICAO address must fit 24 bits (0..0xFFFFFF), got {n:#x}", source, field)
    return n


def _origin(v: Any, source: str) -> GeoOrigin:
    if not isinstance(v, dict):
        raise _err("expected a table", source, "origin")
    unknown = set(v) - {"lat_deg", "lon_deg", "alt_m"}
    if unknown:
        raise _err(f"unknown key {sorted(unknown)[0]!r}", source, f"origin.{sorted(unknown)[0]}")
    for k in ("lat_deg", "lon_deg", "alt_m"):
        if k not in v:
            raise _err("missing", source, f"origin.{k}")
    lat = _number(v["lat_deg"], source, "origin.lat_deg")
    if not -90 <= lat <= 90:
        raise _err("latitude out of [-90, 90]", source, "origin.lat_deg")
    return GeoOrigin(lat_deg=lat, lon_deg=_number(v["lon_deg"], source, "origin.lon_deg"),
                     alt_m=_number(v["alt_m"], source, "origin.alt_m"))


def _rebase(p: np.ndarray, src: GeoOrigin | None, dst: GeoOrigin | None) -> np.ndarray:
    """(P, 3) ENU about ``src`` -> ENU about ``dst`` (identity when either is unknown or equal)."""
    if src is None or dst is None or src == dst:
        return p
    from gcs_planner.geo import enu_to_geodetic, geodetic_to_enu

    return geodetic_to_enu(enu_to_geodetic(p, src), dst)


def _parse(tree: Any, source: str, target: GeoOrigin | None) -> Traffic:
    if not isinstance(tree, dict):
        raise _err("top level must be a table", source, None)
    unknown = set(tree) - {"origin", "obstacle"}
    if unknown:
        key = sorted(unknown)[0]
        raise _err(f"unknown key {key!r} (expected 'origin', 'obstacle')", source, key)
    file_origin = _origin(tree["origin"], source) if "origin" in tree else None
    frame = target if target is not None else file_origin
    raw = tree.get("obstacle", [])
    if not isinstance(raw, list):
        raise _err("expected an array of tables [[obstacle]]", source, "obstacle")
    obstacles: list[Obstacle] = []
    seen: dict[int, int] = {}
    for i, o in enumerate(raw):
        where = f"obstacle[{i}]"
        if not isinstance(o, dict):
            raise _err("expected a table", source, where)
        unknown = set(o) - _OBST_KEYS
        if unknown:
            key = sorted(unknown)[0]
            raise _err(f"unknown key {key!r}", source, f"{where}.{key}")
        for k in ("icao", "radius_m"):
            if k not in o:
                raise _err("missing", source, f"{where}.{k}")
        icao = _icao(o["icao"], source, f"{where}.icao")
        if icao in seen:
            raise _err(f"duplicate ICAO address {icao:#08x} (also obstacle[{seen[icao]}])", source, f"{where}.icao")
        seen[icao] = i
        radius = _number(o["radius_m"], source, f"{where}.radius_m", positive=True)
        callsign = o.get("callsign", "")
        if not isinstance(callsign, str) or len(callsign) > 8 or not callsign.isascii():
            raise _err("expected an ASCII string of at most 8 characters", source, f"{where}.callsign")
        start_s = _number(o.get("start_s", 0.0), source, f"{where}.start_s")
        t_end_s = _number(o["t_end_s"], source, f"{where}.t_end_s") if "t_end_s" in o else float("inf")
        kinds = [k for k in ("start_m", "points_m", "points_geo") if k in o]
        if len(kinds) != 1:
            raise _err("give exactly one of start_m (+ velocity_mps), points_m, points_geo", source, where)
        if kinds[0] == "start_m":
            if "velocity_mps" not in o:
                raise _err("missing (a straight-line obstacle needs start_m and velocity_mps)", source,
                           f"{where}.velocity_mps")
            for k in ("speed_mps", "speeds_mps", "times_s", "ends"):
                if k in o:
                    raise _err("only for waypoint tracks (points_m / points_geo)", source, f"{where}.{k}")
            p0 = _rebase(_vec3(o["start_m"], source, f"{where}.start_m")[None], file_origin, frame)[0]
            v = _vec3(o["velocity_mps"], source, f"{where}.velocity_mps")
            p1 = _rebase((_vec3(o["start_m"], source, f"{where}.start_m") + v)[None], file_origin, frame)[0]
            try:
                obstacles.append(straight_obstacle(icao=icao, radius_m=radius, start_m=p0, velocity_mps=p1 - p0,
                                                   start_s=start_s, callsign=callsign, t_end_s=t_end_s))
            except ValueError as exc:  # e.g. start_m + velocity_mps beyond the float range
                raise _err(str(exc).removeprefix("Obstacle: "), source, where) from None
            continue
        if "velocity_mps" in o:
            raise _err("only for straight-line obstacles (start_m)", source, f"{where}.velocity_mps")
        if kinds[0] == "points_m":
            pts = _rebase(_points(o["points_m"], source, f"{where}.points_m"), file_origin, frame)
        else:
            geo = _points(o["points_geo"], source, f"{where}.points_geo")
            if frame is None:
                raise _err("points_geo needs an [origin] table (or a plan origin)", source, f"{where}.points_geo")
            if np.any(np.abs(geo[:, 0]) > 90):
                raise _err("latitude out of [-90, 90]", source, f"{where}.points_geo")
            from gcs_planner.geo import geodetic_to_enu

            pts = geodetic_to_enu(geo, frame)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if np.any(seg <= 0):
            raise _err("consecutive points must differ", source, f"{where}.{kinds[0]}")
        timing = [k for k in ("speed_mps", "speeds_mps", "times_s") if k in o]
        if len(timing) != 1:
            raise _err("give exactly one of speed_mps, speeds_mps, times_s", source, where)
        if timing[0] == "times_s":
            tv = o["times_s"]
            if not isinstance(tv, list) or len(tv) != len(pts):
                raise _err(f"expected one time per point ({len(pts)})", source, f"{where}.times_s")
            times = np.array([_number(x, source, f"{where}.times_s[{j}]") for j, x in enumerate(tv)])
            if np.any(np.diff(times) <= 0):
                raise _err("times must increase strictly", source, f"{where}.times_s")
            if "start_s" in o:
                raise _err("give start_s or times_s, not both", source, f"{where}.start_s")
        else:
            if timing[0] == "speed_mps":
                speeds = np.full(len(seg), _number(o["speed_mps"], source, f"{where}.speed_mps", positive=True))
            else:
                sv = o["speeds_mps"]
                if not isinstance(sv, list) or len(sv) != len(seg):
                    raise _err(f"expected one speed per leg ({len(seg)})", source, f"{where}.speeds_mps")
                speeds = np.array([_number(x, source, f"{where}.speeds_mps[{j}]", positive=True)
                                   for j, x in enumerate(sv)])
            times = start_s + np.concatenate([[0.0], np.cumsum(seg / speeds)])
        ends_raw = o.get("ends", "hold")
        try:
            ends = EndMode(ends_raw)
        except ValueError:
            raise _err(f"expected 'hold' or 'continue', got {ends_raw!r}", source, f"{where}.ends") from None
        try:
            obstacles.append(Obstacle(icao=icao, radius_m=radius, points_m=pts, times_s=times, ends=ends,
                                      callsign=callsign, t_end_s=t_end_s))
        except ValueError as exc:  # e.g. points so far out that the track's times overflow
            raise _err(str(exc).removeprefix("Obstacle: "), source, where) from None
    return Traffic(obstacles=tuple(obstacles), origin=frame, source=source)


def load_traffic(path: str | Path, *, origin: GeoOrigin | None = None) -> Traffic:
    """Read a traffic TOML file; ``origin`` = the frame to express it in (normally ``plan.origin``)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError("no such file", source=path) from None
    except OSError as exc:
        raise ConfigError(f"cannot read: {exc.strerror}", source=path) from None
    try:
        tree = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ConfigError("not UTF-8 text", source=path) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"invalid TOML: {exc}", source=path) from None
    except RecursionError:
        raise ConfigError("invalid TOML: nested too deeply", source=path) from None
    except ValueError as exc:  # an integer longer than Python's digit limit
        raise ConfigError(f"invalid TOML: {exc}", source=path) from None
    return Traffic.from_dict(tree, str(path), origin=origin)
