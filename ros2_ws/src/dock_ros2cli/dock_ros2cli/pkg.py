"""``ros2 pkg executables [PKG] | list | prefix PKG``: packages of the ament index."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ament_index_python.packages import (
    PackageNotFoundError,
    get_package_prefix,
    get_packages_with_prefixes,
)

from .cli import CliError
from .options import add_verbs


def package_prefix(package: str) -> str:
    """The install prefix of a package (CliError "Package not found")."""
    try:
        return get_package_prefix(package)
    except (PackageNotFoundError, ValueError):
        raise CliError(
            f"Package not found: {package!r} is in no prefix of AMENT_PREFIX_PATH "
            "(source scripts/env.sh; see 'ros2 pkg list')"
        ) from None


def executables_of(package: str) -> dict[str, str]:
    """Executable name → path, of the files in ``<prefix>/lib/<pkg>/``."""
    folder = Path(package_prefix(package)) / "lib" / package
    if not folder.is_dir():
        return {}
    return {
        p.name: str(p) for p in sorted(folder.iterdir()) if p.is_file() and os.access(p, os.X_OK)
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = add_verbs(parser)
    ex = sub.add_parser("executables", help="executables of one package (or of all)")
    ex.add_argument("package", nargs="?", metavar="PKG")
    ex.add_argument("--full-path", action="store_true", help="print the full paths")
    sub.add_parser("list", help="every package of the ament index")
    pre = sub.add_parser("prefix", help="the install prefix of a package")
    pre.add_argument("package", metavar="PKG")


def main(args: argparse.Namespace) -> int:
    if args.verb == "list":
        for name in sorted(get_packages_with_prefixes()):
            print(name)
    elif args.verb == "prefix":
        print(package_prefix(args.package))
    else:
        packages = [args.package] if args.package else sorted(get_packages_with_prefixes())
        for package in packages:
            for name, path in executables_of(package).items():
                print(path if args.full_path else f"{package} {name}")
    return 0
