"""The live status table: per vehicle state, mode, position, speed, distance to goal, nearest
obstacle and setpoint rate.

:class:`StatusDisplay` is a ``LiveLoop`` status callback: a rich ``Live`` table on stderr when it is
a terminal, a plain line per vehicle every ``plain_period_s`` otherwise, nothing when ``quiet``.
:func:`status_rows` is the pure part (tested).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, TextIO

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from gcs_planner.live.loop import LiveLoop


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
    now = time.monotonic() if now_s is None else now_s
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


class StatusDisplay:
    """Status callback for :class:`~gcs_planner.live.loop.LiveLoop`; use as a context manager."""

    def __init__(self, *, quiet: bool = False, stream: TextIO | None = None, rich_live: bool | None = None,
                 plain_period_s: float = 2.0):
        self.quiet = quiet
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

    def __call__(self, loop: "LiveLoop") -> None:
        if self.quiet:
            return
        rows = status_rows(loop)
        if self._live is not None:
            self._live.update(render_table(loop.t_plan_s, rows))
            return
        now = time.monotonic()
        if now - self._last_plain >= self.plain_period_s:
            self._last_plain = now
            for r in rows:
                print(plain_line(loop.t_plan_s, r), file=self.stream, flush=True)
