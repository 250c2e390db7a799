"""The conformance framework: one probe, run against the mock and against a real autopilot.

A **probe** is a function ``fn(target) -> dict`` that does something to one vehicle over raw
pymavlink (no code under test in the loop: it observes the autopilot) and returns what it saw, as
JSON-able observations.  Declare one in any ``tests/conformance/probes_*.py`` module (they are
found by name, so a new module needs no edit elsewhere)::

    from tests.conformance.framework import probe

    @probe("arming.refusals", flavours=("ardupilot", "px4"), links=("primary",))
    def arming_refusals(t):
        with t.client() as c:
            ...
            return {"arm_in_auto": ack_result, ...}

    @arming_refusals.must_hold          # optional: what must hold on the real autopilot
    def _(obs, flavour):
        assert obs["arm_in_auto"] != 0

    @arming_refusals.comparing          # optional: how the mock's observations must match the
    def _(mock, real, flavour):         # real ones (default: equal, floats to 1e-6 relative)
        assert mock["x"] == real["x"]

``tests/conformance/test_conformance.py`` runs every probe and flavour twice:

* ``test_real[probe-flavour]`` (``sitl``): against vehicle 1 of a real rig (``sitl_fleet``); the
  observations go to ``<tmp_path>/observed.json`` and are printed; only ``must_hold`` is asserted
  (the autopilot is the reference, not the facts file);
* ``test_mock[probe-flavour]`` (default run, no SITL): against a one-vehicle ``sitl_mock`` fleet of
  that flavour at the same home; the observations are compared with the real facts recorded in
  ``tests/conformance/real_facts.json`` (a probe with no recorded facts yet fails, naming the
  command that records them).

Record the facts (starts the rigs, runs every probe on every flavour, rewrites the file)::

    python -m tests.conformance.record /work/shared/sitl [--only PROBE ...]

Targets (:class:`Target`) give a probe its vehicle: ``t.client(link, signing_key=None)`` a
:class:`ProbeClient` on one of ``t.links`` (``"primary"``: the link our tools use, ArduCopter's
SERIAL0 = TCP 5760, PX4's API link = UDP 14540; ``"SERIAL1"`` / ``"SERIAL2"`` on ArduCopter
(TCP 5762 / 5763); ``"gcs"`` on PX4, the shared GCS link UDP 14550), ``t.home`` (lat, lon, alt
AMSL), ``t.flavour``, ``t.kind`` ("mock" / "real") and, on the mock, ``t.fleet``.  A probe that
changes stored state a reset cannot undo (parameters) declares ``dirty=True``: the real rig is
restarted after it (a reset restarts it anyway when a vehicle is left armed, in the air or signing);
one that needs the vehicle on its home (not where a flight left it) declares ``needs_home=True``.  Mock targets use UDP ports 27000-27199 (this folder's range).
"""

from __future__ import annotations

import importlib
import json
import math
import os
import pkgutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

os.environ.setdefault("MAVLINK20", "1")

HERE = Path(__file__).resolve().parent
FACTS_PATH = HERE / "real_facts.json"
RECORD_CMD = "python -m tests.conformance.record /path/to/shared/sitl"
FLAVOURS = ("ardupilot", "px4")
MOCK_PORT_BASE, MOCK_PORT_END = 27000, 27200
PORTS_PER_TARGET = 4

ObsFn = Callable[["Target"], dict]
CheckFn = Callable[[dict, str], None]
CompareFn = Callable[[dict, dict, str], None]


# ------------------------------------------------------------------------------ probes
@dataclass
class Probe:
    name: str
    fn: ObsFn
    flavours: tuple[str, ...] = FLAVOURS
    links: tuple[str, ...] = ("primary",)  # which links it needs
    dirty: bool = False  # leaves stored state a reset does not undo: restart the real rig after
    needs_home: bool = False  # the vehicle must stand on its home (not where a flight left it)
    timeout_s: float = 120.0  # per run [s]
    doc: str = ""
    check_real: CheckFn | None = None
    compare: CompareFn | None = None
    mock_fleet: dict = field(default_factory=dict)  # extra MockFleet arguments of its mock target (speedup=...)

    def must_hold(self, fn: CheckFn) -> CheckFn:
        self.check_real = fn
        return fn

    def comparing(self, fn: CompareFn) -> CompareFn:
        self.compare = fn
        return fn

    def run(self, target: "Target") -> dict:
        obs = self.fn(target)
        json.dumps(obs)  # JSON-able, or fail here
        return obs


_PROBES: dict[str, Probe] = {}


def probe(name: str, *, flavours: tuple[str, ...] = FLAVOURS, links: tuple[str, ...] = ("primary",),
          dirty: bool = False, needs_home: bool = False, timeout_s: float = 120.0,
          mock_fleet: dict | None = None) -> Callable[[ObsFn], Probe]:
    """Register ``fn`` as the probe ``name`` (unique).  ``mock_fleet``: extra ``MockFleet``
    arguments for its mock target (``speedup`` for a probe that flies: motion only, the protocol's
    timing stays on the wall clock)."""

    def deco(fn: ObsFn) -> Probe:
        if name in _PROBES:
            raise ValueError(f"probe {name!r} declared twice")
        p = Probe(name=name, fn=fn, flavours=tuple(flavours), links=tuple(links), dirty=dirty,
                  needs_home=needs_home, timeout_s=timeout_s,
                  doc=(fn.__doc__ or "").strip().split("\n")[0], mock_fleet=dict(mock_fleet or {}))
        _PROBES[name] = p
        return p

    return deco


def all_probes() -> dict[str, Probe]:
    """Every probe of every ``probes_*.py`` module in this folder, by name."""
    for mod in sorted(pkgutil.iter_modules([str(HERE)]), key=lambda m: m.name):
        if mod.name.startswith("probes_"):
            importlib.import_module(f"tests.conformance.{mod.name}")
    return dict(sorted(_PROBES.items()))


# ------------------------------------------------------------------------------ facts
def load_facts(path: Path = FACTS_PATH) -> dict:
    """``{"probes": {name: {flavour: observations}}, ...}`` (empty when the file is missing)."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return {"probes": {}}


def save_facts(facts: dict, path: Path = FACTS_PATH) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(facts, indent=1, sort_keys=True, allow_nan=True) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def assert_same(mock: Any, real: Any, where: str = "", rel: float = 1e-6) -> None:
    """Deep equality; floats to ``rel`` relative (NaN equals NaN); names the first difference."""
    if isinstance(real, dict) and isinstance(mock, dict):
        if set(mock) != set(real):
            raise AssertionError(f"{where or 'observations'}: keys differ: mock has {sorted(set(mock) - set(real))} "
                                 f"extra, lacks {sorted(set(real) - set(mock))}")
        for k in real:
            assert_same(mock[k], real[k], f"{where}.{k}" if where else str(k), rel)
        return
    if isinstance(real, list) and isinstance(mock, list):
        if len(mock) != len(real):
            raise AssertionError(f"{where}: mock has {len(mock)} entries, the real autopilot {len(real)}: "
                                 f"mock {mock!r}, real {real!r}")
        for k, (a, b) in enumerate(zip(mock, real)):
            assert_same(a, b, f"{where}[{k}]", rel)
        return
    if isinstance(real, float) or isinstance(mock, float):
        if isinstance(real, (int, float)) and isinstance(mock, (int, float)) and not isinstance(mock, bool):
            a, b = float(mock), float(real)
            if (math.isnan(a) and math.isnan(b)) or a == b or abs(a - b) <= rel * max(1.0, abs(a), abs(b)):
                return
    elif mock == real:
        return
    raise AssertionError(f"{where}: mock {mock!r}, real autopilot {real!r}")


# ------------------------------------------------------------------------------ client
class ProbeClient:
    """A deadline-bounded raw pymavlink ground station (sysid 254, compid 190) on one link: it
    sends its HEARTBEAT once a second while it waits (ArduCopter talks to a GCS it hears), records
    every STATUSTEXT and whether each received frame was signed."""

    def __init__(self, url: str, *, signing_key: bytes | None = None, sysid: int = 254):
        from pymavlink import mavutil

        from gcs_planner.link.url import parse_url

        self.url = url
        self.conn = mavutil.mavlink_connection(parse_url(url).pymavlink(), source_system=sysid,
                                               source_component=190, autoreconnect=False, dialect="ardupilotmega")
        self.mav = self.conn.mav
        import socket

        if isinstance(getattr(self.conn, "port", None), socket.socket):  # UDP: room for PX4's ~400 msg/s
            self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.target = 1
        self.statustexts: list[tuple[float, int, str]] = []  # (monotonic time, severity, text)
        self.seen: list[tuple[float, str, bool]] = []  # (monotonic time, type, signed) of what the vehicle sent
        self._chunks: dict[int, tuple] = {}  # STATUSTEXT id -> the entry a further chunk continues
        self.signed_seen = 0  # frames from the vehicle that arrived signed
        self.unsigned_seen = 0
        self._hb_next = 0.0
        if signing_key is not None:
            self.sign_with(signing_key)

    def sign_with(self, key: bytes | None, link_id: int = 1) -> None:
        """Sign what we send with ``key`` (None: stop); parsing accepts both (we only observe)."""
        from gcs_planner.link.signing import signing_timestamp

        s = self.mav.signing
        if key is None:
            s.secret_key, s.sign_outgoing = None, False
            return
        s.secret_key, s.sign_outgoing, s.link_id = key, True, link_id
        s.timestamp = signing_timestamp()
        s.allow_unsigned_callback = lambda _mav, _msgid: True
        self.mav.check_signature = lambda *_a: True  # observe, do not filter

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> "ProbeClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- receiving
    def _tick(self) -> None:
        now = time.monotonic()
        if now >= self._hb_next:
            self.mav.heartbeat_send(6, 8, 0, 0, 4)  # GCS, MAV_AUTOPILOT_INVALID, active
            self._hb_next = now + 1.0

    def _seen(self, m) -> None:
        from gcs_planner.link.signing import is_signed_frame

        signed = is_signed_frame(m)
        if m.get_srcComponent() == 1 and m.get_srcSystem() == self.target:
            if signed:
                self.signed_seen += 1
            else:
                self.unsigned_seen += 1
        if m.get_srcSystem() == self.target:
            self.seen.append((time.monotonic(), m.get_type(), signed))
            if len(self.seen) > 20000:
                del self.seen[:10000]
        if m.get_type() == "STATUSTEXT" and m.get_srcSystem() == self.target:
            self._statustext(m)

    def _statustext(self, m) -> None:
        """Record a STATUSTEXT, joining PX4's 50-character chunks (a text that fills the field is
        continued by the next with the same ``id`` and ``chunk_seq`` > 0; PX4's first id is 0)."""
        now, text = time.monotonic(), m.text
        sid, part = int(getattr(m, "id", 0) or 0), int(getattr(m, "chunk_seq", 0) or 0)
        prev = self._chunks.pop(sid, None) if part > 0 else None
        if prev is not None:
            self.statustexts.remove(prev)
            text = prev[2] + text
        entry = (now, m.severity, text)
        self.statustexts.append(entry)
        if len(m.text.encode()) >= 50:
            self._chunks[sid] = entry

    def seen_since(self, t0: float, msg_type: str) -> int:
        """How many ``msg_type`` messages from the vehicle arrived since ``t0`` (monotonic)."""
        return sum(1 for (ts, ty, _s) in self.seen if ts >= t0 and ty == msg_type)

    def signed_since(self, t0: float) -> tuple[int, int]:
        """(signed, unsigned) frames from the vehicle since ``t0`` (monotonic)."""
        got = [sg for (ts, _ty, sg) in self.seen if ts >= t0]
        return sum(got), len(got) - sum(got)

    def recv(self, timeout_s: float):
        """The next message from anyone within ``timeout_s`` (None on timeout)."""
        deadline = time.monotonic() + timeout_s
        while True:
            self._tick()
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            m = self.conn.recv_match(blocking=True, timeout=min(left, 0.2))
            if m is None or m.get_type() == "BAD_DATA":
                continue
            self._seen(m)
            return m

    def wait(self, types: str | tuple[str, ...], pred: Callable[[Any], bool] | None = None, timeout_s: float = 3.0,
             *, from_vehicle: bool = True):
        """The next message of ``types`` (from the target vehicle) satisfying ``pred``; None on timeout."""
        want = (types,) if isinstance(types, str) else tuple(types)
        deadline = time.monotonic() + timeout_s
        while True:
            m = self.recv(deadline - time.monotonic())
            if m is None:
                return None
            if m.get_type() not in want:
                continue
            if from_vehicle and (m.get_srcSystem() != self.target or m.get_srcComponent() != 1):
                continue
            if pred is None or pred(m):
                return m

    def drain(self, seconds: float = 0.0) -> list:
        """Everything received within ``seconds`` (at least what is buffered now)."""
        out, deadline = [], time.monotonic() + seconds
        while True:
            m = self.recv(max(0.0, deadline - time.monotonic()) if seconds else 0.0)
            if m is None:
                return out
            out.append(m)

    def heartbeat(self, timeout_s: float = 10.0, sysid: int | None = None):
        """The vehicle's next HEARTBEAT (an autopilot's: compid 1); sets :attr:`target`."""
        m = self.wait("HEARTBEAT", lambda m: m.autopilot in (3, 12) and (sysid is None or m.get_srcSystem() == sysid),
                      timeout_s, from_vehicle=False)
        if m is None or m.get_srcComponent() != 1:
            if m is None:
                raise TimeoutError(f"{self.url}: no autopilot HEARTBEAT within {timeout_s:g} s")
        self.target = m.get_srcSystem()
        return m

    def texts_since(self, t0: float) -> list[str]:
        return [t for (ts, _sev, t) in self.statustexts if ts >= t0]

    # -- commands
    def command(self, command: int, *params: float, timeout_s: float = 3.0, tries: int = 2) -> int | None:
        """COMMAND_LONG -> its COMMAND_ACK result (None: no ACK after ``tries`` sends)."""
        p = (list(params) + [0.0] * 7)[:7]
        for _ in range(tries):
            self.mav.command_long_send(self.target, 1, command, 0, *p)
            ack = self.wait("COMMAND_ACK", lambda m: m.command == command, timeout_s)
            if ack is not None:
                return int(ack.result)
        return None

    def set_interval(self, msg_id: int, hz: float) -> int | None:
        """MAV_CMD_SET_MESSAGE_INTERVAL (``hz`` 0: the default rate; < 0: off)."""
        interval = 0 if hz == 0 else (-1 if hz < 0 else 1e6 / hz)
        return self.command(511, msg_id, interval)

    # -- mission protocol (no retries beyond the re-requests: a probe observes what happens)
    def upload(self, items, mission_type: int = 0, timeout_s: float = 15.0) -> dict:
        """Send ``items`` (mission_io MissionItem); ``{"ack": result or None, "requests": [kind, ...]}``:
        the MISSION_ACK result and which request message the vehicle used."""
        n = len(items)
        kinds: list[str] = []
        self.mav.mission_count_send(self.target, 1, n, mission_type)
        deadline, last = time.monotonic() + timeout_s, time.monotonic()
        while time.monotonic() < deadline:
            m = self.wait(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"),
                          lambda m: getattr(m, "mission_type", 0) == mission_type, 1.0)
            if m is None:
                if not kinds and time.monotonic() - last > 1.5:
                    self.mav.mission_count_send(self.target, 1, n, mission_type)
                    last = time.monotonic()
                continue
            if m.get_type() == "MISSION_ACK":
                return {"ack": int(m.type), "requests": sorted(set(kinds))}
            kinds.append(m.get_type())
            if 0 <= m.seq < n:
                it = items[m.seq]
                self.mav.mission_item_int_send(self.target, 1, m.seq, it.frame, it.command, 0, it.autocontinue,
                                               it.param1, it.param2, it.param3, it.param4, it.x, it.y,
                                               _f(it.z), mission_type)
        return {"ack": None, "requests": sorted(set(kinds))}

    def count(self, mission_type: int = 0, timeout_s: float = 3.0) -> int | None:
        """MISSION_REQUEST_LIST -> the MISSION_COUNT's count (None: no answer)."""
        self.mav.mission_request_list_send(self.target, 1, mission_type)
        m = self.wait("MISSION_COUNT", lambda m: m.mission_type == mission_type, timeout_s)
        if m is not None:
            self.mav.mission_ack_send(self.target, 1, 0, mission_type)  # end the vehicle's side
        return None if m is None else int(m.count)

    def download(self, mission_type: int = 0, timeout_s: float = 15.0) -> list:
        """The vehicle's items (mission_io MissionItem), MISSION_REQUEST_INT per item."""
        from mission_io.items import MissionItem

        deadline = time.monotonic() + timeout_s
        count = None
        while count is None:
            if time.monotonic() > deadline:
                raise TimeoutError(f"{self.url}: no MISSION_COUNT for type {mission_type}")
            self.mav.mission_request_list_send(self.target, 1, mission_type)
            m = self.wait("MISSION_COUNT", lambda m: m.mission_type == mission_type, 1.0)
            count = None if m is None else m.count
        out = []
        for seq in range(count):
            while True:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"{self.url}: no item {seq} of type {mission_type}")
                self.mav.mission_request_int_send(self.target, 1, seq, mission_type)
                m = self.wait(("MISSION_ITEM_INT", "MISSION_ACK"),
                              lambda m: getattr(m, "mission_type", 0) == mission_type, 0.5)
                if m is None:
                    continue
                if m.get_type() == "MISSION_ACK":
                    raise RuntimeError(f"{self.url}: download ended with MISSION_ACK {m.type} at item {seq}")
                if m.seq != seq:
                    continue
                out.append(MissionItem(seq=m.seq, frame=m.frame, command=m.command, current=m.current,
                                       autocontinue=m.autocontinue, param1=m.param1, param2=m.param2,
                                       param3=m.param3, param4=m.param4, x=m.x, y=m.y, z=m.z,
                                       mission_type=m.mission_type))
                break
        self.mav.mission_ack_send(self.target, 1, 0, mission_type)
        return out

    def clear(self, mission_type: int = 0, timeout_s: float = 3.0) -> int | None:
        self.mav.mission_clear_all_send(self.target, 1, mission_type)
        m = self.wait("MISSION_ACK", lambda m: getattr(m, "mission_type", 0) == mission_type, timeout_s)
        return None if m is None else int(m.type)


def _f(z: float) -> float:
    return float(z)


def item_obs(it) -> dict:
    """A mission item as observations (params as floats, NaN kept: JSON writes NaN)."""
    return {"frame": int(it.frame), "command": int(it.command), "autocontinue": int(it.autocontinue),
            "params": [float(it.param1), float(it.param2), float(it.param3), float(it.param4)],
            "x": int(it.x), "y": int(it.y), "z": float(it.z)}


# ------------------------------------------------------------------------------ targets
@dataclass
class Target:
    """One vehicle a probe runs against."""

    flavour: str
    kind: str  # "mock" / "real"
    links: dict[str, str]  # link name -> URL ("primary" always)
    home: tuple[float, float, float]  # (lat_deg, lon_deg, alt_amsl_m)
    sysid: int = 1
    fleet: Any = None  # the MockFleet (mock targets)
    notes: list[str] = field(default_factory=list)

    def client(self, link: str = "primary", *, signing_key: bytes | None = None, heartbeat: bool = True,
               timeout_s: float = 15.0) -> ProbeClient:
        """A :class:`ProbeClient` on ``link``, with the vehicle's heartbeat already heard."""
        try:
            url = self.links[link]
        except KeyError:
            raise KeyError(f"{self.kind} {self.flavour} target has no link {link!r} (has {sorted(self.links)})") from None
        c = ProbeClient(url, signing_key=signing_key)
        if heartbeat:
            try:
                c.heartbeat(timeout_s, sysid=self.sysid)
            except BaseException:
                c.close()
                raise
        return c


_next_port = [MOCK_PORT_BASE]


def _mock_ports() -> int:
    p = _next_port[0]
    _next_port[0] = p + PORTS_PER_TARGET if p + 2 * PORTS_PER_TARGET <= MOCK_PORT_END else MOCK_PORT_BASE
    return p


def mock_target(flavour: str, home: tuple[float, float, float], **fleet_kw) -> Iterator[Target]:
    """A one-vehicle ``sitl_mock`` fleet of ``flavour`` at ``home``, ready as the real rigs are
    when a test gets them (armable, mission store ready).  Links: ``primary`` = the vehicle's own
    link (ArduCopter SERIAL0, PX4's API link); ``gcs`` = the shared GCS link; ArduPilot also names
    the shared link ``SERIAL1`` / ``SERIAL2`` (the mock has one second link)."""
    import contextlib

    from sitl_mock.testing import mock_fleet

    @contextlib.contextmanager
    def cm():
        base = _mock_ports()
        kw = dict(n_vehicles=1, flavour=flavour, base_port=base, gcs_port=base + 1, homes=[home],
                  arm_delay_s=0.0)
        kw.update(fleet_kw)
        with mock_fleet(**kw) as fleet:
            for v in fleet.vehicles:
                v.missions.refuse_uploads_s = 0.0
                v.missions.home_set_s = 0.0
            links = {"primary": fleet.url(1), "gcs": fleet.gcs_url()}
            if flavour == "ardupilot":
                links.update(SERIAL0=fleet.url(1), SERIAL1=fleet.gcs_url(), SERIAL2=fleet.gcs_url())
            yield Target(flavour=flavour, kind="mock", links=links, home=home, fleet=fleet)

    return cm()


def real_target(flavour: str, urls: list[str], home: tuple[float, float, float] | None, rig=None) -> Target:
    """Vehicle 1 of a real rig (or of SITL named by URL, ports by the rigs' convention)."""
    from gcs_planner.link.url import parse_url

    primary = urls[0]
    links = {"primary": primary}
    if flavour == "ardupilot":
        u = parse_url(primary)
        links.update(SERIAL0=primary, SERIAL1=f"tcp://{u.host}:{u.port + 2}", SERIAL2=f"tcp://{u.host}:{u.port + 3}")
    else:
        links["gcs"] = "udpin://127.0.0.1:14550"
    if home is None:
        with ProbeClient(primary) as c:
            c.heartbeat(15.0)
            c.set_interval(242, 1.0)
            hp = c.wait("HOME_POSITION", None, 10.0)
            if hp is None:
                raise TimeoutError(f"{primary}: no HOME_POSITION")
            home = (hp.latitude * 1e-7, hp.longitude * 1e-7, hp.altitude * 1e-3)
        from tests.sitl.rigs import _distance_m, plan_homes

        plan_home = plan_homes(1)[0]
        if _distance_m(home[:2], plan_home[:2]) < 2.0:
            home = plan_home  # the rigs' home, to the digit (their facts are recorded with it)
    return Target(flavour=flavour, kind="real", links=links, home=home)
