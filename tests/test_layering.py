"""The layering of docs/architecture.md holds: no module imports from a layer below its own.

The layers are read from the ```layers block of docs/architecture.md (so the doc and the check
cannot drift apart); every ``import`` / ``from ... import`` of every module of gcs_planner,
mission_io and sitl_mock is checked, at module level and inside functions alike.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("gcs_planner", "mission_io", "sitl_mock")


def read_layers() -> list[tuple[str, list[str]]]:
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    m = re.search(r"```layers\n(.*?)```", text, re.S)
    assert m, "docs/architecture.md has no ```layers block"
    layers = []
    for line in m.group(1).strip().splitlines():
        name, _, mods = line.partition(":")
        layers.append((name.strip(), mods.split()))
    return layers


def layer_of(module: str, layers: list[tuple[str, list[str]]]) -> int | None:
    best: tuple[int, int] | None = None  # (prefix length, layer index): the longest prefix wins
    for i, (_, mods) in enumerate(layers):
        for m in mods:
            if module == m or module.startswith(m + "."):
                if best is None or len(m) > best[0]:
                    best = (len(m), i)
    return None if best is None else best[1]


def imports_of(path: Path, module: str) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    pkg = module.rsplit(".", 1)[0] if path.name != "__init__.py" else module
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out.append((node.lineno, target))
            out += [(node.lineno, f"{target}.{a.name}") for a in node.names]
    return out


def modules():
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            yield path, ".".join(parts)


def test_every_module_has_a_layer():
    layers = read_layers()
    missing = [m for _, m in modules() if layer_of(m, layers) is None and m not in PACKAGES
               and not m.endswith("__main__")]
    assert missing == []


def test_no_import_reaches_a_lower_layer():
    layers = read_layers()
    bad = []
    for path, mod in modules():
        if mod.endswith("__main__"):
            continue  # entry points (python -m ...) call the CLI
        mine = layer_of(mod, layers)
        if mine is None:
            continue
        for line, target in imports_of(path, mod):
            theirs = layer_of(target, layers)
            if theirs is not None and theirs > mine:
                bad.append(f"{path.relative_to(ROOT)}:{line} ({layers[mine][0]}) imports {target} "
                           f"({layers[theirs][0]})")
    assert bad == []


def test_the_check_sees_a_violation():
    """The checker itself: an import from a lower layer is found (guards against a vacuous pass)."""
    layers = read_layers()
    assert layer_of("gcs_planner.cli.app", layers) > layer_of("gcs_planner.planner", layers)
    assert layer_of("gcs_planner.scenario.schema", layers) == layer_of("gcs_planner.scenario", layers)
    assert layer_of("gcs_planner.plan_file", layers) == 0  # not taken for gcs_planner.plan
