"""Say it loudly when a link that should deliver something does not.

A traffic-only link (a ``--connect`` no vehicle is on: a ground ADS-B receiver, a bridge) exists
to deliver ADSB_VEHICLE.  When it delivers none for ``silent_s`` seconds (none at all since it was
opened, or none since its last report) :class:`TrafficLinkWatch` warns once, naming the link and
what it did hear; when reports come back it says so.  A vehicle's own link is not watched (an
autopilot without a receiver sends no traffic, and that is normal).

Also here: the end-of-flight check of the links' own counters (:func:`link_warnings`): MAVSDK
dropping subscription callbacks is telemetry lost on our side, and is said as a warning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

from gcs_planner.link.base import Link

WarnFn = Callable[[str, str, str], None]  # (kind "warning" / "info", link URL, message)


@dataclass(slots=True)
class _Watched:
    link: Link
    t_open_s: float  # monotonic time the watch began [s]
    silent: bool = False  # a warning was given and no report came since
    n_warned: int = 0


@dataclass(slots=True)
class TrafficLinkWatch:
    """Watches ``links`` (traffic-only) from ``now_s``; :meth:`poll` once a second or so."""

    links: Sequence[Link]
    now_s: float
    silent_s: float = 10.0
    warn: WarnFn | None = None
    watched: list[_Watched] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.watched = [_Watched(link=lk, t_open_s=self.now_s) for lk in self.links]

    def poll(self, now_s: float) -> list[tuple[str, str, str]]:
        """The (kind, url, message) said at ``now_s`` (also handed to ``warn``)."""
        out = []
        for w in self.watched:
            last = max((t.t_s for t in w.link.traffic()), default=-math.inf)
            since = now_s - (last if math.isfinite(last) else w.t_open_s)
            if not w.silent and since >= self.silent_s:
                w.silent, w.n_warned = True, w.n_warned + 1
                if math.isfinite(last):
                    msg = (f"traffic link {w.link.url}: no ADSB_VEHICLE for {since:.0f} s (it reported before): "
                           f"its traffic is not seen")
                else:
                    ids = w.link.heard()
                    heard = (f"sysid(s) {', '.join(map(str, ids))}, but no ADSB_VEHICLE" if ids else "nothing at all")
                    msg = (f"traffic link {w.link.url}: no ADSB_VEHICLE in {since:.0f} s since it was opened "
                           f"(heard {heard}): its traffic is not seen")
                out.append(("warning", w.link.url, msg))
            elif w.silent and since < self.silent_s:
                w.silent = False
                out.append(("info", w.link.url, f"traffic link {w.link.url}: ADSB_VEHICLE again"))
        if self.warn is not None:
            for kind, url, msg in out:
                self.warn(kind, url, msg)
        return out


def link_warnings(stats: Sequence[tuple[str, dict]]) -> list[str]:
    """Warnings from the links' counters at the end of a flight (``Link.stats()`` per URL)."""
    out = []
    dropped = max((st.get("dropped_callbacks", 0) for _, st in stats), default=0)  # process-wide: once
    if dropped:
        out.append(f"MAVSDK dropped {dropped} subscription callbacks: telemetry was lost on this machine "
                   f"(too busy?); --backend pymavlink reads the same links without callbacks")
    return out
