"""Traffic (moving obstacles from :mod:`gcs_planner.dwa.traffic`) as ADSB_VEHICLE messages, delivered
the way real receivers deliver them (``/work/shared/reference/mavlink-live.md``, "ADS-B traffic as
real receivers deliver it").

ADSB_VEHICLE: lat/lon degE7, altitude mm AMSL (altitude_type 1 = geometric), heading cdeg = course over ground, hor_velocity cm/s, ver_velocity cm/s positive
up, flags COORDS | ALTITUDE | HEADING | VELOCITY | SIMULATED | VERTICAL_VELOCITY_VALID, tslc whole seconds.

What :class:`AdsbReporter` models, each point measured on real receivers / autopilots:

* about one report per aircraft and second (``rate_hz``, default 1): ADS-B Out broadcasts about
  twice a second, receivers and autopilots forward about once a second;
* each report already ``tslc_s`` old (default 1 s, "commonly 1, sometimes more"): the position and
  velocity sent are the aircraft's ``tslc_s`` before the report, and the message's ``tslc`` field
  is that age truncated to whole seconds (MAVLink carries tslc as uint8 seconds);
* reports lost at random (``loss``, seeded): gaps of 2-3 s are normal;
* an aircraft leaving coverage (the traffic file's ``t_end_s``) is no longer reported.

Not modelled (not measured): per-aircraft phase jitter between reports, position noise (NACp),
receivers that repeat a stale report.  A ground receiver (:data:`RECEIVER_TYPE`, its own sysid and
port) sends its own HEARTBEAT as a non-autopilot component at 1 Hz.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs_planner import geo
from gcs_planner.errors import ConfigError
from gcs_planner.plan import GeoOrigin

ADSB_FLAGS = 1 | 2 | 4 | 8 | 64 | 128
EMITTER_UAV = 14  # ADSB_EMITTER_TYPE_UAV
RECEIVER_TYPE = 27  # MAV_TYPE_ADSB: a ground receiver's HEARTBEAT type
RECEIVER_AUTOPILOT = 8  # MAV_AUTOPILOT_INVALID: no autopilot
RECEIVER_COMPID = 156  # MAV_COMP_ID_ADSB
RECEIVER_SYSID = 200  # default system id of the mock's ground receiver


def adsb_messages(traffic, t_s: float, origin: GeoOrigin, mav, *, tslc_s: int = 0,
                  keep: np.ndarray | None = None) -> list:
    """One ADSB_VEHICLE per obstacle at traffic time ``t_s`` [s] (only where ``keep`` (K,) is True);
    ``mav`` is a message factory; ``tslc_s`` goes into the ``tslc`` field [whole s]."""
    if traffic.n_obstacles == 0:
        return []
    pos = np.asarray(traffic.positions_m(t_s), dtype=float).reshape(-1, 3)  # (K, 3) ENU
    vel = np.asarray(traffic.velocities_mps(t_s), dtype=float).reshape(-1, 3)
    g = geo.enu_to_geodetic(pos, origin).reshape(-1, 3)
    hspeed = np.hypot(vel[:, 0], vel[:, 1])
    hdg = np.degrees(np.arctan2(vel[:, 0], vel[:, 1])) % 360.0  # from north, clockwise
    out = []
    calls = traffic.callsigns
    for k, icao in enumerate(traffic.ids):
        if keep is not None and not keep[k]:
            continue
        cs = (calls[k] or f"T{icao:06X}")[:8].encode()
        out.append(mav.adsb_vehicle_encode(
            int(icao), int(round(g[k, 0] * 1e7)), int(round(g[k, 1] * 1e7)), 1,
            int(round(g[k, 2] * 1000)), int(round(hdg[k] * 100)) % 36000,
            int(round(hspeed[k] * 100)), int(round(vel[k, 2] * 100)), cs, EMITTER_UAV, int(tslc_s),
            ADSB_FLAGS, 0))
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class ReceiverModel:
    """How a receiver forwards traffic: reports per aircraft and second, their age, their loss."""

    rate_hz: float = 1.0  # reports per aircraft per second [Hz]
    tslc_s: float = 1.0  # age of a report when it is sent [s]
    loss: float = 0.0  # fraction of reports dropped at random, 0 <= loss < 1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 0 < self.rate_hz <= 50):
            raise ConfigError(f"must be within (0, 50] Hz, got {self.rate_hz:g}", field="adsb_rate")
        if not (math.isfinite(self.tslc_s) and 0 <= self.tslc_s <= 255):
            raise ConfigError(f"must be within 0 .. 255 s, got {self.tslc_s:g}", field="adsb_tslc")
        if not (math.isfinite(self.loss) and 0 <= self.loss < 1):
            raise ConfigError(f"must be within [0, 1), got {self.loss:g}", field="adsb_loss")


class AdsbReporter:
    """Turns the traffic's true motion into the reports a receiver forwards (see the module doc)."""

    def __init__(self, model: ReceiverModel, rng: np.random.Generator):
        self.model = model
        self.rng = rng
        self.next_s = 0.0  # fleet clock time of the next report round [s]
        self.n_sent = 0  # reports sent
        self.n_lost = 0  # reports dropped by the loss model

    def due(self, now_s: float) -> bool:
        """True (and the next round scheduled) when a report round is due at ``now_s``."""
        if now_s < self.next_s:
            return False
        self.next_s = max(self.next_s + 1.0 / self.model.rate_hz, now_s)
        return True

    def reports(self, traffic, t_traffic_s: float, origin: GeoOrigin, mav) -> list:
        """The ADSB_VEHICLE of one round at traffic time ``t_traffic_s`` [s]: each aircraft as it was
        ``tslc_s`` earlier, those out of coverage then (``t_end_s``) and the lost ones left out."""
        t_meas = t_traffic_s - self.model.tslc_s
        covered = traffic.reported(t_meas)
        kept = covered & (self.rng.random(traffic.n_obstacles) >= self.model.loss)
        self.n_lost += int(np.count_nonzero(covered & ~kept))
        msgs = adsb_messages(traffic, t_meas, origin, mav, tslc_s=int(math.floor(self.model.tslc_s)), keep=kept)
        self.n_sent += len(msgs)
        return msgs


MOTION_SPEED_MPS = 2.0  # a vehicle flying horizontally faster than this starts a "motion" clock [m/s]
# (measured on PX4 SITL: a vertical take-off drifts faster than 0.5 m/s, which started the clock early)


class TrafficSender:
    """A ground ADS-B feed on its own, for flights against real autopilots: ``traffic`` (a
    :class:`gcs_planner.dwa.traffic.Traffic` or a TOML path) as ADSB_VEHICLE reports
    (:class:`AdsbReporter`) from ``sysid`` / ``compid`` to UDP 127.0.0.1:``port`` (a client listens
    there with ``udpin``), with a HEARTBEAT at 1 Hz (MAV_TYPE_ADSB, MAV_AUTOPILOT_INVALID) or, with
    ``heartbeat=False``, none at all (a hand-made bridge), in a thread.

    Traffic time 0 (``clock``): ``"start"`` = :meth:`start`; ``"motion"`` = the first
    GLOBAL_POSITION_INT heard on ``motion_urls`` (pymavlink URLs of the vehicles' links, e.g. PX4's
    shared GCS port ``udpin:127.0.0.1:14550`` or an ArduCopter's spare serial port
    ``tcp:127.0.0.1:5762``) with a horizontal speed over :data:`MOTION_SPEED_MPS`: the flight's
    synchronized start; until then the obstacles are reported at their t = 0 state.  On TCP links
    it asks for GLOBAL_POSITION_INT (4 Hz) and puts the rate back to the default when it closes.
    """

    def __init__(self, traffic, port: int, *, origin: GeoOrigin | None = None,
                 model: ReceiverModel = ReceiverModel(), sysid: int = RECEIVER_SYSID,
                 compid: int = RECEIVER_COMPID, heartbeat: bool = True, clock: str = "start",
                 motion_urls: tuple[str, ...] = (), motion_speed_mps: float = MOTION_SPEED_MPS, seed: int = 0):
        import os

        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil

        if clock not in ("start", "motion"):
            raise ConfigError(f"clock must be 'start' or 'motion', got {clock!r}", field="clock")
        if clock == "motion" and not motion_urls:
            raise ConfigError("a 'motion' clock needs the vehicles' links (motion_urls)", field="motion_urls")
        if isinstance(traffic, (str, bytes)) or hasattr(traffic, "__fspath__"):
            from gcs_planner.dwa.traffic import load_traffic

            traffic = load_traffic(traffic, origin=origin)
        self.traffic = traffic
        self.origin = origin or traffic.origin
        if self.origin is None:
            raise ConfigError("the traffic has no origin: pass origin=", field="origin")
        self.port = int(port)
        self.sysid, self.compid, self.heartbeat = int(sysid), int(compid), bool(heartbeat)
        self.clock = clock
        self.motion_urls = tuple(motion_urls)
        self.motion_speed_mps = float(motion_speed_mps)
        self.reporter = AdsbReporter(model, np.random.default_rng(seed))
        self._mavutil = mavutil
        self._out: Any = None
        self._watch: list[Any] = []
        self._t0: float | None = None  # monotonic time of traffic t = 0
        self._thread: Any = None
        import threading

        self._stop = threading.Event()
        self.n_heartbeats = 0

    @property
    def n_sent(self) -> int:
        return self.reporter.n_sent

    @property
    def traffic_time_s(self) -> float:
        """Seconds since traffic t = 0 (0 before it started)."""
        return 0.0 if self._t0 is None else time.monotonic() - self._t0

    @property
    def started(self) -> bool:
        return self._t0 is not None

    def start(self) -> "TrafficSender":
        import threading

        mu = self._mavutil
        self._out = mu.mavlink_connection(f"udpout:127.0.0.1:{self.port}", source_system=self.sysid,
                                          source_component=self.compid)
        for url in self.motion_urls:
            u = url.replace("://", ":", 1)
            c = mu.mavlink_connection(u, source_system=254, source_component=191, autoreconnect=False)
            self._watch.append((c, set()))
        if self.clock == "start":
            self._t0 = time.monotonic()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="traffic sender", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3.0)
            self._thread = None
        self._close_watch()
        if self._out is not None:
            self._out.close()
            self._out = None

    def _close_watch(self) -> None:
        """Put back what the motion watch asked of each vehicle (default rates), close its links."""
        from gcs_planner.link import streams

        for c, sysids in self._watch:
            try:
                for sid in sysids:
                    for st in (*streams.QUIET, *streams.NEEDED[:1]):
                        c.mav.command_long_send(sid, 1, 511, 0, st.msg_id, 0, 0, 0, 0, 0, 0)
                c.close()
            except OSError:
                pass
        self._watch = []

    def __enter__(self) -> "TrafficSender":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def _run(self) -> None:
        next_hb = next_ask = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if self._t0 is None:
                self._poll_motion(now, ask=now >= next_ask)
                if now >= next_ask:
                    next_ask = now + 1.0
            if self.heartbeat and now >= next_hb:
                next_hb = now + 1.0
                self._out.mav.heartbeat_send(RECEIVER_TYPE, RECEIVER_AUTOPILOT, 0, 0, 4)
                self.n_heartbeats += 1
            if self.reporter.due(now):
                for m in self.reporter.reports(self.traffic, self.traffic_time_s, self.origin, self._out.mav):
                    self._out.mav.send(m)
            self._stop.wait(0.02)

    def _poll_motion(self, now: float, ask: bool) -> None:
        """Drain the watched links for a vehicle moving horizontally; ask each vehicle heard for
        GLOBAL_POSITION_INT at 4 Hz and its unread fast streams off (PX4's GCS port carries about
        650 messages a second per vehicle: link/streams.py), all put back by :meth:`_close_watch`."""
        from gcs_planner.link import streams

        for c, sysids in self._watch:
            try:
                if ask:
                    c.mav.heartbeat_send(6, 8, 0, 0, 4)
                while self._t0 is None:
                    m = c.recv_msg()
                    if m is None:
                        break
                    t = m.get_type()
                    if t == "HEARTBEAT" and m.get_srcComponent() == 1 and m.get_srcSystem() not in sysids \
                            and m.autopilot != RECEIVER_AUTOPILOT:
                        sid = m.get_srcSystem()
                        sysids.add(sid)
                        c.mav.command_long_send(sid, 1, 511, 0, 33, 250_000, 0, 0, 0, 0, 0)
                        for st in streams.QUIET:
                            c.mav.command_long_send(sid, 1, 511, 0, st.msg_id, -1, 0, 0, 0, 0, 0)
                    elif t == "GLOBAL_POSITION_INT" and math.hypot(m.vx, m.vy) / 100.0 > self.motion_speed_mps:
                        self._t0 = now
            except OSError:
                continue
        if self._t0 is not None:
            self._close_watch()


def main(argv: list[str] | None = None) -> int:
    """``python -m sitl_mock.feed TRAFFIC.toml --port P [...]``: a :class:`TrafficSender`
    until Ctrl-C or ``--duration``; prints what it sent."""
    import argparse
    import sys

    from gcs_planner.errors import GcsPlannerError

    ap = argparse.ArgumentParser(prog="python -m sitl_mock.feed", description=TrafficSender.__doc__.split("\n\n")[0])
    ap.add_argument("traffic", help="traffic TOML (gcs_planner.dwa.traffic format)")
    ap.add_argument("--port", type=int, required=True, help="send to UDP 127.0.0.1:PORT (the client: udpin)")
    ap.add_argument("--plan", help="a result.json whose origin anchors the traffic file's ENU points (else its [origin])")
    ap.add_argument("--sysid", type=int, default=RECEIVER_SYSID)
    ap.add_argument("--compid", type=int, default=RECEIVER_COMPID)
    ap.add_argument("--no-heartbeat", action="store_true", help="send ADSB_VEHICLE only, no HEARTBEAT")
    ap.add_argument("--rate", type=float, default=1.0, help="reports per aircraft and second [Hz]")
    ap.add_argument("--tslc", type=float, default=1.0, help="age of each report [s]")
    ap.add_argument("--loss", type=float, default=0.0, help="fraction of reports lost at random")
    ap.add_argument("--clock", choices=("start", "motion"), default="start")
    ap.add_argument("--motion", action="append", default=[], metavar="URL",
                    help="a vehicles' link to watch for the first horizontal motion (repeatable; clock motion)")
    ap.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: Ctrl-C)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    try:
        origin = None
        if a.plan:
            from gcs_planner.plan_file import read_plan

            origin = read_plan(a.plan).origin
        sender = TrafficSender(a.traffic, a.port, origin=origin, model=ReceiverModel(rate_hz=a.rate, tslc_s=a.tslc,
                               loss=a.loss), sysid=a.sysid, compid=a.compid, heartbeat=not a.no_heartbeat,
                               clock=a.clock, motion_urls=tuple(a.motion), seed=a.seed)
    except GcsPlannerError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code if hasattr(exc, "exit_code") else 3
    print(f"traffic: {sender.traffic.n_obstacles} obstacles to udp 127.0.0.1:{a.port} from sysid {a.sysid} "
          f"component {a.compid}, {'no HEARTBEAT' if a.no_heartbeat else 'HEARTBEAT 1 Hz'}, {a.rate:g} report/s, "
          f"tslc {a.tslc:g} s, clock {a.clock}", flush=True)
    t_end = time.monotonic() + a.duration if a.duration > 0 else math.inf
    with sender:
        try:
            started = False
            while time.monotonic() < t_end:
                time.sleep(0.2)
                if sender.started and not started:
                    started = True
                    print(f"traffic clock started at {time.strftime('%H:%M:%S')}", flush=True)
        except KeyboardInterrupt:
            pass
    print(f"sent {sender.n_sent} reports ({sender.reporter.n_lost} lost), {sender.n_heartbeats} heartbeats", flush=True)
    return 0
