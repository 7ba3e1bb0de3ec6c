"""The pure layer imports no rclpy: dock_common's pure modules, the bag library (dock_bag
without its recorder and player), the ros2 verbs' message <-> YAML conversion, the cores of
dock_sim and dock_controller, the Foxglove bridge's protocol, queues and server
(dock_foxglove), and every test module in tests/unit (imported in a fresh interpreter)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

UNIT = Path(__file__).resolve().parent
PURE_MODULES = (
    "dock_common.topics",
    "dock_common.units",
    "dock_common.paper_tables",
    "dock_common.params",
    "dock_common.rotation",
    "dock_common.proc",
    "dock_common.lazy_commands",
    "dock_bag",
    "dock_bag.schema",
    "dock_bag.writer",
    "dock_bag.reader",
    "dock_bag.repair",
    "dock_bag.decoded",
    "dock_ros2cli.message_yaml",
    "dock_sim.scenarios",
    "dock_sim.scenarios.wrench_csv",
    "dock_sim.plant",
    "dock_sim.rollout",
    "dock_sim.contact_metrics",
    "dock_sim.evaluation",
    "dock_sim.signals",
    "dock_sim.tick_wrench",
    "dock_sim.docking_session",
    "dock_sim.sim_settings",
    "dock_sim.sim_messages",
    "dock_sim.sim_core",
    "dock_sim.pacing",
    "dock_sim.lockstep",
    "dock_controller.capture_sequence",
    "dock_controller.controller_settings",
    "dock_controller.controller_core",
    "dock_controller.closed_loop",
    "dock_controller.tuning",
    "dock_controller.control_laws",
    "dock_controller.rate_estimator",
    "dock_controller.pso",
    "dock_foxglove.protocol",
    "dock_foxglove.outbox",
    "dock_foxglove.channels",
    "dock_foxglove.server",
)


def test_pure_modules_and_unit_tests_import_no_rclpy() -> None:
    tests = sorted(p.stem for p in UNIT.glob("test_*.py"))
    code = "\n".join(
        [
            "import importlib, sys",
            f"sys.path.insert(0, {str(UNIT.parent)!r})",
            f"sys.path.insert(0, {str(UNIT)!r})",
            f"for name in {list(PURE_MODULES) + tests!r}:",
            "    importlib.import_module(name)",
            "    assert 'rclpy' not in sys.modules, f'{name} imports rclpy'",
        ]
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
