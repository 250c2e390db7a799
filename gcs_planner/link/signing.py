"""MAVLink 2 message signing for every link gcs-planner opens (and for ``sitl_mock``).

The spec (mavlink.io "Message Signing"): a signed frame carries 13 more bytes, ``link_id`` (1),
``timestamp`` (6, little-endian, 10-us units since 2015-01-01 00:00 UTC) and ``signature`` (6) =
the first 6 bytes of SHA-256(secret_key + header + payload + CRC + link_id + timestamp).  A
receiver keeps the last timestamp of every stream (link_id, sysid, compid) and accepts a frame
only if its signature matches and its timestamp is newer than the stream's (replay protection);
a new stream is accepted if its timestamp is at most 60 s behind the receiver's own.

pymavlink packs signed frames itself (``MAVLink.signing``); the receive check here replaces its
``check_signature`` because pymavlink records a stream's timestamp *before* comparing the
signature (a badly signed frame with a future timestamp would lock the stream) and drops
rejected frames without saying which sysid sent them.  :class:`Verifier` does the C library's
order (signature first, then the timestamp, then the update) and counts per source sysid, so a
tool can say "vehicle 1 signs with a different key" instead of timing out.

Key files hold the 32-byte secret: 32 raw bytes, or 64 hex digits (an optional trailing newline);
:func:`write_new_key` writes 64 hex digits and a newline, mode 0600, atomically.  A key file
readable or writable by group or others is refused (:func:`load_key`).
"""

from __future__ import annotations

import hashlib
import hmac
import itertools
import os
import secrets
import stat
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gcs_planner.errors import ConfigError

SIGNING_KEY_ENV = "GCS_SIGNING_KEY"  # environment variable naming the key file
KEY_LEN = 32  # secret key [bytes]
EPOCH_2015_S = 1420070400  # 2015-01-01 00:00:00 UTC as a Unix time [s]
NEW_STREAM_WINDOW = 60 * 100_000  # a new stream may lag our timestamp by 60 s [10 us]
IFLAG_SIGNED = 0x01  # MAVLINK_IFLAG_SIGNED in incompat_flags
SIGNATURE_LEN = 13  # link_id + timestamp + signature [bytes]

_link_ids = itertools.count(1)
_link_lock = threading.Lock()


def signing_timestamp(now_s: float | None = None) -> int:
    """The MAVLink signing clock: 10-us units since 2015-01-01 UTC (``now_s``: Unix time [s])."""
    t = time.time() if now_s is None else now_s
    return max(0, int((t - EPOCH_2015_S) * 100_000))


def next_link_id() -> int:
    """A fresh link id (1..255) for the next link this process opens (wraps after 255)."""
    with _link_lock:
        return (next(_link_ids) - 1) % 255 + 1


# ----------------------------------------------------------------------------------- key files
def parse_key(data: bytes, source: str = "<key>") -> bytes:
    """Key file bytes -> the 32-byte secret (32 raw bytes, or 64 hex digits + optional newline)."""
    if len(data) == KEY_LEN:
        key = data
    else:
        text = data.rstrip(b"\r\n")
        try:
            key = bytes.fromhex(text.decode("ascii")) if len(text) == 2 * KEY_LEN else b""
        except (UnicodeDecodeError, ValueError):
            key = b""
        if len(key) != KEY_LEN:
            raise ConfigError(f"not a signing key: expected 32 raw bytes or 64 hex digits, got {len(data)} bytes",
                              source=source)
    if key == bytes(KEY_LEN):
        raise ConfigError("the key is all zeros (SETUP_SIGNING with a zero key disables signing)", source=source)
    return key


def load_key(path: str | Path) -> bytes:
    """Read a key file; ConfigError (one line naming the file) if missing, open to others or malformed."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError as exc:
        raise ConfigError(f"cannot read the signing key ({exc.strerror})", source=p) from None
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError("the signing key is not a regular file", source=p)
    if st.st_mode & 0o077:
        raise ConfigError(f"the signing key is readable or writable by group/others (mode "
                          f"{stat.S_IMODE(st.st_mode):04o}): chmod 600 {p}", source=p)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read the signing key ({exc.strerror})", source=p) from None
    return parse_key(data, str(p))


def key_text(key: bytes) -> str:
    """The file form of a key: 64 lower-case hex digits and a newline."""
    return key.hex() + "\n"


def write_key(path: str | Path, key: bytes, *, force: bool = False) -> Path:
    """Write ``key`` to ``path`` (0600, atomically: a 0600 temp file, then rename); refuses to
    overwrite an existing file unless ``force``."""
    p = Path(path)
    if len(key) != KEY_LEN:
        raise ConfigError(f"a signing key has {KEY_LEN} bytes, got {len(key)}", source=p)
    if p.exists() and not force:
        raise ConfigError("exists; pass --force to replace it", source=p)
    tmp = p.with_name(f".{p.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        raise ConfigError(f"cannot write the signing key ({exc.strerror})", source=p) from None
    try:
        with os.fdopen(fd, "w", encoding="ascii") as f:
            f.write(key_text(key))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ConfigError(f"cannot write the signing key ({exc.strerror})", source=p) from None
    return p


def write_new_key(path: str | Path, *, force: bool = False) -> bytes:
    """A new random key (``secrets.token_bytes``) written to ``path``; returns it."""
    key = secrets.token_bytes(KEY_LEN)
    write_key(path, key, force=force)
    return key


@dataclass(frozen=True, slots=True)
class SigningConfig:
    """What a link signs with: the secret (never printed), whether unsigned input is accepted, and
    where the key came from (for messages)."""

    key: bytes = field(repr=False)
    allow_unsigned: bool = False
    source: str = "<key>"

    @classmethod
    def from_file(cls, path: str | Path, *, allow_unsigned: bool = False) -> "SigningConfig":
        return cls(key=load_key(path), allow_unsigned=allow_unsigned, source=str(path))


# ----------------------------------------------------------------------------------- checking
@dataclass(frozen=True, slots=True, kw_only=True)
class SigningCounts:
    """Incoming messages by verdict [count]."""

    signed_ok: int = 0  # signature and timestamp good: accepted
    unsigned_accepted: int = 0  # unsigned, accepted (allow_unsigned)
    unsigned_dropped: int = 0  # unsigned, dropped
    bad_signature: int = 0  # signed with another key (or corrupted): dropped
    replayed: int = 0  # good signature, timestamp not newer than the stream's (or > 60 s old): dropped

    @property
    def dropped(self) -> int:
        return self.unsigned_dropped + self.bad_signature + self.replayed

    def describe(self) -> str:
        """``"3 unsigned dropped, 1 bad signature, ..."``; empty when nothing was dropped or let through."""
        parts = [f"{n} {what}" for n, what in ((self.unsigned_dropped, "unsigned dropped"),
                                               (self.bad_signature, "bad signature dropped"),
                                               (self.replayed, "replayed dropped"),
                                               (self.unsigned_accepted, "unsigned accepted")) if n]
        return ", ".join(parts)

    def __add__(self, other: "SigningCounts") -> "SigningCounts":
        return SigningCounts(**{k: getattr(self, k) + getattr(other, k) for k in self.__slots__})


def is_signed_frame(msg: Any) -> bool:
    """Whether a parsed message arrived as a signed MAVLink 2 frame (pymavlink parses signed frames
    without checking them when it has no key; ``get_signed()`` is only set by its own check)."""
    try:
        return bool(msg.get_header().incompat_flags & IFLAG_SIGNED)
    except AttributeError:
        return False


class Verifier:
    """One receiver's signature check: per-stream timestamps, counters per verdict and per source
    sysid.  Call :meth:`verdict` from the one thread that parses; the readers (:meth:`counts`,
    :meth:`sysids`, :meth:`problem`) may run in another."""

    def __init__(self, key: bytes, *, allow_unsigned: bool = False, timestamp: int | None = None):
        self.key = key
        self.allow_unsigned = allow_unsigned
        self.timestamp = signing_timestamp() if timestamp is None else int(timestamp)  # ours [10 us]
        self.streams: dict[tuple[int, int, int], int] = {}  # (link_id, sysid, compid) -> timestamp
        self._counts: Counter = Counter()
        self._lock = threading.Lock()  # guards the two counters against readers in other threads
        self.by_sysid: dict[int, Counter] = {}  # autopilot (compid 1) sysid -> verdict -> count

    def check_frame(self, buf: bytes | bytearray, src_sys: int, src_comp: int) -> str:
        """Verdict on one signed frame: ``"signed_ok"``, ``"bad_signature"`` or ``"replayed"``."""
        if len(buf) < SIGNATURE_LEN + 12:
            return "bad_signature"
        link_id = buf[-SIGNATURE_LEN]
        ts = int.from_bytes(buf[-12:-6], "little")
        want = hashlib.sha256(self.key + bytes(buf[:-6])).digest()[:6]
        if not hmac.compare_digest(want, bytes(buf[-6:])):
            return "bad_signature"
        stream = (link_id, src_sys, src_comp)
        last = self.streams.get(stream)
        self.timestamp = max(self.timestamp, signing_timestamp())
        if (last is not None and ts <= last) or (last is None and ts + NEW_STREAM_WINDOW < self.timestamp):
            return "replayed"
        self.streams[stream] = ts
        self.timestamp = max(self.timestamp, ts)
        return "signed_ok"

    def verdict(self, msg: Any) -> str:
        """Verdict on a parsed message (its raw frame is ``msg.get_msgbuf()``); counted."""
        src = msg.get_srcSystem()
        if is_signed_frame(msg):
            v = self.check_frame(msg.get_msgbuf(), src, msg.get_srcComponent())
        else:
            v = "unsigned_accepted" if self.allow_unsigned else "unsigned_dropped"
        with self._lock:
            self._counts[v] += 1
            if msg.get_srcComponent() == 1:  # MAV_COMP_ID_AUTOPILOT1: what problem() reports on
                self.by_sysid.setdefault(src, Counter())[v] += 1
        return v

    def accept(self, msg: Any) -> bool:
        """Whether to act on ``msg`` (counted either way)."""
        return self.verdict(msg) in ("signed_ok", "unsigned_accepted")

    def counts(self) -> SigningCounts:
        with self._lock:
            return SigningCounts(**{k: self._counts.get(k, 0) for k in SigningCounts.__slots__})

    def sysids(self) -> list[int]:
        """The autopilot sysids heard (any verdict), sorted."""
        with self._lock:
            return sorted(self.by_sysid)

    def problem(self, sysid: int) -> str | None:
        """Why nothing from vehicle ``sysid`` got through, if that is the reason (None otherwise)."""
        with self._lock:
            c = Counter(self.by_sysid.get(sysid, ()))
        if not c or c["signed_ok"] or c["unsigned_accepted"]:
            return None
        if c["bad_signature"]:
            return f"vehicle {sysid} signs its messages with a different key: check --signing-key"
        if c["unsigned_dropped"]:
            return (f"vehicle {sysid} does not sign its messages: install the key (gcs-planner key install) "
                    f"or pass --allow-unsigned")
        if c["replayed"]:
            return f"vehicle {sysid}: every message from it was a replay (old signing timestamps)"
        return None


def unsigned_problem(sysid: int) -> str:
    """The one line for a vehicle that signs when we have no key."""
    return f"vehicle {sysid} signs its messages: pass --signing-key"


def install(mav: Any, config: SigningConfig, *, link_id: int | None = None) -> Verifier:
    """Sign every message ``mav`` (a pymavlink ``MAVLink``) packs, and check every one it parses
    with a :class:`Verifier`: rejected frames raise ``MAVError("Invalid signature")`` from the
    parser (as pymavlink's own check does), after being counted."""
    s = mav.signing
    ver = Verifier(config.key, allow_unsigned=config.allow_unsigned)
    s.secret_key = config.key
    s.sign_outgoing = True
    s.link_id = next_link_id() if link_id is None else link_id
    s.timestamp = ver.timestamp
    # pymavlink's own check accepts everything; the decode hook below decides
    s.allow_unsigned_callback = lambda _mav, _msg_id: True
    mav.check_signature = lambda _buf, _sys, _comp: True
    orig_decode = mav.decode
    error = sys.modules[type(mav).__module__].MAVError  # the dialect's own error class

    def decode(msgbuf: bytearray) -> Any:
        msg = orig_decode(msgbuf)
        if not ver.accept(msg):
            raise error("Invalid signature")
        s.timestamp = max(s.timestamp, ver.timestamp)
        return msg

    mav.decode = decode
    return ver


def refresh_timestamp(mav: Any) -> None:
    """Keep ``mav``'s outgoing signing timestamp at least the clock (pymavlink only adds 1 per
    message, so a quiet link would fall behind and a receiver's new-stream window refuse it)."""
    s = mav.signing
    if s.sign_outgoing:
        s.timestamp = max(s.timestamp, signing_timestamp())


def sign_outgoing(mav: Any, key: bytes | None, link_id: int, timestamp: int = 0) -> None:
    """Make ``mav`` sign what it packs with ``key`` (None: stop signing) as ``link_id``, with a
    timestamp at least ``timestamp`` and the clock.  Parsing is not affected (see :class:`Verifier`)."""
    s = mav.signing
    if key is None:
        s.secret_key, s.sign_outgoing, s.link_id, s.timestamp = None, False, 0, 0
        return
    if s.secret_key != key or s.link_id != link_id:
        s.secret_key, s.sign_outgoing, s.link_id = key, True, link_id
    s.timestamp = max(s.timestamp, timestamp, signing_timestamp())
