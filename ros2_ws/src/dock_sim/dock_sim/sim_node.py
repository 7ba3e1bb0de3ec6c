"""sim_node: integrates the Kane model in simulated time and publishes the sensors.

A thin rclpy shell around :class:`dock_sim.sim_core.SimCore` (the Section 3 model, its
devices, the tick clock and the docking run) and :mod:`dock_sim.sensors` (Section 2):
parameters, publishers, timers and message conversion only. Every tick advances the model by
1/``sensor_rate`` of simulated time and publishes, stamped with the simulated time
(``use_sim_time``-friendly; the node itself is the ``/clock`` source):

* ``/clock`` (rosgraph_msgs/Clock);
* the Gyro-X/Y/Z encoders (dock_msgs/EncoderReading) and the Slide-Z linear
  displacement sensor (dock_msgs/LinearDisplacement), quantised and optionally noisy;
* ``/joint_states`` (sensor_msgs/JointState): ground-truth x4, x5, x6, x10 and their
  rates y4, y5, y6, y10;
* the base odometry (nav_msgs/Odometry), ground truth: pose of the base frame origin
  (x7..x9) and attitude in "world"; twist in the child frame "base_link" (REP 105):
  A_1ᵀ·(y7, y8, y9) and A_1ᵀ·(y1, y2, y3) (dock_sim.sim_messages);
* ``/dock/load`` (geometry_msgs/WrenchStamped, "world"): the load on segment 5, the mean
  over the tick that ends at the stamp, so Σ wrench·dt is the applied impulse
  (dock_sim.tick_wrench); during a docking run the contact wrench on the plate;
* ``/dock/damper_state`` (dock_msgs/DamperState): the MR dampers and locks of
  dock_sim.devices (commanded and reached coefficients, coil currents, efforts, lock
  states and efforts, energy dissipated since the scenario started). DamperCommands and
  the ``damping`` parameter command them; in the rigid docking mode ideal locks hold
  the joints (reported engaged) and commands are ignored;
* ``/dock/target/odom`` (nav_msgs/Odometry, docking runs only): the target, as the base;
* ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, about 1 Hz wall time): OK;
  WARN near the x2 = ±90° Euler singularity (reporting only: the model integrates
  a quaternion); ERROR with the integrator's message when it stopped. The node
  stays alive; a StartScenario request with ``reset`` true recovers.

Docking (Section 6, ``StartScenario`` scenario "docking", field ``mode``): "rigid",
"damping1" or "damping2" (Table 9; empty = "damping2"). The request always resets: the
mechanism at rest in the zero state and the target (Table 7) 200 mm off the tip on every
axis, at the current simulated time (``start_time``); the node switches to the coupled
mechanism + target model (dock_sim.docking_experiment, maximum step 1 ms; with "rk4" choose
``rk4_dt`` well below the contact's time scale, about 1e-5 s) with the mode's stiffness
(Table 6) and damping, holding every joint in "rigid". The mode's values are written to
the ``stiffness`` and ``damping`` parameters and restored when the run ends
(dock_sim.docking_session). A pulse scenario without reset is refused during a docking
run. ``/dock/load`` then carries the contact wrench on the docking plate, the mean over
the step from the target's momentum change (dock_sim.tick_wrench), exact zeros between
contacts.

Pacing (dock_sim.pacing): ``real_time_factor`` 1 runs at wall-clock pace, k > 0 k times
faster, 0 as fast as possible. The ticks are paced on the steady clock, so the node is
not affected by ``use_sim_time`` (it is the clock source itself).

Lock-step (``step_mode: lockstep``, dock_sim.lockstep): the simulation starts with the
first scenario (or ``autostart_scenario``) at the current time, and every tick waits
for the DamperCommand whose ``sensor_stamp`` is the stamp of the samples it just
published (controller_node with ``step_mode: lockstep``); commands for other stamps are
not applied, and the sensor topics are transient local (a reader matched just after a
tick still gets its samples). ``real_time_factor`` is then an upper bound on the pace. A
silent controller does not freeze the run: after ``lockstep_timeout`` wall seconds the
tick goes ahead with the last command held, with a warning in the log and a WARN on
``/diagnostics`` (and at every report while the silence lasts).

Run: ``ros2 run dock_sim sim_node --ros-args --params-file config/sim_node.yaml``,
here ``ros2_ws/install/dock_sim/lib/dock_sim/sim_node`` or
``python -m dock_sim.sim_node``. ``python -m dock_sim.sim_node --print-params-yaml``
prints the default parameter file (config/sim_node.yaml is that output).
"""

from __future__ import annotations

import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, KeyValue
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.service_introspection import ServiceIntrospectionState
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from dock_common import topics
from dock_common.node import DockNode, events_executor, single_threaded
from dock_common.node import main as run_node
from dock_common.paper_tables import MechanismParameters
from dock_common.params import floats
from dock_common.stamps import to_time
from dock_msgs.msg import (
    DamperCommand,
    DamperState,
    EncoderReading,
    LinearDisplacement,
    ScenarioEvent,
)
from dock_msgs.srv import StartScenario
from dock_sim.description import read_mechanism
from dock_sim.devices import DeviceParameters
from dock_sim.docking_session import DockingSession
from dock_sim.lockstep import LockStep, LockStepTicks, stamp_ns
from dock_sim.pacing import RealTimePacer, timer_period
from dock_sim.plant import make_sensors
from dock_sim.scenarios import ScenarioError, ScenarioSpec, autostart_spec, request_spec
from dock_sim.sim_core import SimCore, Tick
from dock_sim.sim_messages import TickMessages, diagnostic_status, set_vector3
from dock_sim.sim_settings import (
    INTEGRATOR_PARAMETERS,
    MECHANISM_PARAMETERS,
    NODE_NAME,
    PARAMETERS,
    SENSOR_PARAMETERS,
    SimSettings,
    damper_command_problem,
    integrator_options,
    mechanism,
)
from dock_sim.urdf import robot_description
from dock_sim.viz_publisher import VizPublisher

#: With real_time_factor 0, ticks run back to back for this long [s] of wall time
#: before control returns to the executor (services and subscriptions).
FAST_BATCH_WALL_S = 0.005
DIAGNOSTICS_PERIOD_S = 1.0

SENSOR_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: lockstep: the samples of a tick also reach a reader matched just after they went out
#: (the controller waits for those its tick reads; a lost first sample would stall the tick)
#: and deep enough that a reader falling behind (the recorder) loses none of a run's samples
LOCKSTEP_SENSOR_QOS = QoSProfile(
    depth=topics.LOCKSTEP_HISTORY_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
STATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: /dock/start_scenario (and its service events): every request is kept until it is
#: answered. rclpy's default service QoS keeps the last 10, so of more than 10 requests
#: arriving together (11 ``ros2 service call`` at once) the oldest were dropped unanswered.
SERVICE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
EVENT_QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


# --------------------------------------------------------------------------- node
class SimNode(DockNode[SimSettings]):
    """Integrates the docking mechanism in simulated time and publishes its sensors."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, PARAMETERS)
        p = self.settings
        self._core = SimCore(
            p.stiffness,
            p.damping,
            mechanism(p),
            integrator_options(p),
            p.sensor_rate,
            devices=self._file_devices(),
        )
        self._make_sensors()
        self._failure_logged = False
        self._lock_logged = False
        self._refused_commands = 0  # DamperCommands refused since start
        self._max_sin_x2 = 0.0  # max |sin x2| since the last diagnostics report
        self._msgs = TickMessages()
        self._lockstep = p.step_mode == "lockstep"
        self._ls = LockStepTicks(LockStep(float(p.lockstep_timeout)), running=not self._lockstep)

        pub = self.create_publisher
        qos = LOCKSTEP_SENSOR_QOS if self._lockstep else SENSOR_QOS
        self._pub_clock = pub(ClockMsg, topics.CLOCK, qos)
        self._pub_enc = [pub(EncoderReading, name, qos) for name in topics.ENCODERS]
        self._pub_disp = pub(LinearDisplacement, topics.SLIDE_DISPLACEMENT, qos)
        self._pub_joints = pub(JointState, topics.JOINT_STATES, qos)
        self._pub_odom = pub(Odometry, topics.BASE_ODOM, qos)
        self._pub_target = pub(Odometry, topics.TARGET_ODOM, qos)
        self._pub_load = pub(WrenchStamped, topics.LOAD, qos)
        self._pub_damper = pub(DamperState, topics.DAMPER_STATE, qos)
        self._pub_diag = pub(DiagnosticArray, topics.DIAGNOSTICS, STATE_QOS)
        self._pub_event = pub(ScenarioEvent, topics.SCENARIO_EVENT, EVENT_QOS)
        self._viz = VizPublisher(self, self._core.sim.mechanism, self._describe)  # markers, TF
        if p.mechanism_file and p.stiffness == PARAMETERS.settings().stiffness:
            # the file's springs unless the stiffness parameter was given
            self.set_own_parameters(
                {"stiffness": floats(read_mechanism(p.mechanism_file).stiffness)}
            )
        self.create_subscription(
            DamperCommand, topics.DAMPER_COMMAND, self._on_damper_command, STATE_QOS
        )
        srv = self.create_service(
            StartScenario, topics.START_SCENARIO, self._on_start_scenario, qos_profile=SERVICE_QOS
        )
        # requests and responses on /dock/start_scenario/_service_event, for the recorder
        srv.configure_introspection(
            self.get_clock(), SERVICE_QOS, ServiceIntrospectionState.CONTENTS
        )

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._tick_timer = None
        self._schedule_ticks()
        self._diag_t = (time.monotonic(), 0.0)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics, clock=self._steady)

        if p.autostart_scenario:
            self._start(autostart_spec(p.autostart_scenario))
        rtf = p.real_time_factor
        self.get_logger().info(
            f"sim_node ready: {p.sensor_rate:g} Hz, real_time_factor "
            f"{rtf:g}{' (as fast as possible)' if rtf == 0 else ''}, "
            f"integrator {p.integrator}"
        )

    # ----------------------------------------------------------------- set-up helpers
    def _make_sensors(self) -> None:
        p = self.settings
        self._encoder, self._slide = make_sensors(
            p.encoder_counts_per_revolution,
            p.displacement_resolution,
            p.encoder_noise_std,
            p.displacement_noise_std,
            p.noise_seed,
        )

    def _schedule_ticks(self) -> None:
        """(Re)create the tick timer for the current sensor_rate and real_time_factor."""
        if self._tick_timer is not None:
            self.destroy_timer(self._tick_timer)
        rtf, dt = self.settings.real_time_factor, self._core.dt
        timeout = self._ls.gate.timeout if self._lockstep else None
        self._pacer = RealTimePacer(dt, rtf) if rtf > 0 else None  # anchored at the next tick
        period = timer_period(dt, rtf, timeout)
        self._tick_timer = self.create_timer(period, self._on_tick, clock=self._steady)

    # ----------------------------------------------------------------- ticking
    def _on_tick(self) -> None:
        if not self._core.sim.ok:
            return
        if self._lockstep:
            self._lockstep_tick()
        elif self._pacer is None:  # real_time_factor 0: as fast as possible
            deadline = time.perf_counter() + FAST_BATCH_WALL_S
            while self._step() is not None and time.perf_counter() < deadline and self.context.ok():
                pass
        else:
            warning = self._pacer.run_due(time.monotonic(), self._core.t, self._step)
            if warning:
                self.get_logger().warning(warning)

    def _lockstep_tick(self) -> None:
        """lockstep: advance one tick once the command for the current samples is in
        (or the wait timed out), no faster than real_time_factor allows."""
        if not self._core.sim.ok:
            return
        rtf = self.settings.real_time_factor
        d = self._ls.decide(time.monotonic(), self._core.t, self._core.dt / rtf if rtf else 0.0)
        if d.warning:  # the first of a silence: say it at once
            self.get_logger().warning(d.warning)
            self._publish_diagnostics()
        if d.advance and self._step() is not None:
            self._ls.stepped(self._core.t, time.monotonic())

    def _step(self) -> float | None:
        """Advance one tick and publish it: the new simulated time, None when the
        integrator stopped."""
        tick = self._core.step()
        if tick is None:
            self._report_failure()
            return None
        self._publish(tick)
        return tick.t

    def _report_failure(self) -> None:
        self._tick_timer.cancel()  # until a reset; diagnostics keep running
        sim = self._core.sim
        if not self._failure_logged:
            self._failure_logged = True
            self.get_logger().error(
                f"integrator stopped at t = {sim.t:.6g} s: {sim.message}; "
                "the state is frozen until a StartScenario request with reset = true"
            )

    def _publish(self, tick: Tick) -> None:
        """Every topic of one tick, the controller's inputs first: the joint sensors
        (every lock-step answer waits for them), the base odometry and the damper state
        (awaited while used), then /clock, /joint_states, the target and the load. In
        lock-step controller_node computes its answer while the rest goes out (one
        core each); the order of topics within a tick is not part of any interface."""
        core, m = self._core, self._msgs
        s, stamp = core.sim.state, to_time(tick.t)
        m.fill_sensors(s, stamp, self._encoder, self._slide)
        for pub, msg in zip(self._pub_enc, m.encoders, strict=True):
            pub.publish(msg)
        self._pub_disp.publish(m.displacement)
        self._max_sin_x2 = max(self._max_sin_x2, m.fill_odometry(s, stamp))
        self._pub_odom.publish(m.odom)
        m.fill_damper_state(s, stamp, core.dev, core.sim, core.energy_offset)
        self._pub_damper.publish(m.damper)
        self._pub_clock.publish(m.clock)
        self._pub_joints.publish(m.joints)
        if core.docking is not None:
            m.fill_target(s, stamp)
            self._pub_target.publish(m.target)
        m.fill_load(tick.wrench, stamp)
        self._pub_load.publish(m.load)
        self._viz.publish(
            tick.t,
            s,
            core.sim.mechanism,
            rate=self.settings.marker_rate,
            scenario=core.docking.scenario if core.docking else None,
            damping=m.damper.damping,
            lock_state=m.damper.lock_state,
            load_force=m.load.wrench.force,
        )

    # ----------------------------------------------------------------- diagnostics
    def _publish_diagnostics(self) -> None:
        now, t, docking = time.monotonic(), self._core.t, self._core.docking
        wall0, sim0 = self._diag_t
        measured_rtf = (t - sim0) / max(now - wall0, 1e-9)
        self._diag_t = (now, t)
        max_sin_x2, self._max_sin_x2 = self._max_sin_x2, 0.0
        model = "mechanism" if docking is None else f"docking ({docking.mode})"
        status = diagnostic_status(
            f"{NODE_NAME}: Kane model integrator",
            self._core.sim,
            t,
            measured_rtf,
            max_sin_x2,
            self.settings.integrator,
            model,
        )
        silence = self._ls.silence() if self._lockstep else None
        if silence and status.level != status.ERROR:
            status.level, status.message = status.WARN, silence
        values = {"step_mode": self.settings.step_mode, **self._ls.counters()}
        status.values += [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = to_time(t)
        self._pub_diag.publish(msg)

    # ----------------------------------------------------------------- parameters
    def on_parameters_changed(self, changed: frozenset[str], before: SimSettings) -> None:
        p, core = self.settings, self._core
        if "lockstep_timeout" in changed:
            self._ls.gate.timeout = float(p.lockstep_timeout)
            self._schedule_ticks()
        if "stiffness" in changed:
            core.set_stiffness(p.stiffness)
        if "damping" in changed:
            core.set_damping(p.damping)
        if changed & (MECHANISM_PARAMETERS | {"mechanism_file"}):
            core.sim.mechanism = mechanism(p)
            core.devices = self._file_devices()  # from the next scenario start or reset
        if changed & INTEGRATOR_PARAMETERS:
            core.sim.options = integrator_options(p)
        if changed & SENSOR_PARAMETERS:
            self._make_sensors()
        if changed & {"sensor_rate", "real_time_factor"}:
            if "sensor_rate" in changed:
                core.set_rate(p.sensor_rate)
            self._schedule_ticks()
        self.get_logger().info(f"parameters applied from the next step: {sorted(changed)}")

    def _file_devices(self) -> DeviceParameters | None:
        """The MR dampers and locks of mechanism_file (None: the paper's)."""
        path = self.settings.mechanism_file
        return read_mechanism(path).devices() if path else None

    def _describe(self, body: MechanismParameters, plate_radius: float) -> str:
        """/robot_description: the mechanism_file itself when the model is that file's
        mechanism, else the URDF of the parameters (dock_sim.urdf)."""
        path = self.settings.mechanism_file
        if path:
            described = read_mechanism(path)
            if all(
                np.array_equal(getattr(described.body, n), getattr(body, n))
                for n in ("mass", "inertia", "d", "r")
            ):
                return described.urdf
        return robot_description(body, plate_radius)

    # ----------------------------------------------------------------- commands
    def _on_damper_command(self, msg: DamperCommand) -> None:
        damping = list(msg.damping)
        problem = damper_command_problem(damping, msg.lock)
        if problem is not None:
            self._refused_commands += 1  # a flood is logged at most once a second
            self.get_logger().warning(
                f"DamperCommand refused ({problem}); damping unchanged "
                f"({self._refused_commands} refused so far)",
                throttle_duration_sec=1.0,
            )
            return
        if self._lockstep and not self._ls.command(
            stamp_ns(msg.sensor_stamp.sec, msg.sensor_stamp.nanosec)
        ):
            return  # answers another stamp: applying it would depend on timing
        lock = list(msg.lock) if len(msg.lock) else None
        if not self._core.command(damping, lock) and not self._lock_logged:
            self._lock_logged = True
            self.get_logger().info(
                "DamperCommand ignored while the rigid docking mode holds every joint"
            )
        if self._lockstep:
            self._lockstep_tick()

    def _on_start_scenario(
        self, request: StartScenario.Request, response: StartScenario.Response
    ) -> StartScenario.Response:
        core = self._core
        response.start_time = core.t
        try:
            spec = request_spec(request)  # None: reset only
        except ScenarioError as err:
            response.success, response.message = False, str(err)
            self.get_logger().warning(f"StartScenario refused: {err}")
            return response
        if spec is not None and spec.docking:  # reset implied
            response.start_time = self._start_docking(spec)
            response.success = True
            response.message = core.docking.describe(response.start_time)
            self.get_logger().info(response.message)
            return response
        if request.reset:
            self._reset()
        elif (problem := core.refusal(spec)) is not None:
            response.success, response.message = False, problem
            self.get_logger().warning(f"StartScenario refused: {problem}")
            return response
        if spec is None:
            response.success, response.message = True, f"reset at t = {core.t:.6g} s"
            return response
        response.start_time = self._start(spec)
        response.success = True
        response.message = spec.describe(response.start_time)
        self.get_logger().info(response.message)
        return response

    def _reset(self) -> None:
        """Zero state at the current simulated time; clears an integrator failure.

        Ends a docking run: back to the mechanism-only model, with the parameters the
        run replaced restored (unless they were changed during the run).
        """
        if self._core.docking is not None:
            p = self.settings
            run, restore = self._core.leave_docking(
                p.stiffness, p.damping, mechanism(p), integrator_options(p)
            )
            if restore:
                self.set_own_parameters(restore)
            self._msgs.set_locks((False,) * 4)
            self.get_logger().info(
                f"docking run ({run.mode}) ended: mechanism-only model"
                + (f", parameters {sorted(restore)} restored" if restore else "")
            )
        self._core.reset(self.settings.damping)
        self._failure_logged = False
        self._schedule_ticks()
        self.get_logger().info(f"reset to the zero state at t = {self._core.t:.6g} s")

    def _start_docking(self, spec: ScenarioSpec) -> float:
        """Switch to the Section 6 docking run in ``spec.mode`` at the current simulated
        time (a reset); the mode's values go into the stiffness and damping parameters."""
        p, core = self.settings, self._core
        current = {"stiffness": p.stiffness, "damping": p.damping}
        described = read_mechanism(p.mechanism_file) if p.mechanism_file else None
        run = DockingSession.begin(spec.mode, current, core.docking, spec.target, described)
        self._ls.begin()
        start = core.start_docking(run, mechanism(p), integrator_options(p))
        self.set_own_parameters(run.applied)
        self._failure_logged = False
        self._msgs.set_locks(run.locks)
        self._schedule_ticks()
        self._publish_event(ScenarioEvent(scenario="docking", start_time=start, duration=0.0))
        return start

    def _start(self, spec: ScenarioSpec) -> float:
        """Apply the load from the current tick boundary on (the next step); start time."""
        self._ls.begin()
        start = self._core.start(spec)
        event = ScenarioEvent(scenario=spec.name, start_time=start, duration=spec.duration)
        set_vector3(event.force, spec.force)
        set_vector3(event.torque, spec.torque)
        self._publish_event(event)
        return start

    def _publish_event(self, event: ScenarioEvent) -> None:
        event.header.stamp = to_time(event.start_time)
        event.header.frame_id = topics.FRAME_INERTIAL
        self._pub_event.publish(event)


def executor(node: SimNode) -> Executor:
    """lockstep: rclpy's EventsExecutor (one callback per message, each tick waits for the
    other node; dock_common.node.events_executor); free: SingleThreadedExecutor."""
    lockstep = node.settings.step_mode == "lockstep"
    return events_executor(node) if lockstep else single_threaded(node)


def main(args: list[str] | None = None) -> int:
    """Entry point: init, spin, clean exit on Ctrl-C or SIGTERM (exit code 0, no traceback);
    exit code 2 for invalid parameters; ``--print-params-yaml`` prints the parameter file."""
    return run_node(SimNode, args, name=NODE_NAME, parameters=PARAMETERS, executor=executor)


if __name__ == "__main__":
    sys.exit(main())
