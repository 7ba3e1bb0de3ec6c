"""The docking collision experiment of Section 6: a free target meets the docking plate.

Geometry (the paper gives none; these are parameters of :class:`DockingScenario`)::

            target (2 kg, Table 7), spherical probe of radius 50 mm at its centroid
                 o   starts 200 mm from the tip along each inertial axis,
                /    moves at −500 mm/s per axis (towards the tip), spins at
               /     +30 deg/s per axis
        ======+======  circular docking plate, radius 150 mm, at the tip of
              |        segment 5, normal = segment 5's +Z axis
              |  Slide-Z
             [ ]  gyro joints (Gyro-X, Gyro-Y, Gyro-Z)
              |
            base (200 kg), 6.71 m below the gyro point

The probe first touches the plate about 0.3 s after the start, 71 mm off the
plate's centre, sliding across it, so the contact has both a normal (IMPACT) and a
friction part. Modes (Table 9, Table 6 stiffness): ``rigid`` holds every joint
(the lock of dock_sim.docking_model, as the clutches and the brake slide would),
``damping1`` and ``damping2`` leave them free with Table 9's damping. On a mechanism
file the modes take its springs and MR range (:func:`mode_settings`).

The contact is stiff (≈ 3000 to 7000 rad/s for the 2 kg target); the adaptive
integrator resolves it with its error control and a maximum step of 1 ms, so the
slow 10 s dynamics cost nothing extra outside contact. Contact metrics are read
from samples every 0.1 ms during the first second.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from dock_common import paper_tables as P
from dock_sim.attitude import quat_to_matrix
from dock_sim.contact import TABLE8, ContactParameters
from dock_sim.contact_metrics import contact_history, normal_force
from dock_sim.description import Mechanism
from dock_sim.docking_model import N_EXTRA, N_STATE_DOCKING
from dock_sim.integrator import KIND_DOCKING
from dock_sim.kane_model import invariants_many, tip_positions
from dock_sim.packed import body_of
from dock_sim.response_times import rest_time, settling_time
from dock_sim.simulation import ACCURATE, IntegratorOptions, Simulator, zero_state

#: Largest integration step of the docking model [s]: the stiff contact must not be
#: stepped over (sim_node, the closed loop and :func:`simulate_docking` alike).
DOCKING_H_MAX = 1e-3

Mode = Literal["rigid", "damping1", "damping2"]
MODES: dict[str, tuple[NDArray[np.float64], NDArray[np.float64], bool]] = {
    "rigid": (P.STIFFNESS_TABLE6, P.DAMPING_1, True),
    "damping1": (P.STIFFNESS_TABLE6, P.DAMPING_1, False),
    "damping2": (P.STIFFNESS_TABLE6, P.DAMPING_2, False),
}
"""Table 9's modes on the paper's mechanism: (springs, dampers, joints held)."""


def mode_settings(
    mode: str, mechanism: Mechanism | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
    """(springs, dampers, joints held) a docking run in ``mode`` starts with on
    ``mechanism`` (None: the paper's, :data:`MODES`), the one definition every path uses
    (sim_node, the closed loop, ``dock simulate --scenario docking``, campaigns).

    On a mechanism file: its springs (``dock:joint stiffness``; Table 6 for the paper's);
    Damping 1 is its MR dampers' off-state (``<dynamics damping>``, Table 9 Damping 1 =
    the paper's off-state); Damping 2 is Table 9's coefficient inside its MR range
    ``[off-state, damping_max]`` (what its MR dampers give when commanded it); "rigid"
    holds every joint with ideal locks (the dampers then carry no load). For the paper's
    file these are Table 9's values to the last digit.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {sorted(MODES)}, got {mode!r}")
    k, b, locked = MODES[mode]
    if mechanism is None:
        return k.copy(), b.copy(), locked
    if mode == "damping2":
        b = np.clip(b, mechanism.damping_off, mechanism.damping_max)
    else:
        b = mechanism.damping_off
    return np.array(mechanism.stiffness, dtype=float), np.array(b, dtype=float), locked


@dataclass(frozen=True)
class DockingScenario:
    """Target (Table 7), probe/plate geometry and contact law (Table 8), SI."""

    target_mass: float = P.TARGET_MASS
    target_inertia: NDArray[np.float64] = field(default_factory=lambda: P.TARGET_INERTIA.copy())
    target_offset: NDArray[np.float64] = field(default_factory=lambda: P.TARGET_OFFSET.copy())
    target_velocity: NDArray[np.float64] = field(default_factory=lambda: -P.TARGET_SPEED)
    target_angular_velocity: NDArray[np.float64] = field(
        default_factory=lambda: P.TARGET_ANGULAR_SPEED.copy()
    )
    probe_radius: float = 0.05
    plate_radius: float = 0.15
    probe_offset: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    contact: ContactParameters = TABLE8

    def __post_init__(self) -> None:
        for name in (
            "target_inertia",
            "target_offset",
            "target_velocity",
            "target_angular_velocity",
            "probe_offset",
        ):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValueError(f"{name} must be 3 finite values")
            object.__setattr__(self, name, v)
        if not (self.target_mass > 0 and np.all(self.target_inertia > 0)):
            raise ValueError("target mass and inertia must be positive")
        if not (self.probe_radius > 0 and self.plate_radius > 0):
            raise ValueError("probe and plate radius must be positive")

    def extra(self, lock: bool | NDArray[np.bool_]) -> NDArray[np.float64]:
        """Parameter vector of dock_sim.docking_model."""
        out = np.empty(N_EXTRA)
        out[0] = self.target_mass
        out[1:4] = self.target_inertia
        out[4] = self.probe_radius
        out[5] = self.plate_radius
        out[6:9] = self.probe_offset
        out[9:17] = self.contact.as_array()
        out[17:21] = np.broadcast_to(np.asarray(lock, dtype=float), (4,))
        return out

    def simulator(
        self,
        stiffness: NDArray[np.float64],
        damping: NDArray[np.float64],
        *,
        locks: bool | NDArray[np.bool_] = False,
        mechanism: P.MechanismParameters = P.TABLE2,
        options: IntegratorOptions = ACCURATE,
        h_max: float = DOCKING_H_MAX,
        state0: NDArray[np.float64] | None = None,
        t: float = 0.0,
    ) -> Simulator:
        """The coupled mechanism + target model (dock_sim.docking_model) of this scenario
        in its initial state (or ``state0``) at time ``t``, the joints held where
        ``locks`` (ideal locks: the rigid mode). The one place it is assembled: sim_node,
        the closed loop (dock_sim.plant), :func:`simulate_docking` and its refinement."""
        s0 = self.initial_state(mechanism) if state0 is None else state0
        sim = Simulator(
            stiffness,
            damping,
            mechanism=mechanism,
            options=options,
            state0=s0,
            kind=KIND_DOCKING,
            extra=self.extra(locks),
            h_max=h_max,
        )
        sim.reset(s0, t=t)
        return sim

    def initial_state(self, mechanism: P.MechanismParameters = P.TABLE2) -> NDArray[np.float64]:
        """Mechanism at rest in the zero state; the target at tip + offset."""
        s = np.zeros(N_STATE_DOCKING)
        s[:23] = zero_state()
        tip = tip_positions(zero_state()[None], body_of(mechanism))[0]
        s[23:26] = tip + self.target_offset
        s[26] = 1.0
        s[30:33] = self.target_velocity
        s[33:36] = self.target_angular_velocity
        return s


@dataclass
class DockingRun:
    """A sampled docking run with its contact history.

    Attributes:
        t: (S,) sample times [s]; state: (S, 37).
        depth: (S,) penetration [m] (≤ 0 means apart); force: (S, 3) contact force
            on the target [N] (the plate gets the opposite): normal (IMPACT) plus
            friction; torque: (S, 3) moment of the force on the plate about the tip
            of segment 5 [N·m]; normal: (S,) the normal (IMPACT) part of force [N].
        refined: per episode (start, end, peak |force|, peak |torque|, peak normal).
    """

    mode: str
    t: NDArray[np.float64]
    state: NDArray[np.float64]
    depth: NDArray[np.float64]
    force: NDArray[np.float64]
    torque: NDArray[np.float64]
    stiffness: NDArray[np.float64]
    damping: NDArray[np.float64]
    peaks: NDArray[np.float64]
    status: int
    message: str
    scenario: DockingScenario
    mechanism: P.MechanismParameters
    normal: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    refined: list[tuple[float, float, float, float, float]] = field(default_factory=list)
    limited_amplitude: NDArray[np.float64] = field(
        default_factory=lambda: P.LIMITED_AMPLITUDE.copy()
    )  # (4,) the mechanism's Table 1 limited amplitudes [rad, m]

    @property
    def joints(self) -> NDArray[np.float64]:
        return self.state[:, [4, 5, 6, 10]]

    def momentum(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Total linear (S, 3) and angular momentum about the origin (S, 3) of base,
        mechanism and target."""
        m = self.mechanism
        inv = invariants_many(np.ascontiguousarray(self.state[:, :23]), body_of(m), self.stiffness)
        mt = self.scenario.target_mass
        p_t = mt * self.state[:, 30:33]
        R = quat_to_matrix(self.state[:, 26:30])
        w_body = np.einsum("sji,sj->si", R, self.state[:, 33:36])
        h_t = np.einsum("sij,sj->si", R, w_body * self.scenario.target_inertia)
        h_t = h_t + np.cross(self.state[:, 23:26], p_t)
        return inv[:, 0:3] + p_t, inv[:, 3:6] + h_t

    def energy(self, elastic: bool = True) -> NDArray[np.float64]:
        """Kinetic + spring energy of mechanism and target (S,) [J], plus (``elastic``)
        the contact's elastic energy k·δ^(e+1)/(e+1)."""
        m = self.mechanism
        inv = invariants_many(np.ascontiguousarray(self.state[:, :23]), body_of(m), self.stiffness)
        R = quat_to_matrix(self.state[:, 26:30])
        w_body = np.einsum("sji,sj->si", R, self.state[:, 33:36])
        kin_t = 0.5 * self.scenario.target_mass * np.sum(self.state[:, 30:33] ** 2, axis=1)
        kin_t += 0.5 * np.sum(self.scenario.target_inertia * w_body**2, axis=1)
        c = self.scenario.contact
        stored = np.where(
            self.depth > 0,
            c.stiffness * np.clip(self.depth, 0, None) ** (c.exponent + 1) / (c.exponent + 1),
            0.0,
        )
        return inv[:, 6] + inv[:, 7] + kin_t + (stored if elastic else 0.0)

    def contact_episodes(self) -> list[tuple[float, float]]:
        """(start, end) of every interval with a non-zero contact force [s]."""
        on = np.linalg.norm(self.force, axis=1) > 0.0
        edges = np.diff(on.astype(int))
        starts = list(self.t[1:][edges == 1])
        ends = list(self.t[1:][edges == -1])
        if on[0]:
            starts.insert(0, self.t[0])
        if len(ends) < len(starts):
            ends.append(self.t[-1])
        return list(zip(starts, ends, strict=True))

    def _change(self, v: NDArray[np.float64], episodes: list[tuple[float, float]]) -> float:
        return _first_episode_change(self.t, v, episodes)

    def summary(self) -> dict[str, object]:
        """The run's numbers (SI), as ``dock simulate --scenario docking`` prints them.

        Contact duration, episodes and peaks come from the refined re-integration of
        every episode (1 µs samples) when available, else from the samples.
        """
        if self.refined:
            episodes = [(r[0], r[1]) for r in self.refined]
            fpeak = max(r[2] for r in self.refined)
            tpeak = max(r[3] for r in self.refined)
            npeak = max(r[4] for r in self.refined)
        else:
            episodes = self.contact_episodes()
            fpeak = float(np.linalg.norm(self.force, axis=1).max())
            tpeak = float(np.linalg.norm(self.torque, axis=1).max())
            npeak = float(self.normal.max()) if self.normal.size else 0.0
        duration = float(sum(b - a for a, b in episodes))
        base_v = self.state[:, 17:20]
        base_w = self.state[:, 11:14]
        window = self.t <= (episodes[-1][1] + 0.05 if episodes else 0.0)
        joint_names = ("x4", "x5", "x6", "x10")
        out: dict[str, object] = {
            "scenario": "docking",
            "mode": self.mode,
            "status": self.message,
            "contact_duration_s": duration,
            "contact_episodes": len(episodes),
            "first_contact_s": float(episodes[0][0]) if episodes else None,
            "contact_span_s": float(episodes[-1][1] - episodes[0][0]) if episodes else 0.0,
            # |normal + friction| and the normal (IMPACT) part alone
            "peak_contact_force_n": float(fpeak),
            "peak_normal_force_n": float(npeak),
            "peak_contact_torque_nm": float(tpeak),
            # across the first contact episode: a sudden change (rigid) or none (soft)
            "base_velocity_jump_m_s": self._change(base_v, episodes),
            "base_angular_velocity_jump_rad_s": self._change(base_w, episodes),
            # largest deviation from the initial velocity while contacts last (+50 ms)
            "base_velocity_change_max_m_s": float(
                np.linalg.norm(base_v[window] - base_v[0], axis=1).max()
            )
            if window.any()
            else 0.0,
            "base_angular_velocity_change_max_rad_s": float(
                np.linalg.norm(base_w[window] - base_w[0], axis=1).max()
            )
            if window.any()
            else 0.0,
            "peak_units": "rad (x4, x5, x6), m (x10)",
        }
        for i, name in enumerate(joint_names):
            out[f"peak_{name}"] = float(self.peaks[i])
            out[f"settling_{name}_s"] = settling_time(self.t, self.joints[:, i])
        out["exceeds_limited_amplitude"] = bool(np.any(self.peaks > self.limited_amplitude))
        # no capture sequence offline: when the joints come to rest (not a capture time)
        out["rest_time_s"] = rest_time(self.t, self.state[:, [14, 15, 16, 20]])
        return out


def _first_episode_change(
    t: NDArray[np.float64], v: NDArray[np.float64], episodes: list[tuple[float, float]]
) -> float:
    if not episodes:
        return 0.0
    a, b = episodes[0]
    i0 = max(int(np.searchsorted(t, a)) - 1, 0)
    i1 = min(int(np.searchsorted(t, b)) + 1, len(t) - 1)
    return float(np.linalg.norm(v[i1] - v[i0]))


def simulate_docking(
    mode: Mode = "damping2",
    duration: float = 10.0,
    *,
    scenario: DockingScenario | None = None,
    stiffness: NDArray[np.float64] | None = None,
    damping: NDArray[np.float64] | None = None,
    mechanism: Mechanism | P.MechanismParameters = P.TABLE2,
    options: IntegratorOptions = ACCURATE,
    h_max: float = DOCKING_H_MAX,
    fine_until: float = 1.0,
    fine_dt: float = 1e-4,
    sample: float = 0.01,
    refine_dt: float = 1e-6,
) -> DockingRun:
    """Run the Section 6 docking collision in one of the modes of Table 9.

    Samples every ``fine_dt`` up to ``fine_until`` and every ``sample`` after; each
    contact episode is then re-integrated with ``refine_dt`` samples (0: off) so
    that its duration and peak force are resolved to about a microsecond.

    ``mechanism``: a mechanism file's (dock_sim.description.Mechanism): its body, and
    the springs and dampers of :func:`mode_settings` unless ``stiffness`` or ``damping``
    is given; or a Table 2 body alone (the paper's springs and dampers). No MR device
    model is needed: nothing commands the dampers in this passive run, so they give the
    mode's coefficient (inside the file's MR range) from start to end, as sim_node's MR
    dampers do when set to it with no transient (tests/unit/test_mechanism_docking.py).
    """
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive, got {duration}")
    scenario = scenario or DockingScenario()
    full = mechanism if isinstance(mechanism, Mechanism) else Mechanism(body=mechanism)
    k0, b0, locked = mode_settings(mode, full if isinstance(mechanism, Mechanism) else None)
    mechanism = full.body
    k = k0 if stiffness is None else np.asarray(stiffness, dtype=float)
    b = b0 if damping is None else np.asarray(damping, dtype=float)
    extra = scenario.extra(locked)
    sim = scenario.simulator(k, b, locks=locked, mechanism=mechanism, options=options, h_max=h_max)
    fine_end = min(fine_until, duration)
    ts = np.unique(
        np.concatenate(
            [np.arange(0.0, fine_end, fine_dt), np.arange(fine_end, duration, sample), [duration]]
        )
    )
    states = sim.advance(duration, sample_times=ts)
    m = mechanism
    depth, force, point = contact_history(states, extra, body_of(m), sim.stiffness, sim.damping)
    tip = tip_positions(np.ascontiguousarray(states[:, :23]), body_of(m))
    torque = np.cross(point - tip, -force)
    run = DockingRun(
        mode=mode,
        t=ts,
        state=states,
        depth=depth,
        force=force,
        torque=torque,
        stiffness=sim.stiffness,
        damping=sim.damping,
        peaks=sim.peaks.copy(),
        status=sim.status,
        message=sim.message,
        scenario=scenario,
        mechanism=mechanism,
        normal=normal_force(states, force, point, scenario.probe_offset),
        limited_amplitude=full.limited_amplitude,
    )
    if refine_dt > 0 and sim.ok:
        run.refined = [
            _refine(run, a, b, refine_dt, options, h_max, extra) for a, b in run.contact_episodes()
        ]
    return run


def _refine(
    run: DockingRun,
    start: float,
    end: float,
    dt: float,
    options: IntegratorOptions,
    h_max: float,
    extra: NDArray[np.float64],
) -> tuple[float, float, float, float]:
    """Re-integrate one contact episode from the sample before it with dt samples.

    Returns (start, end, peak |force| [N], peak torque about the tip [N·m], peak normal
    force [N]).
    """
    i0 = max(int(np.searchsorted(run.t, start)) - 1, 0)
    i1 = min(int(np.searchsorted(run.t, end)), len(run.t) - 1)
    sim = run.scenario.simulator(
        run.stiffness,
        run.damping,
        locks=extra[17:21] > 0.5,
        mechanism=run.mechanism,
        options=options,
        h_max=min(h_max, dt * 10),
        state0=run.state[i0],
        t=float(run.t[i0]),
    )
    ts = np.arange(run.t[i0], run.t[i1] + 0.5 * dt, dt)
    states = sim.advance(float(ts[-1]), sample_times=ts)
    m = run.mechanism
    depth, force, point = contact_history(states, extra, body_of(m), run.stiffness, run.damping)
    on = np.nonzero(np.linalg.norm(force, axis=1) > 0)[0]
    if on.size == 0:
        return start, end, 0.0, 0.0, 0.0
    tip = tip_positions(np.ascontiguousarray(states[:, :23]), body_of(m))
    torque = np.cross(point - tip, -force)
    normal = normal_force(states, force, point, run.scenario.probe_offset)
    return (
        float(ts[on[0]]),
        float(ts[on[-1]] + dt),
        float(np.linalg.norm(force, axis=1).max()),
        float(np.linalg.norm(torque, axis=1).max()),
        float(normal.max()),
    )
