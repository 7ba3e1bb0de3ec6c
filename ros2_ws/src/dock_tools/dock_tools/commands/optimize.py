"""``dock optimize``: call ``/optimize_stiffness`` (PSO, paper Section 4) with a progress bar.

Every option left out takes the paper's default (the service's empty/zero rule): swarm
30, up to 100 iterations, 50 s horizon, Section 5.1 pulse, Table 3 damping, equal
weights, ω 0.9 → 0.4, c1 = c2 = 2, the default stiffness box, seed 0, stop at the first
F_g < 1 (``--run-all`` runs every iteration and returns the best).

Stiffness bounds and damping are SI ([N·m/rad ×3, N/m], [N·m·s/rad ×3, N·s/m]) unless
``--paper-units`` is given ([N·mm/deg ×3, N/mm], [N·mm·s/deg ×3, N·s/mm]).

If no optimizer_node answers within ``--wait`` seconds, one is started as a child
process (``python -m dock_controller.optimizer_node``, its own process group, its log in
a temporary file) and stopped again when the call ends; ``--no-start`` fails instead.
Only one optimisation runs per optimizer_node: a second call while one runs is refused
with a "busy" message. Ctrl-C cancels the running optimisation through
``/optimize_stiffness/cancel`` and prints the best so far.

The progress bar (stderr) is fed by ``/optimize_stiffness/progress``. ``--json`` prints
the response as one JSON line on stdout with keys stiffness (4 SI values), fitness,
peaks (4 SI values), iterations, simulations, criterion_met, wall_s (plus success and
message). Exit code 0 on success, 1 when the optimiser reports failure, 2 on a usage or
connection error, 130 after Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

from dock_common import proc as process_group
from dock_common import teardown
from dock_common.units import (
    damping_from_paper,
    displacement_to_paper,
    stiffness_from_paper,
    stiffness_to_paper,
)
from dock_tools.commands.options import (
    DAMPING,
    FORCE,
    REAL,
    SEED,
    STIFFNESS,
    TORQUE,
    WEIGHTS,
    add_mechanism,
    add_seconds,
    add_vector,
    count,
    fail,
    mechanism,
)

LABELS = ("Gyro-X", "Gyro-Y", "Gyro-Z", "Slide-Z")
START_TIMEOUT_S = 120.0  # a first start may compile the integrator (numba) for a minute


def add_pso_arguments(p: argparse.ArgumentParser, run_all_help: str) -> None:
    """The PSO settings shared by ``dock optimize`` and ``dock study`` (0/empty = paper's)."""
    p.add_argument("--swarm-size", type=count(0), default=0, help="particles (default 30)")
    p.add_argument("--iterations", type=count(0), default=0, help="iteration limit (default 100)")
    add_seconds(
        p,
        "--horizon",
        0.0,
        "simulated time of every evaluation [s] (default 50)",
        zero_default=True,
    )
    p.add_argument("--run-all", action="store_true", help=run_all_help)
    add_vector(
        p, "--lower", STIFFNESS, "lower stiffness bound (SI, or paper units with --paper-units)"
    )
    add_vector(
        p, "--upper", STIFFNESS, "upper stiffness bound (SI, or paper units with --paper-units)"
    )
    add_vector(p, "--weights", WEIGHTS, "weights a_i of eq. (21), summing to 1 (default 0.25 each)")
    p.add_argument("--c1", type=REAL, default=0.0, help="cognitive coefficient (default 2)")
    p.add_argument("--c2", type=REAL, default=0.0, help="social coefficient (default 2)")
    p.add_argument("--inertia-min", type=REAL, default=0.0, help="ω1 of eq. (22) (0.4)")
    p.add_argument("--inertia-max", type=REAL, default=0.0, help="ω2 of eq. (22) (0.9)")
    add_vector(
        p,
        "--damping",
        DAMPING,
        "joint damping (SI, or paper units with --paper-units; default Table 3)",
    )
    p.add_argument(
        "--paper-units",
        action="store_true",
        help="--lower/--upper in N·mm/deg ×3, N/mm; --damping in N·mm·s/deg ×3, N·s/mm",
    )
    add_mechanism(p)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_pso_arguments(p, "run every iteration and return the best (default: stop at F_g < 1)")
    p.add_argument("--seed", type=SEED, default=0, help="random seed (default 0)")
    add_vector(p, "--force", FORCE, "pulse force [N], inertial frame (default 100 100 100)")
    add_vector(p, "--torque", TORQUE, "pulse torque [N·m], inertial frame (default 100 100 100)")
    add_seconds(p, "--pulse", 0.0, "pulse duration [s] (default 0.01)", zero_default=True)
    p.add_argument(
        "--apply-to-sim",
        action="store_true",
        help="set the optimum on a running sim_node (its 'stiffness' parameter)",
    )
    p.add_argument("--json", action="store_true", help="print the response as one JSON line")
    # A running node can be discovered up to 3.4 s late (docs/discovery_latency.py; Fast DDS
    # announces a participant every 3 s): a shorter look would start a second optimizer_node.
    add_seconds(
        p,
        "--wait",
        5.0,
        "how long to look for a running optimizer_node (default 5 s: discovery of a running "
        "node can take 3.4 s; 0 to 86400)",
        wait=True,
    )
    p.add_argument(
        "--no-start",
        action="store_true",
        help="fail instead of starting an optimizer_node when none is running",
    )
    add_seconds(
        p,
        "--timeout",
        3600.0,
        "give up waiting for the response after this long (default 1 h; at most 1 day)",
        high=86_400.0,
    )


def pso_fields(args: argparse.Namespace) -> dict[str, Any]:
    """The OptimizeStiffness fields of the :func:`add_pso_arguments` options and ``--seed``
    (SI; None where an option is not given)."""
    to_si = stiffness_from_paper if args.paper_units else np.asarray
    damping = None
    if args.damping is not None:
        damping = damping_from_paper(args.damping) if args.paper_units else np.asarray(args.damping)
    return {
        "swarm_size": args.swarm_size,
        "max_iterations": args.iterations,
        "horizon": args.horizon,
        "seed": args.seed,
        "run_all_iterations": args.run_all,
        "lower_bound": None if args.lower is None else to_si(args.lower),
        "upper_bound": None if args.upper is None else to_si(args.upper),
        "weights": args.weights,
        "damping": damping,
        "c1": args.c1,
        "c2": args.c2,
        "inertia_min": args.inertia_min,
        "inertia_max": args.inertia_max,
        # a full path: the optimizer_node that reads it may run in another folder
        "mechanism_file": None if args.mechanism is None else os.path.abspath(args.mechanism),
    }


def build_request(args: argparse.Namespace) -> Any:
    """The OptimizeStiffness request of the options (validation is the node's)."""
    from dock_msgs.srv import OptimizeStiffness

    req = OptimizeStiffness.Request()
    for name, value in pso_fields(args).items():
        if value is not None:
            setattr(req, name, [float(v) for v in value] if np.ndim(value) else value)
    if args.force is not None:
        req.force = [float(v) for v in args.force]
    if args.torque is not None:
        req.torque = [float(v) for v in args.torque]
    req.pulse = args.pulse
    req.apply_to_sim = args.apply_to_sim
    mechanism(args)  # a bad file is refused here with the reader's line (exit 2)
    return req


class ProgressBar:
    """A one-line text bar on stderr: redrawn in place on a terminal, one line per
    iteration otherwise (logs, pipes). The search may stop long before its iteration
    limit (the paper's rule: at the first F_g < 1); :meth:`close` then says so."""

    def __init__(self, stream: Any = sys.stderr, width: int = 30) -> None:
        self.stream = stream
        self.width = width
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.started = time.monotonic()
        self.drawn = False
        self.last: tuple[int, int] = (0, 0)

    def update(
        self, iteration: int, total: int, fitness: float, simulations: int, feasible: float
    ) -> None:
        frac = 0.0 if total <= 0 else min(1.0, iteration / total)
        fill = int(round(frac * self.width))
        fit = f"{fitness:.4f}" if math.isfinite(fitness) else "none"
        line = (
            f"[{'#' * fill}{'.' * (self.width - fill)}] {iteration}/{total} "
            f"F_g={fit} sims={simulations} feasible={feasible:.0%} "
            f"{time.monotonic() - self.started:.0f}s"
        )
        self.last = (iteration, total)
        if self.tty:
            self.stream.write("\r" + line + "\x1b[K")
            self.drawn = True
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty and self.drawn:
            self.stream.write("\n")
            self.drawn = False
        iteration, total = self.last
        if 0 < iteration < total:
            self.stream.write(f"stopped after iteration {iteration} of {total}\n")
            self.last = (0, 0)
        self.stream.flush()


def _start_node(log_dir: str) -> tuple[subprocess.Popen, str]:
    log_path = os.path.join(log_dir, "optimizer_node.log")
    proc = process_group.start([sys.executable, "-m", "dock_controller.optimizer_node"], log_path)
    return proc, log_path


def _stop_node(proc: subprocess.Popen) -> None:
    process_group.stop(proc, grace=10.0)


def response_json(resp: Any) -> dict[str, Any]:
    """The --json keys of an OptimizeStiffness response (SI; NaN/inf → null)."""

    def num(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    return {
        "success": bool(resp.success),
        "message": str(resp.message),
        "stiffness": [num(v) for v in resp.stiffness],
        "fitness": num(resp.fitness),
        "peaks": [num(v) for v in resp.peaks],
        "iterations": int(resp.iterations),
        "simulations": int(resp.simulations),
        "criterion_met": bool(resp.criterion_met),
        "wall_s": float(resp.wall_time),
    }


def _print_human(resp: Any) -> None:
    print(resp.message)
    if len(resp.stiffness) != 4 or not np.all(np.isfinite(resp.stiffness)):
        return
    k_paper = stiffness_to_paper(resp.stiffness)
    peaks_paper = displacement_to_paper(resp.peaks) if len(resp.peaks) == 4 else [math.nan] * 4
    units_k = ("N·m/rad", "N·m/rad", "N·m/rad", "N/m")
    units_kp = ("N·mm/deg", "N·mm/deg", "N·mm/deg", "N/mm")
    units_p = ("deg", "deg", "deg", "mm")
    print(f"{'joint':8s} {'stiffness (SI)':>22s} {'stiffness (paper)':>22s} {'peak':>12s}")
    for i, label in enumerate(LABELS):
        print(
            f"{label:8s} {resp.stiffness[i]:>13.6g} {units_k[i]:8s} "
            f"{k_paper[i]:>13.5g} {units_kp[i]:8s} {peaks_paper[i]:>8.3f} {units_p[i]}"
        )
    print(
        f"F_g = {resp.fitness:.6g} (eq. 21; criterion F_g < 1 "
        f"{'met' if resp.criterion_met else 'not met'}), {resp.iterations} iterations, "
        f"{resp.simulations} simulations, {resp.wall_time:.1f} s"
    )


def main(args: argparse.Namespace) -> int:
    from dock_sim.description import MechanismError

    try:
        request = build_request(args)
    except MechanismError as err:
        return fail("optimize", f"--mechanism: {err}")
    except ValueError as err:
        return fail("optimize", str(err))
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_srvs.srv import Trigger

    from dock_common import topics
    from dock_controller.optimizer_node import CANCEL_SERVICE
    from dock_msgs.msg import OptimizationProgress
    from dock_msgs.srv import OptimizeStiffness

    # Keep Python's own Ctrl-C handling: the context must stay up to send the cancel.
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f"dock_optimize_{os.getpid()}")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    bar = ProgressBar()
    child: subprocess.Popen | None = None
    log_dir = tempfile.mkdtemp(prefix="dock_optimize_")
    code = 0
    try:
        node.create_subscription(
            OptimizationProgress,
            topics.OPTIMIZATION_PROGRESS,
            lambda m: bar.update(
                m.iteration, m.max_iterations, m.best_fitness, m.simulations, m.feasible_fraction
            ),
            10,
        )
        client = node.create_client(OptimizeStiffness, topics.OPTIMIZE_STIFFNESS)
        cancel = node.create_client(Trigger, CANCEL_SERVICE)
        if not client.wait_for_service(timeout_sec=args.wait):
            if args.no_start:
                return fail("optimize", f"no optimizer_node answers on {topics.OPTIMIZE_STIFFNESS}")
            print("dock optimize: no optimizer_node running; starting one", file=sys.stderr)
            child, log_path = _start_node(log_dir)
            deadline = time.monotonic() + START_TIMEOUT_S
            while not client.wait_for_service(timeout_sec=0.5):
                if child.poll() is not None or time.monotonic() > deadline:
                    with open(log_path, errors="replace") as fh:
                        log = fh.read()[-2000:]
                    return fail(
                        "optimize", f"the optimizer_node it started did not come up:\n{log}"
                    )
        future = client.call_async(request)
        deadline = time.monotonic() + args.timeout
        interrupted = False
        while not future.done():
            try:
                executor.spin_once(timeout_sec=0.1)
            except KeyboardInterrupt:
                if interrupted:
                    raise
                interrupted = True
                print("\ndock optimize: cancelling ...", file=sys.stderr)
                cancel.call_async(Trigger.Request())
                deadline = time.monotonic() + 60.0
            if time.monotonic() > deadline:
                return fail("optimize", "no response before --timeout")
        bar.close()
        resp = future.result()
        if args.json:
            print(json.dumps(response_json(resp)), flush=True)
        else:
            _print_human(resp)
        code = 130 if interrupted else (0 if resp.success else 1)
    except KeyboardInterrupt:
        code = 130
    finally:
        bar.close()
        if child is not None:
            _stop_node(child)
        with teardown.bounded(code, what="dock optimize"):
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown()
    return code
