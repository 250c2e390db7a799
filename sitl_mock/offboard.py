"""Offboard / GUIDED setpoints of one mock vehicle: what a position target means, how it is flown.

Models PX4 OFFBOARD and ArduCopter GUIDED: :meth:`OffboardMixin._on_setpoint` turns
SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT into a :class:`Setpoint` (MAV_FRAME offsets and body
frames, POSITION_TARGET_TYPEMASK per axis, yaw or yaw rate); :meth:`OffboardMixin._setpoint_cmd`
follows it, with PX4's offboard-loss failsafe (COM_OF_LOSS_T -> COM_OBL_RC_ACT) and ArduCopter's
GUIDED_TIMEOUT stop for velocity-only targets.  ArduCopter ignores setpoints outside GUIDED; PX4
allows switching to OFFBOARD only with a setpoint fresher than :data:`FRESH_SETPOINT_S`.

:class:`OffboardMixin` is a mixin of :class:`~sitl_mock.vehicle.MockVehicle`: its methods use the
state set in ``MockVehicle.__init__`` (``pos``, ``vel``, ``yaw_rad``, ``_hold``, ``last_setpoint``,
``_sp_times``, ``_guided_stopped``, ``params``, ``limits``...) and methods of the other mixins
(``_goto``, ``_set_mode``, ``statustext``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl_mock.constants import GLOBAL_SP_FRAMES, LOCAL_SP_FRAMES
from sitl_mock.modes import ApMode, Flavour, Px4Mode

FRESH_SETPOINT_S = 0.5  # PX4: a setpoint this recent allows switching to OFFBOARD


@dataclass(frozen=True, slots=True, kw_only=True)
class Setpoint:
    """A position/velocity target as the vehicle understood it (local NED about home)."""

    t_s: float  # receive time (the fleet's clock) [s]
    msg: str  # SET_POSITION_TARGET_LOCAL_NED or SET_POSITION_TARGET_GLOBAL_INT
    frame: int  # MAV_FRAME as sent
    type_mask: int  # POSITION_TARGET_TYPEMASK as sent
    position_ned_m: tuple[float | None, float | None, float | None]  # per axis, None = ignored
    velocity_ned_mps: tuple[float | None, float | None, float | None]  # per axis, None = ignored
    yaw_rad: float | None  # absolute yaw [rad] or None
    yaw_rate_radps: float | None  # yaw rate [rad/s] or None

    @property
    def is_velocity_only(self) -> bool:
        return all(p is None for p in self.position_ned_m)


class OffboardMixin:
    """Setpoint parsing and following (PX4 OFFBOARD, ArduCopter GUIDED) for :class:`MockVehicle`."""

    def _on_setpoint(self, msg, now: float) -> None:
        self._sp_times.append(now)
        mask = int(msg.type_mask)
        frame = int(msg.coordinate_frame)
        yaw = self.yaw_rad
        c, s = math.cos(yaw), math.sin(yaw)
        if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            if frame not in LOCAL_SP_FRAMES:
                return
            pos = [msg.x, msg.y, msg.z]
            if frame in (7, 8, 9):  # offsets from the current position (body: rotated by yaw)
                if frame in (8, 9):
                    pos = [c * pos[0] - s * pos[1], s * pos[0] + c * pos[1], pos[2]]
                pos = [pos[i] + float(self.pos[i]) for i in range(3)]
            vel = [msg.vx, msg.vy, msg.vz]
            if frame in (8, 9):
                vel = [c * vel[0] - s * vel[1], s * vel[0] + c * vel[1], vel[2]]
        else:
            if frame not in GLOBAL_SP_FRAMES:
                return
            alt = float(msg.alt)
            if frame in (3, 6, 10, 11):
                alt += self.home[2]
            ned = self.ned_of(msg.lat_int / 1e7, msg.lon_int / 1e7, alt)
            pos = [float(ned[0]), float(ned[1]), float(ned[2])]
            vel = [msg.vx, msg.vy, msg.vz]
        pmask = [bool(mask & 1), bool(mask & 2), bool(mask & 4)]
        vmask = [bool(mask & 8), bool(mask & 16), bool(mask & 32)]
        sp = Setpoint(t_s=now, msg=msg.get_type(), frame=frame, type_mask=mask,
                      position_ned_m=tuple(None if pmask[i] else float(pos[i]) for i in range(3)),
                      velocity_ned_mps=tuple(None if vmask[i] else float(vel[i]) for i in range(3)),
                      yaw_rad=None if mask & 1024 else float(msg.yaw),
                      yaw_rate_radps=None if mask & 2048 else float(msg.yaw_rate))
        if self.flavour is Flavour.ARDUPILOT and self.mode is not ApMode.GUIDED:
            return  # ArduCopter ignores setpoints outside GUIDED (still counted for the rate)
        self.last_setpoint = sp
        self._guided_stopped = False

    def _setpoint_cmd(self, now: float) -> np.ndarray:
        sp = self.last_setpoint
        if self.flavour is Flavour.PX4:
            if sp is None or now - sp.t_s > self.params.get("COM_OF_LOSS_T"):
                act = int(self.params.get("COM_OBL_RC_ACT"))
                nxt = {3: Px4Mode.RTL, 4: Px4Mode.LAND}.get(act, Px4Mode.HOLD)
                self.statustext(None, 4, "Failsafe activated: offboard signal lost")
                self._set_mode(nxt, "offboard loss")
                return self._goto(self._hold, self.cruise_mps()) if not self.on_ground else np.zeros(3)
        else:
            if self.on_ground:
                return np.zeros(3)  # ArduCopter needs a takeoff command first
            if sp is None:
                return self._goto(self._hold, self.cruise_mps())
            if sp.is_velocity_only and now - sp.t_s > self.params.get("GUID_TIMEOUT"):
                if not self._guided_stopped:
                    self._guided_stopped = True
                    self._hold = self.pos + self.vel * 0.0
                return self._goto(self._hold, self.cruise_mps())
        assert sp is not None
        cmd = np.zeros(3)
        for i in range(3):
            pi, vi = sp.position_ned_m[i], sp.velocity_ned_mps[i]
            if pi is not None:
                err = pi - float(self.pos[i])
                cmd[i] = (vi or 0.0) + 0.8 * err
            elif vi is not None:
                cmd[i] = vi
            else:
                cmd[i] = 0.8 * (float(self._hold[i]) - float(self.pos[i])) if i == 2 else 0.0
        if any(p is not None for p in sp.position_ned_m[:2]):
            h = math.hypot(cmd[0], cmd[1])
            sp_h = self.limits.speed_max_mps
            if h > sp_h:
                cmd[:2] *= sp_h / h
        if sp.yaw_rad is not None:
            self._yaw_target = sp.yaw_rad
        elif sp.yaw_rate_radps is not None:
            self._yaw_target = None
            self._yaw_rate_cmd = sp.yaw_rate_radps
        if sp.position_ned_m[2] is None and sp.velocity_ned_mps[2] is None:
            pass
        else:
            self._hold[2] = self.pos[2]
        if self.on_ground and cmd[2] >= 0:
            return np.zeros(3)
        return cmd
