"""Dependencies point one way: dock_common -> dock_bag -> dock_ros2cli -> dock_foxglove ->
dock_sim -> dock_controller -> dock_tools.

A module may import its own package and the packages before it in :data:`LAYERS`, never
one after it; dock_msgs (interfaces only) may be imported anywhere. The imports are read
from the source with :mod:`ast`, every statement in the module (inside functions, methods
and ``if`` blocks too, where a lazy import hides from readers and linters), plus
``importlib.import_module("...")`` and ``__import__("...")`` calls with a literal name. A
package under ros2_ws/src that is not in the list fails the test until it is placed there,
and every dock package a package imports is declared in its package.xml.
"""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "ros2_ws" / "src"
#: The layers, lowest first: each may import the ones before it. The ROS infrastructure
#: (the bag library with its recorder and player, the ``ros2`` verbs, the Foxglove bridge)
#: sits below the physics: it knows nothing of the mechanism, and the `dock` commands on
#: top use all of it.
LAYERS: tuple[str, ...] = (
    "dock_common",
    "dock_bag",
    "dock_ros2cli",
    "dock_foxglove",
    "dock_sim",
    "dock_controller",
    "dock_tools",
)
#: Packages any layer may import (interfaces, no code of ours).
ANYWHERE: frozenset[str] = frozenset({"dock_msgs"})
#: Upward imports allowed, as (importing module, imported module): none (issue 22 step 1).
KNOWN_UPWARD: frozenset[tuple[str, str]] = frozenset()
DEPEND_TAGS = ("depend", "exec_depend", "build_depend", "build_export_depend")


@dataclass(frozen=True)
class Import:
    module: str  # the importing module, e.g. dock_controller.closed_loop
    target: str  # the imported module, e.g. dock_tools.evaluation
    line: int
    path: Path

    @property
    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def python_packages() -> list[str]:
    """The Python packages of ros2_ws/src: <pkg>/<pkg>/__init__.py."""
    return sorted(
        p.parent.name for p in SRC.glob("*/*/__init__.py") if p.parent.parent.name == p.parent.name
    )


def modules(package: str) -> Iterator[tuple[str, Path]]:
    """(dotted name, path) of every module of a package."""
    base = SRC / package
    for path in sorted((base / package).rglob("*.py")):
        parts = list(path.relative_to(base).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        yield ".".join(parts), path


def _absolute(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute module an ``ImportFrom`` names (relative imports resolved)."""
    if node.level == 0:
        return node.module or ""
    parts = module.split(".")
    if not is_package:
        parts = parts[:-1]
    parts = parts[: len(parts) - (node.level - 1)]
    return ".".join([*parts, node.module] if node.module else parts)


def imports_of(module: str, path: Path) -> list[Import]:
    """Every module that ``module`` imports, wherever the statement is, in line order."""
    return sorted(_walk(module, path), key=lambda found: found.line)


def _walk(module: str, path: Path) -> Iterator[Import]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Import(module, alias.name, node.lineno, path)
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(module, is_package, node)
            for alias in node.names:
                # `from pkg import sub` may name a submodule: keep the longest name, the
                # package is what the layer check reads.
                target = f"{base}.{alias.name}" if alias.name != "*" else base
                yield Import(module, target, node.lineno, path)
        elif isinstance(node, ast.Call) and _is_dynamic_import(node.func):
            first = node.args[0] if node.args else None
            if isinstance(first, ast.Constant) and isinstance(first.value, str):
                yield Import(module, first.value.split(":", 1)[0], node.lineno, path)


def _is_dynamic_import(func: ast.expr) -> bool:
    if isinstance(func, ast.Attribute):
        return func.attr == "import_module"
    return isinstance(func, ast.Name) and func.id in ("import_module", "__import__")


def all_imports() -> list[Import]:
    return [
        found
        for package in python_packages()
        for module, path in modules(package)
        for found in imports_of(module, path)
    ]


def top(name: str) -> str:
    return name.split(".", 1)[0]


def is_upward(found: Import) -> bool:
    own, other = top(found.module), top(found.target)
    if other == own or other in ANYWHERE or other not in LAYERS:
        return False
    return LAYERS.index(other) > LAYERS.index(own)


def _known(found: Import) -> bool:
    return any(
        found.module == module and (found.target == target or found.target.startswith(target + "."))
        for module, target in KNOWN_UPWARD
    )


def test_every_package_has_a_place() -> None:
    placed = set(LAYERS) | ANYWHERE
    unplaced = [p for p in python_packages() if p not in placed]
    assert not unplaced, f"place these packages in LAYERS (or ANYWHERE): {unplaced}"
    assert set(LAYERS) <= set(python_packages())


def test_no_upward_import() -> None:
    upward = [f for f in all_imports() if is_upward(f)]
    unexpected = [f"{f.where}: {f.module} imports {f.target}" for f in upward if not _known(f)]
    assert not unexpected, (
        "imports against the layer order " + " -> ".join(LAYERS) + ":\n" + ("\n".join(unexpected))
    )
    stale = [
        pair
        for pair in sorted(KNOWN_UPWARD)
        if not any(
            _known(f) and (f.module, top(f.target)) == (pair[0], top(pair[1])) for f in upward
        )
    ]
    assert not stale, f"KNOWN_UPWARD lists imports that are gone; remove them: {stale}"


def declared(package: str) -> set[str]:
    root = ET.parse(SRC / package / "package.xml").getroot()
    return {(e.text or "").strip() for tag in DEPEND_TAGS for e in root.iter(tag)}


@pytest.mark.parametrize("package", [p for p in LAYERS if (SRC / p / "package.xml").exists()])
def test_imported_dock_packages_are_declared(package: str) -> None:
    ours = set(LAYERS) | ANYWHERE
    needed = {
        (top(f.target), f.where)
        for f in all_imports()
        if top(f.module) == package
        and top(f.target) in ours
        and top(f.target) != package
        and not _known(f)
    }
    missing = sorted({name for name, _ in needed} - declared(package))
    assert not missing, f"{package}/package.xml does not declare {missing}: " + ", ".join(
        sorted(where for name, where in needed if name in missing)
    )


def test_the_reader_finds_imports_inside_functions(tmp_path: Path) -> None:
    """The reader sees what a lazy import hides: inside a function, relative, dynamic."""
    path = tmp_path / "mod.py"
    path.write_text(
        "import os\n"
        "def f():\n"
        "    from dock_tools.evaluation import x\n"
        "    from . import sibling\n"
        "    from ..up import y\n"
        "    importlib.import_module('dock_tools.report')\n"
        "class C:\n"
        "    def m(self):\n"
        "        import dock_controller.pso\n",
        encoding="utf-8",
    )
    targets = [f.target for f in imports_of("dock_sim.sub.mod", path)]
    assert targets == [
        "os",
        "dock_tools.evaluation.x",
        "dock_sim.sub.sibling",
        "dock_sim.up.y",
        "dock_tools.report",
        "dock_controller.pso",
    ]
    found = [f for f in imports_of("dock_sim.sub.mod", path) if is_upward(f)]
    assert [f.target for f in found] == [
        "dock_tools.evaluation.x",
        "dock_tools.report",
        "dock_controller.pso",
    ]
