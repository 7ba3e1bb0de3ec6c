"""Benchmark: closed-loop simulated seconds per wall second, offline, batched and through the nodes.

Run: ``source scripts/env.sh && python benchmarks/bench_closed_loop.py`` (or ``make
bench``; ``--nodes`` adds the lock-step node pair). The same work on every side: the
Section 5.1 pulse, controller mode ``lyapunov`` with its defaults, 100 Hz sensors and
control, 17-bit encoders, dopri5 at sim_node's tolerance, ``--duration`` simulated
seconds (default 5).

1. One offline case on one core (dock_controller.closed_loop.run: the fused compiled
   loop of plant, devices, sensors and controller), against the MuJoCo + Python peer
   of closed_loop_peer.py (MjData, RK4, the same law in numpy at 100 Hz and the same
   MR lag, continuous in time, as filter actuators; peaks by Hermite interpolation
   inside its steps), interleaved ``--repeat`` times; the ratio best / best with the
   spread of the per-repeat ratios. The peer's step is the largest of
   closed_loop_peer.STEPS (10 to 0.25 ms) whose step error meets the 1e-3 deg | mm
   bar of bench_sim.py on every joint (all of the list printed with its errors;
   chosen outside the timer), or ``--peer-step`` to force one. Each side's accuracy,
   judged the same way: its joint peaks against its own at a finer setting (ours at
   1/100 of the rtol, the peer at a tenth of its step), printed side by side.
2. A batch of ``--batch`` cases (lyapunov and skyhook_on_off, rate and swing capture,
   seeded encoder noise) in one closed_loop.run_many call on both cores (its default
   pool: one thread per core, the fused loop releasing the GIL; ``--pool processes``
   for worker processes; the pool's start-up is inside the timer).
3. With ``--nodes``: the lock-step node pair, sim_node (step_mode lockstep,
   real_time_factor 0) and controller_node (step_mode lockstep, use_sim_time) as real
   processes over Fast DDS, timed as ``dock evaluate`` does.

Offline loop and node pair give the same commands (tests/graph/test_lockstep_nodes.py).
For the node pair it also prints where its time goes: the CPU milliseconds per tick of
sim_node, controller_node, the recorder and the runner (this process, which follows
/clock), from the scenario start to its end. Prints the load average (os.getloadavg)
beside the figures. Never run from tests.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dock_controller import closed_loop
from dock_controller.controller_settings import PARAMETERS
from dock_sim.plant import Plant, PlantSettings
from dock_sim.rollout import rollout

sys.path.insert(0, str(Path(__file__).resolve().parent))
from closed_loop_peer import BAR, MujocoClosedLoop, choose_step, step_error  # noqa: E402

VALUES = {p.name: p.default for p in PARAMETERS}


def offline(duration: float, rtol: float | None = None) -> tuple[float, np.ndarray]:
    """(simulated s per wall s, joint peaks interpolated inside the steps) of one
    offline case (closed_loop.run's work: the plant built, the rollout); rtol: the
    integrator's (default sim_node's)."""
    t = time.perf_counter()
    plant = Plant.build(PlantSettings() if rtol is None else PlantSettings(rtol=rtol))
    result = rollout(plant, closed_loop.CoreController("lyapunov", VALUES), duration)
    wall = time.perf_counter() - t
    assert result.t.size == round(duration * 100)
    return duration / wall, np.asarray(plant.sim.peaks, dtype=float).copy()


def peer(sim: MujocoClosedLoop, duration: float) -> tuple[float, np.ndarray]:
    t = time.perf_counter()
    peaks = sim.run(duration)
    return duration / (time.perf_counter() - t), peaks


def batch(n: int, duration: float, pool: str = "threads") -> float:
    """Simulated s per wall s of n cases in one run_many call on both cores."""
    jobs = [
        closed_loop.Job(
            ("lyapunov", "skyhook_on_off")[i % 2],
            VALUES | {"lock_strategy": ("rate", "swing")[(i // 2) % 2]},
            duration,
            PlantSettings(encoder_noise_std=1e-5, noise_seed=i),
            metrics=False,
        )
        for i in range(n)
    ]
    t = time.perf_counter()
    runs = closed_loop.run_many(jobs, processes=2, pool=pool)
    wall = time.perf_counter() - t
    assert all(r.t.size == round(duration * 100) for r, _ in runs)
    return n * duration / wall


def nodes(duration: float, out: Path, cpu: dict[str, list[float]]) -> float:
    import rclpy

    from dock_tools.commands import evaluate

    args = argparse.Namespace(
        scenario="pulse_6d",
        duration=duration,
        real_time_factor=0.0,
        step_mode="lockstep",
        sim_set=[],
        timeout=300.0,
    )
    rclpy.init()
    node = rclpy.create_node("bench_closed_loop")
    spent: dict[str, float] = {}
    try:
        _, _, sim_wall = evaluate.run_once(node, "bench", "lyapunov", [], args, out, cpu=spent)
        for name, seconds in spent.items():
            cpu.setdefault(name, []).append(seconds / round(duration * 100) * 1e3)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return duration / sim_wall


def _fmt(values: list[float]) -> str:
    return (
        f"{statistics.median(values):8.2f} (range {min(values):.2f} to "
        f"{max(values):.2f}, {len(values)} runs)"
    )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument(
        "--peer-step",
        type=float,
        default=None,
        help="force the MuJoCo RK4 step [s] (default: the largest of "
        "closed_loop_peer.STEPS that meets the 1e-3 deg | mm bar)",
    )
    p.add_argument("--nodes", action="store_true", help="also time the lock-step node pair")
    p.add_argument(
        "--pool",
        choices=closed_loop.POOLS,
        default="threads",
        help="the batch's workers (closed_loop.Workers; default threads)",
    )
    a = p.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(120 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    offline(0.2)  # load the compiled kernels once
    if a.peer_step is not None:
        try:
            MujocoClosedLoop(a.peer_step)
        except ValueError as e:
            p.error(str(e))
        step, err = a.peer_step, step_error(a.peer_step, a.duration)
    else:  # outside the timer: the largest step of the list that meets the bar
        step, errors = choose_step(a.duration)
        print(f"peer's step errors, RK4 at h against h/10 [deg x3, mm], bar {BAR:g}:")
        for h, e in errors:
            mark = "meets" if e.max() <= BAR else "misses"
            print(f"  {h * 1e3:6g} ms  " + " ".join(f"{v:.1e}" for v in e) + f"  {mark}")
        if step is None:
            print("no step of the list meets the bar: the peer is timed at the smallest")
            step = errors[-1][0]
        err = dict(errors)[step]
    mj = MujocoClosedLoop(step)
    mj.run(0.2)
    ours, theirs = [], []
    for _ in range(a.repeat):
        ours.append(offline(a.duration))
        theirs.append(peer(mj, a.duration))
    batches = [batch(a.batch, a.duration, a.pool) for _ in range(a.repeat)]
    print(f"load average at the end: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} cores")
    print(f"closed loop, Section 5.1 pulse, lyapunov, {a.duration:g} s simulated, 100 Hz")
    off = [r for r, _ in ours]
    mjr = [r for r, _ in theirs]
    print(f"offline loop, one case, one core  {_fmt(off)} simulated s per wall s")
    print(f"MuJoCo + Python peer, RK4 {step * 1e3:g} ms  {_fmt(mjr)} simulated s per wall s")
    ratios = [o / m for o, m in zip(off, mjr, strict=True)]
    print(
        f"offline / peer: {max(off) / max(mjr):.2f}x best/best (per-repeat "
        f"{min(ratios):.2f} to {max(ratios):.2f})"
    )
    pk_o = np.degrees(ours[0][1][:3]).tolist() + [ours[0][1][3] * 1e3]
    pk_m = np.degrees(theirs[0][1][:3]).tolist() + [theirs[0][1][3] * 1e3]
    print("peaks [deg x3, mm]: ours " + " ".join(f"{v:.3f}" for v in pk_o))
    print("                    peer " + " ".join(f"{v:.3f}" for v in pk_m))
    ref = offline(a.duration, rtol=PlantSettings().rtol / 100)[1]
    mine = np.abs(ours[0][1] - ref)
    mine = np.concatenate([np.degrees(mine[:3]), [mine[3] * 1e3]])
    print(f"step errors [deg x3, mm] (peaks against a finer run of the same side), bar {BAR:g}:")
    for name, what, e in (
        ("ours", f"dopri5 rtol {PlantSettings().rtol:g} vs rtol/100", mine),
        ("peer", f"RK4 {step * 1e3:g} ms vs {step * 1e2:g} ms", err),
    ):
        mark = "within the bar" if e.max() <= BAR else "OUTSIDE the bar"
        print(f"  {name}  {what:<30} " + " ".join(f"{v:.1e}" for v in e) + f"  ({mark})")
    print(
        f"batch of {a.batch} cases, both cores ({a.pool})  {_fmt(batches)} simulated s per wall s"
    )
    if a.nodes:
        cpu: dict[str, list[float]] = {}
        with tempfile.TemporaryDirectory() as tmp:
            pair = [nodes(a.duration, Path(tmp), cpu) for _ in range(a.repeat)]
        print(f"lock-step sim_node + controller   {_fmt(pair)} simulated s per wall s")
        print("CPU per 10 ms tick of the node pair's processes (user + system, psutil), ms:")
        for name, values in cpu.items():
            print(f"  {name:<16} {_fmt(values)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
