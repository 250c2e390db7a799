"""The live status table: per vehicle state, mode, position, speed, distance to goal, nearest
obstacle and setpoint rate (``fly``); phase, mode, leg, lag behind the plan's clock, commanded speed
and separations (``start``).

:class:`StatusDisplay` is a ``LiveLoop`` status callback: a rich ``Live`` table on stderr when it is
a terminal, a plain line per vehicle every ``plain_period_s`` otherwise, nothing when ``quiet``;
``StatusDisplay(kind="start")`` is the same for a :class:`~gcs_planner.live.mission_run.MissionStart`.
:func:`status_rows` / :func:`mission_rows` are the pure parts (tested).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, TextIO

import numpy as np

from gcs_planner.clock import clock_of

if TYPE_CHECKING:  # pragma: no cover
    from gcs_planner.live.loop import LiveLoop
    from gcs_planner.live.mission_run import MissionStart


@dataclass(frozen=True, slots=True, kw_only=True)
class StatusRow:
    sysid: int
    state: str  # live state (with the failsafe reason)
    mode: str  # autopilot flight mode
    pos_m: tuple[float, float, float] | None  # ENU [m]
    speed_mps: float  # ground speed [m/s]
    dist_goal_m: float  # [m]
    nearest: str  # "id @ distance" of the nearest obstacle track
    rate_hz: float  # setpoints sent per second (last 2 s)
    control: str  # controller label (follow / avoid / brake)


def status_rows(loop: "LiveLoop", now_s: float | None = None) -> list[StatusRow]:
    now = clock_of(loop).now_s() if now_s is None else now_s
    rows = []
    for v in loop.runs:
        state = v.sm.state.value + (f" ({v.sm.reason.value})" if v.sm.reason is not None else "")
        speed = float(np.linalg.norm(v.vel_mps[:2])) if v.vel_mps is not None else math.nan
        nearest = f"{v.nearest_id} @ {v.nearest_m:.1f} m" if math.isfinite(v.nearest_m) else "-"
        tel = v.link.telemetry(v.sysid) if hasattr(v.link, "telemetry") else None
        mode = tel.mode.value if tel is not None else v.mode.value
        rows.append(StatusRow(sysid=v.sysid, state=state, mode=mode,
                              pos_m=tuple(float(x) for x in v.pos_m) if v.pos_m is not None else None,  # type: ignore[arg-type]
                              speed_mps=speed, dist_goal_m=v.dist_goal_m, nearest=nearest, rate_hz=v.rate_hz(now),
                              control=v.control_mode))
    return rows


def _fmt_pos(p: tuple[float, float, float] | None, sep: str = " ") -> str:
    return "-" if p is None else f"{p[0]:.1f}{sep}{p[1]:.1f}{sep}{p[2]:.1f}"


def plain_line(t_plan_s: float, row: StatusRow) -> str:
    return (f"t={t_plan_s:6.1f}s sysid={row.sysid} {row.state} mode={row.mode} enu=[{_fmt_pos(row.pos_m)}] "
            f"v={row.speed_mps:4.1f}m/s goal={row.dist_goal_m:6.1f}m nearest={row.nearest} "
            f"sp={row.rate_hz:4.1f}Hz {row.control}")


def render_table(t_plan_s: float, rows: list[StatusRow]):
    from rich import box
    from rich.table import Table

    table = Table(title=f"gcs-planner fly  t = {t_plan_s:.1f} s", expand=False, box=box.SIMPLE_HEAD,
                  padding=(0, 1))
    for col, left in (("id", False), ("state", True), ("mode", True), ("E,N,U m", False), ("m/s", False),
                      ("goal m", False), ("nearest", True), ("sp Hz", False), ("dwa", True)):
        table.add_column(col, justify="left" if left else "right", no_wrap=col != "state", overflow="ellipsis",
                         min_width=9 if col == "state" else None)
    for r in rows:
        table.add_row(str(r.sysid), r.state, r.mode, _fmt_pos(r.pos_m, ","), f"{r.speed_mps:.1f}",
                      f"{r.dist_goal_m:.1f}" if math.isfinite(r.dist_goal_m) else "-", r.nearest,
                      f"{r.rate_hz:.1f}", r.control)
    return table


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionRow:
    sysid: int
    phase: str  # init, airborne, mission, arrived, stopped, aborted
    mode: str  # autopilot flight mode
    leg: int  # leg flown (0-based)
    n_legs: int
    lag_s: float  # behind the plan's clock [s] (negative: ahead)
    speed_cmd_mps: float  # last DO_CHANGE_SPEED [m/s] (NaN: none sent)
    sep_fleet_m: float  # to the nearest other vehicle [m]
    sep_traffic_m: float  # to the nearest traffic [m]
    note: str  # "fence!", "slow" ...


def mission_rows(start: "MissionStart") -> list[MissionRow]:
    rows = []
    for mv in start.vehicles:
        tel = mv.run.link.telemetry(mv.sysid)
        note = ", ".join(x for x in ("fence" if mv.in_breach else "", "cannot keep up" if mv.cannot_keep_up else "") if x)
        rows.append(MissionRow(sysid=mv.sysid, phase=mv.phase, mode=tel.mode.value if tel is not None else "-",
                               leg=mv.leg, n_legs=mv.route.n_legs, lag_s=mv.lag_s, speed_cmd_mps=mv.speed_cmd_mps,
                               sep_fleet_m=mv.sep_fleet_m, sep_traffic_m=mv.sep_traffic_m, note=note))
    return rows


def _m(x: float) -> str:
    return f"{x:.1f}" if math.isfinite(x) else "-"


def mission_line(t_plan_s: float, r: MissionRow) -> str:
    return (f"t={t_plan_s:6.1f}s sysid={r.sysid} {r.phase} mode={r.mode} leg={r.leg}/{r.n_legs} lag={r.lag_s:+.1f}s "
            f"v_cmd={_m(r.speed_cmd_mps)}m/s fleet={_m(r.sep_fleet_m)}m traffic={_m(r.sep_traffic_m)}m"
            + (f" {r.note}" if r.note else ""))


def render_mission_table(t_plan_s: float, rows: list[MissionRow]):
    from rich import box
    from rich.table import Table

    table = Table(title=f"gcs-planner start  t = {t_plan_s:.1f} s", expand=False, box=box.SIMPLE_HEAD, padding=(0, 1))
    for col in ("id", "phase", "mode", "leg", "lag s", "v cmd", "fleet m", "traffic m", "note"):
        table.add_column(col, justify="left" if col in ("phase", "mode", "note") else "right", no_wrap=True)
    for r in rows:
        table.add_row(str(r.sysid), r.phase, r.mode, f"{r.leg}/{r.n_legs}", f"{r.lag_s:+.1f}", _m(r.speed_cmd_mps),
                      _m(r.sep_fleet_m), _m(r.sep_traffic_m), r.note)
    return table


_KINDS = {"fly": (status_rows, render_table, plain_line), "start": (mission_rows, render_mission_table, mission_line)}


class StatusDisplay:
    """Status callback for :class:`~gcs_planner.live.loop.LiveLoop`; use as a context manager."""

    def __init__(self, *, quiet: bool = False, stream: TextIO | None = None, rich_live: bool | None = None,
                 plain_period_s: float = 2.0, kind: str = "fly"):
        self.quiet = quiet
        self._rows, self._render, self._line = _KINDS[kind]
        self.stream = stream if stream is not None else sys.stderr
        self.rich_live = self.stream.isatty() if rich_live is None else rich_live
        self.plain_period_s = plain_period_s
        self._live = None
        self._last_plain = -math.inf

    def __enter__(self) -> "StatusDisplay":
        if not self.quiet and self.rich_live:
            from rich.console import Console
            from rich.live import Live

            self._live = Live(console=Console(file=self.stream), refresh_per_second=4, transient=False)
            self._live.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._live is not None:
            self._live.__exit__(None, None, None)
            self._live = None

    def __call__(self, loop: "LiveLoop | MissionStart") -> None:
        if self.quiet:
            return
        rows = self._rows(loop)
        if self._live is not None:
            self._live.update(self._render(loop.t_plan_s, rows))
            return
        now = time.monotonic()
        if now - self._last_plain >= self.plain_period_s:
            self._last_plain = now
            for r in rows:
                print(self._line(loop.t_plan_s, r), file=self.stream, flush=True)
