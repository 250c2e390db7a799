"""The live loop: take a :class:`~gcs_planner.plan.Plan` into the air over MAVLink and fly it with
the DWA, every vehicle at once.

Per vehicle, each step awaited and bounded (a :class:`FlightError` / :class:`LinkTimeout` names the
vehicle and the step)::

    heartbeat -> health (position, home) -> onboard avoidance parameter (AVD_ENABLE / NAV_TRAFF_AVOID:
    warn, or set 0 on request) -> [ArduPilot: GUIDED] -> arm (retried until a deadline while refused,
    with the STATUSTEXT reason) -> take-off to the first node's altitude -> airborne at altitude ->
    setpoint stream (zero) -> OFFBOARD (PX4) / GUIDED (ArduPilot)

then, once every vehicle is in offboard, plan time t = 0 (synchronized start) and two tasks run:

* the **sender** at ``rate_hz`` (>= 10 Hz): supervises each vehicle (stale own / other vehicle's
  telemetry over ``stale_s``, or a silent traffic track (older than ``traffic_stale_s``) whose grown
  uncertainty region can reach the vehicle within the DWA horizon -> FAILSAFE and zero setpoints;
  heartbeat silent over
  ``link_lost_s`` -> FAILSAFE "link lost", the autopilot's own failsafe acts; back -> re-enter
  offboard and resume; goal within ``arrive_tol_m`` -> ARRIVED -> hold or land) and sends the
  latest guarded setpoint of every streaming vehicle;
* the **planner**: as fast as the rate asks, one controller (DWA) decision per following vehicle
  on the tracks of the other vehicles (GLOBAL_POSITION_INT) and the traffic (ADSB_VEHICLE, read
  from every link: the vehicles' and ``traffic_links`` such as a ground receiver), all in the plan's
  ENU frame.  A traffic track is dead-reckoned by its age (receive age + tslc) with a radius growing
  ``traffic_growth_mps`` per second of age, and forgotten after ``traffic_drop_s``.

Sending and deciding are decoupled, so a slow decision never lowers the setpoint rate (an old
decision, over ``cmd_max_age_s``, is replaced by a stop).  The plan clock pauses while every
vehicle is in failsafe.  :meth:`LiveLoop.request_stop` (Ctrl-C) holds (or lands) every vehicle and
ends the run cleanly.

With a ``recorder`` (:class:`gcs_planner.live.record.FlightRecorder`) a :class:`~gcs_planner.live.record.LoopSampler`
task feeds it the tracks, the traffic and the events while the loop runs (off the sender's and the
planner's way: it only reads); ``loop.recorder.event(kind, t_plan_s, sysid, **fields)`` adds any event.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from gcs_planner.clock import REAL_CLOCK, Clock, check_same_rate
from gcs_planner.errors import ConfigError, FlightError, GcsPlannerError, LinkError, LinkTimeout
from gcs_planner.link.base import FlightMode, Link, TrafficTrack, VehicleTelemetry
from gcs_planner.live.guard import Setpoint, SetpointLimits, guard_setpoint
from gcs_planner.live.state import AIRBORNE_STATES, FailsafeReason, VehicleState, VehicleStateMachine
from gcs_planner.live.tracks import TrackKind, TrackSet, fleet_tracks, reachable, traffic_tracks, vehicle_enu
from gcs_planner.plan import NoFlyZoneM, Plan

from gcs_planner.live.config import AVOIDANCE_PARAM, ArrivalAction, FlavourChoice, LiveConfig, OnboardAvoidance
from gcs_planner.live.controller import ControlOutput, Controller, DwaController, default_horizon_s
from gcs_planner.live.replanning import EventFn, LiveReplanner, ReplanConfig
from gcs_planner.live.record import FlightRecorder, LoopSampler
from gcs_planner.live.run import FlightReport, VehicleReport, VehicleRun
from gcs_planner.live.linkwatch import TrafficLinkWatch, link_warnings
from gcs_planner.live import steps

__all__ = [
    "AVOIDANCE_PARAM", "ArrivalAction", "ControlOutput", "Controller", "DwaController", "FlavourChoice",
    "FlightReport", "LiveConfig", "LiveLoop", "OnboardAvoidance", "VehicleReport", "VehicleRun",
]

log = logging.getLogger(__name__)


StatusCallback = Callable[["LiveLoop"], None]
STALL_WARN_S = 1.0  # a pause of the sender longer than this is said at the end (PX4's COM_OF_LOSS_T) [s]


class LiveLoop:
    """Fly ``plan`` with ``links[sysid]`` (several sysids may share one link).

    ``controller`` defaults to :class:`DwaController`.  ``status`` is called every
    ``cfg.status_period_s`` with the loop (read ``runs``, ``t_plan_s``).  ``traffic_links``: more
    links to read ADSB_VEHICLE traffic from (a ground receiver, a MAVProxy output: links no vehicle
    is on); the vehicles' own links are always read.  ``clock`` (:mod:`gcs_planner.clock`, real time
    by default): the flight's time base - rates, ages, staleness, retries, the plan clock; the links
    (and the recorder) must run on a clock of the same rate.
    """

    def __init__(self, plan: Plan, links: Mapping[int, Link], cfg: LiveConfig = LiveConfig(), *,
                 controller: Controller | None = None, status: StatusCallback | None = None,
                 traffic_links: Sequence[Link] = (), zones_file: str | Path | None = None,
                 replan_dir: str | Path | None = None, on_event: EventFn | None = None,
                 replan_cfg: ReplanConfig = ReplanConfig(),
                 recorder: "FlightRecorder | None" = None, clock: Clock = REAL_CLOCK):
        missing = [s for s in plan.vehicle_sysids if s not in links]
        if missing:
            raise ConfigError(f"no link for vehicle sysid(s) {missing}", field="connect")
        check_same_rate(clock, (*links.values(), *traffic_links, *((recorder,) if recorder else ())), "live loop")
        self.clock = clock
        self.plan = plan
        self.cfg = cfg
        self.controller = controller
        self.status = status
        self.recorder = recorder
        self.links = dict(links)
        self.traffic_links = tuple({id(lk): lk for lk in (*links.values(), *traffic_links)}.values())
        self.runs = [VehicleRun(index=i, sysid=s, link=links[s], sm=VehicleStateMachine(sysid=s),
                                goal_m=plan.waypoints_m[i, -1].copy(), clock=clock)
                     for i, s in enumerate(plan.vehicle_sysids)]
        safety = plan.safety_distance_m if plan.safety_distance_m > 0 else 5.0
        # the DWA adds its own radius and margin: a fleet vehicle's hard bound is about the safety distance
        self.fleet_radius_m = cfg.fleet_radius_m or max(0.5, safety - 2.0)
        self.traffic_radius_m = cfg.traffic_radius_m or safety
        self.traffic_horizon_s = cfg.traffic_horizon_s or _controller_horizon_s(controller, plan)
        speed = cfg.speed_max_mps or (plan.speed_max_mps if plan.speed_max_mps > 0 else 12.0)
        self.limits = SetpointLimits(speed_max_mps=speed, vz_max_mps=cfg.vz_max_mps)
        self.t_plan_s = 0.0
        self.started = False
        self.warnings: list[str] = []  # the fleet's, for the report (a silent traffic link, telemetry lost)
        self._checked_n = 0  # vehicles past the checks before arming (_checked)
        self.max_tick_gap_s = 0.0  # the longest interval between two sender ticks after the start [s] (a stall)
        self.t_start_mono = math.inf  # monotonic time of the synchronized start [s]
        vehicle_links = {id(lk) for lk in self.links.values()}
        self.traffic_only_links = tuple(lk for lk in self.traffic_links if id(lk) not in vehicle_links)
        self._stop = asyncio.Event()
        self._build: asyncio.Future | None = None
        self._warming: asyncio.Future | None = None
        self._t_last_tick = 0.0
        if on_event is None and recorder is not None:  # replans and zone events go into the flight record
            on_event = recorder.event
        elif on_event is not None and recorder is not None:
            user_fn, rec_fn = on_event, recorder.event

            def on_event(kind, t_plan_s, sysid, **fields):  # both: the record and the caller's callback
                rec_fn(kind, t_plan_s, sysid, **fields)
                user_fn(kind, t_plan_s, sysid, **fields)
        self.replanner = LiveReplanner(self, zones_file=zones_file, out_dir=replan_dir, on_event=on_event,
                                       cfg=replan_cfg)

    # ------------------------------------------------------------------ public
    def request_stop(self) -> None:
        """Ask the loop to hold (or land) every vehicle and return (safe from a signal handler)."""
        self._stop.set()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def add_zone(self, x_m: float, y_m: float, radius_m: float, height_m: float | None = None) -> None:
        """A new no-fly zone in the plan's frame (``height_m`` None: the scenario's ``alt_max_m``, else
        1 km): the DWA keeps out of it at once, the remaining formation is replanned in a worker and
        every vehicle switches to the new plan at one instant.  Call on the loop's event-loop thread."""
        top = height_m if height_m is not None else (self.replanner._height_default or 1000.0)
        self.replanner.add_zone(NoFlyZoneM(x_m=float(x_m), y_m=float(y_m), radius_m=float(radius_m),
                                           height_m=float(top)))

    def switch_plan(self, plan: Plan) -> None:
        """Every vehicle follows ``plan`` from now on (same vehicles, same goals; the plan clock goes on)."""
        if plan.vehicle_sysids != self.plan.vehicle_sysids:
            raise ConfigError("a new plan must fly the same vehicles", field="sysids")
        setter = getattr(self.controller, "set_plan", None)
        if setter is not None:
            setter(plan)
        self.plan = plan

    async def run(self) -> FlightReport:
        """Prepare every vehicle, fly, end; returns the report.  FlightError if preparation fails."""
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="live-controller")
        build: asyncio.Future | None = None
        if self.controller is None:  # built (and warmed up) off the event loop, while the vehicles get ready
            build = asyncio.get_running_loop().run_in_executor(self._pool, DwaController, self.plan)
        self._heavy = asyncio.ensure_future(self._heavy_work(build))
        status_task = asyncio.create_task(self._status_task(), name="live status")
        watch_task = asyncio.create_task(self._watch_links(), name="live traffic-link watch")
        record_task = (asyncio.create_task(LoopSampler(self, self.recorder).run(), name="live record")
                       if self.recorder is not None else None)
        sender = asyncio.create_task(self._sender(), name="live sender")
        planner: asyncio.Task | None = None
        replans: asyncio.Task | None = None
        interrupted = False
        try:
            prep = [asyncio.create_task(self._prepare(v), name=f"prepare sysid {v.sysid}") for v in self.runs]
            stop_wait = asyncio.create_task(self._stop.wait())
            all_prep = asyncio.gather(*prep)
            done, _ = await asyncio.wait([all_prep, stop_wait], return_when=asyncio.FIRST_COMPLETED)
            failed = all_prep in done and all_prep.exception() is not None
            if stop_wait in done or failed:
                for t in prep:
                    t.cancel()
                await asyncio.gather(*prep, return_exceptions=True)
                if not failed:
                    all_prep.cancel()
                await self._end_all(self.cfg.on_stop)
                if failed:
                    raise all_prep.exception()  # type: ignore[misc]
                return self._report(interrupted=True)
            stop_wait.cancel()
            await self._heavy  # done before any vehicle streamed (_prepare)
            # synchronized start
            now = self.clock.now_s()
            for v in self.runs:
                v.sm.to(VehicleState.FOLLOWING, now)
            self.t_start_mono = now
            self.started = True
            self.t_plan_s = 0.0
            log.info("all %d vehicles in offboard: synchronized start", len(self.runs))
            planner = asyncio.create_task(self._planner(), name="live planner")
            replans = asyncio.create_task(self.replanner.run(), name="live replanner")
            while not all(v.sm.state in (VehicleState.DONE, VehicleState.ABORTED) for v in self.runs):
                # a replan may move the arrival: the timeout follows the current plan
                deadline = now + (self.cfg.flight_timeout_s or 2.0 * self.plan.arrival_time_s + 60.0)
                if self._stop.is_set():
                    interrupted = True
                    await self._end_all(self.cfg.on_stop)
                    break
                if self.clock.now_s() > deadline:
                    await self._end_all(self.cfg.on_stop)
                    late = [v.sysid for v in self.runs if not v.sm.visited(VehicleState.ARRIVED)]
                    raise FlightError(f"flight timeout: vehicle sysid(s) {late} did not reach their goals")
                await self.clock.sleep(0.05)
            return self._report(interrupted=interrupted)
        finally:
            for t in (replans, planner, sender, status_task, record_task, watch_task, self._heavy):
                if t is not None:
                    t.cancel()
            for t in (replans, planner, sender, status_task, record_task, watch_task):
                if t is not None:
                    try:
                        await t
                    except (asyncio.CancelledError, Exception):
                        pass
            for v in self.runs:
                for t in (v.reentry, v.ending):
                    if t is not None and not t.done():
                        t.cancel()
            self._pool.shutdown(wait=False, cancel_futures=True)
            self.replanner.shutdown()
            if self.status is not None:
                self.status(self)

    # ------------------------------------------------------------------ preparation
    async def _heavy_work(self, build: "asyncio.Future | None") -> None:
        """The one-off heavy work, done while the vehicles climb and before any of them streams
        setpoints: the controller's build and first decision (numba loaded) and the replanner's
        warm-up.  Measured (a starved machine, load 12): importing and loading numba in the worker
        held the GIL for seconds, the sender stopped, and the autopilots left OFFBOARD (PX4 after
        COM_OF_LOSS_T, 1 s) before the start."""
        if build is not None:
            self.controller = await build
        await self.replanner.warm_up()

    async def _prepare(self, v: VehicleRun) -> None:
        cfg, link, s = self.cfg, v.link, v.sysid
        try:
            z_plan = float(self.plan.waypoints_m[v.index, 0, 2])
            await steps.take_off(v, cfg, self.plan.origin.alt_m + z_plan, z_plan, after_health=self._checked)
            await asyncio.shield(self._heavy)  # nothing heavy once the stream runs
            first_leg = self.plan.waypoints_m[v.index, 1] - self.plan.waypoints_m[v.index, 0]
            yaw = math.atan2(first_leg[0], first_leg[1])
            v.setpoint = Setpoint(vel_ned_mps=(0.0, 0.0, 0.0), yaw_rad=yaw, clipped=False, rejected=False)
            v.streaming = True
            await self.clock.sleep(max(0.3, 3.0 / cfg.rate_hz))  # a few setpoints out before the switch
            tel = link.telemetry(s)
            if tel is None or tel.mode is not FlightMode.OFFBOARD:
                await self._set_mode(v, FlightMode.OFFBOARD)
            v.sm.to(VehicleState.OFFBOARD, self.clock.now_s())
        except GcsPlannerError as exc:
            v.sm.to(VehicleState.ABORTED, self.clock.now_s(), error=str(exc))
            raise

    async def _wait(self, v: VehicleRun, pred: Callable[[VehicleTelemetry], bool], timeout_s: float, what: str,
                    poll: Callable[[VehicleRun], object] | None = None) -> VehicleTelemetry:
        return await steps.wait_for(v, pred, timeout_s, what, poll=poll)  # type: ignore[arg-type]

    async def _checked(self, v: VehicleRun) -> None:
        """What must hold before any vehicle arms: the onboard-avoidance parameter, and a vehicle
        already flying near its start; then wait until every vehicle got this far (so a refusal
        stops the flight before anything moved)."""
        await self._check_avoidance(v)
        self._check_airborne(v)
        self._checked_n += 1
        while self._checked_n < len(self.runs):
            await self.clock.sleep(0.05)

    def _check_airborne(self, v: VehicleRun) -> None:
        """A vehicle already flying continues from the air only when it is within
        ``airborne_start_tol_m`` of its start node (horizontally) and at least ``airborne_min_alt_m``
        above home; else FlightError naming its state (exit 7: the flight is refused)."""
        tel = v.link.telemetry(v.sysid)
        if tel is None or not steps.airborne(tel):
            return
        pos, _ = vehicle_enu(tel, self.plan.origin)
        start = self.plan.waypoints_m[v.index, 0]
        d = float(np.hypot(*(pos[:2] - start[:2])))
        state = steps.describe_state(tel)
        if d > self.cfg.airborne_start_tol_m:
            raise FlightError(f"vehicle sysid {v.sysid} is already flying ({state}) {d:.1f} m from its start node: "
                              f"fly it to the start (within {self.cfg.airborne_start_tol_m:g} m) or land it first")
        if not tel.rel_alt_m >= self.cfg.airborne_min_alt_m:
            raise FlightError(f"vehicle sysid {v.sysid} is already flying ({state}), lower than "
                              f"{self.cfg.airborne_min_alt_m:g} m: land it or climb first")
        if self.recorder is not None:
            self.recorder.event("airborne_at_start", None, v.sysid, state=state, dist_start_m=round(d, 2))

    async def _check_avoidance(self, v: VehicleRun) -> None:
        name = AVOIDANCE_PARAM.get(v.flavour)
        if name is None:
            return
        try:
            value = await v.link.get_param(v.sysid, name, self.cfg.param_timeout_s)
        except LinkTimeout as exc:
            v.warnings.append(f"could not read {name}: {exc}")
            log.warning("vehicle sysid %d: could not read %s (%s)", v.sysid, name, exc)
            return
        if value is None:
            v.warnings.append(f"{name} not present")
            return
        if value == 0:
            return
        if self.cfg.onboard_avoidance is OnboardAvoidance.DISABLE:
            await v.link.set_param(v.sysid, name, 0.0, self.cfg.param_timeout_s)
            msg = f"{name} was {value:g}: set to 0 so onboard avoidance does not fight the DWA"
        else:
            msg = (f"{name} = {value:g}: the autopilot reacts to ADSB_VEHICLE traffic itself and may fight "
                   f"the DWA; pass --onboard-avoidance disable to switch it off")
        v.warnings.append(msg)
        log.warning("vehicle sysid %d: %s", v.sysid, msg)

    async def _arm(self, v: VehicleRun) -> None:
        await steps.arm(v, self.cfg)

    async def _set_mode(self, v: VehicleRun, mode: FlightMode) -> None:
        """Mode change, retried while temporarily rejected, within ``mode_timeout_s`` x 2."""
        await steps.set_mode(v, mode, self.cfg)

    # ------------------------------------------------------------------ flight
    def _fleet_tracks(self, now: float) -> TrackSet:
        tels = [v.link.telemetry(v.sysid) for v in self.runs]
        return fleet_tracks([t for t in tels if t is not None], self.plan.origin, now, radius_m=self.fleet_radius_m,
                            max_extrapolate_s=self.cfg.stale_s)

    def _traffic(self, now: float) -> TrackSet:
        seen: list[TrafficTrack] = []
        for link in self.traffic_links:
            seen.extend(link.traffic())
        return traffic_tracks(seen, self.plan.origin, now, radius_m=self.traffic_radius_m,
                              growth_mps=self.cfg.traffic_growth_mps, drop_s=self.cfg.traffic_drop_s)

    def _obstacles_for(self, v: VehicleRun, fleet: TrackSet, traffic: TrackSet) -> TrackSet:
        return fleet.without(TrackKind.FLEET, v.sysid).concat(traffic)

    def _stale_obstacle(self, v: VehicleRun, obstacles: TrackSet) -> bool:
        """A fleet vehicle's telemetry older than ``stale_s`` within ``stale_relevance_m`` (after its
        drift), or a silent traffic track (older than ``traffic_stale_s``) whose uncertainty region
        can reach this vehicle within the horizon.  A track moving away, or too far, never stops it."""
        if obstacles.n == 0 or v.pos_m is None:
            return False
        is_tr = _traffic_mask(obstacles)
        stale = ~is_tr & (obstacles.age_s > self.cfg.stale_s)
        if stale.any():
            drift = np.linalg.norm(obstacles.vel_mps, axis=1) * np.minimum(obstacles.age_s, self.cfg.traffic_drop_s)
            dist = np.linalg.norm(obstacles.pos_m - v.pos_m, axis=1) - drift - obstacles.radius_m
            if np.any(stale & (dist < self.cfg.stale_relevance_m)):
                return True
        silent = is_tr & (obstacles.age_s > self.cfg.traffic_stale_s)
        if not silent.any():
            return False
        own_vel = v.vel_mps if v.vel_mps is not None else np.zeros(3)
        reach = reachable(obstacles.select(silent), v.pos_m, own_vel, horizon_s=self.traffic_horizon_s,
                          growth_mps=self.cfg.traffic_growth_mps)
        return bool(reach.any())

    def _supervise(self, v: VehicleRun, now: float, fleet: TrackSet, traffic: TrackSet) -> None:
        """Failsafe and arrival transitions of one vehicle (called by the sender every tick)."""
        tel = v.link.telemetry(v.sysid)
        if tel is None:
            return
        v.mode = tel.mode
        if tel.has_position:
            v.pos_m, v.vel_mps = vehicle_enu(tel, self.plan.origin)
            v.dist_goal_m = float(np.linalg.norm(v.goal_m - v.pos_m))
        st = v.sm.state
        if st not in (VehicleState.FOLLOWING, VehicleState.FAILSAFE, VehicleState.OFFBOARD) or not self.started \
                or v.ending is not None:  # being held or landed by this loop (arrival, stop, timeout)
            return
        obstacles = self._obstacles_for(v, fleet, traffic)
        if v.pos_m is not None and obstacles.n:
            d = np.linalg.norm(obstacles.pos_m - v.pos_m, axis=1)
            k = int(np.argmin(d))
            v.nearest_m = float(d[k])
            v.nearest_id = (f"v{obstacles.ids[k]}" if obstacles.kinds[k] is TrackKind.FLEET
                            else f"{obstacles.ids[k]:06X}")
            if st is VehicleState.FOLLOWING and tel.position_age_s(now) <= self.cfg.stale_s:
                is_tr = _traffic_mask(obstacles)
                # fresh: fleet within stale_s; traffic while it reports (age <= traffic_stale_s), dead-reckoned
                fresh = obstacles.age_s <= np.where(is_tr, self.cfg.traffic_stale_s, self.cfg.stale_s)
                if np.any(fresh & is_tr):
                    v.min_sep_traffic_m = min(v.min_sep_traffic_m, float(d[fresh & is_tr].min()))
                if np.any(fresh & ~is_tr):
                    v.min_sep_fleet_m = min(v.min_sep_fleet_m, float(d[fresh & ~is_tr].min()))
        hb_age, pos_age = tel.heartbeat_age_s(now), tel.position_age_s(now)
        if st in (VehicleState.FOLLOWING, VehicleState.FAILSAFE):
            v.max_position_age_s = max(v.max_position_age_s, pos_age)
        if hb_age > 1.5 or pos_age > 0.5 * self.cfg.stale_s:  # a gap in the vehicle's own link
            v.t_own_gap_s = now
        left = tel.mode is not FlightMode.OFFBOARD and st is not VehicleState.OFFBOARD
        reason: FailsafeReason | None = None
        if hb_age > self.cfg.link_lost_s:
            reason = FailsafeReason.LINK_LOST
        elif pos_age > self.cfg.stale_s:
            reason = FailsafeReason.STALE_OWN
        elif left and now - v.t_own_gap_s > self.cfg.own_gap_memory_s:
            # out of offboard with its own link fine: a pilot or an autopilot failsafe took over; do not fight it
            log.warning("vehicle sysid %d: %s (%s): out of the loop", v.sysid, FailsafeReason.LEFT_OFFBOARD.value,
                        tel.mode.value)
            v.failsafes.append((round(self.t_plan_s, 2), FailsafeReason.LEFT_OFFBOARD.value))
            v.streaming = False
            v.sm.to(VehicleState.ABORTED, now, error=f"{FailsafeReason.LEFT_OFFBOARD.value} ({tel.mode.value})")
            return
        elif left and st is VehicleState.FOLLOWING:  # left offboard right after a gap of its own link
            reason = FailsafeReason.STALE_OWN
        elif self._stale_obstacle(v, obstacles):
            reason = FailsafeReason.STALE_OBSTACLE
        if st is VehicleState.FOLLOWING and reason is None and v.dist_goal_m <= self.cfg.arrive_tol_m \
                and tel.t_position_s > self.t_start_mono:  # arrived by a position heard after the start
            v.sm.to(VehicleState.ARRIVED, now)
            log.info("vehicle sysid %d arrived (%.2f m from the goal at t = %.1f s)", v.sysid, v.dist_goal_m,
                     self.t_plan_s)
            v.ending = asyncio.create_task(self._end(v, self.cfg.on_arrival), name=f"arrival sysid {v.sysid}")
            return
        if reason is not None:
            if v.sm.reason is not reason:
                if reason is FailsafeReason.LINK_LOST:
                    log.warning("vehicle sysid %d: link lost (no heartbeat for %.1f s); the autopilot's failsafe acts",
                                v.sysid, tel.heartbeat_age_s(now))
                else:
                    log.warning("vehicle sysid %d: %s: stop and hold", v.sysid, reason.value)
                v.failsafes.append((round(self.t_plan_s, 2), reason.value))
                v.sm.to(VehicleState.FAILSAFE, now, reason=reason)
            return
        if st is VehicleState.FAILSAFE:  # reason cleared
            if tel.mode is FlightMode.OFFBOARD:
                if v.reentry is None or v.reentry.done():
                    log.info("vehicle sysid %d: telemetry back, resuming", v.sysid)
                    v.sm.to(VehicleState.FOLLOWING, now)
            elif v.reentry is None or v.reentry.done():
                v.reentry = asyncio.create_task(self._reenter(v), name=f"re-enter offboard sysid {v.sysid}")

    async def _reenter(self, v: VehicleRun) -> None:
        """The link is back but the autopilot left offboard meanwhile: switch back (stream is running)."""
        try:
            log.info("vehicle sysid %d: link back, re-entering offboard", v.sysid)
            await v.link.set_mode(v.sysid, FlightMode.OFFBOARD, self.cfg.mode_timeout_s)
        except GcsPlannerError as exc:
            log.warning("vehicle sysid %d: re-entering offboard failed: %s", v.sysid, exc)
            await self.clock.sleep(1.0)

    def _needs_end(self, v: VehicleRun) -> bool:
        """Armed (maybe climbing, maybe failed half-way) or streaming: it needs a hold / land."""
        tel = v.link.telemetry(v.sysid)
        return v.streaming or v.sm.state in AIRBORNE_STATES or (tel is not None and tel.armed)

    async def _end(self, v: VehicleRun, action: ArrivalAction) -> None:
        """Hold or land one vehicle, then stop its stream; bounded, never raises."""
        try:
            if self._needs_end(v):
                await v.link.set_mode(v.sysid, FlightMode.HOLD if action is ArrivalAction.HOLD else FlightMode.LAND,
                                      self.cfg.mode_timeout_s)
        except GcsPlannerError as exc:
            v.warnings.append(f"{action.value} failed: {exc}")
            log.warning("vehicle sysid %d: %s failed: %s", v.sysid, action.value, exc)
        finally:
            v.streaming = False
            if v.sm.can(VehicleState.DONE):
                v.sm.to(VehicleState.DONE, self.clock.now_s())

    async def _end_all(self, action: ArrivalAction) -> None:
        """Hold (or land) every vehicle that needs it, at once; bounded."""
        tasks = []
        for v in self.runs:
            if v.ending is not None and not v.ending.done():
                tasks.append(v.ending)
            elif v.sm.state is VehicleState.DONE:
                continue
            elif self._needs_end(v):  # v.ending: the supervisor leaves it alone (its HOLD is ours, not a takeover)
                v.ending = asyncio.create_task(self._end(v, action), name=f"{action.value} sysid {v.sysid}")
                tasks.append(v.ending)
            elif v.sm.can(VehicleState.DONE):
                v.sm.to(VehicleState.DONE, self.clock.now_s())
        if tasks:
            await asyncio.wait(tasks, timeout=self.cfg.mode_timeout_s + 2.0)

    async def _sender(self) -> None:
        period = 1.0 / self.cfg.rate_hz
        next_t = self.clock.now_s()
        last = next_t
        while True:
            now = self.clock.now_s()
            if self.started:
                self.max_tick_gap_s = max(self.max_tick_gap_s, now - last)
                active = [v for v in self.runs if v.sm.state in (VehicleState.FOLLOWING, VehicleState.FAILSAFE)]
                if active and not all(v.sm.state is VehicleState.FAILSAFE for v in active):
                    self.t_plan_s += now - last
            last = now
            streaming = [v for v in self.runs if v.streaming]
            if streaming:
                fleet = self._fleet_tracks(now) if self.started else TrackSet.empty()
                traffic = self._traffic(now) if self.started else TrackSet.empty()
                sends = []
                for v in streaming:
                    self._supervise(v, now, fleet, traffic)
                    if not v.streaming:
                        continue
                    sp = v.setpoint
                    if v.sm.state is not VehicleState.FOLLOWING or now - v.t_cmd_s > self.cfg.cmd_max_age_s:
                        sp = Setpoint(vel_ned_mps=(0.0, 0.0, 0.0), yaw_rad=v.setpoint.yaw_rad, clipped=False,
                                      rejected=False)
                    sends.append(self._send(v, sp, now))
                if sends:
                    await asyncio.gather(*sends)
            next_t += period
            delay = next_t - self.clock.now_s()
            if delay < -period:  # fell behind (a stall): re-anchor instead of bursting
                next_t = self.clock.now_s()
                delay = 0.0
            await self.clock.sleep(max(delay, 0.0))

    async def _send(self, v: VehicleRun, sp: Setpoint, now: float) -> None:
        safe = guard_setpoint(_ned_to_enu_t(sp.vel_ned_mps), self.limits, sp.yaw_rad)  # final guard
        try:
            await v.link.send_velocity_ned(v.sysid, safe.vel_ned_mps, safe.yaw_rad)
        except (LinkError, OSError) as exc:
            log.debug("vehicle sysid %d: setpoint not sent: %s", v.sysid, exc)
            return
        v.n_sent += 1
        v.sent_s.append(now)

    async def _planner(self) -> None:
        period = 1.0 / self.cfg.decide_hz
        assert self.controller is not None
        while True:
            t_cycle = self.clock.now_s()
            fleet = self._fleet_tracks(t_cycle)
            traffic = self._traffic(t_cycle)
            for v in self.runs:
                if v.sm.state is not VehicleState.FOLLOWING or v.pos_m is None or v.vel_mps is None:
                    continue
                obstacles = self._obstacles_for(v, fleet, traffic)
                try:  # in a worker thread: a slow decision never stalls the sender
                    out = await asyncio.get_running_loop().run_in_executor(
                        self._pool, self.controller.decide, v.index, v.pos_m.copy(), v.vel_mps.copy(), self.t_plan_s,
                        obstacles)
                    cmd = np.asarray(out.cmd_vel_mps, dtype=float)
                except (ValueError, FloatingPointError, ZeroDivisionError) as exc:
                    log.warning("vehicle sysid %d: controller failed (%s): stop", v.sysid, exc)
                    cmd = np.full(3, np.nan)
                    out = ControlOutput(cmd_vel_mps=cmd, mode="error")
                sp = guard_setpoint(cmd, self.limits, v.setpoint.yaw_rad)
                v.n_rejected += int(sp.rejected)
                v.n_clipped += int(sp.clipped)
                v.setpoint, v.t_cmd_s = sp, self.clock.now_s()
                v.control_mode, v.min_ttc_s = out.mode, out.min_ttc_s
            await self.clock.sleep(max(0.0, period - (self.clock.now_s() - t_cycle)))

    def fleet_warning(self, message: str, kind: str = "warning", **fields) -> None:
        """A warning of the fleet (no one vehicle's): on the console (log), in the report (kind
        ``warning``) and in the flight record's events."""
        if kind == "warning":
            log.warning("%s", message)
            self.warnings.append(message)
        else:
            log.info("%s", message)
        if self.recorder is not None:
            self.recorder.event(kind, self.t_plan_s if self.started else None, None, message=message, **fields)

    async def _watch_links(self) -> None:
        """Every traffic-only link must deliver ADSB_VEHICLE: warn when one is silent (linkwatch.py)."""
        if not self.traffic_only_links:
            return
        watch = TrafficLinkWatch(self.traffic_only_links, self.clock.now_s(), silent_s=self.cfg.traffic_link_silent_s,
                                 warn=lambda kind, url, msg: self.fleet_warning(msg, kind, link=url))
        while True:
            await self.clock.sleep(1.0)
            watch.poll(self.clock.now_s())

    async def _status_task(self) -> None:
        if self.status is None:
            return
        while True:
            self.status(self)
            await self.clock.sleep(self.cfg.status_period_s)

    def _report(self, *, interrupted: bool) -> FlightReport:
        stats = [(lk.url, lk.stats()) for lk in self.traffic_links]
        lw = [w for w in link_warnings(stats) if w not in self.warnings]
        if self.max_tick_gap_s > STALL_WARN_S:
            lw.append(f"the setpoint stream stopped for {self.max_tick_gap_s:.1f} s once (this process did not run: "
                      f"a machine too busy?); PX4 leaves OFFBOARD after COM_OF_LOSS_T (1 s) without setpoints")
        return FlightReport(
            vehicles=tuple(VehicleReport(
                sysid=v.sysid, state=v.sm.state, reached_goal=v.sm.visited(VehicleState.ARRIVED),
                dist_goal_m=v.dist_goal_m, min_sep_traffic_m=v.min_sep_traffic_m, min_sep_fleet_m=v.min_sep_fleet_m,
                setpoints_sent=v.n_sent, setpoints_rejected=v.n_rejected, arm_refusals=tuple(v.arm_refusals),
                failsafes=tuple(v.failsafes), max_position_age_s=v.max_position_age_s,
                warnings=tuple(v.warnings), error=v.sm.error) for v in self.runs),
            duration_s=self.t_plan_s, interrupted=interrupted, warnings=tuple(self.warnings) + tuple(lw),
            link_stats=tuple(stats), max_tick_gap_s=self.max_tick_gap_s)


def _traffic_mask(tracks: TrackSet) -> np.ndarray:
    """(K,) bool: which tracks are traffic (ADS-B) rather than fleet vehicles."""
    return np.array([k is TrackKind.TRAFFIC for k in tracks.kinds], dtype=bool)


def _controller_horizon_s(controller: Controller | None, plan: Plan) -> float:
    """The controller's look-ahead [s]: its ``horizon_s`` if it has one, else the default DWA's."""
    h = getattr(controller, "horizon_s", None)
    if isinstance(h, (int, float)) and h > 0:
        return float(h)
    return default_horizon_s(plan)


def _ned_to_enu_t(v: tuple[float, float, float]) -> tuple[float, float, float]:
    return (v[1], v[0], -v[2])


async def assign_links(links: list[Link], sysids: tuple[int, ...], timeout_s: float) -> dict[int, Link]:
    """Which link carries which vehicle: one link for all, or one link per vehicle (or a mix).

    Waits (bounded, ``timeout_s`` wall seconds: a wait on the network) until every sysid's HEARTBEAT
    was heard on some link; LinkTimeout naming the missing ones otherwise.  With a single link every sysid maps to it (its heartbeat is awaited
    later, per vehicle).
    """
    if len(links) == 1:
        return {s: links[0] for s in sysids}
    deadline = time.monotonic() + timeout_s
    while True:
        found: dict[int, Link] = {}
        for link in links:
            for s in link.vehicles():
                if s in sysids and s not in found:
                    found[s] = link
        if len(found) == len(sysids):
            return found
        if time.monotonic() >= deadline:
            missing = [s for s in sysids if s not in found]
            raise LinkTimeout(f"no HEARTBEAT from vehicle sysid(s) {missing} on "
                              f"{', '.join(lk.url for lk in links)} within {timeout_s:.1f} s")
        await asyncio.sleep(0.05)
