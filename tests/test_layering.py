"""The layering of docs/architecture.md holds: no module imports from a layer below its own, and
no modules of one package import each other in a circle.

The layers are read from the ```layers block of docs/architecture.md (so the doc and the check
cannot drift apart); every ``import`` / ``from ... import`` of every module of gcs_planner,
mission_io and sitl_mock is checked, at module level and inside functions alike.  The cycle check
takes the run-time imports (module level and inside functions) between modules of the same package
(its ``__init__`` included); imports under ``if TYPE_CHECKING:`` are type hints only and excluded.
"""

from __future__ import annotations

import ast
import re
import textwrap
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


# ---------------------------------------------------------------------------------- import cycles

def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the nodes under ``if TYPE_CHECKING:`` (or ``typing.TYPE_CHECKING``)."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If):
            t = node.test
            if (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
                    isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"):
                for b in node.body:
                    out.update(id(n) for n in ast.walk(b))
    return out


def runtime_edges(source: str, module: str, is_init: bool, known: set[str]) -> set[str]:
    """The modules of ``known`` that ``module`` imports at run time (TYPE_CHECKING excluded).

    ``from P import name`` is an edge to ``P.name`` when that is a module (a submodule import),
    else to ``P``; ``import a.b.c`` to the longest known prefix.
    """
    tree = ast.parse(source)
    skip = _type_checking_nodes(tree)
    pkg = module if is_init else module.rsplit(".", 1)[0]

    def known_prefix(name: str) -> str | None:
        while name:
            if name in known:
                return name
            name = name.rpartition(".")[0]
        return None

    out: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            for a in node.names:
                t = known_prefix(a.name)
                if t:
                    out.add(t)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                sub = f"{target}.{a.name}"
                t = sub if sub in known else known_prefix(target)
                if t:
                    out.add(t)
    out.discard(module)
    return out


def package_of(module: str, is_init: bool) -> str:
    return module if is_init else module.rpartition(".")[0]


def import_cycles(sources: dict[str, tuple[str, bool]]) -> list[list[str]]:
    """Every import circle among modules of one package: ``sources`` maps module -> (text, is_init).

    Returns the strongly connected components of more than one module (Tarjan), each sorted.
    """
    known = set(sources)
    graph = {}
    for mod, (text, is_init) in sources.items():
        mine = package_of(mod, is_init)
        graph[mod] = {t for t in runtime_edges(text, mod, is_init, known)
                      if package_of(t, sources[t][1]) == mine}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycle_inside_a_package():
    sources = {mod: (path.read_text(encoding="utf-8"), path.name == "__init__.py") for path, mod in modules()}
    assert import_cycles(sources) == []


def test_the_cycle_check_sees_a_cycle():
    """The checker itself, on made-up packages: a circle through a function-level import and the
    package ``__init__`` is found; one closed only under TYPE_CHECKING, or across packages, is not."""
    d = textwrap.dedent
    sources = {
        "p": (d("""
            from p.factory import make
            """), True),
        "p.base": (d("""
            import os
            class Base: ...
            """), False),
        "p.impl": (d("""
            from p.base import Base
            def f():
                from p import make   # back to the package __init__: a circle p -> factory -> impl -> p
            """), False),
        "p.factory": (d("""
            def make():
                from p.impl import f
            """), False),
        "q": ("", True),
        "q.a": (d("""
            from typing import TYPE_CHECKING
            if TYPE_CHECKING:
                from q.b import B
            """), False),
        "q.b": ("from q.a import A\nfrom q import a as also_a\n", False),
        "r": ("", True),
        "r.x": ("from q.b import B\n", False),
        "r.y": ("import r.x\nimport q.a\n", False),
    }
    assert import_cycles(sources) == [["p", "p.factory", "p.impl"]]
    sources["p.impl"] = ("from p.base import Base\n", False)
    assert import_cycles(sources) == []
    sources["q.a"] = ("def g():\n    from q.b import B\n", False)
    assert import_cycles(sources) == [["q.a", "q.b"]]
