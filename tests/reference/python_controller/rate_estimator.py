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
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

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


class RateEstimator:
    """Kalman rate estimator for N joints (default 4: Gyro-X, Gyro-Y, Gyro-Z, Slide-Z).

    Args:
        resolution: (N,) sensor resolution per count [rad | m].
        bandwidth_hz: tracking bandwidth f_b [Hz], scalar or (N,).
        noise_std: (N,) or scalar sensor noise σ besides quantisation [rad | m].
        nominal_dt: the sensors' nominal sample interval dt₀ [s] (fixes q).
        max_gap: longest interval [s] across which a joint's filter is continued.
    """

    def __init__(
        self,
        resolution: ArrayLike = DEFAULT_RESOLUTION,
        bandwidth_hz: ArrayLike = DEFAULT_BANDWIDTH_HZ,
        noise_std: ArrayLike = 0.0,
        nominal_dt: float = DEFAULT_NOMINAL_DT,
        max_gap: float = DEFAULT_MAX_GAP,
    ) -> None:
        res = np.array(resolution, dtype=float, ndmin=1)
        self.n = res.size
        self._bandwidth = np.broadcast_to(np.asarray(bandwidth_hz, dtype=float), (self.n,))
        self._noise = np.broadcast_to(np.asarray(noise_std, dtype=float), (self.n,))
        for name, value, positive in (
            ("resolution", res, True),
            ("bandwidth_hz", self._bandwidth, True),
            ("noise_std", self._noise, False),
        ):
            if not np.all(np.isfinite(value)) or np.any(value <= 0 if positive else value < 0):
                raise ValueError(
                    f"{name} must be finite and {'> 0' if positive else '>= 0'}, got {value}"
                )
        for name, value in (("nominal_dt", nominal_dt), ("max_gap", max_gap)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value}")
        self.nominal_dt = float(nominal_dt)
        self.max_gap = float(max_gap)
        self._resolution = res
        self._tune()
        self.reset()

    # ------------------------------------------------------------------ configuration
    def _tune(self) -> None:
        self.measurement_var: Vec = self._resolution**2 / 12.0 + self._noise**2
        omega = 2.0 * math.pi * self._bandwidth
        self.process_density: Vec = omega**4 * self.measurement_var * self.nominal_dt

    def steady_state_gains(self) -> tuple[Vec, Vec]:
        """(α, β) (N,) each: the Kalman gains for position and rate·dt₀ that the filter
        settles to with samples every nominal_dt (Riccati recursion iterated to
        convergence)."""
        dt, q, r = self.nominal_dt, self.process_density, self.measurement_var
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
        if resolution != self._resolution[joint]:
            self._resolution = self._resolution.copy()
            self._resolution[joint] = resolution
            self._tune()

    @property
    def resolution(self) -> Vec:
        return self._resolution.copy()

    @property
    def bandwidth_hz(self) -> Vec:
        return np.array(self._bandwidth)

    def reset(self) -> None:
        """Forget every joint: the next sample of each starts its filter."""
        n = self.n
        self.x: Vec = np.zeros(n)
        self.v: Vec = np.zeros(n)
        self.p11: Vec = np.zeros(n)
        self.p12: Vec = np.zeros(n)
        self.p22: Vec = np.zeros(n)
        self.stamp: Vec = np.full(n, -math.inf)
        self.samples: NDArray[np.int64] = np.zeros(n, dtype=np.int64)

    # ------------------------------------------------------------------ filtering
    def update(self, t: ArrayLike, z: ArrayLike, valid: ArrayLike | None = None) -> None:
        """Add one sample per joint where ``valid`` (default: all).

        Args:
            t: (N,) or scalar sample stamps [s].
            z: (N,) or scalar measured positions [rad | m].
            valid: (N,) bool, which joints have a new sample.
        """
        t = np.broadcast_to(np.asarray(t, dtype=float), (self.n,))
        z = np.broadcast_to(np.asarray(z, dtype=float), (self.n,))
        use = np.isfinite(t) & np.isfinite(z)
        if valid is not None:
            use &= np.asarray(valid, dtype=bool)
        dt = t - self.stamp
        restart = use & ((self.samples == 0) | (dt > self.max_gap) | (dt < -self.max_gap))
        step = use & ~restart & (dt > 0.0)
        if np.any(step):
            self._step(step, dt, z)
            self.stamp = np.where(step, t, self.stamp)
        if np.any(restart):
            self.x = np.where(restart, z, self.x)
            self.v = np.where(restart, 0.0, self.v)
            self.p11 = np.where(restart, self.measurement_var, self.p11)
            self.p12 = np.where(restart, 0.0, self.p12)
            self.p22 = np.where(restart, INITIAL_RATE_STD**2, self.p22)
            self.stamp = np.where(restart, t, self.stamp)
            self.samples = np.where(restart, 0, self.samples)
        self.samples = self.samples + (step | restart)

    def update_one(self, joint: int, t: float, z: float) -> None:
        """Add one sample of one joint: the same filter as :meth:`update`, in plain
        floats (a node calls it once per message; about 30 times cheaper than the
        vectorised path for a single joint)."""
        t, z, i = float(t), float(z), int(joint)
        if not (math.isfinite(t) and math.isfinite(z)):
            return
        dt = t - float(self.stamp[i])
        if self.samples[i] == 0 or dt > self.max_gap or dt < -self.max_gap:
            self.x[i], self.v[i], self.p11[i] = z, 0.0, self.measurement_var[i]
            self.p12[i], self.p22[i] = 0.0, INITIAL_RATE_STD**2
            self.stamp[i], self.samples[i] = t, 1
            return
        if dt <= 0.0:
            return
        q, r = float(self.process_density[i]), float(self.measurement_var[i])
        p11, p12, p22 = float(self.p11[i]), float(self.p12[i]), float(self.p22[i])
        p11 += dt * (2.0 * p12 + dt * p22) + q * dt**3 / 3.0
        p12 += dt * p22 + q * dt**2 / 2.0
        p22 += q * dt
        x = float(self.x[i]) + float(self.v[i]) * dt
        s = p11 + r
        k1, k2 = p11 / s, p12 / s
        innov = z - x
        self.x[i] = x + k1 * innov
        self.v[i] += k2 * innov
        self.p11[i], self.p12[i], self.p22[i] = (1.0 - k1) * p11, (1.0 - k1) * p12, p22 - k2 * p12
        self.stamp[i] = t
        self.samples[i] += 1

    def _step(self, mask: NDArray[np.bool_], dt: Vec, z: Vec) -> None:
        dt = np.where(mask, dt, 0.0)
        q = self.process_density
        p11 = self.p11 + dt * (2.0 * self.p12 + dt * self.p22) + q * dt**3 / 3.0
        p12 = self.p12 + dt * self.p22 + q * dt**2 / 2.0
        p22 = self.p22 + q * dt
        x = self.x + self.v * dt
        s = p11 + self.measurement_var
        k1, k2 = p11 / s, p12 / s
        innov = z - x
        self.x = np.where(mask, x + k1 * innov, self.x)
        self.v = np.where(mask, self.v + k2 * innov, self.v)
        self.p11 = np.where(mask, (1.0 - k1) * p11, self.p11)
        self.p12 = np.where(mask, (1.0 - k1) * p12, self.p12)
        self.p22 = np.where(mask, p22 - k2 * p12, self.p22)

    # ------------------------------------------------------------------ output
    @property
    def ready(self) -> NDArray[np.bool_]:
        """(N,) joints with at least 3 samples since their filter (re)started."""
        return self.samples >= 3

    @property
    def rate_std(self) -> Vec:
        """(N,) standard deviation of the rate estimate (filter's own covariance)."""
        return np.sqrt(np.maximum(self.p22, 0.0))

    def predict(self, t: float | None = None) -> tuple[Vec, Vec]:
        """(positions, rates) (N,) each, extrapolated to time t (not past max_gap).

        Without t: the estimates at each joint's last sample. Joints without any
        sample report 0, 0.
        """
        if t is None:
            return self.x.copy(), self.v.copy()
        dt = np.clip(float(t) - self.stamp, 0.0, self.max_gap)
        dt = np.where(np.isfinite(dt), dt, 0.0)
        return self.x + self.v * dt, self.v.copy()


class SampleHistory:
    """The last ``size`` stamped samples of a vector signal, read back at any time.

    Used to time-align a directly measured rate (the base gyro) with the joint rate
    estimates, which lag by :attr:`RateEstimator.rate_delay`: reading the gyro at
    ``t - rate_delay`` puts both on the same instant. Linear interpolation between
    samples, clamped to the oldest and newest one; out-of-order samples are ignored.
    """

    def __init__(self, size: int = 64) -> None:
        if size < 1:
            raise ValueError(f"size must be at least 1, got {size}")
        self.size = int(size)
        self._t: list[float] = []
        self._v: list[Vec] = []

    def __len__(self) -> int:
        return len(self._t)

    def clear(self) -> None:
        self._t.clear()
        self._v.clear()

    @property
    def latest_stamp(self) -> float:
        return self._t[-1] if self._t else -math.inf

    def push(self, t: float, value: ArrayLike) -> None:
        t = float(t)
        if not math.isfinite(t) or (self._t and t <= self._t[-1]):
            return
        self._t.append(t)
        self._v.append(np.array(value, dtype=float))
        if len(self._t) > self.size:
            del self._t[0], self._v[0]

    def at(self, t: float) -> Vec | None:
        """The signal at time t (interpolated), or None when empty."""
        if not self._t:
            return None
        ts = self._t
        if t <= ts[0]:
            return self._v[0].copy()
        if t >= ts[-1]:
            return self._v[-1].copy()
        k = int(np.searchsorted(ts, t))  # ts[k-1] < t <= ts[k]
        w = (t - ts[k - 1]) / (ts[k] - ts[k - 1])
        return (1.0 - w) * self._v[k - 1] + w * self._v[k]
