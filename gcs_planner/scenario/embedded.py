"""The embedded scenarios (package data ``embedded/NAME.toml``) and :func:`load_scenario`.

:func:`load_scenario` takes an embedded name or a path to a ``.toml`` file; it is the one loader
every command uses.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Iterator

from gcs_planner.errors import ConfigError
from gcs_planner.scenario.reader import embedded_dir, parse_toml
from gcs_planner.scenario.schema import DEFAULT_SCENARIO, Scenario

__all__ = ["embedded_dir", "embedded_names", "list_scenarios", "load_scenario", "scenario_toml_text"]

def _embedded_files() -> Iterator[Path]:
    yield from sorted(p for p in embedded_dir().glob("*.toml") if p.is_file())


def embedded_names() -> list[str]:
    """Sorted names of the embedded scenarios."""
    return [p.stem for p in _embedded_files()]


def _resolve(name_or_path: str | Path) -> tuple[str, str, Path]:
    """(toml text, source, base dir) for an embedded name or a path."""
    s = str(name_or_path)
    embedded = embedded_dir() / f"{s}.toml"
    if not isinstance(name_or_path, Path) and "/" not in s and not s.endswith(".toml") and embedded.is_file():
        return embedded.read_text(encoding="utf-8"), f"<embedded:{s}>", embedded_dir()
    p = Path(name_or_path)
    if p.suffix == ".toml" or isinstance(name_or_path, Path) or "/" in s:
        if not p.is_file():
            raise ConfigError(f"scenario file not found: {p}", source=str(p))
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"cannot read scenario file: {exc}", source=str(p)) from None
        return text, str(p), p.resolve().parent
    raise ConfigError(
        f"unknown scenario {s!r}; embedded scenarios: {', '.join(embedded_names())} (or give a path to a .toml)"
    )


def load_scenario(name_or_path: str | Path = DEFAULT_SCENARIO) -> Scenario:
    """Load and validate an embedded scenario by name, or a scenario TOML file by path."""
    text, source, base = _resolve(name_or_path)
    return Scenario.from_dict(parse_toml(text, source), source, base_dir=base)


def scenario_toml_text(name_or_path: str | Path) -> str:
    """The TOML text of an embedded scenario (or a file), unparsed."""
    return _resolve(name_or_path)[0]


def list_scenarios() -> list[tuple[str, str]]:
    """(name, one-line description) of every embedded scenario, sorted by name.

    Reads only the TOML (no validation, no terrain files), so it is cheap.
    """
    out = []
    for p in _embedded_files():
        try:
            tree = tomllib.loads(p.read_text(encoding="utf-8"))
            desc = str(tree.get("description", "")).strip().splitlines()[0] if tree.get("description") else ""
        except tomllib.TOMLDecodeError:
            desc = "(invalid TOML)"
        out.append((p.stem, desc))
    return out
