"""Joint rate estimation from quantised encoder and displacement samples (no rclpy).

The mechanism measures positions only (paper Section 2: encoders on the gyro joints,
a linear displacement sensor on Slide-Z); the semi-active laws need the joint rates.
:class:`RateEstimator` is a constant-velocity Kalman filter per joint (the optimal
form of the alpha-beta tracker), vectorised over the joints, with the sample
interval taken from each sample's own stamp, so that irregular stamps need nothing
special.

Model, per joint: position x and rate v, the rate driven by white acceleration of
spectral density ``q`` [unit²/s³]; measurement z = x + e, Var(e) = R = res²/12 +
σ² (uniform quantisation of one count ``res``, plus optional Gaussian sensor noise
σ). For a sample interval dt:

* predict: x ← x + v·dt; P ← F·P·Fᵀ + q·[[dt³/3, dt²/2], [dt²/2, dt]];
* update: k = P[:, 0]/(P00 + R); (x, v) ← (x, v) + k·(z - x); P ← (I - k·[1 0])·P.

Bandwidth: with samples every dt₀ the filter behaves like the continuous steady-state
Kalman filter of a double integrator with measurement noise density r = R·dt₀, whose
poles are s² + √2·ω_b·s + ω_b² with ω_b = (q/r)^(1/4) (damping ratio 1/√2). The
estimator is therefore parameterised by that bandwidth ``f_b`` [Hz]:
q = (2π·f_b)⁴·R·dt₀ (then the discrete filter's poles are exactly exp(s·dt₀) of
those). What that means for the rate estimate, at the steady-state gains α (position)
and β (rate·dt₀) of :meth:`RateEstimator.steady_state_gains`:

* a ramp is tracked without error; the rate of a smooth motion comes out delayed by
  τ = dt₀·(α/β - 1/2) (:attr:`RateEstimator.rate_delay`: 18.3 ms at f_b = 10 Hz,
  dt₀ = 10 ms; the continuous value is √2/(2π·f_b) = 22.5 ms), and a sine of
  frequency f keeps its amplitude closely (a Butterworth low-pass of the rate; the
  residual after the delay stays below 0.5 % of the peak rate up to f = 0.17·f_b);
* quantisation adds a rate noise of about 2^(1/4)·(res/√12)·(2π·f_b)^1.5·√dt₀
  (0.8 mrad/s for the default 17-bit encoder, 1.7e-5 m/s for the 1 µm scale).

The default 10 Hz is six times the highest joint frequency (Slide-Z, 1.7 Hz), a fifth
of the 50 Hz Nyquist rate of the 100 Hz sensors, and keeps the rate noise six times
below the default lock thresholds (5 mrad/s, 1 mm/s); a 18 ms delay is well inside
what the switching laws tolerate (closed-loop studies: 50 ms).

Stamps: a sample with a stamp not later than the joint's last one is a duplicate or
out of order and is ignored; a sample after a gap longer than ``max_gap`` (or a
stamp that jumps back by more than ``max_gap``: a restarted source) restarts that
joint's filter from the sample with rate 0 and a wide rate variance; the rate is
then trusted again after a few samples (about 1/(2π·f_b) s).

The filter runs compiled (:mod:`dock_controller.controller_kernel`, ``est_*``) on the
controller's packed state; this class is its Python face (configuration, the
steady-state analysis, views of the filter state).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_controller import controller_kernel as K
from dock_sim.sensors import COUNTS_PER_REVOLUTION_DEFAULT, DISPLACEMENT_RESOLUTION_DEFAULT

Vec = NDArray[np.float64]

#: Default resolutions of the four sensors: 17-bit encoders [rad], 1 µm scale [m].
DEFAULT_RESOLUTION: Vec = np.array(
    [2.0 * math.pi / COUNTS_PER_REVOLUTION_DEFAULT] * 3 + [DISPLACEMENT_RESOLUTION_DEFAULT]
)
DEFAULT_BANDWIDTH_HZ: float = 10.0
DEFAULT_NOMINAL_DT: float = 0.01  # sim_node's default sensor_rate 100 Hz
DEFAULT_MAX_GAP: float = 0.1
#: Rate standard deviation assumed when a filter (re)starts [rad/s or m/s].
INITIAL_RATE_STD: float = 2.0


#: Steady-state gains by (nominal_dt, q (4), R (4)).
_GAINS: dict[tuple[float, ...], tuple[Vec, Vec]] = {}


class RateEstimator:
    """Kalman rate estimator for the 4 joints (Gyro-X, Gyro-Y, Gyro-Z, Slide-Z).

    Args:
        resolution: (4,) sensor resolution per count [rad | m].
        bandwidth_hz: tracking bandwidth f_b [Hz], scalar or (4,).
        noise_std: (4,) or scalar sensor noise σ besides quantisation [rad | m].
        nominal_dt: the sensors' nominal sample interval dt₀ [s] (fixes q).
        max_gap: longest interval [s] across which a joint's filter is continued.
        state, par: the controller's packed state and parameter arrays
            (dock_controller.controller_kernel) to run on (default: its own); the
            estimator writes its parameters into ``par`` and resets its part of
            ``state``.
    """

    def __init__(
        self,
        resolution: ArrayLike = DEFAULT_RESOLUTION,
        bandwidth_hz: ArrayLike = DEFAULT_BANDWIDTH_HZ,
        noise_std: ArrayLike = 0.0,
        nominal_dt: float = DEFAULT_NOMINAL_DT,
        max_gap: float = DEFAULT_MAX_GAP,
        *,
        state: NDArray[np.float64] | None = None,
        par: NDArray[np.float64] | None = None,
    ) -> None:
        res = np.array(resolution, dtype=float, ndmin=1)
        if res.shape != (4,):
            raise ValueError(f"resolution must have 4 values (one per joint), got {res.size}")
        self.n = 4
        bandwidth = np.broadcast_to(np.asarray(bandwidth_hz, dtype=float), (self.n,))
        noise = np.broadcast_to(np.asarray(noise_std, dtype=float), (self.n,))
        for name, value, positive in (
            ("resolution", res, True),
            ("bandwidth_hz", bandwidth, True),
            ("noise_std", noise, False),
        ):
            if not np.all(np.isfinite(value)) or np.any(value <= 0 if positive else value < 0):
                raise ValueError(
                    f"{name} must be finite and {'> 0' if positive else '>= 0'}, got {value}"
                )
        for name, value in (("nominal_dt", nominal_dt), ("max_gap", max_gap)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value}")
        self.st = K.new_state() if state is None else state
        self.par = np.zeros(K.N_PAR) if par is None else par
        self.nominal_dt = float(nominal_dt)
        self.max_gap = float(max_gap)
        self.par[K.V_BANDWIDTH : K.V_BANDWIDTH + 4] = bandwidth
        self.par[K.V_NOISE : K.V_NOISE + 4] = noise
        self.par[K.P_NOMINAL_DT] = self.nominal_dt
        self.par[K.P_MAX_GAP] = self.max_gap
        self.st[K.S_RES : K.S_RES + 4] = res
        K.est_tune(self.st, self.par)
        self.reset()

    def _view(self, start: int) -> Vec:
        return self.st[start : start + 4]

    # ------------------------------------------------------------------ configuration
    @property
    def measurement_var(self) -> Vec:
        """(4,) R = res²/12 + σ² [rad² | m²]."""
        return self._view(K.S_MVAR)

    @property
    def process_density(self) -> Vec:
        """(4,) q = (2π·f_b)⁴·R·dt₀."""
        return self._view(K.S_QDENS)

    def steady_state_gains(self) -> tuple[Vec, Vec]:
        """(α, β) (N,) each: the Kalman gains for position and rate·dt₀ that the filter
        settles to with samples every nominal_dt (Riccati recursion iterated to
        convergence; remembered per tuning, since every closed-loop run asks)."""
        key = (self.nominal_dt, *self.process_density.tolist(), *self.measurement_var.tolist())
        if key not in _GAINS:
            _GAINS[key] = self._riccati()
        alpha, beta = _GAINS[key]
        return alpha.copy(), beta.copy()

    def _riccati(self) -> tuple[Vec, Vec]:
        dt, q, r = self.nominal_dt, self.process_density.copy(), self.measurement_var.copy()
        p11, p12, p22 = r.copy(), np.zeros(self.n), np.full(self.n, INITIAL_RATE_STD**2)
        k1 = k2 = np.zeros(self.n)
        for _ in range(10_000):
            m11 = p11 + dt * (2.0 * p12 + dt * p22) + q * dt**3 / 3.0
            m12 = p12 + dt * p22 + q * dt**2 / 2.0
            m22 = p22 + q * dt
            n1, n2 = m11 / (m11 + r), m12 / (m11 + r)
            p11, p12, p22 = (1.0 - n1) * m11, (1.0 - n1) * m12, m22 - n2 * m12
            if np.allclose(n1, k1, rtol=1e-14, atol=0) and np.allclose(n2, k2, rtol=1e-14):
                break
            k1, k2 = n1, n2
        return k1, k2 * dt

    @property
    def rate_delay(self) -> Vec:
        """(N,) delay of the rate estimate behind the true rate of a smooth motion [s]:
        dt₀·(α/β - 1/2) (steady-state alpha-beta tracker under constant acceleration)."""
        alpha, beta = self.steady_state_gains()
        return self.nominal_dt * (alpha / beta - 0.5)

    def set_resolution(self, joint: int, resolution: float) -> None:
        """Change one joint's sensor resolution (e.g. from the first message); keeps state."""
        if not (math.isfinite(resolution) and resolution > 0.0):
            raise ValueError(f"resolution must be positive and finite, got {resolution}")
        K.est_set_resolution(self.st, self.par, int(joint), float(resolution))

    @property
    def resolution(self) -> Vec:
        return self._view(K.S_RES).copy()

    @property
    def bandwidth_hz(self) -> Vec:
        return self.par[K.V_BANDWIDTH : K.V_BANDWIDTH + 4].copy()

    def reset(self) -> None:
        """Forget every joint: the next sample of each starts its filter."""
        K.est_reset(self.st)

    # ------------------------------------------------------------------ state views
    @property
    def x(self) -> Vec:
        """(4,) position estimates at each joint's last sample."""
        return self._view(K.S_X)

    @property
    def v(self) -> Vec:
        """(4,) rate estimates."""
        return self._view(K.S_V)

    @property
    def p11(self) -> Vec:
        return self._view(K.S_P11)

    @property
    def p12(self) -> Vec:
        return self._view(K.S_P12)

    @property
    def p22(self) -> Vec:
        return self._view(K.S_P22)

    @property
    def stamp(self) -> Vec:
        """(4,) stamp of each joint's last sample (-inf: none)."""
        return self._view(K.S_STAMP)

    @property
    def samples(self) -> NDArray[np.int64]:
        """(4,) samples since each joint's filter (re)started."""
        return self._view(K.S_SAMPLES).astype(np.int64)

    # ------------------------------------------------------------------ filtering
    def update(self, t: ArrayLike, z: ArrayLike, valid: ArrayLike | None = None) -> None:
        """Add one sample per joint where ``valid`` (default: all).

        Args:
            t: (4,) or scalar sample stamps [s].
            z: (4,) or scalar measured positions [rad | m].
            valid: (4,) bool, which joints have a new sample.
        """
        t = np.broadcast_to(np.asarray(t, dtype=float), (self.n,))
        z = np.broadcast_to(np.asarray(z, dtype=float), (self.n,))
        use = np.ones(self.n, bool) if valid is None else np.asarray(valid, dtype=bool)
        for i in range(self.n):
            if use[i]:
                K.est_update(self.st, self.par, i, float(t[i]), float(z[i]))

    def update_one(self, joint: int, t: float, z: float) -> None:
        """Add one sample of one joint (what a node calls once per message)."""
        K.est_update(self.st, self.par, int(joint), float(t), float(z))

    # ------------------------------------------------------------------ output
    @property
    def ready(self) -> NDArray[np.bool_]:
        """(4,) joints with at least 3 samples since their filter (re)started."""
        return self._view(K.S_SAMPLES) >= 3

    @property
    def rate_std(self) -> Vec:
        """(4,) standard deviation of the rate estimate (filter's own covariance)."""
        return np.sqrt(np.maximum(self.p22, 0.0))

    def predict(self, t: float | None = None) -> tuple[Vec, Vec]:
        """(positions, rates) (4,) each, extrapolated to time t (not past max_gap).

        Without t: the estimates at each joint's last sample. Joints without any
        sample report 0, 0.
        """
        if t is None:
            return self.x.copy(), self.v.copy()
        q, qd = np.empty(4), np.empty(4)
        K.est_predict(self.st, self.par, float(t), q, qd)
        return q, qd


class SampleHistory:
    """The last ``size`` stamped samples of a vector signal, read back at any time.

    Used to time-align a directly measured rate (the base gyro) with the joint rate
    estimates, which lag by :attr:`RateEstimator.rate_delay`: reading the gyro at
    ``t - rate_delay`` puts both on the same instant. Linear interpolation between
    samples, clamped to the oldest and newest one; out-of-order samples are ignored.
    Compiled (controller_kernel ``hist_*``); with ``state`` it is the base-rate
    history of the controller's packed state (size controller_kernel.HISTORY, 3
    values), else a buffer of its own, sized by the first sample.
    """

    def __init__(self, size: int = 64, *, state: NDArray[np.float64] | None = None) -> None:
        if size < 1:
            raise ValueError(f"size must be at least 1, got {size}")
        if state is not None and size != K.HISTORY:
            raise ValueError(f"the packed history holds {K.HISTORY} samples, got size {size}")
        self.size = int(size)
        self._buf = state
        self._off = K.S_HIST_N if state is not None else 0
        self._dim = 3 if state is not None else 0

    def _ensure(self, dim: int) -> NDArray[np.float64]:
        if self._buf is None:
            self._buf = np.zeros(1 + self.size * (1 + dim))
            self._dim = dim
        if dim != self._dim:
            raise ValueError(f"samples must have {self._dim} values, got {dim}")
        return self._buf

    def __len__(self) -> int:
        return 0 if self._buf is None else int(self._buf[self._off])

    def clear(self) -> None:
        if self._buf is not None:
            self._buf[self._off] = 0.0

    @property
    def latest_stamp(self) -> float:
        n = len(self)
        return float(self._buf[self._off + n]) if n else -math.inf  # type: ignore[index]

    def push(self, t: float, value: ArrayLike) -> None:
        v = np.ascontiguousarray(value, dtype=float).reshape(-1)
        K.hist_push(self._ensure(v.size), self._off, self.size, float(t), v)

    def at(self, t: float) -> Vec | None:
        """The signal at time t (interpolated), or None when empty."""
        if not len(self):
            return None
        out = np.empty(self._dim)
        K.hist_at(self._buf, self._off, self.size, float(t), out)
        return out
