"""``dock up``: the whole suite in one command, stopped together on Ctrl-C.

Starts, as their own processes and in this order, the recorder (``recorder_node``),
``sim_node``, ``controller_node`` and ``optimizer_node`` — the installed executables that
``ros2 run`` starts — each optional (``--no-record``, ``--no-sim``, ...), all in one
namespace (``-n /chaser`` = ``--ros-args -r __ns:=/chaser``), each with its parameter
YAML (default: the one its package installs, ``share/<pkg>/config/<node>.yaml``, where
there is one) plus any ``--params-file`` given for all of them. Prints where the bag goes.
``--mechanism FILE`` gives sim_node, controller_node and optimizer_node the same
robot description (their ``mechanism_file`` parameter, the full path, after every
parameter file; docs/mechanism.md); a file the model cannot use stops ``dock up``
before anything starts.
``--foxglove [PORT]`` also starts ``foxglove_bridge`` (package dock_foxglove, port 8765 by
default, 127.0.0.1 only) for a live view in the Foxglove app, serving the topics of the
suite's namespace; it stops with the others.

Ctrl-C in the terminal reaches every process of the group: the nodes shut down and the
recorder closes its bag. A SIGINT or SIGTERM is passed on to the nodes at once as a
SIGINT (so a SIGINT to this process alone stops the suite as fast as a Ctrl-C), and each
component's exit time after the stop is logged. Anything still running after the grace
period is killed. If one component exits by itself, the others are stopped too and the
exit code is 1.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

#: After the SIGINT passed on: how long before SIGKILL [s]. Above a node's own bounded
#: stop (dock_common.node: ACK_TIMEOUT_S 2 s + dock_common.teardown.TEARDOWN_S 5 s) and
#: below the 10 s that a caller stopping ``dock up`` gives it (dock_common.proc.STOP_GRACE_S),
#: so that dock up itself always exits before it is killed.
KILL_AFTER_S = 8.0
#: The Foxglove app's default port for a Foxglove WebSocket connection.
FOXGLOVE_PORT = 8765


@dataclass(frozen=True)
class Component:
    key: str  #: the option name (--no-KEY, --KEY-params)
    package: str
    executable: str
    help: str


COMPONENTS = (
    Component("record", "dock_bag", "recorder_node", "the bag recorder (every topic)"),
    Component("sim", "dock_sim", "sim_node", "the simulation"),
    Component("controller", "dock_controller", "controller_node", "MR damper and lock control"),
    Component("optimizer", "dock_controller", "optimizer_node", "the PSO stiffness service"),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    for c in COMPONENTS:
        parser.add_argument(f"--no-{c.key}", action="store_true", help=f"without {c.help}")
    for c in COMPONENTS:
        if c.key != "record":
            parser.add_argument(
                f"--{c.key}-params",
                metavar="YAML",
                default=None,
                help=f"parameter file of {c.executable} (default: the installed one, if any)",
            )
    parser.add_argument(
        "--params-file",
        action="append",
        default=[],
        metavar="YAML",
        help="a parameter file for every node (after its own; repeatable; "
        "'/**:' entries apply to all)",
    )
    from dock_tools.commands.options import add_mechanism

    add_mechanism(parser)
    parser.add_argument(
        "-n", "--namespace", default="", metavar="NS", help="namespace of every node, e.g. /chaser"
    )
    parser.add_argument(
        "--foxglove",
        nargs="?",
        const=FOXGLOVE_PORT,
        default=None,
        type=_port,
        metavar="PORT",
        help=f"also start foxglove_bridge, a live view for the Foxglove app on "
        f"ws://127.0.0.1:PORT (default {FOXGLOVE_PORT})",
    )
    parser.add_argument(
        "-o",
        "--output",
        metavar="BAG",
        help="bag folder to create (default: bags/<YYYYmmdd-HHMMSS>)",
    )


#: The components with a ``mechanism_file`` parameter (``--mechanism``).
MECHANISM_COMPONENTS = ("sim", "controller", "optimizer")


def _mechanism_file(args: argparse.Namespace) -> str:
    """The full path of ``--mechanism`` ("" if not given), read once here: a file the
    model cannot use is refused (ValueError, the reader's one line) before any start."""
    path = getattr(args, "mechanism", None)
    if path is None:
        return ""
    from dock_sim.description import MechanismError, read_mechanism

    full = os.path.abspath(path)
    try:
        read_mechanism(full)
    except MechanismError as err:
        raise ValueError(f"--mechanism: {err}") from None
    return full


def _port(text: str) -> int:
    """A TCP port (argparse type): 1..65535."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 1..65535, got {port}")
    return port


def installed_params(package: str, executable: str) -> Path | None:
    """``share/<pkg>/config/<executable>.yaml`` of the installed package, if it exists."""
    from ament_index_python.packages import get_package_share_directory

    path = Path(get_package_share_directory(package)) / "config" / f"{executable}.yaml"
    return path if path.is_file() else None


def commands(args: argparse.Namespace, bag: Path | None) -> list[tuple[str, list[str], str]]:
    """(name, argv, what it gets) of every component to start, in start order.

    Raises:
        ValueError: a missing parameter file, an invalid namespace, a missing executable.
    """
    from rclpy.validate_namespace import validate_namespace

    from dock_common import params_file
    from dock_ros2cli.cli import CliError
    from dock_ros2cli.pkg import executables_of

    namespace = args.namespace.strip()
    if namespace:
        namespace = "/" + namespace.lstrip("/")
        try:
            validate_namespace(namespace)
        except Exception as exc:  # rclpy's InvalidNamespaceException
            reason = str(exc).splitlines()[0].rstrip(":")
            raise ValueError(f"--namespace {args.namespace!r}: {reason}") from None
    for extra in args.params_file:
        if (problem := params_file.problem(extra)) is not None:
            raise ValueError(f"--params-file {extra}: {problem}")
    mechanism_file = _mechanism_file(args)
    out = []
    for c in COMPONENTS:
        if getattr(args, f"no_{c.key}"):
            continue
        try:
            exe = executables_of(c.package).get(c.executable)
        except CliError as exc:
            raise ValueError(str(exc)) from None
        if exe is None:
            raise ValueError(
                f"{c.package} has no executable {c.executable} (run bash scripts/setup.sh)"
            )
        ros_args = ["--ros-args"]
        notes = []
        if namespace:
            # the suite's names are relative: the namespace moves all of them; its own
            # simulated clock is <ns>/clock, which use_sim_time nodes then follow
            ros_args += ["-r", f"__ns:={namespace}", "-r", f"/clock:={namespace}/clock"]
        if c.key == "record":
            ros_args += ["-p", f"output:={bag}"]
            notes.append(f"bag {bag}")
            if namespace:  # every topic of this namespace, none of the others'
                ros_args += ["-p", f"exclude:=['(?!{namespace}/).*']"]
                notes.append(f"topics under {namespace}/")
        else:
            own = getattr(args, f"{c.key}_params")
            path = Path(own) if own else installed_params(c.package, c.executable)
            if own and (problem := params_file.problem(own)) is not None:
                raise ValueError(f"--{c.key}-params {own}: {problem}")
            if path is not None:
                ros_args += ["--params-file", str(path)]
                notes.append(f"parameters {path}")
        for extra in args.params_file:
            ros_args += ["--params-file", str(extra)]
            notes.append(f"parameters {extra}")
        if mechanism_file and c.key in MECHANISM_COMPONENTS:
            ros_args += ["-p", f"mechanism_file:={mechanism_file}"]
            notes.append(f"mechanism {mechanism_file}")
        out.append((c.executable, [exe, *ros_args], ", ".join(notes) or "defaults"))
    if getattr(args, "foxglove", None) is not None:
        out.append(_foxglove_command(args, namespace))
    if not out:
        raise ValueError("nothing to start (every component is switched off)")
    return out


def _foxglove_command(args: argparse.Namespace, namespace: str) -> tuple[str, list[str], str]:
    """foxglove_bridge on ``args.foxglove`` (its port), serving the suite's namespace."""
    from dock_ros2cli.cli import CliError
    from dock_ros2cli.pkg import executables_of

    try:
        exe = executables_of("dock_foxglove").get("foxglove_bridge")
    except CliError as exc:
        raise ValueError(str(exc)) from None
    if exe is None:
        raise ValueError(
            "dock_foxglove has no executable foxglove_bridge (run bash scripts/setup.sh)"
        )
    ros_args = ["--ros-args", "-p", f"port:={args.foxglove}"]
    notes = [f"ws://127.0.0.1:{args.foxglove}"]
    if namespace:
        ros_args += ["-r", f"__ns:={namespace}", "-p", f"topic_namespace:={namespace}"]
        notes.append(f"topics under {namespace}/")
    for extra in args.params_file:
        ros_args += ["--params-file", str(extra)]
        notes.append(f"parameters {extra}")
    return "foxglove_bridge", [exe, *ros_args], ", ".join(notes)


def main(args: argparse.Namespace) -> int:
    from dock_bag import recorder_node

    bag = None
    if not args.no_record:
        bag = Path(args.output) if args.output else recorder_node.default_bag_path()
        if bag.exists():
            print(f"dock up: {bag} exists already; choose another name with -o", file=sys.stderr)
            return 2
    try:
        planned = commands(args, bag)
    except ValueError as exc:
        print(f"dock up: {exc}", file=sys.stderr)
        return 2

    stop_requested: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        stop_requested.append(signum)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    ns = args.namespace or "/"
    print(
        f"dock up: namespace {ns}" + (f"; recording to {bag}" if bag else "; not recording"),
        flush=True,
    )
    running: list[tuple[str, subprocess.Popen]] = []
    failed = ""
    try:
        for name, argv, notes in planned:
            print(f"dock up: starting {name} ({notes})", flush=True)
            running.append((name, subprocess.Popen(argv, stdin=subprocess.DEVNULL)))
        print("dock up: running; Ctrl-C stops everything", flush=True)
        while not stop_requested:
            ended = [(n, p) for n, p in running if p.poll() is not None]
            if ended:
                name, proc = ended[0]
                failed = f"{name} exited with code {proc.returncode}"
                print(f"dock up: {failed}; stopping the others", file=sys.stderr, flush=True)
                break
            time.sleep(0.2)
    finally:
        _stop_all(running, stop_requested[0] if stop_requested else signal.SIGTERM)
        for s, handler in previous.items():
            signal.signal(s, handler)
    for name, proc in running:
        print(f"dock up: {name} stopped (exit code {proc.returncode})", flush=True)
    if bag is not None:
        print(f"dock up: bag {bag}", flush=True)
    return 1 if failed else 0


def _stop_all(running: list[tuple[str, subprocess.Popen]], cause: int) -> dict[str, float]:
    """Stop the components: SIGINT to each at once (a Ctrl-C in the terminal reached them
    already; a second SIGINT is harmless, and a SIGINT to this process alone or a SIGTERM
    reaches them only so), SIGKILL what is left after KILL_AFTER_S. Returns each one's
    exit time [s after the stop began], also logged as it happens."""
    begun = time.monotonic()
    for _name, proc in running:
        if proc.poll() is None:
            try:
                os.kill(proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
    exited = _wait_all(running, KILL_AFTER_S, begun)
    for name, proc in running:
        if proc.poll() is None:
            print(f"dock up: {name} did not stop; killing it", file=sys.stderr, flush=True)
            proc.kill()
            proc.wait()
            exited[name] = time.monotonic() - begun
    return exited


def _wait_all(
    running: list[tuple[str, subprocess.Popen]], timeout: float, begun: float
) -> dict[str, float]:
    """Wait up to ``timeout`` for every process, logging each exit as it comes."""
    deadline = begun + timeout
    exited: dict[str, float] = {}
    while len(exited) < len(running) and time.monotonic() < deadline:
        for name, proc in running:
            if name not in exited and proc.poll() is not None:
                exited[name] = time.monotonic() - begun
                print(
                    f"dock up: {name} exited {exited[name]:.2f} s after the stop "
                    f"(exit code {proc.returncode})",
                    flush=True,
                )
        time.sleep(0.02)
    return exited
