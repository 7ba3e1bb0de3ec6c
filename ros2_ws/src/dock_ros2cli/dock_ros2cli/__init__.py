"""The ``ros2`` command of the pip install: the suite's own subset of ros2cli.

``python -m dock_tools.ros2`` (the ``.venv/bin/ros2`` that scripts/setup.sh writes where
no upstream ros2cli is importable). Verbs in :mod:`dock_tools.ros2.cli`; message <-> YAML
conversion in :mod:`dock_tools.ros2.message_yaml`.
"""
