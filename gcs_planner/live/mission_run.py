"""``gcs-planner start``: fly the held missions in PX4 AUTO.MISSION / ArduCopter AUTO, started
together, watched (and, with ``keep_time``, kept on the plan's clock) from the ground.

Per vehicle, with the steps ``fly`` uses (:mod:`gcs_planner.live.steps`)::

    heartbeat -> health -> [ArduPilot GUIDED] -> arm (retried) -> take-off to the first node's
    altitude -> at altitude and over the start node (within ``start_tol_m``), holding

then, once every vehicle holds over its start node: the current item of every vehicle is set to
its start node (MISSION_SET_CURRENT, confirmed by MISSION_CURRENT), and all are switched to
mission mode at one instant - that instant is the plan's t = 0.  A PX4 that refuses mission mode
("currently not available", right after an upload) is retried until the heartbeat shows it.

While the missions run, every ``1 / monitor_hz`` s per vehicle: the leg (MISSION_CURRENT and
MISSION_ITEM_REACHED; ArduCopter's seq 65535 on entering AUTO is no item and ignored), the lag
behind the plan's timestamps (:mod:`gcs_planner.live.route`), the node times (lag at each node
from MISSION_ITEM_REACHED of it or of a later item, or from MISSION_CURRENT moving past it:
PX4 reports a waypoint followed by DO_ items with the DO_ item's seq, and may skip the last
waypoint before a LAND), separation to the other vehicles and to ADS-B traffic, fence
breaches of the held fence.  ``keep_time``: DO_CHANGE_SPEED with the proportional law of
:func:`~gcs_planner.live.route.keep_time_speed` (resent when it changes by ``speed_step_mps`` or
a new leg starts, whose DO_CHANGE_SPEED item reset it); a vehicle whose law saturates with a lag
over ``time_tol_s`` for ``slow_after_s`` is reported "cannot keep up", and with
``wait_for_slowest`` the formation's clock is held back by that vehicle's excess lag so that the
others slow down with it.  The run ends when every vehicle has reached its last node (the
autopilot then does the mission's end action itself), on :meth:`MissionStart.request_stop`
(every vehicle holds, or lands), or on a failure (the same, then the error).

**Separation guard** (issue 20, finding 7: three real ArduCopter in AUTO came within 5.0 m of
each other on a plan 8.5 m apart, cutting corners and changing speed at waypoints; nothing acted).
With ``safety_distance_m`` > 0 every monitor tick looks at each pair of vehicles flying their
missions: when a pair is closing (faster than 0.1 m/s; at any speed once inside safety +
``guard_margin_m``) and closer than the guard distance ::

    guard = safety + max(guard_margin_m, closing * guard_reaction_s + closing**2 / (2 guard_decel_mps2))

(what the closing speed covers in the reaction time plus the braking distance), the vehicle that
does the approaching (the larger component of its own velocity toward the other; within 0.3 m/s
of each other, the one further ahead of the plan's clock) is switched to hold; if the other keeps
closing on it, that one holds too (the pair).  A held vehicle resumes its mission (mission mode;
the leg's speed is sent again) after at least ``guard_min_hold_s`` once the pair is opening, or
``guard_resume_m`` beyond the guard, or its way to its next node passes the other (where it is)
at least safety + ``guard_margin_m`` away while the other is not flying at it (of a pair both held
that could both go, the one behind the plan's clock goes first).  A pair still both held after ``guard_max_hold_s`` ends the
flight (everything holds, FlightError): the vehicles cannot pass each other safely on their
missions.  Every hold and resume is an event (``separation_hold`` / ``separation_resume``) and a
line in the vehicle's warnings ("held 3 times, 7.5 s in all, to keep 5 m from vehicle(s) 2: ...").
Our own holds are not "a pilot took over".

Hooks for a flight record: ``on_event(kind, t_plan_s, sysid, **fields)`` (kinds: ``airborne``,
``started``, ``node``, ``cannot_keep_up``, ``fence_breach``, ``left_mission``, ``arrived``,
``stop``, ``speed``, ``separation_hold``, ``separation_resume``) and ``on_sample(t_plan_s, sysid, **fields)`` once per vehicle and monitor
tick (``pos_m``, ``leg``, ``lag_s``, ``speed_cmd_mps``, ``sep_fleet_m``, ``sep_traffic_m``).
"""

from __future__ import annotations

import asyncio
import logging
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gcs_planner.clock import REAL_CLOCK, Clock, check_same_rate
from gcs_planner.errors import ConfigError, FlightError, GcsPlannerError
from gcs_planner.link.base import FlightMode, Link
from gcs_planner.live import steps
from gcs_planner.live.config import ArrivalAction, LiveConfig
from gcs_planner.live.route import FenceShape, MissionRoute, fence_breach, keep_time_speed
from gcs_planner.live.run import VehicleRun
from gcs_planner.live.state import VehicleState, VehicleStateMachine
from gcs_planner.live.tracks import traffic_tracks, vehicle_enu
from gcs_planner.plan import GeoOrigin

log = logging.getLogger(__name__)

EventFn = Callable[..., None]  # on_event(kind, t_plan_s, sysid, **fields); sysid 0 = the fleet
SampleFn = Callable[..., None]  # on_sample(t_plan_s, sysid, **fields)


@dataclass(frozen=True, slots=True, kw_only=True)
class StartConfig:
    """What ``start`` is told besides the routes and the links (timeouts: ``live``'s)."""

    live: LiveConfig = LiveConfig()  # heartbeat .. take-off timeouts, flavour, on_stop
    keep_time: bool = False
    wait_for_slowest: bool = False
    start_tol_m: float = 3.0  # over the start node within this horizontal distance [m]
    start_settle_s: float = 10.0  # wait this long after the take-off for that [s]
    time_tol_s: float = 1.0  # a lag beyond this is "not on the plan's clock" [s]
    gain_per_s: float = 0.5  # keep-time gain on the lag [1/s]
    speed_min_mps: float = 0.5  # keep-time lower speed limit [m/s]
    speed_max_mps: float = 12.0  # keep-time upper speed limit [m/s]
    speed_step_mps: float = 0.2  # resend DO_CHANGE_SPEED when the law moved this much [m/s]
    slow_after_s: float = 2.0  # saturated with a lag over time_tol_s this long: cannot keep up [s]
    monitor_hz: float = 5.0  # [Hz]
    traffic_radius_m: float = 0.0  # added to the separation to traffic (0: centre distance) [m]
    flight_timeout_s: float = 0.0  # after t = 0 [s]; 0 -> 2 x the latest arrival + 60
    safety_distance_m: float = 0.0  # the plan's; > 0 turns the separation guard on [m]
    guard_margin_m: float = 1.5  # least guard distance beyond the safety distance [m]
    guard_reaction_s: float = 1.0  # closing speed x this: what the link and the mode change take [s]
    guard_decel_mps2: float = 2.0  # braking a copter does when switched to hold [m/s^2]
    guard_resume_m: float = 2.0  # resume beyond the guard distance by this much (hysteresis) [m]
    guard_min_hold_s: float = 1.0  # hold at least this long [s]
    guard_max_hold_s: float = 30.0  # a pair both held this long: the flight ends [s]

    def __post_init__(self) -> None:
        for name in ("start_tol_m", "start_settle_s", "time_tol_s", "gain_per_s", "speed_max_mps", "speed_step_mps",
                     "slow_after_s", "monitor_hz", "guard_decel_mps2", "guard_max_hold_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"must be finite and > 0, got {v}", field=name)
        for name in ("speed_min_mps", "traffic_radius_m", "flight_timeout_s", "safety_distance_m", "guard_margin_m",
                     "guard_reaction_s", "guard_resume_m", "guard_min_hold_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"must be finite and >= 0, got {v}", field=name)
        if self.speed_min_mps >= self.speed_max_mps:
            raise ConfigError(f"speed_min_mps {self.speed_min_mps:g} must be below speed_max_mps "
                              f"{self.speed_max_mps:g}", field="speed_min_mps")


@dataclass(slots=True)
class MissionVehicle:
    """Mutable record of one vehicle in ``start`` (read by the status table and the report)."""

    run: VehicleRun  # the preparation's record (link, state machine, refusals)
    route: MissionRoute
    fence: tuple[FenceShape, ...] = ()
    phase: str = "init"  # init, airborne, mission, arrived, stopped, aborted
    t_started_s: float = math.nan  # time mission mode showed (the flight's clock) [s]
    leg: int = 0
    pos_m: np.ndarray | None = None  # (3,) ENU [m]
    lag_s: float = 0.0  # behind the plan's (formation's) clock [s]
    max_abs_lag_s: float = 0.0  # [s]
    node_lag_s: dict[int, float] = field(default_factory=dict)  # node -> lag when reported reached [s]
    n_reached_seen: int = 0
    speed_cmd_mps: float = math.nan  # last DO_CHANGE_SPEED sent [m/s]
    speed_leg: int = -1  # leg the last DO_CHANGE_SPEED was sent on
    t_speed_s: float = 0.0
    saturated_since_s: float = math.inf
    cannot_keep_up: bool = False
    sep_fleet_m: float = math.inf  # now [m]
    sep_traffic_m: float = math.inf  # now [m]
    min_sep_fleet_m: float = math.inf  # over the mission [m]
    min_sep_traffic_m: float = math.inf  # [m]
    fence_breaches: list[tuple[float, str]] = field(default_factory=list)  # (plan time [s], part)
    in_breach: bool = False
    warnings: list[str] = field(default_factory=list)
    vel_m: np.ndarray | None = None  # (3,) ENU [m/s]
    guard_held_since_s: float | None = None  # monotonic time the separation guard held it [s]
    guard_other: int = 0  # the sysid it was held for
    guard_holds: int = 0  # [count]
    guard_hold_s: float = 0.0  # held in all [s]
    guard_closest_m: float = math.inf  # the least distance while held or holding [m]
    guard_others: set = field(default_factory=set)  # sysids it was held for
    command_task: asyncio.Task | None = None  # the speed / hold / resume command in flight (one at a time)

    @property
    def sysid(self) -> int:
        return self.run.sysid


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionVehicleReport:
    sysid: int
    phase: str
    reached_last: bool
    node_lag_s: tuple[tuple[int, float], ...]  # (node, lag [s]) as reported reached
    max_abs_lag_s: float  # [s]
    min_sep_fleet_m: float  # [m]
    min_sep_traffic_m: float  # [m]
    fence_breaches: tuple[tuple[float, str], ...]
    cannot_keep_up: bool
    arm_refusals: tuple[str, ...]
    warnings: tuple[str, ...]
    error: str
    separation_holds: int = 0  # the separation guard held it this often [count]
    separation_hold_s: float = 0.0  # for this long in all [s]


@dataclass(frozen=True, slots=True, kw_only=True)
class StartReport:
    vehicles: tuple[MissionVehicleReport, ...]
    start_spread_s: float  # between the first and the last vehicle showing mission mode [s]
    duration_s: float  # plan time flown [s]
    formation_delay_s: float  # how far --wait-for-slowest held the formation's clock back [s]
    interrupted: bool

    @property
    def all_arrived(self) -> bool:
        return all(v.reached_last for v in self.vehicles)


class MissionStart:
    """Start and watch the missions of ``routes`` (one per vehicle) over ``links[sysid]``."""

    def __init__(self, routes: Sequence[MissionRoute], links: Mapping[int, Link], origin: GeoOrigin,
                 cfg: StartConfig = StartConfig(), *, fences: Mapping[int, tuple[FenceShape, ...]] | None = None,
                 status: Callable[["MissionStart"], None] | None = None, on_event: EventFn | None = None,
                 on_sample: SampleFn | None = None, traffic_links: Sequence[Link] = (), clock: Clock = REAL_CLOCK):
        missing = [r.sysid for r in routes if r.sysid not in links]
        if missing:
            raise ConfigError(f"no link for vehicle sysid(s) {missing}", field="connect")
        check_same_rate(clock, (*links.values(), *traffic_links), "start")
        self.clock = clock  # the flight's time base (gcs_planner.clock): the plan clock, the monitor, every wait
        self.cfg, self.origin, self.status = cfg, origin, status
        self.on_event, self.on_sample = on_event, on_sample
        self.vehicles = [MissionVehicle(run=VehicleRun(index=i, sysid=r.sysid, link=links[r.sysid],
                                                       sm=VehicleStateMachine(sysid=r.sysid), goal_m=r.nodes_m[-1],
                                                       clock=clock),
                                        route=r, fence=(fences or {}).get(r.sysid, ()))
                         for i, r in enumerate(routes)]
        self.traffic_links = tuple({id(lk): lk for lk in (*links.values(), *traffic_links)}.values())
        self.t0: float | None = None  # time of the plan's t = 0 (the flight's clock)
        self.formation_delay_s = 0.0
        self.start_spread_s = math.nan
        self._stop = asyncio.Event()

    # ------------------------------------------------------------------ public
    def request_stop(self) -> None:
        """Hold (or land, ``live.on_stop``) every vehicle and return (safe from a signal handler)."""
        self._stop.set()

    @property
    def t_plan_s(self) -> float:
        """The formation's plan time [s] (0 before the start)."""
        return 0.0 if self.t0 is None else self.clock.now_s() - self.t0 - self.formation_delay_s

    async def run(self) -> StartReport:
        status_task = asyncio.create_task(self._status_task(), name="start status")
        try:
            if not await self._until_stop(self._prepare_all()):
                await self._end_all(self.cfg.live.on_stop)
                return self._report(interrupted=True)
            if not await self._until_stop(self._start_all()):
                await self._end_all(self.cfg.live.on_stop)
                return self._report(interrupted=True)
            return await self._monitor()
        except GcsPlannerError:
            await self._end_all(self.cfg.live.on_stop)
            raise
        finally:
            status_task.cancel()
            try:
                await status_task
            except (asyncio.CancelledError, Exception):
                pass
            if self.status is not None:
                self.status(self)

    # ------------------------------------------------------------------ phases
    async def _until_stop(self, coro) -> bool:
        """Run ``coro``; False (it cancelled) if a stop came first; its error propagates."""
        work = asyncio.ensure_future(coro)
        stop = asyncio.create_task(self._stop.wait())
        done, _ = await asyncio.wait([work, stop], return_when=asyncio.FIRST_COMPLETED)
        stop.cancel()
        if work in done:
            work.result()
            return True
        work.cancel()
        await asyncio.gather(work, return_exceptions=True)
        return False

    async def _prepare_all(self) -> None:
        tasks = [asyncio.create_task(self._prepare(mv), name=f"prepare sysid {mv.sysid}") for mv in self.vehicles]
        try:
            await asyncio.gather(*tasks)
        except BaseException:
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            raise

    async def _prepare(self, mv: MissionVehicle) -> None:
        v, r, cfg = mv.run, mv.route, self.cfg
        try:
            z = float(r.nodes_m[0, 2])
            await steps.take_off(v, cfg.live, self.origin.alt_m + z, z)
            await steps.wait_for(v, lambda t: self._horizontal_to_start(mv, t) <= cfg.start_tol_m, cfg.start_settle_s,
                                 f"over the start node within {cfg.start_tol_m:g} m (is the vehicle on its launch "
                                 f"spot? {self._start_distance_text(mv)})")
            mv.phase = "airborne"
            self._event("airborne", mv.sysid, alt_m=z)
        except GcsPlannerError as exc:
            mv.phase = "aborted"
            v.sm.to(VehicleState.ABORTED, self.clock.now_s(), error=str(exc))
            raise

    def _horizontal_to_start(self, mv: MissionVehicle, tel) -> float:
        if not tel.has_position:
            return math.inf
        pos, _ = vehicle_enu(tel, self.origin)
        return float(np.linalg.norm(pos[:2] - mv.route.nodes_m[0, :2]))

    def _start_distance_text(self, mv: MissionVehicle) -> str:
        tel = mv.run.link.telemetry(mv.sysid)
        d = self._horizontal_to_start(mv, tel) if tel is not None else math.inf
        return f"it is {d:.1f} m away" if math.isfinite(d) else "no position"

    async def _start_all(self) -> None:
        """Current item = start node on every vehicle, then mission mode on all at one instant."""
        timeout = self.cfg.live.mode_timeout_s
        await asyncio.gather(*(mv.run.link.set_mission_current(mv.sysid, mv.route.start_seq, timeout)
                               for mv in self.vehicles))
        t_cmd = self.clock.now_s()
        await asyncio.gather(*(self._start_one(mv) for mv in self.vehicles))
        starts = [mv.t_started_s for mv in self.vehicles]
        self.t0 = t_cmd
        self.start_spread_s = max(starts) - min(starts)
        log.info("every mission started (spread %.2f s): plan t = 0", self.start_spread_s)
        self._event("started", 0, spread_s=self.start_spread_s)

    async def _start_one(self, mv: MissionVehicle) -> None:
        t_cmd = self.clock.now_s()
        try:
            await steps.set_mode(mv.run, FlightMode.MISSION, self.cfg.live)
        except GcsPlannerError as exc:
            mv.phase = "aborted"
            mv.run.sm.to(VehicleState.ABORTED, self.clock.now_s(), error=str(exc))
            raise
        # when it switched: the ACK (pymavlink), else the heartbeat that showed it (PX4 sends its
        # 1-Hz heartbeat, not one more on a mode change: a spread by heartbeats reads up to 1 s more)
        acked = mv.run.link.mode_accepted_s(mv.sysid)
        mv.t_started_s = acked if math.isfinite(acked) and acked >= t_cmd else self.clock.now_s()
        mv.phase = "mission"

    def _launch(self, mv: MissionVehicle, coro) -> bool:
        """Run ``coro`` (a command to ``mv``) as a task unless one is in flight; False if one is."""
        if mv.command_task is not None and not mv.command_task.done():
            coro.close()
            return False
        mv.command_task = asyncio.create_task(coro, name=f"command sysid {mv.sysid}")
        return True

    async def _commands_done(self) -> None:
        """Let the commands in flight finish (bounded by their own timeouts), or cancel them."""
        tasks = [mv.command_task for mv in self.vehicles if mv.command_task is not None and not mv.command_task.done()]
        if tasks:
            await asyncio.wait(tasks, timeout=self.cfg.live.mode_timeout_s + 1.0)
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)

    async def _monitor(self) -> StartReport:
        try:
            return await self._monitor_loop()
        finally:
            await self._commands_done()

    async def _monitor_loop(self) -> StartReport:
        cfg = self.cfg
        period = 1.0 / cfg.monitor_hz
        latest = max(mv.route.arrival_s for mv in self.vehicles)
        deadline = self.clock.now_s() + (cfg.flight_timeout_s or 2.0 * latest + 60.0)
        while True:
            if self._stop.is_set():
                self._event("stop", 0, action=cfg.live.on_stop.value)
                await self._end_all(cfg.live.on_stop)
                return self._report(interrupted=True)
            self._tick()
            flying = [mv for mv in self.vehicles if mv.phase == "mission"]
            if not flying:
                break
            if self.clock.now_s() > deadline:
                late = [mv.sysid for mv in flying]
                raise FlightError(f"flight timeout: vehicle sysid(s) {late} did not reach their last node")
            # commands go out as tasks (one per vehicle at a time): a vehicle slow to answer must
            # not stop the watch (measured on 3 PX4 at load 11-15: DO_CHANGE_SPEED ACKs 3 s late
            # held the monitor to one tick in 2 s, and two vehicles came within 1.3 m unseen)
            if cfg.safety_distance_m > 0:
                self._guard()
            if cfg.keep_time:
                for mv in flying:
                    if mv.guard_held_since_s is None:
                        self._keep_time(mv)
            await self.clock.sleep(period)
        aborted = [mv for mv in self.vehicles if mv.phase == "aborted"]
        if aborted:
            await self._end_all(cfg.live.on_stop)
        return self._report(interrupted=False)

    # ------------------------------------------------------------------ one monitor tick
    def _tick(self) -> None:
        now = self.clock.now_s()
        t_plan = self.t_plan_s
        tels = {mv.sysid: mv.run.link.telemetry(mv.sysid) for mv in self.vehicles}
        for mv in self.vehicles:
            tel = tels[mv.sysid]
            if tel is not None and tel.has_position:
                mv.pos_m, mv.vel_m = vehicle_enu(tel, self.origin)
        seen = []
        for link in self.traffic_links:
            seen.extend(link.traffic())
        traffic = traffic_tracks(seen, self.origin, now, radius_m=0.0, drop_s=self.cfg.live.traffic_drop_s)
        for mv in self.vehicles:
            if mv.phase != "mission":
                continue
            tel = tels[mv.sysid]
            self._progress(mv, t_plan)
            if mv.phase != "mission":
                continue
            if (tel is not None and tel.mode is not FlightMode.MISSION and tel.mode is not FlightMode.UNKNOWN
                    and mv.guard_held_since_s is None):  # our own separation hold is no pilot
                msg = f"left mission mode ({tel.mode.value}): a pilot or a failsafe took over; not fought"
                log.warning("vehicle sysid %d: %s", mv.sysid, msg)
                mv.warnings.append(msg)
                mv.phase = "aborted"
                mv.run.sm.to(VehicleState.ABORTED, now, error=msg)
                self._event("left_mission", mv.sysid, mode=tel.mode.value)
                continue
            if mv.pos_m is None:
                continue
            mv.lag_s = mv.route.lag_s(t_plan, mv.leg, mv.pos_m)
            mv.max_abs_lag_s = max(mv.max_abs_lag_s, abs(mv.lag_s))
            others = [o.pos_m for o in self.vehicles if o is not mv and o.pos_m is not None]
            mv.sep_fleet_m = min((float(np.linalg.norm(p - mv.pos_m)) for p in others), default=math.inf)
            mv.sep_traffic_m = (float(np.min(np.linalg.norm(traffic.pos_m - mv.pos_m, axis=1))) - self.cfg.traffic_radius_m
                                if traffic.n else math.inf)
            mv.min_sep_fleet_m = min(mv.min_sep_fleet_m, mv.sep_fleet_m)
            mv.min_sep_traffic_m = min(mv.min_sep_traffic_m, mv.sep_traffic_m)
            part = fence_breach(mv.fence, mv.pos_m) if mv.fence else ""
            if part and not mv.in_breach:
                mv.fence_breaches.append((round(t_plan, 2), part))
                log.warning("vehicle sysid %d: fence breach (%s) at t = %.1f s", mv.sysid, part, t_plan)
                self._event("fence_breach", mv.sysid, part=part)
            mv.in_breach = bool(part)
            if self.on_sample is not None:
                self.on_sample(t_plan, mv.sysid, pos_m=tuple(float(x) for x in mv.pos_m), leg=mv.leg, lag_s=mv.lag_s,
                               speed_cmd_mps=mv.speed_cmd_mps, sep_fleet_m=mv.sep_fleet_m,
                               sep_traffic_m=mv.sep_traffic_m)

    def _progress(self, mv: MissionVehicle, t_plan: float) -> None:
        """Leg from MISSION_CURRENT / MISSION_ITEM_REACHED; node lags; arrival at the last node."""
        st = mv.run.link.mission_status(mv.sysid)
        if st is None:
            return
        new = [(seq, t) for seq, t in st.reached if t >= mv.t_started_s][mv.n_reached_seen:]
        mv.n_reached_seen += len(new)
        for seq, t in new:
            if seq < 65535:  # 65535: ArduCopter entering AUTO, no item
                self._nodes_passed(mv, seq, t, inclusive=True)
        cur = st.current_seq if st.t_current_s >= mv.t_started_s else mv.route.start_seq
        if st.t_current_s >= mv.t_started_s and cur < 65535:
            self._nodes_passed(mv, cur, st.t_current_s, inclusive=False)
        reached_nodes = list(mv.node_lag_s)
        mv.leg = mv.route.leg_of(cur, reached_nodes)
        if mv.route.n_legs in mv.node_lag_s:
            mv.phase = "arrived"
            if mv.run.sm.can(VehicleState.DONE):
                mv.run.sm.to(VehicleState.DONE, self.clock.now_s())
            self._event("arrived", mv.sysid, lag_s=mv.node_lag_s[mv.route.n_legs])

    def _nodes_passed(self, mv: MissionVehicle, seq: int, t: float, *, inclusive: bool) -> None:
        """Every node up to item ``seq`` (``inclusive``: MISSION_ITEM_REACHED of ``seq``; else
        MISSION_CURRENT = ``seq``, so the nodes before it) was reached by ``t``: record the lag of
        those not seen yet.  Measured on PX4 v1.16 (sitl start): a waypoint followed by DO_ items
        is reported reached with the last DO_ item's seq, and the last waypoint before a LAND at the
        same spot may not be reported at all; the mission's current item moves on either way."""
        t0 = self.t0 or 0.0
        for node in range(1, len(mv.route.node_seq)):
            nseq = mv.route.node_seq[node]
            if not (nseq <= seq if inclusive else nseq < seq):
                break
            if node not in mv.node_lag_s:
                lag = (t - t0 - self.formation_delay_s) - mv.route.node_t_s[node]
                mv.node_lag_s[node] = lag
                self._event("node", mv.sysid, node=node, seq=nseq, lag_s=lag)

    def _keep_time(self, mv: MissionVehicle) -> None:
        cfg = self.cfg
        if mv.pos_m is None or mv.leg >= mv.route.n_legs:
            return
        planned = mv.route.leg_speed_mps[mv.leg]
        if planned <= 0:
            return  # a hold: the autopilot waits at the node
        speed, saturated = keep_time_speed(planned, mv.lag_s, gain_per_s=cfg.gain_per_s,
                                           speed_min_mps=cfg.speed_min_mps, speed_max_mps=cfg.speed_max_mps)
        now = self.clock.now_s()
        if saturated and mv.lag_s > cfg.time_tol_s:
            mv.saturated_since_s = min(mv.saturated_since_s, now)
            if not mv.cannot_keep_up and now - mv.saturated_since_s >= cfg.slow_after_s:
                mv.cannot_keep_up = True
                msg = (f"cannot keep up: {mv.lag_s:.1f} s behind at {cfg.speed_max_mps:g} m/s on leg {mv.leg}"
                       + ("; the formation waits" if cfg.wait_for_slowest else ""))
                log.warning("vehicle sysid %d: %s", mv.sysid, msg)
                mv.warnings.append(msg)
                self._event("cannot_keep_up", mv.sysid, lag_s=mv.lag_s, leg=mv.leg)
        else:
            mv.saturated_since_s = math.inf
        if cfg.wait_for_slowest and mv.cannot_keep_up and mv.lag_s > cfg.time_tol_s:
            self.formation_delay_s += mv.lag_s - cfg.time_tol_s  # hold the formation's clock back
        new_leg = mv.leg != mv.speed_leg  # the leg's DO_CHANGE_SPEED item reset the speed
        if not (new_leg or abs(speed - mv.speed_cmd_mps) >= cfg.speed_step_mps or not math.isfinite(mv.speed_cmd_mps)):
            return
        if not new_leg and now - mv.t_speed_s < 1.0 / cfg.monitor_hz:
            return
        self._launch(mv, self._send_speed(mv, speed, mv.leg, mv.lag_s))

    async def _send_speed(self, mv: MissionVehicle, speed: float, leg: int, lag_s: float) -> None:
        mv.t_speed_s = self.clock.now_s()
        try:
            await mv.run.link.change_speed(mv.sysid, speed, self.cfg.live.command_timeout_s)
        except GcsPlannerError as exc:
            log.warning("vehicle sysid %d: speed change failed: %s", mv.sysid, exc)
            return
        mv.speed_cmd_mps, mv.speed_leg = speed, leg
        self._event("speed", mv.sysid, speed_mps=speed, lag_s=lag_s, leg=leg)

    # ------------------------------------------------------------------ separation guard
    def guard_distance_m(self, closing_mps: float) -> float:
        """The distance at which a pair closing at ``closing_mps`` is acted on [m]."""
        c = self.cfg
        v = max(0.0, closing_mps)
        return c.safety_distance_m + max(c.guard_margin_m, v * c.guard_reaction_s + v * v / (2.0 * c.guard_decel_mps2))

    @staticmethod
    def _pair_geometry(a: MissionVehicle, b: MissionVehicle) -> tuple[float, float, float, float]:
        """(distance [m], closing speed [m/s], a's speed toward b, b's speed toward a [m/s])."""
        r = b.pos_m - a.pos_m
        d = float(np.linalg.norm(r))
        if d < 1e-6:
            return d, math.inf, math.inf, math.inf
        u = r / d
        va = a.vel_m if a.vel_m is not None else np.zeros(3)
        vb = b.vel_m if b.vel_m is not None else np.zeros(3)
        toward_a, toward_b = float(va @ u), float(-vb @ u)
        return d, toward_a + toward_b, toward_a, toward_b

    def _path_clear(self, mv: MissionVehicle, other: MissionVehicle) -> bool:
        """Whether ``mv``'s way to its next node passes ``other`` (where it is now) at least the
        safety distance plus the guard margin away."""
        if mv.pos_m is None or other.pos_m is None or mv.leg >= mv.route.n_legs:
            return False
        a, b, p = mv.pos_m, mv.route.nodes_m[mv.leg + 1], other.pos_m
        ab = b - a
        t = float(np.clip((p - a) @ ab / max(float(ab @ ab), 1e-9), 0.0, 1.0))
        return float(np.linalg.norm(a + t * ab - p)) >= self.cfg.safety_distance_m + self.cfg.guard_margin_m

    def _guard(self) -> None:
        """One look at every pair flying its mission: hold the approaching vehicle of a pair inside its
        guard distance, resume held vehicles whose pair is clear (module docstring)."""
        cfg, now = self.cfg, self.clock.now_s()
        # flying their missions (these may be held), and those that arrived: still in the air
        # while the autopilot does the end action, so they count, but they are not held
        fly = [mv for mv in self.vehicles if mv.phase in ("mission", "arrived") and mv.pos_m is not None]
        to_hold: dict[int, tuple[MissionVehicle, MissionVehicle, float, float]] = {}
        for i, a in enumerate(fly):
            for b in fly[i + 1:]:
                if a.phase == "arrived" and b.phase == "arrived":
                    continue
                d, closing, ta, tb = self._pair_geometry(a, b)
                for mv in (a, b):
                    if mv.guard_held_since_s is not None:
                        mv.guard_closest_m = min(mv.guard_closest_m, d)
                if d >= self.guard_distance_m(closing):
                    continue
                # closing, or already inside safety + margin and not opening (3 real PX4: a pair
                # drifting together at under 0.1 m/s came to 4.2 m before a faster test fired)
                if closing <= (0.1 if d >= cfg.safety_distance_m + cfg.guard_margin_m else 0.0):
                    continue
                held_a, held_b = a.guard_held_since_s is not None, b.guard_held_since_s is not None
                if held_a and held_b:
                    continue
                if a.phase == "arrived" or b.phase == "arrived":
                    who, other = (b, a) if a.phase == "arrived" else (a, b)
                    if who.guard_held_since_s is not None:
                        continue
                elif held_a or held_b:  # the other flies at a held one: the pair holds
                    who, other = (b, a) if held_a else (a, b)
                    if (tb if held_a else ta) <= 0.3:
                        continue  # only the held one's braking closes: not the other's doing
                elif abs(ta - tb) > 0.3:
                    who, other = (a, b) if ta > tb else (b, a)
                else:  # the one further ahead of the plan's clock
                    who, other = (a, b) if a.lag_s <= b.lag_s else (b, a)
                to_hold.setdefault(who.sysid, (who, other, d, closing))
        for who, other, d, closing in to_hold.values():
            self._guard_hold(who, other, d, closing)
        held = [mv for mv in fly if mv.guard_held_since_s is not None]
        for mv in held:
            other = next((o for o in fly if o.sysid == mv.guard_other), None)
            if other is None:
                self._guard_resume(mv, math.inf)
                continue
            d, closing, _ta, _tb = self._pair_geometry(mv, other)
            held_for = now - mv.guard_held_since_s
            if other.guard_held_since_s is not None and held_for > cfg.guard_max_hold_s:
                raise FlightError(f"vehicles {mv.sysid} and {other.sysid} cannot pass each other on their missions: "
                                  f"both held {held_for:.0f} s, {d:.1f} m apart (safety {cfg.safety_distance_m:g} m)")
            if held_for < cfg.guard_min_hold_s:
                continue
            clear = closing < -0.2 or d > self.guard_distance_m(closing) + cfg.guard_resume_m
            _d, _c, _ta, toward_mv = self._pair_geometry(mv, other)
            # or its way to its next node passes the other with the margin kept, the other not flying
            # at it (a pair held side by side resumes; one held in the other's path waits for it)
            passes = toward_mv <= 0.3 and self._path_clear(mv, other)
            if other.guard_held_since_s is not None and passes and self._path_clear(other, mv) \
                    and mv.lag_s < other.lag_s:
                continue  # both held, both could go: the one behind the plan's clock goes first
            if clear or passes:
                self._guard_resume(mv, d)

    def _guard_hold(self, mv: MissionVehicle, other: MissionVehicle, d: float, closing: float) -> None:
        if mv.command_task is not None and not mv.command_task.done():
            mv.command_task.cancel()  # a speed change in flight: the hold goes first
        mv.command_task = None
        self._launch(mv, self._send_hold(mv))
        mv.guard_held_since_s, mv.guard_other = self.clock.now_s(), other.sysid
        mv.guard_holds += 1
        mv.guard_others.add(other.sysid)
        mv.guard_closest_m = min(mv.guard_closest_m, d)
        log.warning("vehicle sysid %d: held: %.1f m from vehicle %d, closing at %.1f m/s (safety %g m)", mv.sysid, d,
                    other.sysid, closing, self.cfg.safety_distance_m)
        self._event("separation_hold", mv.sysid, other=other.sysid, distance_m=round(d, 2),
                    closing_mps=round(closing, 2))

    async def _send_hold(self, mv: MissionVehicle) -> None:
        try:
            await mv.run.link.set_mode(mv.sysid, FlightMode.HOLD, self.cfg.live.mode_timeout_s)
        except GcsPlannerError as exc:
            log.warning("vehicle sysid %d: separation hold failed: %s", mv.sysid, exc)
            mv.warnings.append(f"separation hold failed: {exc}")

    def _guard_resume(self, mv: MissionVehicle, d: float) -> None:
        self._launch(mv, self._send_resume(mv, d))

    async def _send_resume(self, mv: MissionVehicle, d: float) -> None:
        if mv.guard_held_since_s is None:
            return
        try:
            await steps.set_mode(mv.run, FlightMode.MISSION, self.cfg.live)
        except GcsPlannerError as exc:  # stays held; the next tick tries again
            log.warning("vehicle sysid %d: resuming the mission failed: %s", mv.sysid, exc)
            return
        held = self.clock.now_s() - (mv.guard_held_since_s or self.clock.now_s())
        mv.guard_hold_s += held
        mv.guard_held_since_s = None
        mv.speed_leg = -1  # the leg's speed again (an autopilot re-entering its mission may reset it)
        if not self.cfg.keep_time and mv.leg < mv.route.n_legs and mv.route.leg_speed_mps[mv.leg] > 0:
            try:
                await mv.run.link.change_speed(mv.sysid, float(mv.route.leg_speed_mps[mv.leg]),
                                               self.cfg.live.command_timeout_s)
            except GcsPlannerError as exc:
                log.warning("vehicle sysid %d: speed after resuming: %s", mv.sysid, exc)
        self._event("separation_resume", mv.sysid, held_s=round(held, 2),
                    distance_m=round(d, 2) if math.isfinite(d) else None)

    def _guard_summary(self, mv: MissionVehicle) -> None:
        if not mv.guard_holds or any(w.startswith("separation guard:") for w in mv.warnings):
            return
        if mv.guard_held_since_s is not None:
            mv.guard_hold_s += self.clock.now_s() - mv.guard_held_since_s
        who = ", ".join(str(s) for s in sorted(mv.guard_others))
        times = "once" if mv.guard_holds == 1 else f"{mv.guard_holds} times"
        mv.warnings.append(f"separation guard: held {times}, {mv.guard_hold_s:.1f} s in all, to keep "
                           f"{self.cfg.safety_distance_m:g} m from vehicle(s) {who} (closest {mv.guard_closest_m:.1f} m)")

    # ------------------------------------------------------------------ ending
    async def _end_all(self, action: ArrivalAction) -> None:
        """Hold (or land) every vehicle still armed and not arrived, at once; bounded, never raises."""
        mode = FlightMode.HOLD if action is ArrivalAction.HOLD else FlightMode.LAND

        async def end(mv: MissionVehicle) -> None:
            tel = mv.run.link.telemetry(mv.sysid)
            if mv.phase == "arrived" or tel is None or not tel.armed:
                return
            try:
                await mv.run.link.set_mode(mv.sysid, mode, self.cfg.live.mode_timeout_s)
            except GcsPlannerError as exc:
                mv.warnings.append(f"{action.value} failed: {exc}")
                log.warning("vehicle sysid %d: %s failed: %s", mv.sysid, action.value, exc)
            if mv.phase != "aborted":
                mv.phase = "stopped"
            if mv.run.sm.can(VehicleState.DONE):
                mv.run.sm.to(VehicleState.DONE, self.clock.now_s())

        await asyncio.wait_for(asyncio.gather(*(end(mv) for mv in self.vehicles), return_exceptions=True),
                               timeout=self.cfg.live.mode_timeout_s + 2.0)

    # ------------------------------------------------------------------ helpers
    def _event(self, kind: str, sysid: int, **fields: Any) -> None:
        if self.on_event is not None:
            self.on_event(kind, self.t_plan_s, sysid, **fields)

    async def _status_task(self) -> None:
        if self.status is None:
            return
        while True:
            self.status(self)
            await self.clock.sleep(self.cfg.live.status_period_s)

    def _report(self, *, interrupted: bool) -> StartReport:
        for mv in self.vehicles:
            self._guard_summary(mv)
        return StartReport(
            vehicles=tuple(MissionVehicleReport(
                sysid=mv.sysid, phase=mv.phase, reached_last=mv.route.n_legs in mv.node_lag_s,
                node_lag_s=tuple(sorted(mv.node_lag_s.items())), max_abs_lag_s=mv.max_abs_lag_s,
                min_sep_fleet_m=mv.min_sep_fleet_m, min_sep_traffic_m=mv.min_sep_traffic_m,
                fence_breaches=tuple(mv.fence_breaches), cannot_keep_up=mv.cannot_keep_up,
                arm_refusals=tuple(mv.run.arm_refusals), warnings=tuple(mv.warnings), error=mv.run.sm.error,
                separation_holds=mv.guard_holds, separation_hold_s=round(mv.guard_hold_s, 2))
                for mv in self.vehicles),
            start_spread_s=self.start_spread_s, duration_s=self.t_plan_s, formation_delay_s=self.formation_delay_s,
            interrupted=interrupted)
