"""``ros2 run PKG EXE [args] [--ros-args ...]``: an executable of a package, by its name.

Executables are what ament_python and ament_cmake install into ``<prefix>/lib/<pkg>/``,
the package's prefix found in the ament index (``AMENT_PREFIX_PATH``). The process is
replaced by the executable (same pid, so Ctrl-C and SIGTERM reach the node itself).
"""

from __future__ import annotations

import os

from .cli import CliError
from .pkg import executables_of, package_prefix

USAGE = "usage: ros2 run [--prefix PREFIX] PKG EXE [args ...] [--ros-args ...]"


def run_from_argv(argv: list[str]) -> int:
    """Parse ``[--prefix P] PKG EXE args...`` by hand: everything after EXE is the node's."""
    prefix_cmd: list[str] = []
    while argv and argv[0].startswith("-"):
        flag = argv.pop(0)
        if flag in ("-h", "--help"):
            print(USAGE)
            print(
                "\nRun the executable EXE of package PKG (found in <prefix>/lib/PKG via "
                "the ament index);\nevery later argument goes to it unchanged.\n"
                "  --prefix PREFIX  run it as PREFIX EXE ... (e.g. --prefix 'python -X dev')"
            )
            return 0
        if flag == "--prefix" and argv:
            prefix_cmd = argv.pop(0).split()
        else:
            raise CliError(f"ros2 run: unknown option {flag!r}\n{USAGE}")
    if len(argv) < 2:
        raise CliError(f"ros2 run: needs a package and an executable\n{USAGE}")
    package, executable, rest = argv[0], argv[1], argv[2:]
    package_prefix(package)  # raises "Package not found"
    found = executables_of(package)
    if executable not in found:
        listed = ", ".join(sorted(found)) or "none"
        raise CliError(
            f"No executable found: {package} has no executable {executable!r} (it has: {listed})"
        )
    path = found[executable]
    cmd = [*prefix_cmd, path, *rest]
    os.execvp(cmd[0], cmd)
    return 0  # not reached
