"""``dock demo``: the suite's main job on the paper's defaults.

Starts sim_node (and, where available, the bag recorder) as real processes, applies
the Section 5.1 six-dimensional collision through ``/dock/start_scenario``, listens
to the encoder and Slide-Z displacement topics until the horizon, then prints the
joint peaks measured by the sensors beside the offline model and Table 1, and
leaves the run behind in ``bags/<name>/``: the rosbag2 recording, ``summary.json``
and ``joints.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from dock_common import paper_tables as P
from dock_common import proc as process_group
from dock_common import topics
from dock_common.units import displacement_to_paper
from dock_sim.limits import MAX_RUN_DURATION
from dock_sim.simulation import simulate
from dock_tools.commands.options import Number, seconds

STIFFNESS_SETS = {
    "table6": P.STIFFNESS_TABLE6,
    "min_fitness": P.STIFFNESS_MIN_FITNESS,
    "max_fitness": P.STIFFNESS_MAX_FITNESS,
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--duration",
        type=seconds(MAX_RUN_DURATION),
        default=P.HORIZON_SECTION_51,
        help="simulated seconds after the collision (default 50)",
    )
    p.add_argument(
        "--real-time-factor",
        type=Number(0.0, 1e6),
        default=5.0,
        help="sim_node pace: 1 = wall clock, 0 = as fast as possible; default 5, "
        "which the recorder keeps up with on 2 cores",
    )
    p.add_argument(
        "--stiffness-set",
        choices=sorted(STIFFNESS_SETS),
        default="table6",
        help="spring set (Table 6 = the paper's optimum, or Table 4 rows)",
    )
    p.add_argument("--name", help="run name under bags/ (default: demo-<timestamp>)")
    p.add_argument("--bags", default=None, help="folder for runs (default: <repo>/bags)")
    p.add_argument("--no-record", action="store_true", help="do not record a bag")
    p.add_argument("--timeout", type=seconds(86_400.0), default=300.0, help="wall-clock limit [s]")


def _repo_root() -> Path:
    env = os.environ.get("DOCK_ROOT")
    return Path(env) if env else Path.cwd()


def _stop(proc: subprocess.Popen, grace: float = 10.0) -> None:
    process_group.stop(proc, grace)


def _recorder_available() -> bool:
    import importlib.util

    return importlib.util.find_spec("dock_bag.recorder_node") is not None


class _Listener:
    """Collects the sensor topics of one run (what a controller would see)."""

    def __init__(self, node: Any) -> None:  # an rclpy Node
        from rosgraph_msgs.msg import Clock

        from dock_msgs.msg import EncoderReading, LinearDisplacement

        self.samples: dict[str, list[tuple[float, float]]] = {n: [] for n in range(4)}
        self.clock = 0.0
        for j, name in enumerate(topics.ENCODERS):
            node.create_subscription(EncoderReading, name, self._encoder(j), 1000)
        node.create_subscription(
            LinearDisplacement,
            topics.SLIDE_DISPLACEMENT,
            self._encoder(3, field="displacement"),
            1000,
        )
        node.create_subscription(Clock, topics.CLOCK, self._on_clock, 100)

    def _encoder(self, j: int, field: str = "angle") -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            self.samples[j].append((t, getattr(msg, field)))

        return callback

    def _on_clock(self, msg: Any) -> None:
        self.clock = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def load_bag(self, bag: Path) -> None:
        """Replace the live samples by the recorded ones (the recorder loses nothing;
        a Python subscriber at many times real time may)."""
        from dock_bag.decoded import DecodedBag

        names = {topics.absolute(name): j for j, name in enumerate(topics.ENCODERS)}
        names[topics.absolute(topics.SLIDE_DISPLACEMENT)] = 3
        self.samples = {j: [] for j in range(4)}
        for m in DecodedBag(bag).messages(list(names)):
            j = names[m.topic]
            self.samples[j].append((m.stamp, m.msg.displacement if j == 3 else m.msg.angle))

    def series(self, t0: float) -> tuple[np.ndarray, np.ndarray]:
        """(S,) times since t0 and (S, 4) joint readings on the common stamps."""
        per_joint = [dict(self.samples[j]) for j in range(4)]
        stamps = sorted(set.intersection(*(set(d) for d in per_joint)))
        stamps = [s for s in stamps if s >= t0 - 1e-9]
        joints = np.array([[per_joint[j][s] for j in range(4)] for s in stamps])
        return np.array(stamps) - t0, joints.reshape(-1, 4)


class _Failed(Exception):
    """A step of the demo failed: its one-line reason (``dock demo: error: ...``, exit 1)."""


def main(args: argparse.Namespace) -> int:
    import rclpy  # noqa: F401  (imported before any node starts: a broken install fails here)

    from dock_msgs.srv import StartScenario  # noqa: F401

    root = _repo_root()
    bags = Path(args.bags) if args.bags else root / "bags"
    name = args.name or datetime.now().strftime("demo-%Y%m%d-%H%M%S")
    run_dir = bags / name
    if run_dir.exists():
        print(f"dock demo: error: {run_dir} exists already; choose another --name", file=sys.stderr)
        return 2
    bags.mkdir(parents=True, exist_ok=True)
    stiffness = STIFFNESS_SETS[args.stiffness_set]
    logs = bags / f".{name}-logs"
    logs.mkdir(parents=True, exist_ok=True)
    sim, recorder = _start_nodes(args, stiffness, run_dir, logs)
    try:
        listener, t0, wall = _collision_run(args, sim, recorder, logs)
    except _Failed as e:
        print(f"dock demo: error: {e}", file=sys.stderr)
        return 1
    if recorder is not None:
        listener.load_bag(run_dir)
    _report(args, stiffness, run_dir, listener.series(t0), wall, record=recorder is not None)
    return 0


def _start_nodes(
    args: argparse.Namespace, stiffness: np.ndarray, run_dir: Path, logs: Path
) -> tuple[subprocess.Popen, subprocess.Popen | None]:
    """sim_node, and the recorder into ``run_dir`` unless --no-record or none is
    available (then ``run_dir`` is made for the summary): (sim_node, recorder or None)."""

    def start(cmd: list[str], log: str) -> subprocess.Popen:
        return process_group.start(cmd, logs / f"{log}.log")

    sim = start(
        [
            sys.executable,
            "-m",
            "dock_sim.sim_node",
            "--ros-args",
            "-p",
            f"real_time_factor:={args.real_time_factor}",
            "-p",
            f"stiffness:={list(map(float, stiffness))}",
        ],
        "sim_node",
    )
    recorder = None
    record = not args.no_record and _recorder_available()
    if record:
        recorder = start(
            [sys.executable, "-m", "dock_tools.cli", "record", "-o", str(run_dir)], "recorder"
        )
    else:
        run_dir.mkdir(parents=True)
    return sim, recorder


def _collision_run(
    args: argparse.Namespace,
    sim: subprocess.Popen,
    recorder: subprocess.Popen | None,
    logs: Path,
) -> tuple[_Listener, float, float]:
    """The Section 5.1 collision through sim_node, listened to until ``args.duration``
    after it; stops the nodes. (listener, collision time [s, simulated], wall time [s])."""
    import rclpy

    from dock_msgs.srv import StartScenario

    rclpy.init()
    node = rclpy.create_node("dock_demo")
    listener = _Listener(node)
    deadline = time.monotonic() + args.timeout
    try:
        client = node.create_client(StartScenario, topics.START_SCENARIO)
        while not client.wait_for_service(timeout_sec=0.5):
            if sim.poll() is not None or time.monotonic() > deadline:
                raise _Failed(f"sim_node did not start; see {logs}/sim_node.log")
        if recorder is not None:  # let the recorder subscribe before the collision
            while node.count_subscribers(topics.ENCODER_GYRO_X) < 2:
                rclpy.spin_once(node, timeout_sec=0.1)
                if recorder.poll() is not None or time.monotonic() > deadline:
                    print(
                        f"dock demo: warning: recorder not subscribed; see {logs}", file=sys.stderr
                    )
                    break
            time.sleep(1.0)  # it discovers the remaining topics on its next poll
        request = StartScenario.Request(scenario="pulse_6d", reset=True)
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=30.0)
        response = future.result()
        if response is None or not response.success:
            reason = "no answer" if response is None else response.message
            raise _Failed(f"scenario refused: {reason}")
        t0 = response.start_time
        print(
            f"Section 5.1 collision applied at t = {t0:.3f} s (simulated); "
            f"integrating {args.duration:g} s ...",
            flush=True,
        )
        wall = time.monotonic()
        while listener.clock < t0 + args.duration:
            rclpy.spin_once(node, timeout_sec=0.1)
            if sim.poll() is not None or time.monotonic() > deadline:
                raise _Failed("sim_node stopped or the run timed out")
        for _ in range(20):  # drain what is still in flight
            rclpy.spin_once(node, timeout_sec=0.02)
        wall = time.monotonic() - wall
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        if recorder is not None:
            _stop(recorder)
        _stop(sim)
    return listener, t0, wall


def _report(
    args: argparse.Namespace,
    stiffness: np.ndarray,
    run_dir: Path,
    series: tuple[np.ndarray, np.ndarray],
    wall: float,
    record: bool,
) -> None:
    """summary.json and joints.png in ``run_dir``, the peak table on stdout: the sensor
    samples (t from the collision, joints) beside the offline model."""
    t, measured = series
    keep = t <= args.duration + 1e-9
    t, measured = t[keep], measured[keep]
    model = simulate(stiffness, P.DAMPING_TABLE3, None, args.duration)
    sensor_peaks = np.abs(measured).max(axis=0)
    summary = {
        "scenario": "pulse_6d (Section 5.1)",
        "stiffness": stiffness.tolist(),
        "damping": P.DAMPING_TABLE3.tolist(),
        "simulated_s": args.duration,
        "wall_s": round(wall, 3),
        "sensor_samples": int(t.size),
        "sensor_source": "recorded bag" if record else "live subscription",
        "peaks_sensor_si": sensor_peaks.tolist(),
        "peaks_model_si": model.peaks.tolist(),
        "peak_times_model_s": model.peak_times.tolist(),
        "within_limited_amplitude": bool(np.all(sensor_peaks <= P.LIMITED_AMPLITUDE)),
        "above_control_amplitude": [m != "" for m in P.amplitude_marks(sensor_peaks)],
        "bag": str(run_dir) if record else None,
    }
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    from dock_tools.figures.joints import plot_joints

    plot_joints(
        run_dir / "joints.png",
        {"sensors (sim_node topics)": (t, measured), "offline model": (model.t, model.joints)},
        f"Section 5.1 collision, {SET_TITLES[args.stiffness_set]} stiffness, Table 3 damping",
    )
    _print_table(sensor_peaks, model.peaks)
    print(f"\n{t.size} sensor samples over {args.duration:g} s simulated in {wall:.1f} s wall.")
    print(
        f"Run data: {run_dir}/ ({'rosbag2 MCAP bag, ' if record else ''}summary.json, joints.png)"
    )


SET_TITLES = {
    "table6": "Table 6",
    "min_fitness": "Table 4 min-fitness",
    "max_fitness": "Table 4 max-fitness",
}  # figure titles, not option keys


def _print_table(sensor: np.ndarray, model: np.ndarray) -> None:
    """The peaks beside Table 1; a peak marked ! exceeds the control amplitude, !! the
    limited amplitude (:func:`dock_common.paper_tables.amplitude_marks`, as summary.json's
    above_control_amplitude and every other peak table)."""
    marks = [P.amplitude_marks(p) for p in (sensor, model)]
    rows = zip(
        ("Gyro-X", "Gyro-Y", "Gyro-Z", "Slide-Z"),
        displacement_to_paper(sensor),
        displacement_to_paper(model),
        displacement_to_paper(P.CONTROL_AMPLITUDE),
        displacement_to_paper(P.LIMITED_AMPLITUDE),
        ("deg",) * 3 + ("mm",),
        *marks,
        strict=True,
    )
    print(
        f"\n{'joint':8} {'sensor peak':>12} {'model peak':>11} {'control':>8} {'limited':>8}  unit"
    )
    seen: set[str] = set()
    for name, s, m, c, lim, unit, ms, mm in rows:
        seen.update({ms, mm} - {""})
        print(f"{name:8} {s:10.2f}{ms:2} {m:9.2f}{mm:2} {c:8.1f} {lim:8.1f}  {unit}")
    if seen:
        print("! above the control amplitude (Table 1), !! above the limited amplitude")
    if "!!" in seen:
        print(
            "!! this stiffness lets the joint move past its limited amplitude (Table 1): "
            "the mechanism would hit its stop."
        )
