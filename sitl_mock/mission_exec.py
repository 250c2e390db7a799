"""Mission execution of one mock vehicle in PX4 MISSION / ArduCopter AUTO.

Models how the autopilots fly the held mission (the transfer protocol itself is
:mod:`sitl_mock.mission_server`): NAV_WAYPOINT with acceptance radius and hold time, LOITER_*,
NAV_TAKEOFF, NAV_LAND, NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED and DO_JUMP (repeat counts, -1
forever); MISSION_ITEM_REACHED and MISSION_CURRENT as items complete (``reached`` / ``reached_at``
keep what was sent, with the fleet clock's time: the ground truth tests measure a mission's timing by); PX4 "Mission finished,
loitering"; ArduCopter's item 0 = home and AUTO on the ground waiting for MISSION_START; the
MISSION_CURRENT.mission_state value; restarting a finished mission on re-entering the mode.

:class:`MissionExecMixin` is a mixin of :class:`~sitl_mock.vehicle.MockVehicle`: its methods use
the state set in ``MockVehicle.__init__`` (``missions``, ``mission_seq``, ``_mission_done``,
``_mission_started``, ``_item_reached_sent``, ``_hold_until``, ``_jumps``, ``_cruise_mps``,
``_mission_ned``, ``reached``, ``pos``, ``_hold``, ``home``, ``fleet``...) and methods of the
vehicle and the other mixins (``emit``, ``statustext``, ``_goto``, ``_land_cmd``, ``_rtl_cmd``,
``_rebuild_fence``).
"""

from __future__ import annotations

import math

import numpy as np

from mission_io.items import MissionItem
from sitl_mock.modes import MISSION_MODES, Flavour


_NAV_CMDS = frozenset({16, 17, 18, 19, 20, 21, 22, 31, 82, 84, 85})  # items flown (the rest run at once)


class MissionExecMixin:
    """Flying the held mission (MISSION / AUTO) for :class:`MockVehicle`."""

    # ------------------------------------------------------------------ mission hooks
    def _restart_mission(self) -> None:
        self.mission_seq = 1 if self.flavour is Flavour.ARDUPILOT else 0
        self._mission_done = False
        self._jumps.clear()
        self._cruise_mps = None
        self._item_reached_sent = -1

    def on_mission_changed(self, mission_type: int) -> None:
        if mission_type == 0:
            self._mission_ned.clear()
            self._restart_mission()
            items = self.missions.held[0]
            for it in items:
                if it.current and not (self.flavour is Flavour.ARDUPILOT and it.seq == 0):
                    self.mission_seq = it.seq
                    break
            self.emit(self.telemetry.mission_current())
        elif mission_type == 1:
            self._rebuild_fence()

    def set_mission_current(self, seq: int) -> bool:
        n = len(self.missions.held[0])
        if not 0 <= seq < max(n, 1):
            return False
        self.mission_seq = seq
        self._mission_done = False
        self._hold_until = None
        self._item_reached_sent = -1
        self.emit(self.telemetry.mission_current())
        return True

    def mission_total(self) -> int:
        return len(self.missions.held[0])

    def mission_state(self) -> int:
        n = len(self.missions.held[0]) - (1 if self.flavour is Flavour.ARDUPILOT else 0)
        if n <= 0:
            return 1  # NO_MISSION
        if self._mission_done:
            return 5  # COMPLETE
        if self.mode in MISSION_MODES:
            return 3  # ACTIVE
        return 2 if self.mission_seq <= (1 if self.flavour is Flavour.ARDUPILOT else 0) else 4

    # ------------------------------------------------------------------ mission execution
    def _item_ned(self, it: MissionItem) -> np.ndarray:
        got = self._mission_ned.get(it.seq)
        if got is not None:
            return got
        cur = self.geodetic_now()
        lat = it.lat_deg if it.x != 0 or it.y != 0 else cur[0]
        lon = it.lon_deg if it.x != 0 or it.y != 0 else cur[1]
        if it.frame in (3, 6, 10, 11):
            alt = it.z + self.home[2]
        elif it.frame in (0, 5):
            alt = it.z
        else:
            alt = cur[2]
        ned = self.ned_of(lat, lon, alt)
        if it.x != 0 or it.y != 0:
            self._mission_ned[it.seq] = ned
        return ned

    def _reached(self, seq: int) -> None:
        items = self.missions.held[0]
        if (self.flavour is Flavour.PX4 and 0 <= seq < len(items) and items[seq].command == 16
                and not (math.isfinite(items[seq].param1) and items[seq].param1 > 0)):
            # measured on PX4 v1.16 SITL (start on the rig): a waypoint followed by DO_ items is
            # reported reached with the seq of the last of those (they run at once after it)
            while seq + 1 < len(items) and items[seq + 1].command not in _NAV_CMDS:
                seq += 1
        if self._item_reached_sent != seq:
            self._item_reached_sent = seq
            self.reached.append(seq)
            self.reached_at.append((seq, self.fleet.clock.now_s()))
            self.emit(self.mav.mission_item_reached_encode(seq))

    def _advance(self, to: int | None = None) -> None:
        nxt = self.mission_seq + 1 if to is None else to
        n = len(self.missions.held[0])
        if nxt >= n:  # past the last item: done, MISSION_CURRENT stays at the last item
            nxt = max(0, n - 1)
            self._mission_done = True
            if self.flavour is Flavour.PX4:
                self.statustext(None, 6, "Mission finished, loitering")
        self.mission_seq = nxt
        self._hold_until = None
        self._hold = self.pos.copy()
        self.emit(self.telemetry.mission_current())

    def _mission_cmd(self, now: float, dt_s: float) -> np.ndarray:
        items = self.missions.held[0]
        ap = self.flavour is Flavour.ARDUPILOT
        if ap and self.on_ground and not self._mission_started:
            return np.zeros(3)  # ArduCopter: AUTO on the ground waits for MISSION_START
        if ap and self.mission_seq == 0:
            self.mission_seq = 1
        for _ in range(16):  # DO_ items run at once
            if self._mission_done or self.mission_seq >= len(items):
                return np.zeros(3) if self.on_ground else self._goto(self._hold, self.cruise_mps())
            it = items[self.mission_seq]
            c = it.command
            if c == 178:  # DO_CHANGE_SPEED
                if it.param2 > 0:
                    self._cruise_mps = float(it.param2)
                self._advance()
                continue
            if c == 177:  # DO_JUMP: param1 target seq, param2 repeat count (-1 forever)
                n = self._jumps.get(it.seq, 0)
                if it.param2 < 0 or n < int(it.param2):
                    self._jumps[it.seq] = n + 1
                    self._advance(int(it.param1))
                else:
                    self._advance()
                continue
            if c not in (16, 17, 18, 19, 20, 21, 22):
                self._advance()
                continue
            break
        if self._mission_done:
            return np.zeros(3) if self.on_ground else self._goto(self._hold, self.cruise_mps())
        it = items[self.mission_seq]
        c = it.command
        if c == 22:  # TAKEOFF
            alt = it.z if it.frame in (3, 6) else it.z - self.home[2]
            tgt = np.array([self._hold[0], self._hold[1], -max(alt, 1.0)])
            if abs(self.pos[2] - tgt[2]) < 0.3:
                self._reached(it.seq)
                self._advance()
            return self._goto(tgt, self.cruise_mps())
        if c == 20:  # RTL inside a mission
            cmd = self._rtl_cmd()
            if self._rtl_phase == 3 and self.on_ground:
                self._reached(it.seq)
                self._advance()
            return cmd
        tgt = self._item_ned(it)
        if c == 21:  # LAND at the item (or here)
            horiz = math.hypot(tgt[0] - self.pos[0], tgt[1] - self.pos[1])
            if horiz > self.acc_radius_m() and not self.on_ground:
                return self._goto(np.array([tgt[0], tgt[1], self.pos[2]]), self.cruise_mps())
            self._hold = np.array([tgt[0], tgt[1], 0.0])
            if self.on_ground:
                self._reached(it.seq)
                self._advance()
                return np.zeros(3)
            return self._land_cmd()
        cmd = self._goto(tgt, self.cruise_mps())
        if self._hold_until is None and float(np.linalg.norm(tgt - self.pos)) < self.acc_radius_m():
            self._reached(it.seq)
            hold = it.param1 if c in (16, 19) and math.isfinite(it.param1) else 0.0
            self._hold_until = self.fleet.sim_time + max(0.0, hold) if c != 17 else math.inf
        if self._hold_until is not None and self.fleet.sim_time >= self._hold_until:
            self._advance()
        return cmd
