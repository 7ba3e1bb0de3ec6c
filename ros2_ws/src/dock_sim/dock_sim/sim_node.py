"""sim_node: integrates the Kane model in simulated time and publishes the sensors.

A thin rclpy shell around :class:`dock_sim.simulation.Simulator` (paper Section 3)
and :mod:`dock_sim.sensors` (Section 2). Every tick advances the model by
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
mechanism + target model (dock_sim.docking, maximum step 1 ms; with "rk4" choose
``rk4_dt`` well below the contact's time scale, about 1e-5 s) with the mode's stiffness
(Table 6) and damping, holding every joint in "rigid". The mode's values are written to
the ``stiffness`` and ``damping`` parameters and restored when the run ends
(dock_sim.docking_session). A pulse scenario without reset is refused during a docking
run. ``/dock/load`` then carries the contact wrench on the docking plate, the mean over
the step from the target's momentum change (dock_sim.tick_wrench), exact zeros between
contacts.

Pacing: ``real_time_factor`` 1 runs at wall-clock pace, k > 0 k times faster,
0 as fast as possible. The ticks are paced on the steady clock, so the node is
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
from collections.abc import Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, KeyValue
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from numpy.typing import NDArray
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_services_default
from rclpy.service_introspection import ServiceIntrospectionState
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from dock_common import topics
from dock_common.node import DockNode
from dock_common.node import main as run_node
from dock_common.stamps import to_time
from dock_msgs.msg import (
    DamperCommand,
    DamperState,
    EncoderReading,
    LinearDisplacement,
    ScenarioEvent,
)
from dock_msgs.srv import StartScenario
from dock_sim import layout as L
from dock_sim.devices import DeviceSimulator
from dock_sim.docking_session import DOCKING_H_MAX, DockingSession
from dock_sim.integrator import KIND_DOCKING
from dock_sim.kane_model import tip_positions
from dock_sim.loads import LoadSchedule
from dock_sim.lockstep import LockStep, Verdict, stamp_ns
from dock_sim.packed import body_of
from dock_sim.scenarios import ScenarioError, ScenarioSpec, autostart_spec, request_spec
from dock_sim.sensors import Encoder, LinearDisplacementSensor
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
from dock_sim.simulation import Simulator
from dock_sim.tick_wrench import contact_wrench, mean_wrench
from dock_sim.viz_publisher import VizPublisher

#: With real_time_factor 0, ticks run back to back for this long [s] of wall time
#: before control returns to the executor (services and subscriptions).
FAST_BATCH_WALL_S = 0.005
#: With real_time_factor > 0, at most this many ticks are caught up in one callback;
#: beyond it the pace is re-anchored (the node cannot keep up) and a warning logged.
#: Small, so that damper commands arriving meanwhile apply within 50 ms of sim time
#: even when the machine is loaded (a closed loop degrades more from late commands
#: than from a slower pace).
MAX_CATCH_UP_TICKS = 5
DIAGNOSTICS_PERIOD_S = 1.0
MIN_TIMER_PERIOD_S = 1e-3

SENSOR_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: lockstep: the samples of a tick also reach a reader matched just after they went out
#: (the controller waits for every one of them; a lost first sample would stall the tick)
#: and deep enough that a reader falling behind (the recorder) loses none of a run's samples
LOCKSTEP_SENSOR_QOS = QoSProfile(
    depth=topics.LOCKSTEP_HISTORY_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
STATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
EVENT_QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


def _warm_up(sim: Simulator) -> None:
    """Load the compiled integrator (numba cache) before the first paced tick."""
    probe = Simulator(sim.stiffness, sim.damping, mechanism=sim.mechanism, options=sim.options)
    probe.load = LoadSchedule.pulse(duration=1e-3)
    probe.advance(2e-3)
    tip_positions(np.ascontiguousarray(probe.state[None]), body_of(sim.mechanism))


# --------------------------------------------------------------------------- node
class SimNode(DockNode[SimSettings]):
    """Integrates the docking mechanism in simulated time and publishes its sensors."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, PARAMETERS)
        p = self.settings
        self._sim = self._mechanism_only()
        _warm_up(self._sim)
        self._dev: DeviceSimulator | None = None  # MR dampers and locks on the joints
        self._attach_devices(p.damping)
        self._make_sensors()
        self._t = 0.0  # simulated time of the last tick [s]
        self._rate_epoch = 0.0  # simulated time of tick 0 at the current sensor_rate
        self._tick = 0
        self._energy_offset = 0.0
        self._failure_logged = False
        self._lock_logged = False
        self._refused_commands = 0  # DamperCommands refused since start
        self._max_sin_x2 = 0.0  # max |sin x2| since the last diagnostics report
        self._docking: DockingSession | None = None  # set while the docking model runs
        self._msgs = TickMessages()
        self._lockstep = p.step_mode == "lockstep"
        self._gate = LockStep(float(p.lockstep_timeout))
        self._running = not self._lockstep  # lockstep: from the first scenario on
        self._last_step_wall = -float("inf")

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
        self._viz = VizPublisher(self, self._sim.mechanism)  # markers, TF, URDF
        self.create_subscription(
            DamperCommand, topics.DAMPER_COMMAND, self._on_damper_command, STATE_QOS
        )
        srv = self.create_service(StartScenario, topics.START_SCENARIO, self._on_start_scenario)
        # requests and responses on /dock/start_scenario/_service_event, for the recorder
        srv.configure_introspection(
            self.get_clock(), qos_profile_services_default, ServiceIntrospectionState.CONTENTS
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
    def _mechanism_only(self) -> Simulator:
        """The mechanism-only model with the current parameters."""
        p = self.settings
        return Simulator(
            p.stiffness, p.damping, mechanism=mechanism(p), options=integrator_options(p)
        )

    def _make_sensors(self) -> None:
        p = self.settings
        seeds = np.random.SeedSequence(int(p.noise_seed)).spawn(2)
        self._encoder = Encoder(p.encoder_counts_per_revolution, p.encoder_noise_std, seed=seeds[0])
        self._slide = LinearDisplacementSensor(
            p.displacement_resolution, p.displacement_noise_std, seed=seeds[1]
        )

    def _schedule_ticks(self) -> None:
        """(Re)create the tick timer for the current sensor_rate and real_time_factor."""
        if self._tick_timer is not None:
            self.destroy_timer(self._tick_timer)
        rtf = self.settings.real_time_factor
        self._dt = 1.0 / self.settings.sensor_rate
        # rtf 0: always ready; otherwise one tick per period, at most 1 kHz of callbacks
        # (the anchor logic in _on_tick runs as many ticks as are due)
        period = 0.0 if rtf == 0 else max(self._dt / rtf, MIN_TIMER_PERIOD_S)
        if self._lockstep:  # commands drive the ticks; the timer paces and times out
            wait = min(0.1 * self._gate.timeout, 0.01)
            period = max(min(period, wait) if rtf > 0 else wait, MIN_TIMER_PERIOD_S)
        self._anchor: tuple[float, float] | None = None  # (wall, sim) set at the next tick
        self._behind_warned = 0.0
        self._tick_timer = self.create_timer(period, self._on_tick, clock=self._steady)

    # ----------------------------------------------------------------- ticking
    def _on_tick(self) -> None:
        if not self._sim.ok:
            return
        if self._lockstep:
            self._lockstep_tick()
            return
        rtf = self.settings.real_time_factor
        if rtf == 0:
            deadline = time.perf_counter() + FAST_BATCH_WALL_S
            while self._step() and time.perf_counter() < deadline and self.context.ok():
                pass
            return
        now = time.monotonic()
        if self._anchor is None:
            self._anchor = (now - self._dt / rtf, self._t)
        wall0, sim0 = self._anchor
        due = sim0 + (now - wall0) * rtf
        n = 0
        while self._t + 0.5 * self._dt <= due and n < MAX_CATCH_UP_TICKS:
            if not self._step():
                return
            n += 1
        if n == MAX_CATCH_UP_TICKS and self._t + self._dt <= due:
            self._anchor = (now, self._t)
            if now - self._behind_warned > 10.0:
                self._behind_warned = now
                self.get_logger().warning(
                    f"cannot keep up with real_time_factor {rtf:g}; running slower"
                )

    def _lockstep_tick(self) -> None:
        """lockstep: advance one tick once the command for the current samples is in
        (or the wait timed out), no faster than real_time_factor allows."""
        if not (self._running and self._sim.ok):
            return
        now = time.monotonic()
        verdict = self._gate.verdict(now)
        if verdict is Verdict.WAIT:
            return
        if verdict is Verdict.TIMEOUT:
            self._lockstep_timed_out()
        rtf = self.settings.real_time_factor
        if rtf > 0 and now - self._last_step_wall < self._dt / rtf:
            return
        self._last_step_wall = now
        if self._step():
            self._gate.published(round(self._t * 1e9), time.monotonic())

    def _lockstep_timed_out(self) -> None:
        gate = self._gate
        if gate.consecutive_timeouts == 1:  # the first of a silence: say it at once
            self.get_logger().warning(
                f"lockstep: no DamperCommand for t = {self._t:.6f} s within "
                f"{gate.timeout:g} s; advancing with the last command held "
                f"({gate.timeouts} timeouts so far)"
            )
            self._publish_diagnostics()

    def _step(self) -> bool:
        """Advance one tick and publish it; False when the integrator stopped."""
        t_prev = self._t
        t_next = self._rate_epoch + (self._tick + 1) * self._dt
        s_prev = self._sim.state.copy() if self._docking is not None else None
        (self._dev or self._sim).advance(t_next)
        if not self._sim.ok:
            self._report_failure()
            return False
        self._tick += 1
        self._t = t_next
        self._publish(t_prev, t_next, s_prev)
        return True

    def _report_failure(self) -> None:
        self._tick_timer.cancel()  # until a reset; diagnostics keep running
        if not self._failure_logged:
            self._failure_logged = True
            self.get_logger().error(
                f"integrator stopped at t = {self._sim.t:.6g} s: {self._sim.message}; "
                "the state is frozen until a StartScenario request with reset = true"
            )

    def _publish(self, t_prev: float, t: float, s_prev: NDArray[np.float64] | None) -> None:
        """Every topic of one tick; s_prev: the state at t_prev (docking runs only)."""
        s, m = self._sim.state, self._msgs
        stamp = to_time(t)
        m.fill_sensors(s, stamp, self._encoder, self._slide)
        self._pub_clock.publish(m.clock)
        for pub, msg in zip(self._pub_enc, m.encoders, strict=True):
            pub.publish(msg)
        self._pub_disp.publish(m.displacement)
        self._pub_joints.publish(m.joints)
        self._max_sin_x2 = max(self._max_sin_x2, m.fill_odometry(s, stamp))
        self._pub_odom.publish(m.odom)
        if self._docking is not None and s_prev is not None:
            m.fill_target(s, stamp)
            self._pub_target.publish(m.target)
            w = contact_wrench(s_prev, s, t - t_prev, self._docking.scenario, self._sim.mechanism)
        else:
            w = mean_wrench(self._sim.load, t_prev, t)
        m.fill_load(w, stamp)
        self._pub_load.publish(m.load)
        m.fill_damper_state(s, stamp, self._dev, self._sim, self._energy_offset)
        self._pub_damper.publish(m.damper)
        self._viz.publish(
            t,
            s,
            self._sim.mechanism,
            rate=self.settings.marker_rate,
            scenario=self._docking.scenario if self._docking else None,
            damping=m.damper.damping,
            lock_state=m.damper.lock_state,
            load_force=m.load.wrench.force,
        )

    # ----------------------------------------------------------------- diagnostics
    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        wall0, sim0 = self._diag_t
        measured_rtf = (self._t - sim0) / max(now - wall0, 1e-9)
        self._diag_t = (now, self._t)
        max_sin_x2, self._max_sin_x2 = self._max_sin_x2, 0.0
        model = "mechanism" if self._docking is None else f"docking ({self._docking.mode})"
        status = diagnostic_status(
            f"{NODE_NAME}: Kane model integrator",
            self._sim,
            self._t,
            measured_rtf,
            max_sin_x2,
            self.settings.integrator,
            model,
        )
        gate = self._gate
        if self._lockstep and gate.consecutive_timeouts and status.level != status.ERROR:
            status.level = status.WARN
            status.message = (
                f"lockstep: no DamperCommand within lockstep_timeout "
                f"{gate.timeout:g} s for the last {gate.consecutive_timeouts} "
                "ticks; advancing with the last command held"
            )
        status.values += [
            KeyValue(key=k, value=v)
            for k, v in (
                ("step_mode", self.settings.step_mode),
                ("lockstep_timeouts", str(gate.timeouts)),
                ("lockstep_ignored_commands", str(gate.ignored)),
            )
        ]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = to_time(self._t)
        self._pub_diag.publish(msg)

    # ----------------------------------------------------------------- parameters
    def on_parameters_changed(self, changed: frozenset[str], before: SimSettings) -> None:
        p = self.settings
        if "lockstep_timeout" in changed:
            self._gate.timeout = float(p.lockstep_timeout)
            self._schedule_ticks()
        if "stiffness" in changed:
            self._sim.set_stiffness(p.stiffness)
        if "damping" in changed:
            if self._dev is not None:  # a new MR command: reached with the damper's lag
                self._dev.command(damping=p.damping)
            else:
                self._sim.set_damping(p.damping)
        if changed & MECHANISM_PARAMETERS:
            self._sim.mechanism = mechanism(p)
        if changed & INTEGRATOR_PARAMETERS:
            self._sim.options = integrator_options(p)
        if changed & SENSOR_PARAMETERS:
            self._make_sensors()
        if changed & {"sensor_rate", "real_time_factor"}:
            if "sensor_rate" in changed:
                self._rate_epoch, self._tick = self._t, 0
            self._schedule_ticks()
        self.get_logger().info(f"parameters applied from the next step: {sorted(changed)}")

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
        if self._lockstep and not self._gate.command(
            stamp_ns(msg.sensor_stamp.sec, msg.sensor_stamp.nanosec)
        ):
            return  # answers another stamp: applying it would depend on timing
        self._apply_command(msg, damping)
        if self._lockstep:
            self._lockstep_tick()

    def _apply_command(self, msg: DamperCommand, damping: list[float]) -> None:
        if self._dev is None:  # rigid docking mode: ideal locks, commands do not apply
            if not self._lock_logged:
                self._lock_logged = True
                self.get_logger().info(
                    "DamperCommand ignored while the rigid docking mode holds every joint"
                )
            return
        self._dev.command(damping=damping, lock=list(msg.lock) if len(msg.lock) else None)

    def _on_start_scenario(
        self, request: StartScenario.Request, response: StartScenario.Response
    ) -> StartScenario.Response:
        response.start_time = self._t
        try:
            spec = request_spec(request)  # None: reset only
        except ScenarioError as err:
            response.success, response.message = False, str(err)
            self.get_logger().warning(f"StartScenario refused: {err}")
            return response
        if spec is not None and spec.docking:  # reset implied
            response.start_time = self._start_docking(spec.mode)
            response.success = True
            response.message = self._docking.describe(response.start_time)
            self.get_logger().info(response.message)
            return response
        if request.reset:
            self._reset()
        elif not self._sim.ok:
            response.success = False
            response.message = (
                f"simulation stopped at t = {self._sim.t:.6g} s "
                f"({self._sim.message}); send reset = true to recover"
            )
            return response
        elif spec is not None and self._docking is not None:
            response.success = False
            response.message = (
                f"reset: a docking run ({self._docking.mode}) is in progress; "
                f"{spec.name!r} needs reset = true (back to the mechanism-only "
                "model)"
            )
            self.get_logger().warning(f"StartScenario refused: {response.message}")
            return response
        if spec is None:
            response.success, response.message = True, f"reset at t = {self._t:.6g} s"
            return response
        response.start_time = self._start(spec)
        response.success = True
        response.message = spec.describe(response.start_time)
        self.get_logger().info(response.message)
        return response

    def _reset(self) -> None:
        """Zero state at the current simulated time; clears an integrator failure.

        Ends a docking run: back to the mechanism-only model.
        """
        if self._docking is not None:
            self._leave_docking()
        self._sim.reset(t=self._t)
        self._sim.load = LoadSchedule.none()
        # the locks are released; the dampers keep the last command (no transient)
        keep = self._dev.dampers.commanded if self._dev is not None else self.settings.damping
        self._attach_devices(keep)
        self._energy_offset = 0.0
        self._failure_logged = False
        self._schedule_ticks()
        self.get_logger().info(f"reset to the zero state at t = {self._t:.6g} s")

    def _attach_devices(
        self, damping: Sequence[float], base_extra: NDArray[np.float64] | None = None
    ) -> None:
        """Fresh MR dampers (at ``damping``, no transient) and released locks on the
        current Simulator (dock_sim.devices)."""
        self._dev = DeviceSimulator(self._sim, base_extra=base_extra)
        self._dev.dampers.set_now(damping, self._sim.t)
        self._dev.command()

    def _start_docking(self, mode: str) -> float:
        """Switch to the coupled mechanism + target model in the Section 6 initial state
        at the current simulated time (a reset) with the mode's stiffness, damping and
        locks; returns the start time."""
        p = self.settings
        run = DockingSession.begin(
            mode, {"stiffness": p.stiffness, "damping": p.damping}, self._docking
        )
        scenario, applied = run.scenario, run.applied
        start = self._t
        self._begin()
        state0 = scenario.initial_state(mechanism(p))
        self._sim = Simulator(
            applied["stiffness"],
            applied["damping"],
            mechanism=mechanism(p),
            options=integrator_options(p),
            state0=state0,
            kind=KIND_DOCKING,
            extra=scenario.extra(np.array(run.locks)),
            h_max=DOCKING_H_MAX,
        )
        self._sim.reset(state0, t=start)
        if run.rigid:
            self._dev = None  # "rigid": the paper's rigid condition, ideal locks
        else:
            self._attach_devices(applied["damping"], base_extra=scenario.extra(False))
        self._docking = run
        self.set_own_parameters(applied)
        self._energy_offset = 0.0
        self._failure_logged = False
        self._msgs.set_locks(run.locks)
        self._schedule_ticks()
        event = ScenarioEvent(scenario="docking", start_time=start, duration=0.0)
        event.header.stamp = to_time(start)
        event.header.frame_id = topics.FRAME_INERTIAL
        self._pub_event.publish(event)
        return start

    def _leave_docking(self) -> None:
        """Back to the mechanism-only model; restore the parameters the run replaced
        (unless they were changed during the run)."""
        run, self._docking = self._docking, None
        assert run is not None
        p = self.settings
        restore = run.to_restore({"stiffness": p.stiffness, "damping": p.damping})
        self._sim = self._mechanism_only()
        self._attach_devices(p.damping)
        if restore:
            self.set_own_parameters(restore)
        self._msgs.set_locks((False,) * 4)
        self.get_logger().info(
            f"docking run ({run.mode}) ended: mechanism-only model"
            + (f", parameters {sorted(restore)} restored" if restore else "")
        )

    def _begin(self) -> None:
        """A scenario starts: lockstep runs from here, its first tick not yet awaited."""
        self._running = True
        self._gate.awaited = None

    def _start(self, spec: ScenarioSpec) -> float:
        """Apply the load from the current tick boundary on (the next step); start time."""
        self._begin()
        start = self._t
        self._sim.load = spec.schedule(start)  # replaces any load still pending
        self._energy_offset = float(self._sim.state[L.I_DISSIPATED])
        event = ScenarioEvent(scenario=spec.name, start_time=start, duration=spec.duration)
        event.header.stamp = to_time(start)
        event.header.frame_id = topics.FRAME_INERTIAL
        set_vector3(event.force, spec.force)
        set_vector3(event.torque, spec.torque)
        self._pub_event.publish(event)
        return start


def main(args: list[str] | None = None) -> int:
    """Entry point: init, spin, clean exit on Ctrl-C or SIGTERM (exit code 0, no traceback);
    exit code 2 for invalid parameters; ``--print-params-yaml`` prints the parameter file."""
    return run_node(SimNode, args, name=NODE_NAME, parameters=PARAMETERS)


if __name__ == "__main__":
    sys.exit(main())
