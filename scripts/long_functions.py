"""List the functions of the suite's packages longer than a limit (default 80 lines).

    python scripts/long_functions.py [LIMIT]

An ast walk over ros2_ws/src/*/<package>/**/*.py: length, file:line, name, and
"numba" for a compiled kernel (which may stay long where splitting costs speed,
issue 22). Exit code 0 always: a list to read, not a gate.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def long_functions(limit: int = 80) -> list[tuple[int, str, str, bool]]:
    """(lines, "path:line", name, compiled) of every function longer than ``limit``."""
    rows = []
    for package in sorted((ROOT / "ros2_ws" / "src").glob("*/*/__init__.py")):
        for path in sorted(package.parent.rglob("*.py")):
            tree = ast.parse(path.read_text(), str(path))
            for node in ast.walk(tree):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    n = (node.end_lineno or node.lineno) - node.lineno + 1
                    if n > limit:
                        compiled = any("jit" in ast.unparse(d) for d in node.decorator_list)
                        where = f"{path.relative_to(ROOT)}:{node.lineno}"
                        rows.append((n, where, node.name, compiled))
    return sorted(rows, reverse=True)


def main(argv: list[str]) -> int:
    limit = int(argv[0]) if argv else 80
    for n, where, name, compiled in long_functions(limit):
        print(f"{n:5d}  {where}  {name}{'  (numba)' if compiled else ''}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
