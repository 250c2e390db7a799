"""Flight model of one mock vehicle: guidance toward targets and the state after each physics step.

Models a multirotor's position controller well enough for a ground station: a velocity command
with a braking profile toward a target (:meth:`FlightMixin._goto`), LAND (slow below 10 m) and
RTL (climb to RTL_RETURN_ALT / RTL_ALT, return, land), and after each physics step (batched over
the fleet by :class:`~sitl_mock.fleet.MockFleet`): ground contact, yaw slew, roll / pitch from the
acceleration, auto-disarm after landing (COM_DISARM_LAND / DISARM_DELAY) and the fence check.

:class:`FlightMixin` is a mixin of :class:`~sitl_mock.vehicle.MockVehicle`: its methods use the
state set in ``MockVehicle.__init__`` (``pos``, ``vel``, ``yaw_rad``, ``on_ground``, ``_hold``,
``_rtl_phase``, ``_rtl_alt``, ``_yaw_target``, ``limits``, ``fleet``...) and methods of the vehicle
and the other mixins (``cruise_mps``, ``_p``, ``_disarm``, ``_check_fence``).
"""

from __future__ import annotations

import math

import numpy as np

from sitl_mock.modes import SETPOINT_MODES

YAW_RATE_MAX = 1.5  # [rad/s] yaw slew limit


class FlightMixin:
    """Guidance (goto, land, RTL) and the post-step state update for :class:`MockVehicle`."""

    # ------------------------------------------------------------------ flight logic
    def _goto(self, target: np.ndarray, speed_h: float, speed_up: float | None = None,
              speed_dn: float | None = None) -> np.ndarray:
        """Velocity command [m/s] NED flying to ``target`` with a braking profile."""
        lim = self.limits
        d = target - self.pos
        dh = math.hypot(d[0], d[1])
        a = 0.5 * lim.accel_max_mps2
        vmag = min(speed_h, math.sqrt(2 * a * dh), 0.8 * dh)
        cmd = np.zeros(3)
        if dh > 1e-6:
            cmd[0], cmd[1] = d[0] / dh * vmag, d[1] / dh * vmag
        up = self.speed_up_mps() if speed_up is None else speed_up
        dn = self.speed_dn_mps() if speed_dn is None else speed_dn
        az = 0.5 * lim.accel_z_max_mps2
        vz = math.copysign(min(math.sqrt(2 * az * abs(d[2])), 0.8 * abs(d[2])), d[2])
        cmd[2] = min(max(vz, -up), dn)
        if vmag > 1.0:
            self._yaw_target = math.atan2(d[1], d[0])
        return cmd

    def _land_cmd(self) -> np.ndarray:
        if self.on_ground:
            return np.zeros(3)
        tgt = np.array([self._hold[0], self._hold[1], 0.0])
        cmd = self._goto(tgt, self.cruise_mps())
        cmd[2] = self.land_speed_mps() if -self.pos[2] < 10.0 else max(self.speed_dn_mps(),
                                                                       self.land_speed_mps())
        return cmd

    def _rtl_cmd(self) -> np.ndarray:
        rtl_alt = self._p("RTL_RETURN_ALT", "RTL_ALT", 0.01)
        if self._rtl_phase == 0:
            self._rtl_alt = max(rtl_alt, -self.pos[2])
            self._rtl_phase = 1 if not self.on_ground else 3
        if self._rtl_phase == 1:  # climb
            tgt = np.array([self.pos[0], self.pos[1], -self._rtl_alt])
            if abs(self.pos[2] - tgt[2]) < 0.3:
                self._rtl_phase = 2
            return self._goto(np.array([self._hold[0], self._hold[1], -self._rtl_alt]),
                              self.cruise_mps())
        if self._rtl_phase == 2:  # return
            tgt = np.array([0.0, 0.0, -self._rtl_alt])
            if math.hypot(self.pos[0], self.pos[1]) < 0.5:
                self._rtl_phase = 3
                self._hold = np.array([0.0, 0.0, self.pos[2]])
            return self._goto(tgt, self.cruise_mps())
        self._hold[:2] = 0.0
        return self._land_cmd()

    def post_step(self, new_pos: np.ndarray, new_vel: np.ndarray, dt_s: float, now: float) -> None:
        """Take the stepped state (ground contact, yaw, attitude, landing, fence, failsafes)."""
        if new_pos[2] >= 0.0:  # at or below ground
            new_pos[2] = 0.0
            if new_vel[2] >= 0.0:
                new_vel[:] = 0.0
                new_pos[:2] = self.pos[:2]
        acc = (new_vel - self.vel) / max(dt_s, 1e-6)
        self.pos, self.vel = new_pos, new_vel
        self._geo = None
        alt = -new_pos[2]
        was_ground = self.on_ground
        self.on_ground = alt < 0.05 and new_vel[2] >= -0.05
        if not self.on_ground:
            self._has_flown = True
        if self.on_ground and not was_ground:
            self._hold = self.pos.copy()
        # yaw
        yr = 0.0
        if self._yaw_target is not None:
            err = (self._yaw_target - self.yaw_rad + math.pi) % (2 * math.pi) - math.pi
            yr = max(-YAW_RATE_MAX, min(YAW_RATE_MAX, err / max(dt_s, 1e-6), 2.0 * err))
        elif self._yaw_rate_cmd is not None and self.mode in SETPOINT_MODES:
            yr = max(-YAW_RATE_MAX, min(YAW_RATE_MAX, self._yaw_rate_cmd))
        if self.on_ground:
            yr = 0.0
        self.yaw_rate_radps = yr
        self.yaw_rad = (self.yaw_rad + yr * dt_s) % (2 * math.pi)
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        a_fwd, a_right = c * acc[0] + s * acc[1], -s * acc[0] + c * acc[1]
        self.pitch_rad = -math.atan2(a_fwd, 9.81)
        self.roll_rad = math.atan2(a_right, 9.81)
        # auto-disarm after landing
        if self.armed and self.on_ground and self._has_flown:  # (simulated time)
            t_sim = self.fleet.sim_time
            if self._ground_since is None:
                self._ground_since = t_sim
            elif t_sim - self._ground_since >= self._p("COM_DISARM_LAND", "DISARM_DELAY", 0.2):
                self._disarm()
        else:
            self._ground_since = None
        if self.armed and self._fence:
            self._check_fence(now)
