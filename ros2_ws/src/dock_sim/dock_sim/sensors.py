"""Sensor models of the docking mechanism: gyro-joint encoders and the Slide-Z scale.

Paper Section 2 (Fig. 3): every gyro-structure assembly carries an *encoder* on its
joint (Gyro-X, Gyro-Y, Gyro-Z) and the sliding-structure assembly a *linear
displacement sensor* on the slide (Slide-Z); they "measure the motion parameters
of the gyro mechanism and the sliding mechanism for the closed-loop control".
The paper gives no sensor data sheet, so the defaults below are typical parts of
that class, chosen so that the quantisation is far below every amplitude of
Table 1:

* Encoder: 17-bit single-turn absolute encoder, 2**17 = 131072 counts per
  revolution (resolution 2π/131072 ≈ 47.9 µrad ≈ 0.0027°), the common resolution
  of servo-grade absolute encoders. The smallest control amplitude of Table 1,
  Gyro-Y's 20°, spans about 7300 counts.
* Linear displacement sensor: incremental linear scale with 1 µm per count (the
  usual resolution of magnetic and optical scales on precision slides). The
  Slide-Z control amplitude of 17 mm spans 17000 counts.
* Noise: off by default (the paper treats measurements as ideal). When enabled it
  is zero-mean Gaussian, added to the true value *before* quantisation (it models
  the analogue front end), so the reported value is always an integer number of
  counts and ``counts * resolution == value`` holds exactly.

Quantisation rounds to the nearest count, so without noise the error is at most
half a count. Everything is vectorised: any array of angles or displacements is
converted in one call (sim_node converts the three encoders at once). No rclpy.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

NoiseUnit = Literal["rad", "m", "counts"]

ENCODER_BITS_DEFAULT: int = 17
"""Single-turn resolution of the default absolute encoder [bit]."""

COUNTS_PER_REVOLUTION_DEFAULT: int = 2**ENCODER_BITS_DEFAULT
"""131072 counts per revolution (17-bit absolute encoder)."""

DISPLACEMENT_RESOLUTION_DEFAULT: float = 1e-6
"""1 µm per count (linear scale) [m]."""

SeedLike = int | np.random.Generator | np.random.SeedSequence | None


def make_rng(seed: SeedLike) -> np.random.Generator:
    """A numpy Generator from a seed, a SeedSequence or an existing Generator."""
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)


def _check_std(noise_std: float, name: str) -> float:
    value = float(noise_std)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be finite and non-negative, got {noise_std}")
    return value


class _QuantisingSensor:
    """Shared core: value → (noise) → nearest count → value of that count."""

    def __init__(
        self,
        resolution: float,
        noise_std: float,
        noise_unit: str,
        value_unit: str,
        seed: SeedLike,
    ) -> None:
        if not (math.isfinite(resolution) and resolution > 0.0):
            raise ValueError(f"resolution must be positive and finite, got {resolution}")
        if noise_unit not in (value_unit, "counts"):
            raise ValueError(f"noise_unit must be {value_unit!r} or 'counts', got {noise_unit!r}")
        std = _check_std(noise_std, "noise_std")
        self._resolution = float(resolution)
        self._inv_resolution = 1.0 / self._resolution
        self._noise_std = std * self._resolution if noise_unit == "counts" else std
        self._rng = make_rng(seed)

    @property
    def resolution(self) -> float:
        """Value of one count [rad or m]."""
        return self._resolution

    @property
    def noise_std(self) -> float:
        """Standard deviation of the additive noise in the measured unit [rad or m]."""
        return self._noise_std

    @property
    def noise_std_counts(self) -> float:
        """Standard deviation of the additive noise in counts."""
        return self._noise_std / self._resolution

    @property
    def rng(self) -> np.random.Generator:
        """The noise stream (shared with the compiled tick, dock_sim.device_kernel)."""
        return self._rng

    def reseed(self, seed: SeedLike) -> None:
        """Restart the noise stream (same seed → same noise sequence)."""
        self._rng = make_rng(seed)

    def _noisy(self, value: ArrayLike) -> NDArray[np.float64]:
        v = np.asarray(value, dtype=float)
        if not np.isfinite(v).all():
            raise ValueError("sensor input must be finite")
        if self._noise_std > 0.0:
            v = v + self._rng.normal(0.0, self._noise_std, size=v.shape)
        return v

    def _quantise(self, value: NDArray[np.float64]) -> NDArray[np.int64]:
        return np.rint(value * self._inv_resolution).astype(np.int64)

    def value_of(self, counts: ArrayLike) -> NDArray[np.float64]:
        """Measured value [rad or m] of raw counts."""
        return np.asarray(counts, dtype=np.int64) * self._resolution


class Encoder(_QuantisingSensor):
    """Rotary encoder of a gyro joint (Section 2), vectorised over any array of joints.

    Args:
        counts_per_revolution: resolution, counts per full turn (default 2**17).
        noise_std: standard deviation of Gaussian noise added before quantisation,
            in ``noise_unit`` (0 = ideal sensor).
        noise_unit: "rad" (default) or "counts".
        wrap: True (default) models a single-turn absolute encoder: counts lie in
            [-N/2, N/2), i.e. the angle in [-π, π), and a joint turned by more than
            half a revolution reads the wrapped angle. False: multi-turn, counts
            unbounded (angle = counts · 2π/N for any angle).
        seed: seed or Generator of the noise stream (reproducible when given).

    Counts are zero at the torsion spring's rest angle (the model's x4 = x5 = x6 = 0)
    and follow the joint's positive sense of rotation.
    """

    def __init__(
        self,
        counts_per_revolution: int = COUNTS_PER_REVOLUTION_DEFAULT,
        noise_std: float = 0.0,
        *,
        noise_unit: Literal["rad", "counts"] = "rad",
        wrap: bool = True,
        seed: SeedLike = None,
    ) -> None:
        n = int(counts_per_revolution)
        if n != counts_per_revolution or n < 2:
            raise ValueError(
                f"counts_per_revolution must be an integer >= 2, got {counts_per_revolution}"
            )
        super().__init__(2.0 * math.pi / n, noise_std, noise_unit, "rad", seed)
        self._cpr = n
        self._wrap = bool(wrap)

    @property
    def counts_per_revolution(self) -> int:
        return self._cpr

    @property
    def wrap(self) -> bool:
        return self._wrap

    def counts(self, angle: ArrayLike) -> NDArray[np.int64]:
        """Raw counts of joint angles [rad] (any shape), noise included when enabled."""
        c = self._quantise(self._noisy(angle))
        if self._wrap:
            half = self._cpr // 2
            c = (c + half) % self._cpr - half
        return c

    def measure(self, angle: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """(counts, measured angle [rad]) of joint angles [rad]; angle = counts · 2π/N."""
        c = self.counts(angle)
        return c, self.value_of(c)


class LinearDisplacementSensor(_QuantisingSensor):
    """Slide-Z linear displacement sensor (Section 2): a scale read in counts.

    Args:
        resolution: metres per count (default 1 µm).
        noise_std: standard deviation of Gaussian noise added before quantisation,
            in ``noise_unit`` (0 = ideal sensor).
        noise_unit: "m" (default) or "counts".
        seed: seed or Generator of the noise stream.

    Counts are zero at the linear spring's rest length (x10 = 0), positive along
    the slide's +Z axis; the range is not limited.
    """

    def __init__(
        self,
        resolution: float = DISPLACEMENT_RESOLUTION_DEFAULT,
        noise_std: float = 0.0,
        *,
        noise_unit: Literal["m", "counts"] = "m",
        seed: SeedLike = None,
    ) -> None:
        super().__init__(resolution, noise_std, noise_unit, "m", seed)

    def counts(self, displacement: ArrayLike) -> NDArray[np.int64]:
        """Raw counts of slide displacements [m] (any shape), noise included when enabled."""
        return self._quantise(self._noisy(displacement))

    def measure(self, displacement: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """(counts, measured displacement [m]); displacement = counts · resolution."""
        c = self.counts(displacement)
        return c, self.value_of(c)
