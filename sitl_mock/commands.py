"""Commands, arming and mode changes of one mock vehicle, with PX4's and ArduCopter's rules.

Models how the autopilots answer COMMAND_LONG / COMMAND_INT with COMMAND_ACK (MAV_RESULT) and
what a mode change sends (an ArduCopter switched to AUTO in flight first sends MISSION_ITEM_REACHED
seq 65535, no such item: mavlink-live.md, "What a real ArduCopter does"):
COMPONENT_ARM_DISARM (arming delay until the EKF is ready, refused arming, PX4 force magic,
no disarm in the air), DO_SET_MODE / SET_MODE (OFFBOARD needs a fresh setpoint, AUTO / MISSION
needs a mission), NAV_TAKEOFF (PX4 TAKEOFF mode with an AMSL param7; ArduCopter only in GUIDED on
the ground), NAV_LAND, NAV_RETURN_TO_LAUNCH, MISSION_START, DO_SET_MISSION_CURRENT,
DO_CHANGE_SPEED, DO_REPOSITION, DO_SET_HOME and the message-request / message-interval commands.

:class:`CommandsMixin` is a mixin of :class:`~sitl_mock.vehicle.MockVehicle`: its methods use the
state set in ``MockVehicle.__init__`` (``flavour``, ``mode``, ``armed``, ``on_ground``, ``pos``,
``_hold``, ``_takeoff_alt``, mission and setpoint state, ``params``, ``telemetry``, ``mav``...) and
methods of the vehicle and the other mixins (``statustext``, ``reply``, ``send_heartbeat_now``,
``set_mission_current``, ``_restart_mission``).
"""

from __future__ import annotations

import logging
import math

from sitl_mock import telemetry as tm
from sitl_mock.constants import (ACCEPTED, DENIED, FAILED, FORCE_MAGIC, GLOBAL_SP_FRAMES,
                                 TEMP_REJECTED, UNSUPPORTED)
from sitl_mock.modes import LAND_MODES, MISSION_MODES, ApMode, Flavour, Px4Mode
from sitl_mock.offboard import FRESH_SETPOINT_S, Setpoint

log = logging.getLogger("sitl_mock.vehicle")  # the vehicle's log, as before the split


class CommandsMixin:
    """COMMAND_LONG / COMMAND_INT, arming and mode changes for :class:`MockVehicle`."""

    # ------------------------------------------------------------------ modes / arming
    def _set_mode(self, mode: Px4Mode | ApMode, reason: str = "") -> None:
        if mode == self.mode:
            return
        now = self.fleet.clock.now_s()
        leaving = self.mode
        if mode in LAND_MODES and leaving not in LAND_MODES:
            self._mode_before_land = leaving
        self.mode = mode
        self.mode_history.append((now, mode))
        self._hold = self.pos.copy()
        self._takeoff_alt = None if mode is not Px4Mode.TAKEOFF else self._takeoff_alt
        self._rtl_phase = 0
        self._yaw_target = None
        self._guided_stopped = False
        if mode in MISSION_MODES and leaving not in MISSION_MODES:
            self._hold_until = None
            self._item_reached_sent = -1
            if self._mission_done:
                self._restart_mission()
            if self.flavour is Flavour.ARDUPILOT:
                self._mission_started = not self.on_ground
                if self.mission_seq == 0:
                    self.mission_seq = 1
                if not self.on_ground:  # ArduCopter switched to AUTO in flight: a reached seq 65535 first
                    self.emit(self.mav.mission_item_reached_encode(65535))
        log.debug("sysid %d: mode %s -> %s %s", self.sysid, leaving.name, mode.name, reason)
        self.send_heartbeat_now()

    def request_mode(self, mode: Px4Mode | ApMode, link=None) -> int:
        """Apply a mode-change request with the flavour's rules; returns a MAV_RESULT."""
        now = self.fleet.clock.now_s()
        # measured on the rigs (conformance probe modes.ground): on the ground, disarmed, both take
        # every mode our links set, PX4 OFFBOARD without a setpoint and AUTO / MISSION without a
        # mission included; the checks below are the armed ones (arming refuses those modes instead)
        grounded = not self.armed and self.on_ground
        if mode is Px4Mode.OFFBOARD and not grounded:
            sp = self.last_setpoint
            if sp is None or now - sp.t_s > FRESH_SETPOINT_S:
                self.statustext(link, 6, "Switching to Offboard is currently not available")
                return TEMP_REJECTED
        if mode in MISSION_MODES and not grounded:
            if not self._has_mission():
                if self.flavour is Flavour.PX4:
                    self.statustext(link, 6, "Switching to Mission is currently not available")
                    return TEMP_REJECTED
                self.statustext(link, 6, "Mode change to AUTO failed: no mission")
                return FAILED
        if mode is Px4Mode.TAKEOFF:
            if not self.armed and self.on_ground:
                self._takeoff_alt = None
            else:
                self._takeoff_alt = max(-self.pos[2], self.params.get("MIS_TAKEOFF_ALT"))
                self._takeoff_from_ground = self.on_ground
        self._set_mode(mode, "requested")
        return ACCEPTED

    def _has_mission(self) -> bool:
        """Whether the vehicle holds a mission item to fly (ArduPilot's item 0 is home)."""
        return any(not (self.flavour is Flavour.ARDUPILOT and it.seq == 0) for it in self.missions.held[0])

    def _mode_refuses_arming(self, link) -> int | None:
        """The MAV_RESULT (and STATUSTEXT) of arming in a mode that does not arm, else None
        (measured: conformance probe arming.refusals; ArduCopter AUTO with a mission from its source)."""
        if self.flavour is Flavour.ARDUPILOT:
            if self.mode is ApMode.AUTO:
                if not self._has_mission():
                    self.statustext(link, 2, "PreArm: Mode requires mission")
                    self.statustext(link, 2, "Arm: Mode requires mission")
                else:
                    self.statustext(link, 2, "Arm: Mode not armable")
                return FAILED
            if self.mode is ApMode.LAND:
                self.statustext(link, 2, "Arm: LAND mode not armable")
                return FAILED
            return None
        sp = self.last_setpoint
        no_setpoint = sp is None or self.fleet.clock.now_s() - sp.t_s > FRESH_SETPOINT_S
        if (self.mode is Px4Mode.LAND or (self.mode is Px4Mode.MISSION and not self._has_mission())
                or (self.mode is Px4Mode.OFFBOARD and no_setpoint)):
            self.statustext(link, 2, "Arming denied: Resolve system health failures first")
            return TEMP_REJECTED
        return None

    def _arm(self, arm: bool, force: bool, link) -> int:
        now = self.fleet.clock.now_s()
        if arm:
            if self.armed:
                return ACCEPTED
            if self.faults.refuse_arm:
                if self.flavour is Flavour.PX4:
                    self.statustext(link, 2, "Arming denied: preflight checks failed")
                    return TEMP_REJECTED
                self.statustext(link, 2, "PreArm: refused (fault injected)")
                return FAILED
            if not force and now - self.boot_s < self.arm_delay_s:
                if self.flavour is Flavour.ARDUPILOT:
                    self.statustext(link, 2, "Arm: Need Position Estimate")
                    return FAILED
                self.statustext(link, 2, "Arming denied: Preflight Fail: ekf2 not ready")
                return TEMP_REJECTED
            refused = None if force else self._mode_refuses_arming(link)
            if refused is not None:
                return refused
            self.armed = True
            self.statustext(link, 6, "Arming motors" if self.flavour is Flavour.ARDUPILOT else "Armed by external command")
            self._has_flown = False
            self._ground_since = None
            self.arm_history.append((now, True))
            self.send_heartbeat_now()
            return ACCEPTED
        if not self.armed:
            return ACCEPTED
        if not self.on_ground and not force:
            self.statustext(link, 4, "Disarming denied: not landed")
            return DENIED if self.flavour is Flavour.PX4 else FAILED
        self._disarm()
        return ACCEPTED

    def _disarm(self) -> None:
        self.armed = False
        self._takeoff_alt = None
        self._has_flown = False
        self.arm_history.append((self.fleet.clock.now_s(), False))
        if self.flavour is Flavour.PX4 and self.mode is Px4Mode.LAND and self._mode_before_land is Px4Mode.OFFBOARD:
            # measured on PX4 v1.16 SITL: landed (NAV_LAND or AUTO.LAND from OFFBOARD) and disarmed, the
            # heartbeat shows OFFBOARD again (only landings begun in OFFBOARD were measured)
            self._set_mode(Px4Mode.OFFBOARD, "disarmed after landing: back to the mode before LAND")
        elif self.flavour is Flavour.PX4 and self.mode in (Px4Mode.TAKEOFF, Px4Mode.LAND, Px4Mode.RTL):
            self._set_mode(Px4Mode.HOLD, "disarmed")
        self.send_heartbeat_now()

    # ------------------------------------------------------------------ commands
    def _decode_custom_mode(self, custom_mode: int) -> Px4Mode | ApMode | None:
        if self.flavour is Flavour.PX4:
            return Px4Mode.from_custom_mode(int(custom_mode))
        try:
            return ApMode(int(custom_mode))
        except ValueError:
            return None

    def _on_command(self, msg, link, peer, *, is_int: bool) -> None:
        cmd = int(msg.command)
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        if is_int:
            frame = int(msg.frame)
            lat = msg.x / 1e7 if frame in GLOBAL_SP_FRAMES else float(msg.x)
            lon = msg.y / 1e7 if frame in GLOBAL_SP_FRAMES else float(msg.y)
            p += [lat, lon, float(msg.z)]
        else:
            frame = 0
            p += [msg.param5, msg.param6, msg.param7]
        result, after = self._command(cmd, p, frame, is_int, link)
        self.reply(link, self.mav.command_ack_encode(cmd, result, 0, 0, peer[0], peer[1]))
        if after is not None:
            self.reply(link, after)

    def _command(self, cmd: int, p: list[float], frame: int, is_int: bool, link):
        """Execute a command; returns (MAV_RESULT, message to send after the ACK or None)."""
        if cmd == 400:  # COMPONENT_ARM_DISARM
            return self._arm(_f(p[0]) >= 0.5, _i(p[1]) == FORCE_MAGIC, link), None
        if cmd == 176:  # DO_SET_MODE
            if self.flavour is Flavour.PX4:
                mode = Px4Mode.from_main_sub(_i(p[1]), _i(p[2]))
            else:
                mode = self._decode_custom_mode(_i(p[1]))
            if mode is None:
                return DENIED, None
            return self.request_mode(mode, link), None
        if cmd == 22:  # NAV_TAKEOFF
            return self._takeoff_cmd(p[6], frame if is_int else None, link), None
        if cmd == 21:  # NAV_LAND
            return self.request_mode(Px4Mode.LAND if self.flavour is Flavour.PX4 else ApMode.LAND,
                                     link), None
        if cmd == 20:  # NAV_RETURN_TO_LAUNCH
            return self.request_mode(Px4Mode.RTL if self.flavour is Flavour.PX4 else ApMode.RTL,
                                     link), None
        if cmd == 300:  # MISSION_START
            if self.flavour is Flavour.PX4 and not self.armed:
                return DENIED, None  # measured (commands.acks)
            first = _i(p[0])
            res = self.request_mode(Px4Mode.MISSION if self.flavour is Flavour.PX4 else ApMode.AUTO,
                                    link)
            if res == ACCEPTED:
                if first > 0:
                    self.set_mission_current(first)
                self._mission_started = True
            return res, None
        if cmd == 224:  # DO_SET_MISSION_CURRENT
            return (ACCEPTED if self.set_mission_current(_i(p[0])) else DENIED), None
        if cmd == 178:  # DO_CHANGE_SPEED
            if self.flavour is Flavour.ARDUPILOT and not self.armed:
                return FAILED, None  # measured (commands.acks): ArduCopter takes it in flight only
            if _f(p[1]) > 0:
                self._cruise_mps = float(p[1])
            return ACCEPTED, None
        if cmd == 192:  # DO_REPOSITION
            return self._reposition(p, frame if is_int else 0, link), None
        if cmd == 179:  # DO_SET_HOME: accepted, home stays the EKF origin in the mock
            return ACCEPTED, None
        if cmd == 512:  # REQUEST_MESSAGE
            m = self.telemetry.build(_i(p[0])) if _i(p[0]) != 0 else self.heartbeat()
            return (ACCEPTED, m) if m is not None else (UNSUPPORTED, None)
        if cmd == 520:  # REQUEST_AUTOPILOT_CAPABILITIES
            return ACCEPTED, self.telemetry.autopilot_version()
        if cmd == 511:  # SET_MESSAGE_INTERVAL: on the link it came in on (PX4 per MAVLink instance,
            mid, us = _i(p[0]), _f(p[1])  # ArduPilot per serial port)
            if mid not in self.telemetry.builders or mid == tm.AUTOPILOT_VERSION:
                # measured (conformance streams.asked): ArduCopter DENIES what it cannot stream
                return (DENIED if self.flavour is Flavour.ARDUPILOT else UNSUPPORTED), None
            if self.flavour is Flavour.PX4 and mid == tm.MISSION_CURRENT:
                return FAILED, None  # measured: PX4 v1.16 keeps MISSION_CURRENT at its own 1 Hz
            if us < 0:
                self.telemetry.set_interval(mid, None, link)
            elif us == 0:
                self.telemetry.set_interval(mid, self.telemetry.default_interval(mid, link), link)
            else:
                self.telemetry.set_interval(mid, us / 1e6, link)
            return ACCEPTED, None
        if cmd == 510:  # GET_MESSAGE_INTERVAL
            mid = _i(p[0])
            iv = (self.telemetry.intervals_on(link) if link is not None else self.telemetry.intervals).get(mid)
            us = int(iv * 1e6) if iv else (0 if mid in self.telemetry.builders else -1)
            return ACCEPTED, self.mav.message_interval_encode(mid, us)
        return UNSUPPORTED, None

    def _takeoff_cmd(self, alt7: float, frame: int | None, link) -> int:
        if not self.armed and self.flavour is Flavour.PX4 and self.on_ground:
            self._set_mode(Px4Mode.TAKEOFF, "takeoff command, disarmed")  # measured: ACCEPTED, stays on
            self._takeoff_alt = None  # the ground in TAKEOFF (commands.acks)
            return ACCEPTED
        if not self.armed:
            self.statustext(link, 4, "Takeoff denied: disarmed" if self.flavour is Flavour.PX4
                            else "Takeoff: not armed")
            return DENIED if self.flavour is Flavour.PX4 else FAILED
        if self.flavour is Flavour.ARDUPILOT:
            if self.mode is not ApMode.GUIDED:
                self.statustext(link, 4, "Takeoff: mode not GUIDED")
                return FAILED
            if not self.on_ground:
                return FAILED  # ArduCopter refuses a takeoff while flying
            alt = float(alt7) if math.isfinite(alt7) else 0.0
            if alt <= 0:
                alt = max(1.0, self.params.get("PILOT_TKOFF_ALT") / 100.0)
            self._takeoff_alt = alt
            self._takeoff_from_ground = True
            self._hold = self.pos.copy()
            return ACCEPTED
        # PX4: param7 is AMSL; missing (NaN) or below home: MIS_TAKEOFF_ALT above home
        if frame == 3 or frame == 6:
            rel = float(alt7) if math.isfinite(alt7) else float("nan")
        else:
            rel = float(alt7) - self.home[2] if math.isfinite(alt7) else float("nan")
        if not (math.isfinite(rel) and rel > 0.5):
            rel = self.params.get("MIS_TAKEOFF_ALT")
        self._set_mode(Px4Mode.TAKEOFF, "takeoff command")
        self._takeoff_from_ground = self.on_ground
        self._takeoff_alt = rel
        self._hold = self.pos.copy()
        return ACCEPTED

    def _reposition(self, p: list[float], frame: int, link) -> int:
        if not self.armed or self.on_ground:
            return DENIED
        lat, lon, alt = p[4], p[5], p[6]
        cur = self.geodetic_now()
        lat = lat if math.isfinite(lat) and lat != 0 else cur[0]
        lon = lon if math.isfinite(lon) and lon != 0 else cur[1]
        if not math.isfinite(alt):
            alt = cur[2]
        elif frame in (3, 6):
            alt = alt + self.home[2]
        target = self.ned_of(lat, lon, alt)
        if self.flavour is Flavour.PX4:
            self._set_mode(Px4Mode.HOLD, "reposition")
        elif self.mode is not ApMode.GUIDED:
            return FAILED
        self._hold = target
        if self.flavour is Flavour.ARDUPILOT:  # GUIDED goes there through a position target
            self.last_setpoint = Setpoint(t_s=self.fleet.clock.now_s(), msg="DO_REPOSITION", frame=frame,
                                          type_mask=0xDF8, position_ned_m=tuple(target.tolist()),
                                          velocity_ned_mps=(None, None, None), yaw_rad=None,
                                          yaw_rate_radps=None)
        return ACCEPTED


def _f(x: float, default: float = 0.0) -> float:
    """A command param as float; NaN (unused) -> ``default``."""
    x = float(x)
    return x if math.isfinite(x) else default


def _i(x: float, default: int = 0) -> int:
    """A command param as int; NaN (unused) -> ``default``."""
    x = float(x)
    return int(round(x)) if math.isfinite(x) else default
