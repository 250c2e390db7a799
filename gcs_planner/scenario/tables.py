"""Typed, key-checked access to the tables of a parsed TOML tree (the scenario reader's rules).

:class:`_Table` wraps one table: every getter checks the type and records the key as used, and
:meth:`_Table.done` rejects the keys nobody asked for; every problem is a
:class:`~gcs_planner.errors.ConfigError` naming the source and the dotted key.  Shared by the
scenario reader, the geographic pre-pass and the zones files.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

from gcs_planner.errors import ConfigError
from gcs_planner.scenario.schema import _rewrap

__all__ = ["_MISSING", "_Table", "_tname"]

_MISSING = object()


class _Table:
    """Typed, key-checked access to one TOML table; ``path`` is its dotted key ('' at the top)."""

    def __init__(self, tree: Any, path: str, source: str):
        self.path = path
        self.source = source
        if not isinstance(tree, Mapping):
            raise ConfigError(f"must be a table, got {type(tree).__name__}", source=source, field=path or None)
        self.tree = tree
        self.used: set[str] = set()

    def key(self, k: str) -> str:
        return f"{self.path}.{k}" if self.path else k

    def error(self, k: str, message: str) -> ConfigError:
        return ConfigError(message, source=self.source, field=self.key(k))

    def has(self, k: str) -> bool:
        return k in self.tree

    def raw(self, k: str, default: Any = _MISSING) -> Any:
        self.used.add(k)
        if k not in self.tree:
            if default is _MISSING:
                where = f"[{self.path}]" if self.path else "the top level"
                raise self.error(k, f"missing required key {k!r} in {where}")
            return default
        return self.tree[k]

    def number(self, k: str, default: Any = _MISSING) -> Any:
        v = self.raw(k, default)
        if v is default and default is not _MISSING:
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(k, f"must be a number, got {_tname(v)} {v!r}")
        try:
            return float(v)
        except OverflowError:
            raise self.error(k, f"must be a number a float can hold, got an integer of {len(str(abs(v)))} digits") from None

    def integer(self, k: str, default: Any = _MISSING) -> Any:
        v = self.raw(k, default)
        if v is default and default is not _MISSING:
            return v
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(k, f"must be an integer, got {_tname(v)} {v!r}")
        return v

    def string(self, k: str, default: Any = _MISSING) -> Any:
        v = self.raw(k, default)
        if v is default and default is not _MISSING:
            return v
        if not isinstance(v, str):
            raise self.error(k, f"must be a string, got {_tname(v)} {v!r}")
        return v

    def numbers(self, k: str, length: int | None = None, default: Any = _MISSING) -> Any:
        v = self.raw(k, default)
        if v is default and default is not _MISSING:
            return v
        if not isinstance(v, (list, tuple)) or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v):
            raise self.error(k, f"must be an array of numbers, got {_tname(v)} {v!r}")
        if length is not None and len(v) != length:
            raise self.error(k, f"must have {length} numbers, got {len(v)}")
        try:
            return tuple(float(x) for x in v)
        except OverflowError:
            raise self.error(k, "holds an integer too large for a float") from None

    def points(self, k: str, default: Any = _MISSING) -> Any:
        """An array of [x, y] number pairs (a ring) as a tuple of float pairs."""
        v = self.raw(k, default)
        if v is default and default is not _MISSING:
            return v
        return _points(v, self, k)

    def rings(self, k: str, default: Any = _MISSING) -> Any:
        """An array of rings (each an array of [x, y] pairs)."""
        v = self.raw(k, default)
        if v is default and default is not _MISSING:
            return v
        if not isinstance(v, (list, tuple)):
            raise self.error(k, f"must be an array of rings [[[x, y], ...], ...], got {_tname(v)}")
        return tuple(_points(r, self, f"{k}[{i}]") for i, r in enumerate(v))

    def table(self, k: str, default: Any = _MISSING) -> "_Table":
        v = self.raw(k, default)
        if v is not _MISSING and v is default:
            return _Table({}, self.key(k), self.source)
        if not isinstance(v, Mapping):
            raise self.error(k, f"must be a table [{self.key(k)}], got {_tname(v)}")
        return _Table(v, self.key(k), self.source)

    def tables(self, k: str) -> list["_Table"]:
        v = self.raw(k, [])
        if not isinstance(v, (list, tuple)):
            raise self.error(k, f"must be an array of tables [[{self.key(k)}]], got {_tname(v)}")
        return [_Table(t, f"{self.key(k)}[{i}]", self.source) for i, t in enumerate(v)]

    def done(self) -> None:
        """Reject keys nobody asked for."""
        extra = [k for k in self.tree if k not in self.used]
        if extra:
            where = f"section [{self.path}]" if self.path else "the top level"
            allowed = ", ".join(sorted(self.used))
            raise self.error(extra[0], f"unknown key {extra[0]!r} in {where} (allowed: {allowed})")

    def build(self, factory: Callable[..., Any], **kwargs: Any) -> Any:
        """``factory(**kwargs)`` with its ConfigErrors placed under this table's key and source."""
        self.done()
        try:
            return factory(**kwargs)
        except ConfigError as err:
            raise _rewrap(err, self.path or None, self.source) from None


def _points(v: Any, t: _Table, k: str) -> tuple[tuple[float, float], ...]:
    if not isinstance(v, (list, tuple)):
        raise t.error(k, f"must be an array of [x, y] points, got {_tname(v)} {v!r}")
    out = []
    for i, p in enumerate(v):
        if (not isinstance(p, (list, tuple)) or len(p) != 2
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in p)):
            raise t.error(f"{k}[{i}]", f"must be [x, y] (two numbers), got {p!r}")
        try:
            out.append((float(p[0]), float(p[1])))
        except OverflowError:
            raise t.error(f"{k}[{i}]", "holds an integer too large for a float") from None
    return tuple(out)


def _tname(v: Any) -> str:
    return {bool: "boolean", int: "integer", float: "float", str: "string", list: "array",
            dict: "table"}.get(type(v), type(v).__name__)
