"""The lower packages import nothing from the ones above them (issue 22's one direction,
common -> sim -> controller -> tools), read from the source of every module, imports
inside functions included, and each package's package.xml declares what it imports."""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "ros2_ws" / "src"
ORDER = ("dock_common", "dock_sim", "dock_controller", "dock_tools")


def _imported_packages(path: Path) -> set[str]:
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module.split(".")[0])
    return found & set(ORDER)


@pytest.mark.parametrize("package", ORDER[:-1])
def test_no_upward_import(package: str) -> None:
    above = set(ORDER[ORDER.index(package) + 1 :])
    upward = {
        str(p.relative_to(SRC)): sorted(_imported_packages(p) & above)
        for p in sorted((SRC / package / package).rglob("*.py"))
        if _imported_packages(p) & above
    }
    assert upward == {}, f"{package} imports from a package above it: {upward}"


@pytest.mark.parametrize("package", ORDER)
def test_package_xml_declares_imported_packages(package: str) -> None:
    imported: set[str] = set()
    for p in (SRC / package / package).rglob("*.py"):
        imported |= _imported_packages(p)
    imported.discard(package)
    root = ET.parse(SRC / package / "package.xml").getroot()
    declared = {e.text for tag in ("depend", "exec_depend") for e in root.iter(tag)}
    assert imported <= declared, f"{package}/package.xml misses {sorted(imported - declared)}"
