"""Benchmark of recorder_node (real processes, Fast DDS), against a peer in the same run.

1. Throughput: a publisher process steps through rates (messages/s, each held for
   ``--step-s`` seconds on a fresh topic); the highest rate at which every message
   reaches the bag is the recorder's sustained loss-free throughput. The peer is a
   plain rclpy subscriber (raw=True, SingleThreadedExecutor) that only counts messages:
   the ceiling of rclpy + the middleware on this machine. It batches like the recorder:
   each callback also takes up to 255 more waiting messages straight from the
   subscription handle (the recorder's DRAIN_MAX = 256). Done for one JointState topic
   and for a set of 10 topics (the rate is the total over the set).
2. CPU share at the suite's default load (8 topics at 100 Hz, like sim_node): user+system
   CPU time of the recorder process over the window, per wall second, and the same for
   the counting peer.

Usage: ``python benchmarks/bench_recorder.py [--quick]`` (with scripts/env.sh sourced).
Prints a table and the ratios recorder / peer, each as the median and min..max over
``--repeat`` repeats (default 3). Never run by the tests.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from dock_common.proc import node_command, start, stop

RATES = (1000, 2000, 3000, 4000, 5000, 6000, 8000, 10000, 12000, 16000)

PUBLISHER = r"""
import json, sys, time
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
rates = [int(r) for r in sys.argv[1].split(",")]
n_topics, step_s, prefix = int(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
rclpy.init()
node = Node("bench_publisher")
js = JointState(name=["gyro_x", "gyro_y", "gyro_z", "slide_z"], position=[0.1, 0.2, 0.3, 0.4],
                velocity=[0.0] * 4, effort=[0.0] * 4)
data = serialize_message(js)
sent = {}
for k, rate in enumerate(rates):
    pubs = [node.create_publisher(JointState, f"{prefix}/r{k}_t{j}", QoSProfile(depth=1000))
            for j in range(n_topics)]
    end = time.time() + 30
    while any(p.get_subscription_count() == 0 for p in pubs) and time.time() < end:
        time.sleep(0.01)
    time.sleep(0.5)
    n = int(rate * step_s)
    t0 = time.perf_counter()
    for i in range(n):
        pubs[i % n_topics].publish(data)
        if i % 50 == 49:
            delay = t0 + (i + 1) / rate - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
    elapsed = time.perf_counter() - t0
    sent[rate] = {"sent": n, "achieved_hz": n / elapsed, "topics": [p.topic_name for p in pubs]}
    time.sleep(1.0)  # let the subscriber drain before the next step
print("RESULT " + json.dumps(sent), flush=True)
"""

LOAD_PUBLISHER = r"""
import sys, time
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
n_topics, rate, duration = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
rclpy.init()
node = Node("bench_load")
data = serialize_message(JointState(name=["a", "b", "c", "d"], position=[0.0] * 4))
pubs = [node.create_publisher(JointState, f"/bench/load_{j}", QoSProfile(depth=10))
        for j in range(n_topics)]
end = time.time() + 30
while any(p.get_subscription_count() == 0 for p in pubs) and time.time() < end:
    time.sleep(0.01)
time.sleep(0.5)
print("LOAD_START", flush=True)
t0 = time.perf_counter()
i = 0
while time.perf_counter() - t0 < duration:
    for p in pubs:
        p.publish(data)
    i += 1
    time.sleep(max(0.0, t0 + i / rate - time.perf_counter()))
print("LOAD_END", flush=True)
time.sleep(0.5)
"""

PEER = r"""
import json, signal, sys, threading
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
topics = sys.argv[1].split(",")
rclpy.init()
node = Node("bench_peer")
counts = dict.fromkeys(topics, 0)
DRAIN_MAX = 256  # the recorder's batching (dock_bag.recorder_node.DRAIN_MAX)
subs = {}
def make(topic):
    def cb(data):
        taken = 1
        sub = subs[topic]
        with sub.handle:
            while taken < DRAIN_MAX:
                if sub.handle.take_message(JointState, True) is None:
                    break
                taken += 1
        counts[topic] += taken
    return cb
for t in topics:
    subs[t] = node.create_subscription(JointState, t, make(t), QoSProfile(depth=1000),
                                       raw=True)
print("PEER_READY", flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
print("COUNTS " + json.dumps(counts), flush=True)
"""


def _env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _wait_text(log: Path, text: str, proc: subprocess.Popen, timeout: float) -> str:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        content = log.read_text(errors="replace")
        if text in content:
            return content
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    raise RuntimeError(f"{proc.args[:3]} did not print {text!r}:\n{log.read_text()[-2000:]}")


def _cpu_seconds(pid: int) -> float:
    """utime + stime of a process [s], from /proc/<pid>/stat."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _topics(prefix: str, rates: tuple[int, ...], n_topics: int) -> list[str]:
    return [f"{prefix}/r{k}_t{j}" for k in range(len(rates)) for j in range(n_topics)]


def _recorder_command(bag: Path, discovery_period: float, topics: list[str]) -> list[str]:
    """recorder_node writing ``bag`` from ``topics`` (no rosbag2 plugins, no ros2 CLI)."""
    return node_command(
        "dock_bag.recorder_node",
        f"output:={bag}",
        f"discovery_period:={discovery_period}",
        "topics:=[" + ",".join(topics) + "]",
    )


def _throughput(
    kind: str, n_topics: int, rates: tuple[int, ...], step_s: float, work: Path, domain: int
) -> dict[int, tuple[int, int, float]]:
    """rate → (sent, received, achieved publish rate) for 'recorder' or 'peer'."""
    env = _env(domain)
    prefix = f"/bench/{kind}{n_topics}"
    topics = _topics(prefix, rates, n_topics)
    bag = work / f"bag_{kind}_{n_topics}_{time.monotonic_ns()}"  # a fresh bag per repeat
    if kind == "recorder":
        sub = start(_recorder_command(bag, 0.1, topics), work / f"{kind}{n_topics}.log", env=env)
        _wait_text(work / f"{kind}{n_topics}.log", "recording to", sub, 60)
    else:
        sub = start(
            [sys.executable, "-c", PEER, ",".join(topics)], work / f"{kind}{n_topics}.log", env=env
        )
        _wait_text(work / f"{kind}{n_topics}.log", "PEER_READY", sub, 60)
    pub_log = work / f"pub_{kind}{n_topics}.log"
    pub = start(
        [
            sys.executable,
            "-c",
            PUBLISHER,
            ",".join(map(str, rates)),
            str(n_topics),
            str(step_s),
            prefix,
        ],
        pub_log,
        env=env,
    )
    text = _wait_text(pub_log, "RESULT ", pub, 60 + len(rates) * (step_s + 3) * 3)
    sent = json.loads(text.split("RESULT ", 1)[1].splitlines()[0])
    pub.wait(timeout=30)
    stop(sub, grace=20.0)
    if kind == "recorder":
        from dock_bag import BagReader

        counts = {name: t.message_count for name, t in BagReader(bag).topics.items()}
    else:
        log = (work / f"{kind}{n_topics}.log").read_text()
        counts = json.loads(log.split("COUNTS ", 1)[1].splitlines()[0])
    out = {}
    for rate in rates:
        info = sent[str(rate)]
        got = sum(counts.get(t, 0) for t in info["topics"])
        out[rate] = (info["sent"], got, info["achieved_hz"])
    return out


def _cpu_share(
    kind: str, n_topics: int, rate: float, duration: float, work: Path, domain: int
) -> float:
    """CPU seconds per wall second of the recorder / peer under the default load."""
    env = _env(domain)
    topics = [f"/bench/load_{j}" for j in range(n_topics)]
    log = work / f"cpu_{kind}.log"
    if kind == "recorder":
        bag = work / f"bag_cpu_{time.monotonic_ns()}"
        sub = start(_recorder_command(bag, 0.2, topics), log, env=env)
        _wait_text(log, "recording to", sub, 60)
    else:
        sub = start([sys.executable, "-c", PEER, ",".join(topics)], log, env=env)
        _wait_text(log, "PEER_READY", sub, 60)
    pub_log = work / f"load_{kind}.log"
    pub = start(
        [sys.executable, "-c", LOAD_PUBLISHER, str(n_topics), str(rate), str(duration)],
        pub_log,
        env=env,
    )
    _wait_text(pub_log, "LOAD_START", pub, 60)
    time.sleep(1.0)  # past discovery and the first flush
    c0, t0 = _cpu_seconds(sub.pid), time.monotonic()
    time.sleep(duration - 2.0)
    c1, t1 = _cpu_seconds(sub.pid), time.monotonic()
    pub.wait(timeout=60)
    stop(sub, grace=20.0)
    return (c1 - c0) / (t1 - t0)


def _max_loss_free(results: dict[int, tuple[int, int, float]]) -> int:
    """The highest rate up to which every step lost nothing (stops at the first loss)."""
    best = 0
    for rate in sorted(results):
        sent, got, _ = results[rate]
        if got == sent:
            best = rate
        else:
            break
    return best


def _lossy_steps(results: dict[int, tuple[int, int, float]]) -> str:
    lossy = [
        f"{rate} ({sent - got} lost)"
        for rate, (sent, got, _) in sorted(results.items())
        if got != sent
    ]
    return ", ".join(lossy) or "none"


def _spread(values: list[float]) -> str:
    return f"{sorted(values)[len(values) // 2]:.2f} (spread {min(values):.2f}..{max(values):.2f})"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--quick", action="store_true", help="fewer rates, shorter steps")
    parser.add_argument("--repeat", type=int, default=3, help="repeats of every measurement")
    args = parser.parse_args()
    rates = RATES[::2] if args.quick else RATES
    step_s = 1.0 if args.quick else 2.0
    # the caller's isolated domain when it has one (DOCK_TEST_ROS_DOMAIN_ID), else a
    # pid-derived one
    domain = int(os.environ.get("DOCK_TEST_ROS_DOMAIN_ID", 150 + os.getpid() % 60))
    summary = []
    with tempfile.TemporaryDirectory(prefix="bench_recorder_") as tmp:
        work = Path(tmp)
        print(
            f"recorder_node benchmark (ROS_DOMAIN_ID={domain}, {os.cpu_count()} cores, "
            f"load average {os.getloadavg()[0]:.2f} at start, {args.repeat} repeats)"
        )
        for n_topics in (1, 10):
            label = "1 JointState topic" if n_topics == 1 else f"{n_topics} JointState topics"
            ratios, maxima = [], []
            for rep in range(args.repeat):
                rec = _throughput("recorder", n_topics, rates, step_s, work, domain)
                peer = _throughput("peer", n_topics, rates, step_s, work, domain)
                print(
                    f"\nthroughput, {label}, repeat {rep + 1} (rate = total messages/s, "
                    f"{step_s:g} s per step)"
                )
                print(f"  {'rate':>7} {'sent':>7} {'achieved':>9} {'recorder':>9} {'peer':>9}")
                for rate in rates:
                    s, g, hz = rec[rate]
                    print(f"  {rate:>7} {s:>7} {hz:>9.0f} {g:>9} {peer[rate][1]:>9}")
                r_max, p_max = _max_loss_free(rec), _max_loss_free(peer)
                ratio = r_max / p_max if p_max else float("nan")
                ratios.append(ratio)
                maxima.append((r_max, p_max))
                print(
                    f"  loss-free up to: recorder {r_max} msg/s, batching counting peer "
                    f"{p_max} msg/s, ratio {ratio:.2f} (the publisher tops out near the "
                    f"last rates)"
                )
                print(f"  steps with loss: recorder {_lossy_steps(rec)}; peer {_lossy_steps(peer)}")
            summary.append(
                f"loss-free throughput, {label}: recorder "
                f"{[m[0] for m in maxima]} msg/s, peer {[m[1] for m in maxima]} "
                f"msg/s; ratio recorder / peer {_spread(ratios)}"
            )
        duration = 6.0 if args.quick else 12.0
        cpu = []
        for _ in range(args.repeat):
            rec_cpu = _cpu_share("recorder", 8, 100.0, duration, work, domain)
            peer_cpu = _cpu_share("peer", 8, 100.0, duration, work, domain)
            cpu.append((rec_cpu, peer_cpu))
            print(
                f"\nCPU share at the default load (8 topics x 100 Hz = 800 msg/s): "
                f"recorder {100 * rec_cpu:.1f} % of one core, batching counting peer "
                f"{100 * peer_cpu:.1f} %, ratio {rec_cpu / peer_cpu:.2f}"
            )
        summary.append(
            f"CPU at 8 topics x 100 Hz: recorder "
            f"{[round(100 * c[0], 1) for c in cpu]} %, peer "
            f"{[round(100 * c[1], 1) for c in cpu]} % of a core; ratio recorder / "
            f"peer {_spread([c[0] / c[1] for c in cpu])} (> 1: recorder costs more)"
        )
    print(f"\nsummary (load average {os.getloadavg()[0]:.2f} at the end)")
    for line in summary:
        print(f"  {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
