"""The one error tree of gcs-planner.

Every error a user can cause derives from :class:`GcsPlannerError`; the CLI prints ``str(err)``
as one line (no traceback) and exits with ``err.exit_code``::

    GcsPlannerError                 exit 1
    ├── ConfigError                 exit 3  scenario / option is malformed or infeasible to fly
    ├── PlanFileError               exit 4  result JSON / fleet manifest unreadable or malformed
    ├── MissionFormatError          exit 4  .plan / .waypoints malformed (carries path and line/key)
    ├── ZoneFileError               exit 4  a zone / area file (GeoJSON, KML, .plan geoFence) malformed or refused
    ├── LinkError                   exit 5  cannot open / lost a MAVLink link
    │   └── LinkTimeout             exit 5  a bounded wait ran out
    ├── MissionTransferError        exit 6  upload / download / verify failed (vehicle, item, result)
    └── FlightError                 exit 7  live flight aborted (failsafe, refused arm / mode, ...)

Exit code 2 is reserved for command-line usage errors (typer/click), 0 for success and
8 for "ran, but the result is not acceptable" (e.g. a plan with no-fly-zone crossings when the
user asked for ``--strict``).  Non-convergence of an optimizer is *not* an exception: it is
``success=False`` plus a message on the result, as in scipy.
"""

from __future__ import annotations

from pathlib import Path

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_RESULT_UNACCEPTABLE = 8


class GcsPlannerError(Exception):
    """Root of every error gcs-planner raises on purpose."""

    exit_code: int = 1


class ConfigError(GcsPlannerError):
    """A scenario, option or configuration is malformed, inconsistent or cannot be flown.

    ``source`` names the file (or "<embedded:name>"), ``field`` the dotted key, when known.
    """

    exit_code = 3

    def __init__(self, message: str, *, source: str | Path | None = None, field: str | None = None):
        self.source = str(source) if source is not None else None
        self.field = field
        prefix = ""
        if self.source:
            prefix += f"{self.source}: "
        if field:
            prefix += f"{field}: "
        super().__init__(prefix + message)


class PlanFileError(GcsPlannerError):
    """A result JSON or fleet manifest cannot be read or is malformed."""

    exit_code = 4

    def __init__(self, message: str, *, path: str | Path | None = None, key: str | None = None):
        self.path = str(path) if path is not None else None
        self.key = key
        prefix = f"{self.path}: " if self.path else ""
        if key:
            prefix += f"{key}: "
        super().__init__(prefix + message)


class MissionFormatError(GcsPlannerError):
    """A mission file (.plan JSON, QGC WPL 110) is malformed.

    Carries ``path`` and the 1-based ``line`` (WPL) or the JSON ``key`` path (.plan).
    """

    exit_code = 4

    def __init__(
        self,
        message: str,
        *,
        path: str | Path | None = None,
        line: int | None = None,
        key: str | None = None,
    ):
        self.path = str(path) if path is not None else None
        self.line = line
        self.key = key
        where = self.path or "<string>"
        if line is not None:
            where += f":{line}"
        if key:
            where += f": {key}"
        super().__init__(f"{where}: {message}")


class ZoneFileError(GcsPlannerError):
    """A zone or area file (GeoJSON, KML, a ``.plan``'s geoFence) is malformed, or holds a zone
    that cannot be used (a polygon crossing the antimeridian, self-intersecting, ...).

    Carries ``path`` and ``feature`` ("feature 3 'stadium'", "geoFence.polygons[1]")."""

    exit_code = 4

    def __init__(self, message: str, *, path: str | Path | None = None, feature: str | None = None):
        self.path = str(path) if path is not None else None
        self.feature = feature
        prefix = f"{self.path}: " if self.path else ""
        if feature:
            prefix += f"{feature}: "
        super().__init__(prefix + message)


class LinkError(GcsPlannerError):
    """A MAVLink link cannot be opened, or was lost."""

    exit_code = 5


class LinkTimeout(LinkError):
    """A bounded wait on a link ran out (what was awaited is in the message)."""


class MissionTransferError(GcsPlannerError):
    """A mission-protocol transfer failed: names the vehicle, mission type, item and result."""

    exit_code = 6

    def __init__(
        self,
        message: str,
        *,
        sysid: int | None = None,
        mission_type: str | None = None,
        seq: int | None = None,
        result: str | None = None,
    ):
        self.sysid = sysid
        self.mission_type = mission_type
        self.seq = seq
        self.result = result
        parts = []
        if sysid is not None:
            parts.append(f"vehicle sysid {sysid}")
        if mission_type:
            parts.append(mission_type)
        if seq is not None:
            parts.append(f"item {seq}")
        prefix = (", ".join(parts) + ": ") if parts else ""
        super().__init__(prefix + message)


class FlightError(GcsPlannerError):
    """Live flight was aborted: a refused arm or mode change, a failsafe, a lost vehicle."""

    exit_code = 7
