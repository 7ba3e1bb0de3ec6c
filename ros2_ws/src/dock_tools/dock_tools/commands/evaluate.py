"""``dock evaluate``: every controller mode through the real nodes, one collision each.

Per mode (or per value of ``--sweep``) it starts three real processes, sim_node
(``step_mode`` lockstep, ``real_time_factor``, ``--sim-set`` parameters),
controller_node (``use_sim_time``, ``step_mode`` lockstep, ``mode``, ``--set``
parameters) and the recorder (``recorder_node``, as ``dock record -o
<output>/bags/<run>`` starts it, polling every :data:`RECORDER_POLL_S`); waits for
the scenario service and for every subscription of the controller and the recorder;
triggers the scenario at simulated time 0 (``pulse_6d`` with reset, Section 5.1;
or ``docking`` in mode ``damping1``, Section 6, where the controller's commands drive
the MR dampers and locks); follows ``/clock`` to start + ``--duration``; stops the
processes (SIGINT, then SIGKILL) and analyses the bag with :mod:`dock_sim.evaluation`.

Lock-step (the default, dock_sim.lockstep) makes every run reproducible: the
simulation advances a sensor period only once the controller answered the samples,
so two runs give the same bag up to the run's end (message data and stamps) and the
same table to the last digit, whatever the machine load. ``--step-mode free`` runs
the two processes against each other in wall time as before (results then vary).

``--offline`` gives the same table (the same metrics, dock_sim.evaluation, the same
columns) without the nodes: every run through the fused offline closed loop
(dock_controller.closed_loop.run_many, the plant and controller compiled, one worker
thread per core), which is the lock-step node pair's closed loop command for
command (tests/graph/test_lockstep_nodes.py). It takes the ``--sim-set`` parameters
the offline plant has (:data:`OFFLINE_SIM`) and refuses the others, and writes no
bags.

Writes ``<output>/evaluation.md`` and ``evaluation.json`` (default output
``out/evaluate/<scenario>/``; with ``--sweep`` also ``tradeoff.png``), keeps the bags
under ``<output>/bags/`` and the node logs under ``<output>/logs/``. Unless
ROS_DOMAIN_ID is set, the run uses a domain of its own so that other sessions on
this host do not meet its nodes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from dock_common import proc as process_group
from dock_common import topics as suite_topics
from dock_controller.control_laws import MODES, PASSIVE_MODES
from dock_sim.limits import MAX_RUN_DURATION
from dock_tools.commands.options import Number, seconds

#: The recorder is subscribed to these before the scenario starts: what the analysis
#: (dock_sim.evaluation) and the lock-step tests read, the closed loop's every topic.
RECORDED = (
    suite_topics.CLOCK,
    *suite_topics.ENCODERS,
    suite_topics.SLIDE_DISPLACEMENT,
    suite_topics.JOINT_STATES,
    suite_topics.BASE_ODOM,
    suite_topics.LOAD,
    suite_topics.DAMPER_STATE,
    suite_topics.DAMPER_COMMAND,
    suite_topics.SCENARIO_EVENT,
    suite_topics.DIAGNOSTICS,
)

PASSIVE_DEFAULT = ("passive_damping1", "passive_damping2")
#: The registered modes that are not passive presets (dock_controller.laws).
SEMI_ACTIVE = tuple(m for m in MODES if m not in PASSIVE_MODES)
DEFAULT_MODES = PASSIVE_DEFAULT + SEMI_ACTIVE
ALL_MODES = MODES
#: Wall time the recorder gets to write what is in flight once sim_node stopped [s].
DRAIN_S = 1.5
#: sim_node's lockstep_timeout here: a live controller on a loaded machine must never
#: be skipped (a timeout makes the run depend on timing; counted and reported).
LOCKSTEP_TIMEOUT_S = 10.0
#: The recorder's poll_period here [s] (its default 0.01): each poll is a turn of its
#: executor, whose wait-set scan cost as much CPU as the bag writing itself (py-spy: 50 %
#: of the recorder's samples) at 100 polls a second; the lock-step topics' histories
#: (LOCKSTEP_HISTORY_DEPTH) and the recorder's queue_depth hold what 50 ms bring.
RECORDER_POLL_S = 0.05
#: How often the runner reads the newest /clock while a run goes [s] (its end is seen
#: within this).
CLOCK_POLL_S = 0.02
#: The sim_node parameters ``--offline`` takes (dock_sim.plant.PlantSettings fields of
#: the same name and meaning); stiffness and damping on a pulse only.
OFFLINE_SIM = (
    "encoder_noise_std",
    "displacement_noise_std",
    "noise_seed",
    "encoder_counts_per_revolution",
    "displacement_resolution",
    "sensor_rate",
    "rtol",
    "stiffness",
    "damping",
)
#: The node runs' options and their defaults, refused with ``--offline`` when changed.
NODES_ONLY = {"real_time_factor": 0.0, "step_mode": "lockstep", "timeout": 180.0}


def add_arguments(p: argparse.ArgumentParser) -> None:
    from dock_tools.commands.options import add_mechanism

    add_mechanism(p)  # both nodes' mechanism_file
    p.add_argument(
        "--scenario",
        default="pulse_6d",
        help="any scenario of the registry (docs/scenarios.md), started with reset: "
        "pulse_6d (Section 5.1, default), custom, unidirectional:<axis>, "
        "wrench_csv:<file>, docking (Section 6 in mode damping1, or docking:damping2; "
        "dampers and locks driven by the controller)",
    )
    p.add_argument(
        "--modes",
        nargs="+",
        choices=ALL_MODES,
        default=None,
        help="controller modes (default: passive_damping1 passive_damping2 and "
        "every semi-active mode; with --sweep: skyhook)",
    )
    p.add_argument(
        "--duration",
        type=seconds(MAX_RUN_DURATION),
        default=10.0,
        help="simulated seconds after the scenario start (default 10)",
    )
    p.add_argument(
        "--real-time-factor",
        type=Number(0.0, 1e6),
        default=0.0,
        help="sim_node pace; with lockstep an upper bound (default 0: as fast "
        "as the closed loop runs)",
    )
    p.add_argument(
        "--step-mode",
        choices=("lockstep", "free"),
        default="lockstep",
        help="lockstep (default): reproducible; free: sim_node and "
        "controller_node race in wall time",
    )
    p.add_argument(
        "--sim-set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="extra sim_node parameter, repeatable, NAME=VALUE or NAME:=VALUE (the value "
        "in ROS/YAML syntax), e.g. --sim-set encoder_noise_std=1e-5 --sim-set noise_seed=3; "
        "sim_node runs headless (marker_rate 0: no /dock/markers, /tf) unless "
        "--sim-set marker_rate=30.0",
    )
    p.add_argument("--output", default=None, help="output folder (default out/evaluate/<scenario>)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="extra controller parameter, repeatable, NAME=VALUE or NAME:=VALUE (the value "
        "in ROS/YAML syntax), e.g. --set hold_time=0.05",
    )
    p.add_argument(
        "--sweep",
        nargs="+",
        metavar=("NAME", "VALUES"),
        default=None,
        help="one mode over several values of one controller parameter, e.g. "
        "--sweep skyhook_gain [1.6,4.0,0.8,80] [3.2,8.0,1.6,160]; "
        "writes tradeoff.png",
    )
    p.add_argument(
        "--timeout",
        type=seconds(86_400.0),
        default=180.0,
        help="wall-clock limit per run [s] (default 180)",
    )
    p.add_argument(
        "--offline",
        action="store_true",
        help="no nodes: the same table from the fused offline closed loop "
        "(dock_controller.closed_loop), every run on one worker per core; --sim-set "
        f"takes {', '.join(OFFLINE_SIM)} (stiffness, damping: pulses only)",
    )


def _stop(procs: list[subprocess.Popen], grace: float = 10.0) -> None:
    """SIGINT to every process group, then SIGKILL to what is left after grace."""
    process_group.stop(procs, grace)


def ros_value(text: str) -> str:
    """A ROS override value: a numeric list with any float becomes all floats (ROS
    refuses mixed arrays such as [1.6,4.0,0.8,80]); anything else is passed as is."""
    import yaml

    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    if (
        isinstance(value, list)
        and value
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        and any(isinstance(v, float) for v in value)
    ):
        return "[" + ",".join(repr(float(v)) for v in value) + "]"
    return text


class RunFailed(RuntimeError):
    pass


def silent_controller(controller: subprocess.Popen, logs: Path) -> str:
    """The one line that fails a lock-step run at sim_node's first lockstep timeout: the
    controller did not answer a tick within LOCKSTEP_TIMEOUT_S, so the run would go on at
    one tick per timeout (and its result would depend on timing)."""
    state = ""
    try:
        fields = Path(f"/proc/{controller.pid}/stat").read_text().rsplit(")", 1)[1].split()
        if fields[0] in ("T", "t"):
            state = " (its process is stopped, e.g. by SIGSTOP)"
    except (OSError, IndexError):
        pass
    return (
        f"controller_node sent no DamperCommand within sim_node's lockstep_timeout "
        f"({LOCKSTEP_TIMEOUT_S:g} s){state}; run failed; see {logs}/controller_node.log"
    )


def start_request(scenario: str) -> Any:
    """The StartScenario request of ``--scenario`` (dock_sim.scenarios.spec_from_text's
    forms), with reset; a docking starts its dampers at Damping 1 unless named."""
    from dock_msgs.srv import StartScenario

    name, _, arg = scenario.partition(":")
    request = StartScenario.Request(scenario=name, reset=True)
    if name == "unidirectional":
        request.axis = arg
    elif name == "wrench_csv":
        request.file = str(Path(arg).resolve())
    elif name == "docking":
        request.mode = arg or "damping1"
    return request


def node_arguments(
    mode: str, params: list[str], args: argparse.Namespace
) -> tuple[list[str], list[str]]:
    """The ``--ros-args`` of sim_node and controller_node for one run: (sim, controller)."""
    step = getattr(args, "step_mode", "lockstep")
    ctl_args = ["-p", "use_sim_time:=true", "-p", f"mode:={mode}", "-p", f"step_mode:={step}"]
    mechanism_file = getattr(args, "mechanism_file", "")
    if mechanism_file:  # the same file for both nodes
        ctl_args += ["-p", f"mechanism_file:={mechanism_file}"]
    for item in params:
        name, value = split_item(item)
        ctl_args += ["-p", f"{name}:={ros_value(value)}"]
    sim_args = [
        "-p",
        f"real_time_factor:={args.real_time_factor}",
        "-p",
        f"step_mode:={step}",
        "-p",
        f"lockstep_timeout:={LOCKSTEP_TIMEOUT_S}",
        # headless: no /dock/markers and /tf (a quarter of sim_node's CPU per tick at
        # 30 Hz; nothing here reads them); --sim-set marker_rate=30.0 to watch a run live
        "-p",
        "marker_rate:=0.0",
    ]
    if mechanism_file:
        sim_args += ["-p", f"mechanism_file:={mechanism_file}"]
    for item in getattr(args, "sim_set", []):
        name, value = split_item(item)
        sim_args += ["-p", f"{name}:={ros_value(value)}"]
    return sim_args, ctl_args


#: The node processes of one run, in the order :func:`run_once` starts them.
NODE_NAMES = ("sim_node", "controller_node", "recorder")


class _Watch:
    """What :func:`run_once` follows on the graph while the nodes run: the newest
    /clock, the DamperCommands seen, sim_node's lockstep_timeouts (its /diagnostics),
    and whether the processes are alive and in time."""

    def __init__(self, procs: list[subprocess.Popen], logs: Path, deadline: float, lockstep: bool):
        self.procs, self.logs, self.deadline, self.lockstep = procs, logs, deadline, lockstep
        self.clock = -math.inf
        self.commands = 0
        self.lockstep_timeouts = 0

    def on_clock(self, msg: Any) -> None:
        self.clock = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def on_command(self, msg: Any) -> None:
        self.commands += 1

    def on_diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            count = {kv.key: kv.value for kv in status.values}.get("lockstep_timeouts", "")
            if count.isdigit():
                self.lockstep_timeouts = max(self.lockstep_timeouts, int(count))

    def check(self, what: str) -> None:
        """RunFailed if a node exited, the run timed out or the controller went silent."""
        for proc, name in zip(self.procs, NODE_NAMES, strict=True):
            if proc.poll() is not None:
                raise RunFailed(
                    f"{name} exited ({proc.returncode}) while {what}; see {self.logs}/{name}.log"
                )
        if time.monotonic() > self.deadline:
            raise RunFailed(f"timed out while {what}; see {self.logs}")
        if self.lockstep and self.lockstep_timeouts:
            raise RunFailed(silent_controller(self.procs[1], self.logs))


def _wait_until_ready(node: Any, client: Any, watch: _Watch) -> None:
    """Until the scenario service answers, the controller commands (free running) and
    the controller and the recorder have subscribed to what the run needs."""
    import rclpy

    from dock_bag.recorder_node import NODE_NAME as RECORDER_NODE
    from dock_common import topics
    from dock_msgs.msg import DamperCommand

    def recording(topic: str) -> bool:
        return any(
            i.node_name == RECORDER_NODE for i in node.get_subscriptions_info_by_topic(topic)
        )

    cmd_sub = node.create_subscription(DamperCommand, topics.DAMPER_COMMAND, watch.on_command, 10)
    try:
        while not client.wait_for_service(timeout_sec=0.2):
            watch.check("waiting for /dock/start_scenario")
        # lock-step: the simulation waits for the scenario, the controller for samples
        while watch.commands == 0 and not watch.lockstep:
            rclpy.spin_once(node, timeout_sec=0.1)
            watch.check("waiting for the first DamperCommand")
    finally:
        node.destroy_subscription(cmd_sub)
    # controller_node on the encoders (lock-step: on the odometry and the damper
    # state too); the recorder on every topic the analysis reads, the controller's
    # commands included (under load it subscribes one topic after another over
    # seconds, and a volatile topic's samples before its match are not recorded)
    both = 2 if watch.lockstep else 1
    while (
        node.count_subscribers(topics.ENCODER_GYRO_X) < 2
        or node.count_subscribers(topics.BASE_ODOM) < both
        or node.count_subscribers(topics.DAMPER_STATE) < both
        or node.count_publishers(topics.DAMPER_COMMAND) < 1
        or not all(recording(t) for t in RECORDED)
    ):
        rclpy.spin_once(node, timeout_sec=0.1)
        watch.check("waiting for the controller and the recorder to subscribe")
    time.sleep(0.5)  # the matches with the publishers follow the subscriptions


def _start_scenario(node: Any, client: Any, scenario: str) -> float:
    """Call /dock/start_scenario; the scenario's start time [s] (RunFailed if refused)."""
    import rclpy

    future = client.call_async(start_request(scenario))
    rclpy.spin_until_future_complete(node, future, timeout_sec=30.0)
    response = future.result()
    if response is None or not response.success:
        raise RunFailed(
            "scenario refused: " + ("no answer" if response is None else response.message)
        )
    return float(response.start_time)


def _stop_nodes(procs: list[subprocess.Popen], lockstep: bool) -> None:
    """Stop the node processes so that the recorder gets every sample and command."""
    if lockstep:
        # Upstream first, each exit waiting until a live subscriber acknowledged
        # its samples (dock_common.node.main): sim_node (no new tick; its sensor
        # samples reach the controller and the recorder), then the controller (its
        # last commands reach the recorder), then the recorder, which writes what
        # is still queued when it closes.
        _stop(procs[:1])
        _stop(procs[1:2])
        _stop(procs[2:])
    else:
        # sim_node and controller first; the recorder gets what is still in flight
        _stop(procs[:2])
        if len(procs) > 2:
            time.sleep(DRAIN_S)
        _stop(procs[2:])


def run_once(
    node: Any,
    label: str,
    mode: str,
    params: list[str],
    args: argparse.Namespace,
    out: Path,
    cpu: dict[str, float] | None = None,
) -> tuple[Path, float, float]:
    """One collision through the real nodes; returns (bag, scenario start, wall s).

    With ``cpu`` (a dict), it receives the CPU seconds (user + system, psutil) each
    process spent from the scenario start until /clock passed the duration: keys
    ``sim_node``, ``controller_node``, ``recorder`` and ``runner`` (this process).
    Steps: the nodes' arguments (:func:`node_arguments`), the processes, the wait for
    their subscriptions (:func:`_wait_until_ready`), the scenario
    (:func:`_start_scenario`), /clock followed to the duration, the stop
    (:func:`_stop_nodes`).
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    from dock_common import topics
    from dock_msgs.srv import StartScenario

    safe = re.sub(r"[^A-Za-z0-9_.=-]+", "_", label)
    bag = out / "bags" / safe
    logs = out / "logs" / safe
    if bag.exists():
        shutil.rmtree(bag)
    bag.parent.mkdir(parents=True, exist_ok=True)
    logs.mkdir(parents=True, exist_ok=True)

    py = sys.executable
    sim_args, ctl_args = node_arguments(mode, params, args)
    procs: list[subprocess.Popen] = []
    watch = _Watch(
        procs,
        logs,
        time.monotonic() + args.timeout,
        getattr(args, "step_mode", "lockstep") == "lockstep",
    )
    subs: list[Any] = []
    try:
        for cmd, name in (
            ([py, "-m", "dock_sim.sim_node", "--ros-args", *sim_args], "sim_node"),
            (
                [py, "-m", "dock_controller.controller_node", "--ros-args", *ctl_args],
                "controller_node",
            ),
            (
                [py, "-m", "dock_bag.recorder_node", "--ros-args", "-p", f"output:={bag}"]
                + ["-p", f"poll_period:={RECORDER_POLL_S}"],
                "recorder",
            ),
        ):
            procs.append(process_group.start(cmd, logs / f"{name}.log"))
        # The newest /clock only, read every CLOCK_POLL_S: one callback per 100 Hz
        # sample cost this process 1.1 to 1.5 ms of CPU per tick, beside the nodes.
        subs.append(node.create_subscription(Clock, topics.CLOCK, watch.on_clock, 1))
        subs.append(
            node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, watch.on_diagnostics, 10)
        )
        client = node.create_client(StartScenario, topics.START_SCENARIO)
        _wait_until_ready(node, client, watch)
        t0 = _start_scenario(node, client, args.scenario)
        cpu0 = _cpu_seconds(procs, NODE_NAMES) if cpu is not None else {}
        sim_wall = time.monotonic()
        while watch.clock < t0 + args.duration + 0.05:
            time.sleep(CLOCK_POLL_S)
            rclpy.spin_once(node, timeout_sec=0.1)
            watch.check("following /clock")
        sim_wall = time.monotonic() - sim_wall
        if cpu is not None:
            cpu.update({k: v - cpu0[k] for k, v in _cpu_seconds(procs, NODE_NAMES).items()})
        node.destroy_client(client)
    finally:
        for s in subs:
            node.destroy_subscription(s)
        _stop_nodes(procs, watch.lockstep)
    return bag, t0, sim_wall


def _cpu_seconds(procs: list[subprocess.Popen], names: tuple[str, ...]) -> dict[str, float]:
    """CPU seconds (user + system) so far of each node process and of this one."""
    import psutil

    out = {}
    for proc, name in zip(procs, names, strict=True):
        t = psutil.Process(proc.pid).cpu_times()
        out[name] = t.user + t.system
    t = psutil.Process().cpu_times()
    out["runner"] = t.user + t.system
    return out


def _labels(args: argparse.Namespace) -> list[tuple[str, str, list[str]]]:
    """(label, mode, controller parameters) of every run."""
    if args.sweep:
        if len(args.sweep) < 2:
            raise ValueError("--sweep needs NAME and at least one VALUE")
        if args.modes and len(args.modes) != 1:
            raise ValueError("--sweep runs one mode; give one --modes")
        mode = args.modes[0] if args.modes else "skyhook"
        name, values = args.sweep[0], args.sweep[1:]
        return [(f"{mode} {name}={v}", mode, [*args.set, f"{name}={v}"]) for v in values]
    return [(m, m, list(args.set)) for m in (args.modes or DEFAULT_MODES)]


def split_item(item: str) -> tuple[str, str]:
    """``NAME=VALUE`` or ROS's ``NAME:=VALUE`` → (name, value); ValueError without '='."""
    name, sep, value = item.partition(":=") if ":=" in item else item.partition("=")
    if not sep or not name.strip():
        raise ValueError("needs NAME=VALUE (or NAME:=VALUE)")
    return name.strip(), value.strip()


def _mechanism_file(args: argparse.Namespace) -> str:
    """The full path of ``--mechanism`` ("" if not given); ValueError naming the element
    of a file the model cannot use, or a mechanism_file also given with --set/--sim-set."""
    for flag, items in (("--set", args.set), ("--sim-set", args.sim_set)):
        for item in items:
            if item.split(":=", 1)[0].split("=", 1)[0].strip() == "mechanism_file":
                raise ValueError(f"{flag} {item!r}: give mechanism_file with --mechanism")
    if args.mechanism is None:
        return ""
    from dock_sim.description import MechanismError, read_mechanism

    full = os.path.abspath(args.mechanism)
    try:
        read_mechanism(full)
    except MechanismError as err:
        raise ValueError(f"--mechanism: {err}") from None
    return full


def check_items(flag: str, items: list[str], parameters: Any, fixed: dict[str, Any]) -> str | None:
    """Why the ``--set``/``--sim-set`` items cannot go to the node, as one line naming
    the item and the field (unknown name, refused value), or None. ``fixed`` are the
    values this command sets itself (the mode of the run, step_mode)."""
    import yaml

    changed = dict(fixed)
    for item in items:
        try:
            name, text = split_item(item)
        except ValueError as err:
            return f"{flag} {item!r}: {err}"
        if name not in parameters:
            return f"{flag} {item!r}: {parameters.node} has no parameter {name!r}"
        try:
            changed[name] = _numbers(yaml.safe_load(ros_value(text)))
        except yaml.YAMLError:
            return f"{flag} {item!r}: {name}: the value is not a ROS parameter value"
        refused = parameters.by_name[name].check(changed[name])
        if refused is not None:
            return f"{flag} {item!r}: {name} {refused}"
    problem = parameters.validate(changed)
    return None if problem is None else f"{flag}: {problem}"


def _numbers(value: Any) -> Any:
    """YAML 1.1 reads ``2e-5`` as a string, ROS's parameter parser as a double."""
    if isinstance(value, list):
        return [_numbers(v) for v in value]
    if isinstance(value, str):
        for kind in (int, float):
            try:
                return kind(value)
            except ValueError:
                pass
    return value


def _inputs(args: argparse.Namespace) -> tuple[Any, list[tuple[str, str, list[str]]], dict]:
    """The checked inputs: (scenario spec, runs (label, mode, --set items), the
    controller values this command fixes). ValueError with the one line to print;
    sets ``args.mechanism_file`` (the full path of --mechanism, or "")."""
    from dock_controller.controller_settings import PARAMETERS as CONTROLLER
    from dock_sim.scenarios import ScenarioError, spec_from_text
    from dock_sim.sim_settings import PARAMETERS as SIM

    try:
        spec = spec_from_text(args.scenario)
        if spec.docking and spec.mode == "rigid":
            raise ScenarioError("mode: rigid holds every joint; the controller needs damping1/2")
    except ScenarioError as err:
        raise ValueError(f"--scenario: {err}") from None
    runs = _labels(args)
    args.mechanism_file = _mechanism_file(args)
    step = {"step_mode": args.step_mode}
    sim_fixed, ctl_fixed = dict(step), dict(step)
    if args.mechanism_file:
        from dock_controller.controller_settings import following_mechanism

        sim_fixed["mechanism_file"] = args.mechanism_file
        defaults = {p.name: p.default for p in CONTROLLER}
        ctl_fixed.update(following_mechanism(defaults, args.mechanism_file, ()))
        ctl_fixed["mechanism_file"] = args.mechanism_file
    problem = check_items("--sim-set", args.sim_set, SIM, sim_fixed) or next(
        filter(
            None,
            (check_items("--set", p, CONTROLLER, {**ctl_fixed, "mode": m}) for _, m, p in runs),
        ),
        None,
    )
    if problem is not None:
        raise ValueError(problem)
    return spec, runs, ctl_fixed


def main(args: argparse.Namespace) -> int:
    """``dock evaluate``: the inputs checked (:func:`_inputs`), then every run offline
    (:func:`run_offline`) or through the real nodes (:func:`_run_on_graph`), then the
    results written (:func:`write_results`)."""
    offline = getattr(args, "offline", False)
    try:
        spec, runs, ctl_fixed = _inputs(args)
        jobs = offline_jobs(args, spec, runs, ctl_fixed) if offline else []
    except ValueError as err:
        print(f"dock evaluate: {err}", file=sys.stderr)
        return 2
    root = Path(os.environ.get("DOCK_ROOT") or Path.cwd())
    out = Path(args.output) if args.output else root / "out" / "evaluate" / spec.name
    out.mkdir(parents=True, exist_ok=True)
    if offline:
        total = time.monotonic()
        print(f"running {len(jobs)} runs of {args.duration:g} s of {args.scenario} offline ...")
        results, failed = run_offline(runs, jobs, args.duration)
        return write_results(args, spec, out, results, failed, total)
    return _run_on_graph(args, spec, runs, out)


def _run_on_graph(
    args: argparse.Namespace, spec: Any, runs: list[tuple[str, str, list[str]]], out: Path
) -> int:
    """Every run through the real nodes (:func:`run_once`), each bag evaluated
    (:func:`_bag_result`); the exit code of :func:`write_results` (130: interrupted)."""
    if "ROS_DOMAIN_ID" not in os.environ:  # keep away from other sessions on this host
        os.environ["ROS_DOMAIN_ID"] = str(120 + os.getpid() % 100)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

    import rclpy

    rclpy.init()
    node = rclpy.create_node("dock_evaluate")
    results: dict[str, dict[str, Any]] = {}
    failed: dict[str, str] = {}
    total = time.monotonic()
    try:
        for label, mode, params in runs:
            wall = time.monotonic()
            print(f"[{label}] running {args.duration:g} s of {args.scenario} ...", flush=True)
            try:
                bag, t0, sim_wall = run_once(node, label, mode, params, args, out)
            except RunFailed as err:
                print(f"[{label}] FAILED: {err}", file=sys.stderr, flush=True)
                failed[label] = str(err)
                continue
            r = _bag_result(args, out, mode, params, bag, t0, sim_wall, wall)
            results[label] = r
            if r["lockstep_timeouts"]:
                print(
                    f"[{label}] WARNING: {r['lockstep_timeouts']} lock-step timeouts "
                    "(the controller did not answer in time): not reproducible",
                    file=sys.stderr,
                    flush=True,
                )
            print(
                f"[{label}] done in {r['wall_s']:.1f} s wall "
                f"(x{r['achieved_real_time_factor']} real time), {r['samples']} samples",
                flush=True,
            )
    except KeyboardInterrupt:
        print("dock evaluate: interrupted", file=sys.stderr)
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return write_results(args, spec, out, results, failed, total)


def _bag_result(
    args: argparse.Namespace,
    out: Path,
    mode: str,
    params: list[str],
    bag: Path,
    t0: float,
    sim_wall: float,
    wall: float,
) -> dict[str, Any]:
    """The dock evaluate metrics of one run's bag (dock_sim.evaluation, read back by
    dock_tools.evaluation.load_run) with the run's mode, parameters, bag and timing."""
    from dock_sim import evaluation as ev
    from dock_tools.evaluation import load_run

    r = ev.evaluate_run(load_run(bag, t0), args.duration)
    r.update(
        mode=mode,
        parameters=params,
        bag=str(bag),
        wall_s=round(time.monotonic() - wall, 2),
        achieved_real_time_factor=round(args.duration / sim_wall, 2) if sim_wall > 0 else None,
        paper_units=ev.to_paper(r),
        lockstep_timeouts=_lockstep_timeouts(out / "logs" / bag.name),
    )
    return r


def offline_jobs(
    args: argparse.Namespace, spec: Any, runs: list[tuple[str, str, list[str]]], fixed: dict
) -> list[Any]:
    """The closed_loop Jobs of ``--offline``: the plant from ``--scenario``,
    ``--mechanism`` and ``--sim-set`` (:data:`OFFLINE_SIM`), each run's controller from
    controller_node's defaults, ``fixed`` (the mechanism's) and its ``--set`` items, as
    the node pair gets them. ValueError naming an option or item the offline loop does
    not use."""
    import yaml

    from dock_controller import closed_loop
    from dock_controller.controller_settings import PARAMETERS as CONTROLLER

    for name, default in NODES_ONLY.items():
        if getattr(args, name) != default:
            raise ValueError(f"--{name.replace('_', '-')}: not used with --offline (no nodes)")
    plant_kw: dict[str, Any] = {}
    for item in args.sim_set:
        name, text = split_item(item)
        if name not in OFFLINE_SIM or (spec.docking and name in ("stiffness", "damping")):
            raise ValueError(
                f"--sim-set {item!r}: {name} is not used by --offline (it takes "
                f"{', '.join(OFFLINE_SIM)}; stiffness and damping on a pulse only)"
            )
        value = _numbers(yaml.safe_load(ros_value(text)))
        plant_kw[name] = tuple(float(v) for v in value) if isinstance(value, list) else value
    if spec.docking and not args.scenario.partition(":")[2]:
        from dataclasses import replace

        spec = replace(spec, mode="damping1")  # as start_request: the dampers at Damping 1
    if args.mechanism_file:
        from dock_sim.description import read_mechanism

        plant_kw["mechanism"] = read_mechanism(args.mechanism_file)
    plant = closed_loop.PlantSettings(scenario=spec, **plant_kw)
    defaults = {p.name: p.default for p in CONTROLLER}
    jobs = []
    for _, mode, params in runs:
        values = {**defaults, **{k: v for k, v in fixed.items() if k != "step_mode"}}
        for item in params:
            name, text = split_item(item)
            values[name] = _numbers(yaml.safe_load(ros_value(text)))
        jobs.append(closed_loop.Job(mode, values, args.duration, plant))
    return jobs


def run_offline(
    runs: list[tuple[str, str, list[str]]], jobs: list[Any], duration: float
) -> tuple[dict[str, dict[str, Any]], dict[str, str]]:
    """Every job through closed_loop.run_many: (results by label, failures by label),
    the results dock_sim.evaluation's metrics of each run as the node path has them."""
    from dock_controller import closed_loop

    results: dict[str, dict[str, Any]] = {}
    failed: dict[str, str] = {}
    wall = time.monotonic()
    done = closed_loop.run_many(jobs)
    wall = time.monotonic() - wall
    for (label, mode, params), (run, r) in zip(runs, done, strict=True):
        if run.status != "ok":
            failed[label] = f"the simulation stopped: {run.status}"
            continue
        r = dict(r or {})
        r.pop("contact", None)  # refined contact: none offline (the node pair has none)
        r.update(mode=mode, parameters=params, lockstep_timeouts=0)
        results[label] = r
        print(f"[{label}] done, {r['samples']} samples", flush=True)
    print(
        f"{len(jobs)} runs in {wall:.2f} s wall ({len(jobs) * duration / wall:.0f} simulated s/s)"
    )
    return results, failed


def write_results(
    args: argparse.Namespace,
    spec: Any,
    out: Path,
    results: dict[str, dict[str, Any]],
    failed: dict[str, str],
    total: float,
) -> int:
    """evaluation.md, evaluation.json (and tradeoff.png with --sweep); the table
    printed. Exit status 1 if a run failed."""
    from dock_sim import evaluation as ev

    table = ev.markdown_table(results, docking=spec.docking)
    if getattr(args, "offline", False):
        pace = "offline (dock_controller.closed_loop, the lock-step pair's loop)"
    elif args.step_mode == "lockstep":
        pace = "lock-step (reproducible)"
    else:
        pace = f"free, real_time_factor {args.real_time_factor:g}"
    title = f"# dock evaluate: {args.scenario}, {args.duration:g} s simulated, {pace}\n"
    if args.set:
        title += f"\nController parameters: {' '.join(args.set)}\n"
    if args.sim_set:
        title += f"\nsim_node parameters: {' '.join(args.sim_set)}\n"
    if args.mechanism_file:
        title += f"\nMechanism (both nodes' mechanism_file): {args.mechanism_file}\n"
    text = title + "\n" + table + "\n"
    late = {k: r["lockstep_timeouts"] for k, r in results.items() if r["lockstep_timeouts"]}
    if late:
        text += (
            "\nNot reproducible (lock-step timeouts): "
            + ", ".join(f"{k} ×{n}" for k, n in late.items())
            + "\n"
        )
    if failed:
        text += "\nFailed runs:\n" + "".join(f"- {k}: {v}\n" for k, v in failed.items())
    (out / "evaluation.md").write_text(text)
    doc = {
        "scenario": args.scenario,
        "offline": bool(getattr(args, "offline", False)),
        "duration_s": args.duration,
        "real_time_factor": args.real_time_factor,
        "step_mode": args.step_mode,
        "sim_parameters": args.sim_set,
        "units": "SI (rad, m, s, J, N)",
        "sweep": args.sweep,
        "runs": results,
        "failed": failed,
        "wall_s": round(time.monotonic() - total, 2),
    }
    (out / "evaluation.json").write_text(json.dumps(doc, indent=2, default=_json) + "\n")
    print("\n" + text)
    if args.sweep and results:
        from dock_tools.figures.tradeoff import plot_tradeoff

        plot_tradeoff(out / "tradeoff.png", results, args.sweep[0], args.scenario, args.duration)
        print(f"trade-off plot: {out / 'tradeoff.png'}")
    bags = "" if getattr(args, "offline", False) else f"; bags in {out / 'bags'}"
    print(
        f"written: {out / 'evaluation.md'}, {out / 'evaluation.json'}{bags}; "
        f"total {doc['wall_s']:.1f} s wall"
    )
    return 1 if failed else 0


def _lockstep_timeouts(logs: Path) -> int:
    """Silences of the controller that sim_node logged (each breaks reproducibility)."""
    log = logs / "sim_node.log"
    if not log.exists():
        return 0
    return log.read_text(errors="replace").count("lockstep: no DamperCommand")


def _json(x: Any) -> Any:
    try:
        return float(x)
    except (TypeError, ValueError):
        return str(x)
