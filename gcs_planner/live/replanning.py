"""In-flight global replanning for the live loop (:class:`LiveReplanner`).

New no-fly zones come from the zones file ``fly --zones-updates FILE`` watches (polled by mtime
every ``zones_poll_s``; zones appended while flying; an unreadable or invalid file is one warning
line and an event, and the flight goes on), from :meth:`LiveReplanner.add_zone` (the loop's
``add_zone``), or a replan is asked for because the DWA could not follow the path: a vehicle in
BRAKE / AVOID farther than ``blocked_dist_m`` from its planned path for ``blocked_s``.

A new zone is a no-fly zone for the DWA at once (it brakes or steers if the old path enters it),
then the remaining formation is replanned (:func:`gcs_planner.replan.replan`) in a worker thread
while the vehicles keep flying, and every vehicle switches to the new plan at one instant (one
assignment on the event loop: the controller's references and the loop's plan).  Each replan is
reported to ``on_event("replan", t_plan_s, None, **fields)`` (and ``replan_failed``,
``zone_added``, ``zones_file_error``, ``escape``) and, with ``out_dir``, written as
``replan-<n>.json`` (a result file ``export`` accepts, atomically).
"""

from __future__ import annotations

import asyncio
import logging
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence

import numpy as np

from gcs_planner.clock import Clock
from gcs_planner.errors import ConfigError, GcsPlannerError
from gcs_planner.live.state import VehicleState
from gcs_planner.plan import NoFlyZoneM, Plan, PolygonZoneM
from gcs_planner.scenario.zones import zone_top_default

log = logging.getLogger(__name__)

EventFn = Callable[..., None]  # on_event(kind, t_plan_s, sysid | None, **fields)


class ReplanHost(Protocol):
    """What the replanner reads and calls on its loop (:class:`~gcs_planner.live.loop.LiveLoop` is
    one): passed in, so this module never imports the loop that owns it."""

    plan: Plan  # the plan being flown
    controller: Any  # the DWA controller (``set_zones(zones)`` when it has one)
    started: bool  # the formation has been started on the plan's clock
    runs: Sequence[Any]  # per vehicle: ``index``, ``pos_m``, ``vel_mps`` (plan frame), ``sm.state``
    t_plan_s: float  # the plan clock now [s]
    clock: Clock  # the flight's time base (gcs_planner.clock): the blocked rule, the zones file poll

    def switch_plan(self, plan: Plan) -> None:
        """Fly ``plan`` from now on (every vehicle at one instant)."""
        ...


@dataclass(frozen=True, slots=True, kw_only=True)
class ReplanConfig:
    """When and how the live loop replans."""

    zones_poll_s: float = 0.5  # zones file mtime poll period [s]
    blocked_s: float = 10.0  # a vehicle blocked this long asks for a replan [s]; 0 = never
    blocked_dist_m: float = 0.0  # ... farther than this from its path [m]; 0 -> 2 x safety distance
    cooldown_s: float = 5.0  # no blocked-triggered replan sooner than this after the last one [s]
    n_agents: int = 0  # NI-GWO budget of a replan; 0 -> gcs_planner.replan.REPLAN_BUDGET
    n_iter: int = 0
    warm_up: bool = True  # one small replan in the worker at the start (terrain, numba kernels loaded)

    def __post_init__(self) -> None:
        for name in ("zones_poll_s",):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"must be finite and > 0, got {v}", field=name)
        for name in ("blocked_s", "blocked_dist_m", "cooldown_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"must be finite and >= 0, got {v}", field=name)


def _polyline_distance(p: np.ndarray, nodes: np.ndarray) -> float:
    a, b = nodes[:-1], nodes[1:]
    ab = b - a
    ap = p[None, :] - a
    u = np.clip(np.einsum("gk,gk->g", ap, ab) / np.maximum(np.einsum("gk,gk->g", ab, ab), 1e-12), 0, 1)
    return float(np.linalg.norm(ap - u[:, None] * ab, axis=1).min())


class LiveReplanner:
    """The replanning side of one :class:`~gcs_planner.live.loop.LiveLoop` (see the module docstring)."""

    def __init__(self, loop: ReplanHost, *, zones_file: str | Path | None = None, out_dir: str | Path | None = None,
                 on_event: EventFn | None = None, cfg: ReplanConfig = ReplanConfig()):
        self.loop = loop
        self.cfg = cfg
        self.zones_file = Path(zones_file) if zones_file is not None else None
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.on_event = on_event
        self.zones: list[NoFlyZoneM | PolygonZoneM] = [*loop.plan.nfz, *loop.plan.polygons]
        self.replans: list[dict[str, Any]] = []  # one event dict per replan (done or failed)
        self.files: list[Path] = []
        self._first_plan = loop.plan
        self._world: Any = None
        self._pending: list[str] = []  # reasons waiting for the next replan
        self._running = False
        self._wake = asyncio.Event()
        self._seen_file_zones: list[NoFlyZoneM | PolygonZoneM] = []
        self._mtime: int | None = None
        self._blocked_since: dict[int, float] = {}
        self._t_last = -math.inf
        self._pool: ThreadPoolExecutor | None = None
        self._warming: asyncio.Future | None = None
        safety = loop.plan.safety_distance_m if loop.plan.safety_distance_m > 0 else 5.0
        self._blocked_dist_m = cfg.blocked_dist_m or 2.0 * safety
        self._height_default = zone_top_default(loop.plan)

    # ------------------------------------------------------------------ inputs
    def add_zone(self, zone: NoFlyZoneM | PolygonZoneM, *, source: str = "api") -> None:
        """A new no-fly zone, a cylinder or a polygon prism (plan frame): the DWA avoids it now, a
        replan follows.  Call on the loop's event-loop thread."""
        if isinstance(zone, PolygonZoneM):  # validated on construction
            self.zones.append(zone)
            self._apply_zones()
            self._emit("zone_added", None, source=source, name=zone.label(len(self.zones) - 1),
                       points_m=[list(p) for p in zone.outer_m], floor_m=zone.floor_m, ceiling_m=zone.ceiling_m)
            log.info("new polygon no-fly zone (%s): %d vertices, floor %s, ceiling %.1f m: replanning", source,
                     len(zone.outer_m), "ground" if zone.floor_m is None else f"{zone.floor_m:.1f} m",
                     zone.ceiling_m)
            self.request(f"zone ({source})")
            return
        if not (zone.radius_m > 0 and all(math.isfinite(v) for v in (zone.x_m, zone.y_m, zone.radius_m,
                                                                       zone.height_m))):
            raise ConfigError(f"zone ({zone.x_m}, {zone.y_m}) r {zone.radius_m}: must be finite with radius > 0",
                              field="nfz")
        self.zones.append(zone)
        self._apply_zones()
        self._emit("zone_added", None, source=source, x_m=zone.x_m, y_m=zone.y_m, radius_m=zone.radius_m,
                   height_m=zone.height_m)
        log.info("new no-fly zone (%s): (%.1f, %.1f) m, radius %.1f m, top %.1f m: replanning", source, zone.x_m,
                 zone.y_m, zone.radius_m, zone.height_m)
        self.request(f"zone ({source})")

    def request(self, reason: str) -> None:
        """Ask for a replan (coalesced with any already waiting)."""
        self._pending.append(reason)
        self._wake.set()

    def _apply_zones(self) -> None:
        ctl = self.loop.controller
        setter = getattr(ctl, "set_zones", None)
        if setter is not None:
            setter(self.zones)

    # ------------------------------------------------------------------ task
    def start_warm_up(self) -> "asyncio.Future | None":
        """Start the warm-up (``cfg.warm_up``) in the worker now (the loop does it while the vehicles
        get ready, before any setpoint stream has to keep its rate); :meth:`run` awaits it."""
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="live-replan")
        if self.cfg.warm_up and self._warming is None:
            self._warming = asyncio.get_running_loop().run_in_executor(self._pool, self._warm_up)
        return self._warming

    async def run(self) -> None:
        """Watch the zones file and the blocked rule; run the replans.  Cancelled with the flight."""
        warming = self.start_warm_up()
        try:
            self._apply_zones()  # zones added before the start
            if warming is not None:
                await warming
            while True:
                self._poll_file()
                self._check_blocked()
                if self._pending and not self._running and self.loop.started:
                    await self._replan_once()
                    continue
                self._wake.clear()
                try:
                    await asyncio.wait_for(self._wake.wait(), timeout=self.loop.clock.wall_s(self.cfg.zones_poll_s))
                except asyncio.TimeoutError:
                    pass
        finally:
            self.shutdown()

    def shutdown(self) -> None:
        """Stop the worker (a warm-up or replan still running ends on its own; nothing waits for it)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)

    def _poll_file(self) -> None:
        if self.zones_file is None:
            return
        try:
            mtime = os.stat(self.zones_file).st_mtime_ns
        except OSError:
            return  # not there (yet): nothing new
        if mtime == self._mtime:
            return
        self._mtime = mtime
        from gcs_planner.scenario.zones import read_zones

        try:
            zones = read_zones(self.zones_file, height_default_m=self._height_default)
        except GcsPlannerError as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            log.warning("zones file %s: %s (ignored; the flight goes on)", self.zones_file, msg)
            self._emit("zones_file_error", None, file=str(self.zones_file), error=msg)
            return
        seen = list(self._seen_file_zones)
        for z in zones:
            if z in seen:
                seen.remove(z)  # already taken (the file is appended to)
                continue
            self._seen_file_zones.append(z)
            self.add_zone(z, source=f"file {self.zones_file.name}")

    def _check_blocked(self) -> None:
        if not self.cfg.blocked_s or not self.loop.started:
            return
        now = self.loop.clock.now_s()
        plan = self.loop.plan
        for v in self.loop.runs:
            blocked = (v.sm.state is VehicleState.FOLLOWING and v.pos_m is not None
                       and v.control_mode in ("brake", "avoid")
                       and _polyline_distance(v.pos_m, plan.waypoints_m[v.index]) > self._blocked_dist_m)
            if not blocked:
                self._blocked_since.pop(v.sysid, None)
                continue
            t0 = self._blocked_since.setdefault(v.sysid, now)
            if now - t0 >= self.cfg.blocked_s and now - self._t_last >= self.cfg.cooldown_s and not self._running:
                self._blocked_since.pop(v.sysid, None)
                log.warning("vehicle sysid %d: blocked off its path for %.0f s: replanning", v.sysid, now - t0)
                self.request(f"blocked (sysid {v.sysid})")

    # ------------------------------------------------------------------ one replan
    def _state(self) -> Any:
        from gcs_planner.replan import ReplanState

        plan, t = self.loop.plan, self.loop.t_plan_s
        ref = plan.position_at(t)
        pos = np.array([v.pos_m if v.pos_m is not None else ref[v.index] for v in self.loop.runs])
        vel = np.array([v.vel_mps if v.vel_mps is not None else np.zeros(3) for v in self.loop.runs])
        active = np.array([v.sm.state in (VehicleState.FOLLOWING, VehicleState.FAILSAFE) for v in self.loop.runs])
        return ReplanState(pos_m=pos, vel_mps=vel, t_plan_s=t, active=active)

    async def warm_up(self) -> None:
        """The warm-up replan in the worker, once (the loop runs it while the vehicles climb)."""
        warming = self.start_warm_up()
        if warming is not None:
            await warming

    def _warm_up(self) -> None:
        """The first replan pays one-off costs (the terrain resampled, kernels loaded): pay them now."""
        from gcs_planner.replan import ReplanState, plan_world, replan

        try:
            if self._world is None:
                self._world = plan_world(self._first_plan)
            p = self._first_plan
            replan(p, ReplanState(pos_m=p.waypoints_m[:, 0], vel_mps=np.zeros((p.n_vehicles, 3)), t_plan_s=0.0),
                   (*p.nfz, *p.polygons), world=self._world, n_agents=8, n_iter=1)
        except (GcsPlannerError, ValueError) as exc:  # the real replan reports it
            log.debug("replan warm-up: %s", exc)

    def _work(self, plan: Plan, state: Any, zones: list[NoFlyZoneM | PolygonZoneM], reason: str,
              n: int) -> tuple[Any, Path | None]:
        from gcs_planner.plan_file import write_plan
        from gcs_planner.replan import plan_world, replan

        if self._world is None:
            self._world = plan_world(self._first_plan)
        rp = replan(plan, state, zones, reason=reason, world=self._world, seed=n,
                    n_agents=self.cfg.n_agents or None, n_iter=self.cfg.n_iter or None)
        path = None
        if self.out_dir is not None:
            path = write_plan(rp.plan, self.out_dir / f"replan-{n}.json")
        return rp, path

    async def _replan_once(self) -> None:
        from gcs_planner.replan import replan_event

        reasons, self._pending = self._pending, []
        reason = "; ".join(dict.fromkeys(reasons))
        n = len(self.replans) + 1
        state = self._state()
        zones = list(self.zones)
        self._running = True
        t_wall = time.perf_counter()
        self._emit("replan_started", None, n=n, reason=reason)
        try:
            rp, path = await asyncio.get_running_loop().run_in_executor(
                self._pool, self._work, self.loop.plan, state, zones, reason, n)
        except (GcsPlannerError, ValueError, OSError) as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            log.warning("replan %d (%s) failed: %s; keeping the current plan (the DWA avoids the zones)", n, reason,
                        msg)
            ev = {"n": n, "reason": reason, "t_start_s": state.t_plan_s, "error": msg,
                  "runtime_s": round(time.perf_counter() - t_wall, 4)}
            self.replans.append(ev)
            self._emit("replan_failed", state.t_plan_s, **ev)
            return
        finally:
            self._running = False
            self._t_last = self.loop.clock.now_s()
        # the switch: one instant for every vehicle
        self.loop.switch_plan(rp.plan)
        self._apply_zones()  # zones added while it ran stay in the DWA's set (a new replan is pending)
        ev = replan_event(rp, n=n, path=str(path) if path is not None else None)
        ev["t_switch_s"] = self.loop.t_plan_s
        self.replans.append(ev)
        if path is not None:
            self.files.append(path)
        for s in rp.escapes:
            self._emit("escape", state.t_plan_s, sysid=s, n=n)
        self._emit("replan", state.t_plan_s, **ev)
        log.info("replan %d (%s): %.3f s, fitness %.4g, %s; switched at t = %.1f s", n, reason, rp.runtime_s,
                 rp.fitness, rp.plan.message, self.loop.t_plan_s)

    def _emit(self, kind: str, t_plan_s: float | None, sysid: int | None = None, **fields: Any) -> None:
        if self.on_event is None:
            return
        try:
            self.on_event(kind, self.loop.t_plan_s if t_plan_s is None else t_plan_s, sysid, **fields)
        except Exception as exc:  # a broken recorder must not stop the flight
            log.warning("event callback failed on %s: %s", kind, exc)
