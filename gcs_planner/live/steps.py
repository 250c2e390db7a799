"""The bounded, retried, reasoned per-vehicle steps both live flows use (``fly``'s
:class:`~gcs_planner.live.loop.LiveLoop` and ``start``'s :class:`~gcs_planner.live.mission_run.MissionStart`).

Each step waits for what the vehicle *shows* (its heartbeat and telemetry), never only for an ACK,
and raises :class:`LinkTimeout` / :class:`FlightError` naming the vehicle and the step::

    heartbeat -> flavour check -> health (position, home; HOME_POSITION asked again every second)
    -> [the caller's check] -> [ArduPilot: GUIDED] -> arm (retried until a deadline while refused,
    with the STATUSTEXT reason) -> take-off to an altitude AMSL -> at altitude (not in TAKEOFF mode)

A vehicle that is already flying (:func:`airborne`: armed and in the air) is not armed or taken off
again: it goes straight to AIRBORNE (after a take-off it is in has ended); whether it may continue
from where it is, is the caller's check (``fly``: near its start node, see docs/live.md).  A PX4 on
the ground in another mode than HOLD is switched to HOLD before arming: measured on PX4 v1.16 SITL,
a vehicle that landed (NAV_LAND or AUTO.LAND from OFFBOARD) shows OFFBOARD again once disarmed, and
refuses to arm there ("Arming denied: Resolve system health failures first", TEMPORARILY_REJECTED).

``cfg`` is a :class:`~gcs_planner.live.config.LiveConfig` (its timeouts and ``flavour`` choice);
``v`` a :class:`~gcs_planner.live.run.VehicleRun` (link, sysid, state machine, refusals, and the
flight's ``clock``: every wait, retry and time stamp here is in its seconds).
"""

from __future__ import annotations

import logging
import math
from typing import Awaitable, Callable

from gcs_planner.errors import FlightError, LinkTimeout
from gcs_planner.link.base import Flavour, FlightMode, LandedState, VehicleTelemetry
from gcs_planner.live.config import FlavourChoice, LiveConfig
from gcs_planner.live.run import VehicleRun
from gcs_planner.live.state import VehicleState

log = logging.getLogger("gcs_planner.live.loop")  # the loop's log, as before the extraction


async def wait_for(v: VehicleRun, pred: Callable[[VehicleTelemetry], bool], timeout_s: float, what: str,
                   poll: Callable[[VehicleRun], Awaitable[object]] | None = None) -> VehicleTelemetry:
    """Poll ``v``'s telemetry every 50 ms until ``pred`` holds; ``poll(v)`` once a second meanwhile;
    LinkTimeout naming ``what`` after ``timeout_s``."""
    deadline = v.clock.now_s() + timeout_s
    next_poll = v.clock.now_s() + 1.0
    while True:
        tel = v.link.telemetry(v.sysid)
        if tel is not None and pred(tel):
            return tel
        now = v.clock.now_s()
        if now >= deadline:
            raise LinkTimeout(f"vehicle sysid {v.sysid}: {what}: not within {timeout_s:.1f} s")
        if poll is not None and now >= next_poll:
            next_poll = now + 1.0
            await poll(v)
        await v.clock.sleep(0.05)


async def poke_home(v: VehicleRun) -> None:
    """Ask for HOME_POSITION again, when the backend can (no wait)."""
    req = getattr(v.link, "request_home", None)
    if req is not None:
        await req(v.sysid)


def check_flavour(v: VehicleRun, want: FlavourChoice) -> None:
    """FlightError when the heartbeat's autopilot is unknown (with ``auto``) or not the one asked for."""
    if want is FlavourChoice.AUTO:
        if v.flavour is Flavour.UNKNOWN:
            raise FlightError(f"vehicle sysid {v.sysid}: autopilot is neither PX4 nor ArduPilot; "
                              f"say --flavour px4|ardupilot")
        return
    if v.flavour.value != want.value:
        raise FlightError(f"vehicle sysid {v.sysid}: heartbeat says {v.flavour.value}, --flavour says {want.value}")


async def arm(v: VehicleRun, cfg: LiveConfig) -> None:
    """Arm, retried every ``arm_retry_s`` while refused (refusals kept in ``v.arm_refusals``) until
    ``arm_timeout_s``; then wait for the armed bit in the heartbeat.  An arm left unanswered
    (LinkTimeout: the command or its ACK lost, a starved machine) is sent again within the same
    deadline, unless the heartbeat shows the vehicle armed meanwhile (both autopilots accept arming
    an armed vehicle)."""
    tel = v.link.telemetry(v.sysid)
    if tel is not None and tel.armed:
        return
    deadline = v.clock.now_s() + cfg.arm_timeout_s
    while True:
        try:
            await v.link.arm(v.sysid, cfg.command_timeout_s)
        except LinkTimeout as exc:  # no ACK (a busy link or machine): armed anyway, or try again
            t = v.link.telemetry(v.sysid)
            if t is not None and t.armed:
                return
            if v.clock.now_s() + cfg.arm_retry_s >= deadline:
                raise
            log.info("vehicle sysid %d: %s; retrying", v.sysid, exc)
            continue
        except FlightError as exc:  # refused: retry while the EKF settles
            v.arm_refusals.append(str(exc))
            if v.clock.now_s() + cfg.arm_retry_s >= deadline:
                raise FlightError(f"vehicle sysid {v.sysid}: arming refused for {cfg.arm_timeout_s:.0f} s; "
                                  f"last: {exc}") from None
            log.info("vehicle sysid %d: %s; retrying", v.sysid, exc)
            await v.clock.sleep(cfg.arm_retry_s)
            continue
        await wait_for(v, lambda t: t.armed, cfg.mode_timeout_s, "armed state in the heartbeat")
        return


async def set_mode(v: VehicleRun, mode: FlightMode, cfg: LiveConfig) -> None:
    """Mode change, retried while temporarily rejected, within ``mode_timeout_s`` x 2."""
    deadline = v.clock.now_s() + 2 * cfg.mode_timeout_s
    while True:
        try:
            await v.link.set_mode(v.sysid, mode, cfg.mode_timeout_s)
            return
        except FlightError:
            if v.clock.now_s() + 0.3 >= deadline:
                raise
            await v.clock.sleep(0.3)


AIRBORNE_REL_ALT_M = 1.0  # without a landed state: armed and higher than this above home is flying [m]


def airborne(tel: VehicleTelemetry) -> bool:
    """Flying: armed and in the air (landed state in air, taking off or landing; without a landed
    state, more than :data:`AIRBORNE_REL_ALT_M` above home)."""
    if not tel.armed:
        return False
    if tel.landed in (LandedState.IN_AIR, LandedState.TAKING_OFF, LandedState.LANDING):
        return True
    if tel.landed is LandedState.ON_GROUND:
        return False
    return math.isfinite(tel.rel_alt_m) and tel.rel_alt_m > AIRBORNE_REL_ALT_M


def describe_state(tel: VehicleTelemetry) -> str:
    """The state of a vehicle in words: "armed, in air, 19.8 m above home, mode hold"."""
    alt = f"{tel.rel_alt_m:.1f} m above home" if math.isfinite(tel.rel_alt_m) else "altitude unknown"
    landed = tel.landed.value.replace("_", " ")
    return f"{'armed' if tel.armed else 'disarmed'}, {landed}, {alt}, mode {tel.mode.value}"


def takeoff_alt_rel(z_amsl_m: float, z_plan_m: float, tel: VehicleTelemetry | None) -> float:
    """Take-off altitude above the vehicle's home [m] for a target ``z_amsl_m`` AMSL (``z_plan_m``,
    the plan's z, when the home altitude is unknown); at least 1 m."""
    home = tel.home_alt_amsl_m if tel is not None and math.isfinite(tel.home_alt_amsl_m) else math.nan
    if not math.isfinite(home) and tel is not None and math.isfinite(tel.alt_amsl_m) and math.isfinite(tel.rel_alt_m):
        home = tel.alt_amsl_m - tel.rel_alt_m
    alt = z_amsl_m - home if math.isfinite(home) else z_plan_m
    return max(alt, 1.0)


def alt_tol(alt_rel: float) -> float:
    """Altitude tolerance [m] of "at take-off altitude": 10 %, at least 0.5 m."""
    return max(0.5, 0.1 * alt_rel)


async def take_off(v: VehicleRun, cfg: LiveConfig, z_amsl_m: float, z_plan_m: float, *,
                   after_health: Callable[[VehicleRun], Awaitable[None]] | None = None) -> float:
    """Heartbeat -> health -> ``after_health(v)`` -> [ArduPilot GUIDED] -> arm -> take-off to
    ``z_amsl_m`` -> at altitude; moves ``v.sm`` CONNECTED .. AIRBORNE.  Returns the take-off
    altitude above home [m].  PX4 ends in HOLD (AUTO.LOITER) after its TAKEOFF mode; ArduCopter
    holds in GUIDED.  A vehicle already at the altitude is not sent a take-off."""
    link, s = v.link, v.sysid
    v.flavour = await link.wait_heartbeat(s, cfg.heartbeat_timeout_s)
    check_flavour(v, cfg.flavour)
    v.sm.to(VehicleState.CONNECTED, v.clock.now_s())
    await wait_for(v, lambda t: t.position_ok and t.home_ok, cfg.health_timeout_s,
                   "health (position estimate and home)", poll=poke_home)
    if after_health is not None:
        await after_health(v)
    v.sm.to(VehicleState.HEALTHY, v.clock.now_s())
    tel = link.telemetry(s)
    if tel is not None and airborne(tel):  # already flying: no arming, no take-off
        v.airborne_at_start = describe_state(tel)
        log.info("vehicle sysid %d: already flying (%s): continuing from the air", s, v.airborne_at_start)
        v.sm.to(VehicleState.ARMED, v.clock.now_s())
        await wait_for(v, lambda t: t.mode is not FlightMode.TAKEOFF, cfg.takeoff_timeout_s,
                       "the take-off it is in to end")
        v.sm.to(VehicleState.AIRBORNE, v.clock.now_s())
        return takeoff_alt_rel(z_amsl_m, z_plan_m, link.telemetry(s))
    if v.flavour is Flavour.ARDUPILOT:  # ArduCopter takes off in GUIDED only
        await set_mode(v, FlightMode.OFFBOARD, cfg)
    elif v.flavour is Flavour.PX4 and tel is not None and not tel.armed and tel.mode not in (FlightMode.HOLD,
                                                                                            FlightMode.UNKNOWN):
        log.info("vehicle sysid %d: on the ground in %s: HOLD before arming (PX4 refuses to arm in offboard "
                 "without setpoints)", s, tel.mode.value)
        await set_mode(v, FlightMode.HOLD, cfg)
    await arm(v, cfg)
    v.sm.to(VehicleState.ARMED, v.clock.now_s())
    tel = link.telemetry(s)
    alt_rel = takeoff_alt_rel(z_amsl_m, z_plan_m, tel)
    if tel is None or tel.rel_alt_m < alt_rel - alt_tol(alt_rel):
        await link.takeoff(s, alt_rel, cfg.command_timeout_s)
    await wait_for(v, lambda t: t.rel_alt_m >= alt_rel - alt_tol(alt_rel) and t.mode is not FlightMode.TAKEOFF,
                   cfg.takeoff_timeout_s, f"reaching take-off altitude {alt_rel:.1f} m")
    v.sm.to(VehicleState.AIRBORNE, v.clock.now_s())
    return alt_rel
