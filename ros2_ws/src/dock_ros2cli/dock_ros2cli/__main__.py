"""``python -m dock_ros2cli``: upstream ros2cli where it is importable, else ours."""

from __future__ import annotations

import importlib.util
import sys


def main() -> int:
    if importlib.util.find_spec("ros2cli") is not None:  # a full ROS 2 install: its own ros2
        from ros2cli.cli import main as upstream_main

        return int(upstream_main() or 0)
    from dock_ros2cli.cli import main as dock_main

    return dock_main()


if __name__ == "__main__":
    sys.exit(main())
