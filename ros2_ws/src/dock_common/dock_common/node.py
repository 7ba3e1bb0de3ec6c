"""The rclpy side of the shared layer: a node base that owns its parameters, and ``main``.

:class:`DockNode` declares every parameter of a :class:`dock_common.params.ParameterSet`
with a ParameterDescriptor (description, constraints, float/integer range, read-only),
refuses invalid start-up values (:class:`InvalidParameters`, which :func:`main` turns
into exit code 2 with the reason on stderr), refuses invalid changes at run time
(``SetParametersResult(successful=False, reason="name: why")``, logged as a warning)
and keeps ``self.settings``, the typed frozen settings object, current; after an
accepted change it calls :meth:`DockNode.on_parameters_changed` with the names that
changed.

:func:`main` is every node's entry point: rclpy init, spin (the executor the node
chooses: single-threaded, multi-threaded, or rclpy's EventsExecutor, :func:`events_executor`),
a clean exit on Ctrl-C or SIGTERM (exit code 0, no traceback, every reliable
publisher's samples acknowledged before the node goes), exit code 2 for invalid
start-up parameters, and ``--print-params-yaml`` for the node's default parameter file.
"""

from __future__ import annotations

import difflib
import re
import signal
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Generic, TypeVar

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy._rclpy_pybind11 import RCLError
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from dock_common import params_file, teardown
from dock_common.params import ParameterSet, ParamSpec

S = TypeVar("S")
N = TypeVar("N", bound=Node)


def rcl_error_line(err: BaseException) -> str:
    """The first line of an RCLError without rcutils' ", at ./src/...c:123" context."""
    text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    return re.sub(r",? at \S+\.c:\d+.*$", "", text).strip()


class InvalidParameters(ValueError):
    """A start-up parameter value that the node refuses; the text names the parameter."""


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of one parameter (type from its default, rule's range)."""
    d = ParameterDescriptor(
        description=spec.description,
        additional_constraints=spec.constraints,
        read_only=spec.read_only,
        type=Parameter.Type.from_parameter_value(spec.default).value,
    )
    rule = spec.rule
    if rule is not None and rule.float_range is not None:
        lo, hi = rule.float_range
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi)]
    if rule is not None and rule.int_range is not None:
        lo, hi = rule.int_range
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    return d


class DockNode(Node, Generic[S]):
    """An rclpy node whose parameters are a ParameterSet; ``self.settings`` holds them.

    Subclasses pass their node name and ParameterSet, then create their publishers,
    subscriptions, services and timers; they override :meth:`on_parameters_changed`
    to act on accepted run-time changes.
    """

    def __init__(self, node_name: str, parameters: ParameterSet[S], **node_kwargs: Any) -> None:
        super().__init__(node_name, **node_kwargs)
        self.parameter_set = parameters
        for spec in parameters:
            self.declare_parameter(spec.name, spec.default, descriptor(spec))
        values = {spec.name: self.get_parameter(spec.name).value for spec in parameters}
        defaults = {spec.name: spec.default for spec in parameters}
        given = frozenset(n for n, v in values.items() if _listed(v) != _listed(defaults[n]))
        follow = self.following(values, defaults, given)
        if follow:  # not given at start-up: the values another parameter gives them
            values.update(follow)
            self.set_parameters([Parameter(k, value=v) for k, v in follow.items()])
        problem = parameters.validate(values)
        if problem is not None:
            raise InvalidParameters(f"invalid parameter {problem}")
        unknown = undeclared_overrides(self._parameter_overrides, parameters)
        if unknown:
            self.get_logger().warning(
                f"ignoring {', '.join(unknown)}: not a parameter of {self.get_name()} "
                f"(see 'ros2 param list {self.get_fully_qualified_name()}')"
            )
        self.settings: S = parameters.settings(values)
        self.add_on_set_parameters_callback(self._refuse_invalid)
        self.add_post_set_parameters_callback(self._apply_parameters)

    def on_parameters_changed(self, changed: frozenset[str], before: S) -> None:
        """Called after an accepted change; ``self.settings`` already holds the new values."""

    def following(
        self, changed: Mapping[str, Any], before: Mapping[str, Any], given: frozenset[str]
    ) -> dict[str, Any]:
        """Parameters whose values follow a change of others (none here; controller_node's
        mechanism defaults follow mechanism_file): their new values, for ``changed`` on
        top of the values ``before``, leaving the names in ``given`` alone. At start-up
        ``before`` is the defaults and ``given`` the names given another value than their
        default (a parameter file that lists the defaults gives none); at run time
        ``given`` is the names of the change, and the values returned are checked with
        it and set right after it."""
        return {}

    def set_own_parameters(self, values: dict[str, Any]) -> bool:
        """Set some of the node's parameters at once (visible to ``ros2 param``; the
        change goes through the same checks and on_parameters_changed); logs a refusal."""
        result = self.set_parameters_atomically([Parameter(k, value=v) for k, v in values.items()])
        if not result.successful:
            self.get_logger().error(f"could not set parameters {sorted(values)}: {result.reason}")
        return bool(result.successful)

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """rclpy's, but an undeclared name is refused naming it (rclpy raises
        ParameterNotDeclaredException with an empty list, which its parameter service
        turns into the reason "Invalid access to undeclared parameter(s): []")."""
        unknown = [p.name for p in parameter_list if not self.has_parameter(p.name)]
        if unknown:
            reason = (
                f"{', '.join(unknown)}: not a parameter of {self.get_fully_qualified_name()}"
                f"{_did_you_mean(unknown[0], self._parameters)} (see 'ros2 param list "
                f"{self.get_fully_qualified_name()}')"
            )
            self.get_logger().warning(f"parameter change refused: {reason}")
            return SetParametersResult(successful=False, reason=reason)
        return super().set_parameters_atomically(parameter_list)

    def _values(self) -> dict[str, Any]:
        return {spec.name: getattr(self.settings, spec.name) for spec in self.parameter_set}

    def _refuse_invalid(self, params: list[Parameter]) -> SetParametersResult:
        changed = {p.name: p.value for p in params}
        changed.update(self.following(changed, self._values(), frozenset(changed)))
        problem = self.parameter_set.validate(changed, self.settings)
        if problem is not None:
            self.get_logger().warning(f"parameter change refused: {problem}")
            return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        changed = {p.name: p.value for p in params if p.name in self.parameter_set}
        if not changed:
            return
        before = self.settings
        follow = self.following(changed, self._values(), frozenset(changed))
        self.settings = self.parameter_set.replace(before, changed)
        self.on_parameters_changed(frozenset(changed), before)
        if follow:  # checked with the change; set as a change of their own
            self.set_own_parameters(follow)


def _listed(value: Any) -> Any:
    """A parameter value with any array (rclpy's array.array, a tuple) as a list."""
    return value if isinstance(value, str | bytes) or not hasattr(value, "__len__") else list(value)


#: Parameters rclpy itself declares or reads on every node: never "unknown".
RCLPY_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})


def undeclared_overrides(overrides: Any, parameters: ParameterSet[Any]) -> list[str]:
    """The start-up values (``-p NAME:=V``, ``--params-file``) that name no parameter of
    the node, each with a close match if there is one, e.g. ``'rtf' (did you mean
    'real_time_factor'?)``.

    They are warned about, not refused: as in ROS, an undeclared override is ignored,
    and one parameter file may serve several nodes (``/**:`` entries, ``dock up
    --params-file``), so a name meant for another node is not an error.
    """
    names = sorted(
        name
        for name in overrides
        if name not in parameters
        and name not in RCLPY_PARAMETERS
        and not name.startswith("qos_overrides.")
    )
    return [f"{name!r}{_did_you_mean(name, parameters.by_name)}" for name in names]


def _did_you_mean(name: str, known: Any) -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


#: How often the spin loop looks at the stop flag [s]: a stop acts within this.
STOP_POLL_S = 0.1
#: Wall time every reliable publisher of an exiting node gets to be acknowledged [s].
ACK_TIMEOUT_S = 2.0


class _StopRequest:
    """SIGINT/SIGTERM only ask the spin loop to stop (set a flag, Python-level).

    rclpy's own handlers (off here) shut the context down at the signal, so the node
    could no longer wait for its publishers' samples to be acknowledged and Fast DDS
    dropped what a subscriber had not yet received when the process exited.
    """

    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum: int, frame: object) -> None:
        self.requested = True


def wait_for_acks(node: Node, timeout_s: float = ACK_TIMEOUT_S) -> bool:
    """Wait until every reliable publisher's samples are acknowledged by its matched
    subscribers, ``timeout_s`` in total; logs the topics still unacknowledged."""
    deadline = time.monotonic() + timeout_s
    late: list[str] = []
    for pub in list(node.publishers):
        left = max(0.0, deadline - time.monotonic())
        try:
            acked = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        except Exception:  # a publisher already destroyed by the node
            continue
        if not acked:
            late.append(pub.topic_name)
    if late:
        node.get_logger().warning(
            f"exiting with samples not acknowledged after {timeout_s:g} s on {', '.join(late)}"
        )
    return not late


def single_threaded(node: Node) -> Executor:
    """rclpy's SingleThreadedExecutor (every node's default)."""
    return SingleThreadedExecutor()


def events_executor(node: Node) -> Executor:
    """rclpy's EventsExecutor (``rclpy.experimental``, in Jazzy since rclpy 7.1.4).

    It queues each subscription's, timer's and service's events in C++ as they happen
    and runs the callbacks from that queue, where SingleThreadedExecutor rebuilds and
    scans a wait set of every entity of the node for each callback it runs. For a node
    whose work is one callback per message (a lock-step sim_node or controller_node: 7
    to 10 messages per 10 ms tick) that scan was most of the node's CPU time
    (docs/speed.md, "The lock-step node pair").
    """
    from rclpy.experimental import EventsExecutor

    return EventsExecutor(context=node.context)


def main(
    make_node: Callable[[], N],
    args: Sequence[str] | None = None,
    *,
    name: str,
    parameters: ParameterSet[Any] | None = None,
    executor: Callable[[N], Executor] = single_threaded,
    startup_errors: tuple[type[BaseException], ...] = (),
    on_exit: Callable[[N], None] | None = None,
    exit_process: bool = True,
) -> int:
    """Run a node until Ctrl-C or SIGTERM; the exit code (0, or 2 for bad parameters).

    ``make_node`` builds the node after rclpy.init; :class:`InvalidParameters`,
    rclpy's ParameterException (a value outside a descriptor's range, from a params
    file) and ``startup_errors`` raised there print ``"<name>: <reason>"`` on stderr
    and give exit code 2. On a stop the context is still up: ``on_exit(node)`` runs
    (close a file, stop a worker), then every reliable publisher gets ``ACK_TIMEOUT_S``
    to be acknowledged (nothing published is lost with the exiting process), then the
    node is destroyed (within :func:`dock_common.teardown.bounded`). Then, with
    ``exit_process`` (every node's entry point), the process ends at once with the exit
    code (:func:`dock_common.teardown.exit_now`): nothing is owed any more, and the
    interpreter's own finalisation took 1 to 4 s per node at load 12-18, most of ``dock
    up``'s stop time. With ``parameters``, ``--print-params-yaml`` prints the default
    parameter file and exits. ``executor(node)`` gives the executor that spins the node
    (:func:`single_threaded` unless the node needs another).
    """
    argv = list(sys.argv if args is None else args)
    early = _before_init(argv, name, parameters)
    if early is not None:
        return early
    stop = _StopRequest()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as err:  # what rcl refuses in the ROS arguments themselves
        print(f"{name}: invalid ROS arguments: {rcl_error_line(err)}", file=sys.stderr)
        return 2
    node: N | None = None
    spinner: Executor | None = None
    exit_code = 0
    try:
        try:
            node = make_node()
        except (InvalidParameters, ParameterException, *startup_errors) as err:
            print(f"{name}: {err}", file=sys.stderr)
            exit_code = 2
        if node is not None:
            spinner = executor(node)
            spinner.add_node(node)
            _spin_until_stopped(spinner, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # The context shut down from outside, possibly in the middle of a publish,
        # which then fails: that is a clean exit, anything else is a real error.
        if rclpy.ok():
            raise
    finally:
        _stop_node(node, spinner, on_exit, exit_code, name)
    if exit_process:
        teardown.exit_now(exit_code)
    return exit_code


def _before_init(argv: list[str], name: str, parameters: ParameterSet[Any] | None) -> int | None:
    """What ends :func:`main` before rclpy starts: ``--print-params-yaml`` (exit 0), a
    --params-file that cannot be used (exit 2, one line on stderr); None to go on."""
    if parameters is not None and "--print-params-yaml" in argv:
        sys.stdout.write(parameters.yaml())
        return 0
    for path in params_file.params_files(argv):
        problem = params_file.problem(path)
        if problem is not None:
            print(f"{name}: --params-file {path}: {problem}", file=sys.stderr)
            return 2
    return None


def _spin_until_stopped(spinner: Executor, stop: _StopRequest) -> None:
    """Spin until a stop is requested or the context shuts down."""
    # The signal's Python handler runs between two waits: a short wait bounds the stop.
    while not stop.requested and rclpy.ok():
        spinner.spin_once(timeout_sec=STOP_POLL_S)


def _stop_node(
    node: N | None,
    spinner: Executor | None,
    on_exit: Callable[[N], None] | None,
    exit_code: int,
    name: str,
) -> None:
    """The stop of :func:`main`: ``on_exit``, the acknowledgements, the bounded teardown;
    then further Ctrl-C/SIGTERM are ignored."""
    try:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            if rclpy.ok():
                wait_for_acks(node)
        with teardown.bounded(exit_code, what=name):
            if spinner is not None:
                spinner.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    finally:
        # Stopping already: a repeated Ctrl-C/SIGTERM (dock up's, after its grace) must
        # not kill the interpreter's teardown, which resets Python-level handlers to the
        # default (exit -2) but leaves SIG_IGN alone. SIGKILL still ends a hung exit.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
