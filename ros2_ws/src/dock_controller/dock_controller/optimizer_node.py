"""optimizer_node: PSO stiffness optimisation (paper Section 4) behind ``/optimize_stiffness``.

Interfaces (SI units and radians):

* service ``/optimize_stiffness`` (dock_msgs/srv/OptimizeStiffness): every request
  field that is zero or empty takes the paper's default (swarm 30, 100 iterations,
  50 s horizon, Section 5.1 pulse, Table 3 damping, equal weights, ω 0.9 → 0.4,
  c1 = c2 = 2, the default box of :mod:`dock_controller.fitness`); ``seed`` is used as
  given (0 is a seed like any other, so every run is reproducible). An invalid request
  is answered with success false and a message "invalid request: <field>: <reason>";
  the node keeps serving. Only one optimisation runs at a time: a request that arrives
  while one is running is refused at once (success false, message starting with
  "busy"), it is not queued.
* service ``/optimize_stiffness/cancel`` (std_srvs/srv/Trigger): asks the running
  optimisation to stop within about a second (between two chunks of particles of the
  iteration under way, which is dropped); its response then carries the best
  so far with success false and a message starting with "cancelled".
* topic ``/optimize_stiffness/progress`` (dock_msgs/msg/OptimizationProgress): one
  message per PSO iteration.
* with ``apply_to_sim`` the optimum is set on a running sim_node through its
  ``stiffness`` parameter (rcl_interfaces/srv/SetParameters on
  ``<sim_node>/set_parameters``); if no sim_node answers, the response keeps
  success true (the optimisation did succeed) and its message says that the stiffness
  was not applied and why.

Threading: the optimisation runs in the service callback, on one thread of a
MultiThreadedExecutor; the model's batch integration releases the GIL while it runs on
both cores, so the other callbacks stay responsive. The optimisation service sits in a
ReentrantCallbackGroup guarded by a non-blocking lock, so that a second request is
answered (refused) while the first one runs: in a MutuallyExclusiveCallbackGroup it
would wait in the queue until the first finished and then start. Cancel and the
sim_node client have MutuallyExclusive groups of their own.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from rcl_interfaces.srv import SetParameters
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidNamespaceException, InvalidNodeNameException
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_services_default
from rclpy.service_introspection import ServiceIntrospectionState
from rclpy.validate_namespace import validate_namespace
from rclpy.validate_node_name import validate_node_name
from std_srvs.srv import Trigger

from dock_common import topics
from dock_common.node import DockNode
from dock_common.node import main as run_node
from dock_common.params import ParameterSet, custom, floats, integer, one_of, param, scalar, vector
from dock_controller.fitness import (
    DEFAULT_FEASIBILITY_MARGIN,
    DEFAULT_STAGE_ENDS,
    DEFAULT_UPPER_BOUND,
    MAX_ESTIMATED_STEPS,
    MAX_HORIZON,
    MAX_ITERATIONS,
    MAX_SWARM_SIZE,
    CollisionCase,
    StiffnessObjective,
    StiffnessResult,
    optimize_stiffness,
)
from dock_controller.pso import DEFAULT_VELOCITY_CLAMP, IterationReport
from dock_controller.stiffness_request import (
    SearchLimits,
    problem_from_request,
    stiffness_request,
)
from dock_msgs.msg import OptimizationProgress
from dock_msgs.srv import OptimizeStiffness
from dock_sim.description import mechanism_file_param

NODE_NAME = "optimizer_node"
CANCEL_SERVICE = topics.OPTIMIZE_STIFFNESS_CANCEL
"""std_srvs/srv/Trigger: stop the running optimisation (within a chunk of particles)."""


@dataclass(frozen=True)
class OptimizerSettings:
    """Every optimizer_node parameter: limits on requests and the search's fixed settings."""

    max_swarm_size: int = param(
        MAX_SWARM_SIZE,
        "Largest swarm_size a request may ask for (larger ones are refused).",
        integer(1, 100_000),
    )
    max_iterations_limit: int = param(
        MAX_ITERATIONS, "Largest max_iterations a request may ask for.", integer(1, 1_000_000)
    )
    max_horizon: float = param(
        MAX_HORIZON, "Longest simulated horizon a request may ask for [s].", scalar(0.01, 36_000.0)
    )
    velocity_clamp: float = param(
        DEFAULT_VELOCITY_CLAMP,
        "PSO velocity limit as a fraction of (upper_bound - lower_bound).",
        scalar(1e-3, 1.0),
    )
    feasibility_margin: float = param(
        DEFAULT_FEASIBILITY_MARGIN,
        "Relative safety margin below the Table 1 limited amplitudes (0.001 = 0.1 %).",
        scalar(0.0, 0.1),
    )
    stage_ends: tuple[float, ...] = param(
        list(DEFAULT_STAGE_ENDS),
        "Times [s] at which particles that already exceeded a limited amplitude are "
        "dropped from the rest of the horizon (empty: one stage).",
        vector(None, lo=0.0, strict_lo=True),
    )
    convergence_check: str = param(
        "refuse",
        "What to do when c1, c2, inertia_min, inertia_max violate eq. (23): "
        "'refuse' the request or 'warn' in the response message and run.",
        one_of("refuse", "warn"),
    )
    sim_node: str = param(
        "sim_node",
        "Name of the sim_node that apply_to_sim updates (its <name>/set_parameters "
        "service); relative names are in this node's namespace.",
        custom(lambda v: check_node_name(v), "a node name like sim_node or /ns/sim_node"),
    )
    max_estimated_steps: float = param(
        MAX_ESTIMATED_STEPS,
        "Largest estimated integrator work of a request: swarm x iterations x horizon / "
        "min(1 ms, fastest joint time scale); larger ones are refused (default 1.5e9, "
        "10 x the paper's search).",
        scalar(1.0, 1e15),
    )
    mechanism_file: str = mechanism_file_param(read_only=False)
    apply_timeout: float = param(
        3.0, "How long apply_to_sim waits for the sim_node to answer [s].", scalar(0.1, 60.0)
    )


PARAMETERS: ParameterSet[OptimizerSettings] = ParameterSet(OptimizerSettings, node=NODE_NAME)


def check_node_name(value: Any) -> str | None:
    """Why ``value`` is not a node name like 'sim_node', '/sim_node' or '/ns/sim', or None
    (rclpy's own rules for namespaces and node names; a relative name is resolved in the
    optimizer's namespace)."""
    text = str(value)
    path = text.rstrip("/") if text.startswith("/") else text
    if not path.lstrip("/"):
        return f"must be a node name like 'sim_node' or '/sim_node', got {text!r}"
    namespace, _, name = path.rpartition("/")
    try:
        validate_namespace("/" + namespace.lstrip("/") if namespace else "/")
        validate_node_name(name)
    except (InvalidNamespaceException, InvalidNodeNameException) as err:
        return f"{text!r} is not a valid node name: {str(err).splitlines()[0]}"
    return None


def _request_fields(request: OptimizeStiffness.Request) -> dict[str, Any]:
    """The fields of the request that define the search, by name, arrays as lists of
    floats: those of :class:`dock_controller.stiffness_request.StiffnessRequest`, which
    bear the same names (``apply_to_sim`` is the node's own: where the result goes)."""
    fields = {}
    for name, kind in request.get_fields_and_field_types().items():
        if name == "apply_to_sim":
            continue
        value = getattr(request, name)
        fields[name] = floats(value) if kind.startswith("sequence") else value
    return fields


class OptimizerNode(DockNode[OptimizerSettings]):
    """Serves /optimize_stiffness; the search itself is dock_controller.fitness."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, PARAMETERS)

        self._busy = threading.Lock()
        self._cancel = threading.Event()
        self._running: dict[str, int] = {}
        self._wall_clock = Clock(clock_type=ClockType.SYSTEM_TIME)

        self._progress_pub = self.create_publisher(
            OptimizationProgress, topics.OPTIMIZATION_PROGRESS, 10
        )
        self._optimize_srv = self.create_service(
            OptimizeStiffness,
            topics.OPTIMIZE_STIFFNESS,
            self._on_optimize,
            callback_group=ReentrantCallbackGroup(),
        )
        # requests and responses on /optimize_stiffness/_service_event, for the recorder
        self._optimize_srv.configure_introspection(
            self.get_clock(), qos_profile_services_default, ServiceIntrospectionState.CONTENTS
        )
        self._cancel_srv = self.create_service(
            Trigger,
            CANCEL_SERVICE,
            self._on_cancel,
            callback_group=MutuallyExclusiveCallbackGroup(),
        )
        self._client_group = MutuallyExclusiveCallbackGroup()
        self._sim_clients: dict[str, Any] = {}
        self._warm_up()
        self.get_logger().info(
            f"ready: {topics.OPTIMIZE_STIFFNESS}, {CANCEL_SERVICE}, "
            f"progress on {topics.OPTIMIZATION_PROGRESS}"
        )

    def _warm_up(self) -> None:
        """Load the compiled integrator (numba cache) before the first request."""
        objective = StiffnessObjective(CollisionCase(horizon=0.05), stage_ends=(0.02,))
        objective.evaluate(np.tile(DEFAULT_UPPER_BOUND, (2, 1)))

    def _limits(self) -> SearchLimits:
        """What this node fixes besides a request: its parameters of the same names."""
        s = self.settings
        return SearchLimits(
            max_swarm_size=s.max_swarm_size,
            max_iterations_limit=s.max_iterations_limit,
            max_horizon=s.max_horizon,
            max_estimated_steps=s.max_estimated_steps,
            velocity_clamp=s.velocity_clamp,
            feasibility_margin=s.feasibility_margin,
            require_convergence=s.convergence_check == "refuse",
        )

    # ------------------------------------------------------------------ services
    def _on_cancel(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        if not self._busy.locked():
            response.success = False
            response.message = "no optimisation is running"
            return response
        self._cancel.set()
        response.success = True
        response.message = (
            f"cancel requested at iteration {self._running.get('iteration', 0)}"
            f"/{self._running.get('max_iterations', 0)}; the optimisation stops "
            "within the current chunk of particles"
        )
        return response

    def _on_optimize(
        self, request: OptimizeStiffness.Request, response: OptimizeStiffness.Response
    ) -> OptimizeStiffness.Response:
        if not self._busy.acquire(blocking=False):
            response.success = False
            response.message = (
                f"busy: an optimisation is already running (iteration "
                f"{self._running.get('iteration', 0)}/{self._running.get('max_iterations', 0)});"
                f" wait for it or call {CANCEL_SERVICE}"
            )
            return response
        try:
            self._cancel.clear()
            self._running = {"iteration": 0, "max_iterations": 0}
            return self._optimize(request, response)
        except Exception as err:  # the node keeps serving whatever happens
            self.get_logger().error(f"optimisation failed: {err!r}")
            response.success = False
            response.message = f"internal error: {err}"
            return response
        finally:
            self._running = {}
            self._busy.release()

    def _optimize(
        self, request: OptimizeStiffness.Request, response: OptimizeStiffness.Response
    ) -> OptimizeStiffness.Response:
        fields = _request_fields(request)
        fields["mechanism_file"] = request.mechanism_file or self.settings.mechanism_file
        try:
            problem, settings, report = problem_from_request(
                stiffness_request(fields), self._limits()
            )
        except ValueError as err:
            response.success = False
            response.message = f"invalid request: {err}"
            self.get_logger().warning(response.message)
            return response
        self._running["max_iterations"] = settings.max_iterations
        objective = problem.objective(stage_ends=tuple(self.settings.stage_ends))
        self.get_logger().info(
            f"optimising: swarm {settings.swarm_size}, up to {settings.max_iterations} "
            f"iterations, horizon {problem.case.horizon:g} s, seed {settings.seed}, "
            f"{'all iterations' if settings.stop_below is None else 'stop at F_g < 1'}"
        )
        result = optimize_stiffness(
            problem,
            settings,
            self._progress_callback(),
            cancel=self._cancel,
            objective=objective,
            require_convergence=False,
        )
        message = result.message
        if not report.ok:
            message += f"; warning: {report}"
        if request.apply_to_sim:
            try:
                message += "; " + self._apply_to_sim(result)
            except Exception as err:  # the result is returned whatever happened here
                message += f"; apply_to_sim failed: {err}"
        self.get_logger().info(message)
        _fill_response(response, result, message)
        return response

    def _progress_callback(self) -> Callable[[IterationReport], None]:
        def publish(report: IterationReport) -> None:
            self._running["iteration"] = report.iteration
            msg = OptimizationProgress()
            msg.header.stamp = self._wall_clock.now().to_msg()
            msg.iteration = report.iteration
            msg.max_iterations = report.max_iterations
            msg.simulations = report.evaluations
            msg.best_fitness = float(report.best_value)
            msg.best_stiffness = (
                [] if report.best_position is None else floats(report.best_position)
            )
            msg.feasible_fraction = float(report.feasible_fraction)
            self._progress_pub.publish(msg)

        return publish

    def _apply_to_sim(self, result: StiffnessResult) -> str:
        """Set the optimum on sim_node; returns a sentence for the response message."""
        if not result.success:
            return "stiffness not applied to sim_node (no optimum)"
        name = str(self.settings.sim_node).rstrip("/") or "sim_node"
        service = self.resolve_service_name(f"{name}/set_parameters")
        timeout = float(self.settings.apply_timeout)
        client = self._sim_clients.get(service)
        if client is None:
            client = self.create_client(SetParameters, service, callback_group=self._client_group)
            self._sim_clients[service] = client
        if not client.wait_for_service(timeout_sec=timeout):
            return f"apply_to_sim failed: no sim_node answered on {service} within {timeout:g} s"
        request = SetParameters.Request()
        request.parameters = [
            Parameter(
                "stiffness", Parameter.Type.DOUBLE_ARRAY, floats(result.stiffness)
            ).to_parameter_msg()
        ]
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(timeout) or future.result() is None:
            return f"apply_to_sim failed: {service} did not answer within {timeout:g} s"
        answer = future.result().results[0]
        if not answer.successful:
            return f"apply_to_sim failed: sim_node refused the stiffness: {answer.reason}"
        return f"stiffness applied to {name}"


def _fill_response(
    response: OptimizeStiffness.Response, result: StiffnessResult, message: str
) -> None:
    response.success = bool(result.success)
    response.message = message
    response.stiffness = floats(result.stiffness)
    response.fitness = float(result.fitness)
    response.peaks = floats(result.peaks)
    response.iterations = int(result.iterations)
    response.simulations = int(result.simulations)
    response.criterion_met = bool(result.criterion_met)
    response.wall_time = float(result.wall_time)


def main(args: list[str] | None = None) -> int:
    """Entry point: init, spin a MultiThreadedExecutor, clean exit on Ctrl-C or SIGTERM;
    exit code 2 for invalid parameters."""
    return run_node(
        OptimizerNode,
        args,
        name=NODE_NAME,
        parameters=PARAMETERS,
        executor=lambda node: MultiThreadedExecutor(num_threads=4),
        on_exit=lambda node: node._cancel.set(),
    )


if __name__ == "__main__":
    sys.exit(main())
