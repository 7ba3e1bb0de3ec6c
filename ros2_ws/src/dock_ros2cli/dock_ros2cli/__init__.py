"""The ``ros2`` command of the pip install: the suite's own subset of ros2cli.

``python -m dock_ros2cli`` (the ``.venv/bin/ros2`` that scripts/setup.sh writes where
no upstream ros2cli is importable). Verbs in :mod:`dock_ros2cli.cli`; message <-> YAML
conversion in :mod:`dock_ros2cli.message_yaml`.
"""
