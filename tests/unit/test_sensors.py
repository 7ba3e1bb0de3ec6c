"""Unit tests of dock_sim.sensors (no ROS graph): quantisation, wrap, noise."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from dock_sim.sensors import (
    COUNTS_PER_REVOLUTION_DEFAULT,
    DISPLACEMENT_RESOLUTION_DEFAULT,
    Encoder,
    LinearDisplacementSensor,
)


def test_defaults_are_17_bit_and_1_micrometre() -> None:
    enc = Encoder()
    assert enc.counts_per_revolution == 131072 == COUNTS_PER_REVOLUTION_DEFAULT
    assert enc.resolution == pytest.approx(2 * math.pi / 131072, rel=1e-15)
    assert LinearDisplacementSensor().resolution == DISPLACEMENT_RESOLUTION_DEFAULT == 1e-6


@pytest.mark.parametrize("cpr", [4, 1000, 4096, 131072, 2**24])
def test_encoder_quantisation_error_at_most_half_a_count(cpr: int) -> None:
    enc = Encoder(cpr, wrap=False)
    rng = np.random.default_rng(1)
    angles = np.concatenate([rng.uniform(-3.0, 3.0, 20_000), [0.0, -0.0, 1e-12, -1e-12]])
    counts, measured = enc.measure(angles)
    assert counts.dtype == np.int64
    res = 2 * math.pi / cpr
    # measured is an exact multiple of the resolution, within half a count of the input
    np.testing.assert_array_equal(measured, counts * res)
    assert np.max(np.abs(measured - angles)) <= 0.5 * res * (1 + 1e-12)


def test_encoder_known_values_and_sign() -> None:
    enc = Encoder(360, wrap=False)  # one count per degree
    deg = math.pi / 180
    angles = np.array([0.0, 1.0, 1.49, 1.51, -1.49, -1.51, -10.0, 45.2]) * deg
    np.testing.assert_array_equal(enc.counts(angles), [0, 1, 1, 2, -1, -2, -10, 45])


def test_encoder_accepts_scalars_and_any_shape() -> None:
    enc = Encoder()
    assert enc.counts(0.0).shape == ()
    assert enc.counts(np.zeros((2, 3))).shape == (2, 3)


def test_single_turn_encoder_wraps_to_minus_pi_pi() -> None:
    n = 1024
    enc = Encoder(n, wrap=True)
    res = 2 * math.pi / n
    angles = np.array(
        [
            math.pi - 0.4 * res,
            math.pi,
            3 * math.pi / 2,
            2 * math.pi,
            -math.pi,
            -3 * math.pi / 2,
            5 * math.pi + 0.1,
        ]
    )
    counts, measured = enc.measure(angles)
    assert np.all(counts >= -n // 2) and np.all(counts < n // 2)
    # π is reported as -π (range [-π, π)), 3π/2 as -π/2, 2π as 0
    np.testing.assert_array_equal(counts[:6], [-n // 2, -n // 2, -n // 4, 0, -n // 2, n // 4])
    # every reading is the input modulo one turn, within half a count
    diff = np.angle(np.exp(1j * (measured - angles)))
    assert np.max(np.abs(diff)) <= 0.5 * res * (1 + 1e-9)
    # the multi-turn encoder does not wrap
    assert Encoder(n, wrap=False).counts(2 * math.pi) == n


def test_linear_sensor_quantisation_and_sign() -> None:
    sensor = LinearDisplacementSensor(1e-6)
    x = np.array([0.0, 0.4e-6, 0.6e-6, -0.6e-6, 0.017, -0.025, 1.0])
    counts, measured = sensor.measure(x)
    np.testing.assert_array_equal(counts, [0, 0, 1, -1, 17000, -25000, 1_000_000])
    assert np.max(np.abs(measured - x)) <= 0.5e-6 * (1 + 1e-9)
    np.testing.assert_array_equal(measured, counts * 1e-6)


def test_seeded_noise_is_reproducible_and_seed_dependent() -> None:
    angles = np.linspace(-1.0, 1.0, 500)
    a = Encoder(noise_std=1e-3, seed=42).counts(angles)
    b = Encoder(noise_std=1e-3, seed=42).counts(angles)
    c = Encoder(noise_std=1e-3, seed=43).counts(angles)
    np.testing.assert_array_equal(a, b)
    assert np.any(a != c)
    lin = LinearDisplacementSensor(noise_std=5e-6, seed=7)
    first = lin.counts(np.zeros(100))
    lin.reseed(7)
    np.testing.assert_array_equal(lin.counts(np.zeros(100)), first)


def test_no_noise_is_deterministic_without_seed() -> None:
    angles = np.linspace(-1.0, 1.0, 100)
    np.testing.assert_array_equal(Encoder().counts(angles), Encoder().counts(angles))


def test_encoder_noise_statistics_in_rad() -> None:
    std = 20 * 2 * math.pi / 131072  # 20 counts: quantisation adds only res²/12
    enc = Encoder(noise_std=std, seed=3, wrap=False)
    true = 0.3
    _, measured = enc.measure(np.full(200_000, true))
    err = measured - true
    expected_var = std**2 + enc.resolution**2 / 12
    assert abs(err.mean()) < 5 * math.sqrt(expected_var / err.size)
    assert err.std() == pytest.approx(math.sqrt(expected_var), rel=0.01)


def test_linear_noise_statistics_in_counts() -> None:
    sensor = LinearDisplacementSensor(2e-6, 3.0, noise_unit="counts", seed=11)
    assert sensor.noise_std == pytest.approx(6e-6)
    assert sensor.noise_std_counts == pytest.approx(3.0)
    counts = sensor.counts(np.full(200_000, 0.01))
    dev = counts - 5000
    assert abs(dev.mean()) < 5 * 3.0 / math.sqrt(dev.size)
    assert dev.std() == pytest.approx(math.sqrt(9.0 + 1 / 12), rel=0.01)


def test_encoder_noise_in_counts_matches_rad() -> None:
    a = Encoder(4096, 2.0, noise_unit="counts", seed=5)
    b = Encoder(4096, 2.0 * 2 * math.pi / 4096, seed=5)
    assert a.noise_std == pytest.approx(b.noise_std, rel=1e-15)
    x = np.linspace(-0.5, 0.5, 1000)
    np.testing.assert_array_equal(a.counts(x), b.counts(x))


@pytest.mark.parametrize(
    "make",
    [
        lambda: Encoder(1),
        lambda: Encoder(1000.5),
        lambda: Encoder(noise_std=-1.0),
        lambda: Encoder(noise_std=float("nan")),
        lambda: Encoder(noise_unit="m"),
        lambda: LinearDisplacementSensor(0.0),
        lambda: LinearDisplacementSensor(-1e-6),
        lambda: LinearDisplacementSensor(float("inf")),
        lambda: LinearDisplacementSensor(noise_unit="rad"),
    ],
)
def test_invalid_configuration_is_refused(make: Any) -> None:
    with pytest.raises(ValueError):
        make()


def test_non_finite_input_is_refused() -> None:
    with pytest.raises(ValueError):
        Encoder().counts([0.0, float("nan")])
    with pytest.raises(ValueError):
        LinearDisplacementSensor().counts(float("inf"))
