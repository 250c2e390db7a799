"""One time base for a flight: :class:`Clock` (real time) and :class:`ScaledClock` (faster than
real time, for flights against ``sitl_mock``).

Everything the live layer and the mock measure in vehicle seconds reads one clock, handed to each
part explicitly: the live loop's rates, ages, staleness rules, retries, take-off and mission waits,
the plan clock, the flight record's time stamps (``LiveLoop(..., clock=)``, ``MissionStart``,
``FlightRecorder``), the links' receive stamps (``open_link(..., clock=)``) and the mock's physics,
telemetry rates, arm delays, setpoint timeouts and link faults (``MockFleet(clock=)``).  A real
flight uses :data:`REAL_CLOCK` (``time.monotonic``, ``asyncio.sleep``): the default everywhere.

A test that flies the mock faster than real time gives the fleet, the links and the loop one
``ScaledClock(rate)`` object: ``rate`` clock seconds pass per wall second, so every duration in
clock seconds passes ``rate`` times faster on the wall.  A simulation clock, it does not run while
its process does not: a wall gap longer than ``max_step_s`` between two readings (the process
descheduled on a loaded machine, every thread stalled) advances it by ``rate * max_step_s`` only,
so the mock's physics, its timeouts and the loop's staleness rules all see the same short pause
instead of a starved process's seconds (a real-time flight cannot do that: its tests stay on
:data:`REAL_CLOCK`).  Parts in another process run on their own clock of the same rate.  What protects the process stays in wall seconds:
a link's bounded await of an answer over the network (an ACK, a PARAM_VALUE), joining a thread, a
shutdown; and the mission protocol between a ground station and the mock (``mission_io`` runs on
the wall clock).  Mixing clocks of different rates in one flight is refused
(:func:`check_same_rate`).
"""

from __future__ import annotations

import asyncio
import math
import threading
import time
from typing import Iterable

from gcs_planner.errors import ConfigError


class Clock:
    """Real time: ``time.monotonic()`` seconds and ``asyncio.sleep``.  ``rate`` = 1."""

    rate: float = 1.0  # clock seconds per wall second

    def now_s(self) -> float:
        """Monotonic seconds on this clock (> 0; only differences mean anything)."""
        return time.monotonic()

    def unix_s(self) -> float:
        """Unix time [s] on this clock: differences between two readings are clock seconds."""
        return time.time()

    def wall_s(self, clock_s: float) -> float:
        """A duration of ``clock_s`` clock seconds in wall seconds."""
        return clock_s / self.rate

    async def sleep(self, clock_s: float) -> None:
        """Sleep ``clock_s`` clock seconds (0 or less: yield once)."""
        await asyncio.sleep(max(0.0, clock_s) / self.rate)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class ScaledClock(Clock):
    """``rate`` clock seconds per wall second, a wall gap between readings counted as at most
    ``max_step_s`` (see the module doc).  Thread-safe; starts at ``rate * time.monotonic()``."""

    def __init__(self, rate: float, *, max_step_s: float = 0.05):
        if not (math.isfinite(rate) and rate > 0):
            raise ConfigError(f"clock rate must be finite and > 0, got {rate}", field="clock-rate")
        if not (math.isfinite(max_step_s) and max_step_s > 0):
            raise ConfigError(f"max_step_s must be finite and > 0, got {max_step_s}", field="max_step_s")
        self.rate = float(rate)
        self.max_step_s = float(max_step_s)  # [wall s]
        self._lock = threading.Lock()
        self._wall = time.monotonic()  # wall time of the last reading [s]
        self._t = self.rate * self._wall  # clock time of the last reading [s]
        self._t0, self._unix0 = self._t, time.time()
        self.stalled_s = 0.0  # wall seconds not counted (gaps beyond max_step_s), for diagnostics

    def now_s(self) -> float:
        with self._lock:
            w = time.monotonic()
            dt = w - self._wall
            self._wall = w
            if dt > self.max_step_s:
                self.stalled_s += dt - self.max_step_s
                dt = self.max_step_s
            self._t += self.rate * dt
            return self._t

    def unix_s(self) -> float:
        return self._unix0 + (self.now_s() - self._t0)

    async def sleep(self, clock_s: float) -> None:
        """Sleep until ``clock_s`` clock seconds have passed on this clock, waking at least every
        ``max_step_s / 2`` wall seconds (a sleeper keeps its clock running)."""
        if clock_s <= 0:
            await asyncio.sleep(0)
            return
        end = self.now_s() + clock_s
        while (left := end - self.now_s()) > 0:
            await asyncio.sleep(min(left / self.rate, 0.5 * self.max_step_s))

    def __repr__(self) -> str:
        return f"ScaledClock({self.rate:g})"


REAL_CLOCK = Clock()


def clock_of(obj: object) -> Clock:
    """The clock an object (a link, a fleet) runs on; real time for one that names none."""
    c = getattr(obj, "clock", None)
    return c if isinstance(c, Clock) else REAL_CLOCK


def check_same_rate(clock: Clock, parts: Iterable[object], what: str) -> None:
    """ConfigError when one of ``parts`` (links, ...) runs on a clock of another rate than ``clock``:
    their time stamps and the loop's rules would not measure the same seconds."""
    for p in parts:
        c = clock_of(p)
        if c.rate != clock.rate:
            name = getattr(p, "url", type(p).__name__)
            raise ConfigError(f"{what}: {name} runs on a clock of rate {c.rate:g}, the flight on rate {clock.rate:g}",
                              field="clock")
