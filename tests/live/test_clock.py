"""The flight's clock (gcs_planner.clock): real time by default, a ScaledClock shared by the mock, the
links and the loop for flights faster than real time; clocks of different rates are refused."""

from __future__ import annotations

import asyncio
import time

import pytest

from gcs_planner.clock import REAL_CLOCK, ScaledClock, check_same_rate, clock_of
from gcs_planner.errors import ConfigError
from gcs_planner.link import open_link
from gcs_planner.live.loop import LiveConfig, LiveLoop

from .helpers import lanes_plan


def test_a_scaled_clock_runs_rate_times_real_time_and_sleeps_in_its_seconds():
    c = ScaledClock(4.0)
    w0, t0, u0 = time.monotonic(), c.now_s(), c.unix_s()
    asyncio.run(c.sleep(0.4))  # 0.4 clock seconds = at least 0.1 wall seconds
    w1, t1, u1 = time.monotonic(), c.now_s(), c.unix_s()
    assert w1 - w0 >= 0.1 - 1e-3
    assert t1 - t0 >= 0.4 - 1e-3 and t1 - t0 == pytest.approx(4.0 * (w1 - w0), rel=0.05, abs=0.02)
    assert u1 - u0 == pytest.approx(t1 - t0, abs=0.02)  # unix time advances in clock seconds too
    assert c.wall_s(2.0) == 0.5 and REAL_CLOCK.wall_s(2.0) == 2.0
    assert REAL_CLOCK.now_s() == pytest.approx(time.monotonic(), abs=0.01)


def test_a_scaled_clock_does_not_run_while_nobody_reads_it_for_longer_than_its_step():
    c = ScaledClock(4.0, max_step_s=0.05)
    t0 = c.now_s()
    time.sleep(0.3)  # a stall: nobody reads the clock (a descheduled process)
    t1 = c.now_s()
    assert t1 - t0 == pytest.approx(4.0 * 0.05, abs=1e-6) and c.stalled_s >= 0.25 - 1e-3
    ts = [c.now_s() for _ in range(1000)]
    assert all(b >= a for a, b in zip(ts, ts[1:]))  # monotonic


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan"), float("inf")])
def test_a_clock_rate_must_be_finite_and_positive(rate):
    with pytest.raises(ConfigError, match="clock rate"):
        ScaledClock(rate)


def test_links_and_loop_on_clocks_of_different_rates_are_refused():
    fast = ScaledClock(3.0)
    link = open_link("udpin://127.0.0.1:22990", "pymavlink", clock=fast)
    assert clock_of(link) is fast and clock_of(object()) is REAL_CLOCK
    plan = lanes_plan(1)
    with pytest.raises(ConfigError, match=r"udpin://127.0.0.1:22990 runs on a clock of rate 3, the flight on rate 1"):
        LiveLoop(plan, {1: link}, LiveConfig())
    LiveLoop(plan, {1: link}, LiveConfig(), clock=ScaledClock(3.0))  # same rate: accepted
    check_same_rate(fast, [link], "x")
