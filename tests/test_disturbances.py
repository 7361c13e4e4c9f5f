"""Disturbances: the random wind's statistics, reproducibility, exact kinds, validation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmpc.disturbances import (
    DISTURBANCE_CHANNELS,
    DISTURBANCE_KINDS,
    THESIS_WIND_MEAN,
    THESIS_WIND_STD,
    Constant,
    Gust,
    RandomWind,
    Step,
    Sum,
    make_disturbance,
)
from quadmpc.dynamics import DISTURBANCE_NAMES
from quadmpc.errors import NonFiniteError, ParameterError, ShapeError

TAU = np.array([1.0, 0.5, 2.0, 1.0, 1.5, 0.8])


def _rng(seed=0):
    return np.random.default_rng(seed)


def test_channels_match_the_plant_disturbance():
    assert DISTURBANCE_CHANNELS == ("ax", "ay", "az", "alpha_x", "alpha_y", "alpha_z")
    assert DISTURBANCE_CHANNELS == DISTURBANCE_NAMES


def test_default_wind_is_sized_against_the_thesis_vehicle_authority():
    # mean + 3·std below 30 % of each channel's authority (module docstring table)
    authority = np.array(
        [9.8 * math.tan(math.radians(10))] * 2
        + [4 * 28 / 8 - 9.8]
        + [28 * 0.2 / 10] * 2
        + [2 * 11 / 15]
    )
    wind = RandomWind()
    np.testing.assert_array_equal(wind.mean, THESIS_WIND_MEAN)
    np.testing.assert_array_equal(wind.std, THESIS_WIND_STD)
    np.testing.assert_array_equal(wind.correlation_time, 1.0)
    ratio = (np.abs(wind.mean) + 3 * wind.std) / authority
    assert np.all(ratio < 0.3) and np.all(np.abs(wind.mean) / authority >= 0.04)


def test_seeded_reproducibility():
    t = np.arange(0.0, 20.0, 0.01)
    wind = RandomWind()
    a = wind.sample(t, _rng(7))
    np.testing.assert_array_equal(a, wind.sample(t, _rng(7)))
    b = wind.sample(t, _rng(8))
    assert a.shape == b.shape == (t.size, 6)
    assert np.min(np.abs(a - b).max(axis=0)) > 1e-3  # every channel differs


@pytest.mark.parametrize("grid", ["uniform", "jittered"])
def test_gauss_markov_mean_std_and_lag1_autocorrelation(grid):
    # 100 000 samples at dt ≈ 0.1 s. With ρ = exp(−dt/τ), the effective sample size of the mean
    # is n·(1−ρ)/(1+ρ) (≈ 5000 for τ = 1 s); the standard error of the sample variance is
    # σ²·sqrt(2(1+ρ²)/(n(1−ρ²))) and that of the lag-1 autocorrelation sqrt((1−ρ²)/n).
    # Tolerances are 4.5 standard errors (two-sided p ≈ 7e-6 per check, fixed seed).
    n, dt = 100_000, 0.1
    if grid == "uniform":
        t = dt * np.arange(n)
    else:
        t = np.concatenate([[0.0], np.cumsum(_rng(99).uniform(0.05, 0.15, n - 1))])
    wind = RandomWind(correlation_time=TAU)
    d = wind.sample(t, _rng(2024))
    x = d - wind.mean
    sigma = wind.std
    rho = np.exp(-dt / TAU)
    n_eff = n * (1 - rho) / (1 + rho)
    np.testing.assert_array_less(np.abs(d.mean(axis=0) - wind.mean), 4.5 * sigma / np.sqrt(n_eff))
    se_var = np.sqrt(2 * (1 + rho**2) / (n * (1 - rho**2)))
    np.testing.assert_array_less(np.abs(x.var(axis=0) / sigma**2 - 1), 4.5 * se_var)
    if grid == "uniform":
        lag1 = np.sum(x[1:] * x[:-1], axis=0) / np.sum(x * x, axis=0)
        np.testing.assert_array_less(np.abs(lag1 - rho), 4.5 * np.sqrt((1 - rho**2) / n))
    else:  # the normalized innovations of the exact discretization are white N(0, 1)
        a = np.exp(-np.diff(t)[:, None] / TAU)
        z = (x[1:] - a * x[:-1]) / (sigma * np.sqrt(1 - a**2))
        np.testing.assert_array_less(np.abs(z.mean(axis=0)), 4.5 / np.sqrt(n))
        np.testing.assert_array_less(np.abs(z.std(axis=0) - 1), 4.5 / np.sqrt(2 * n))
        lag1 = np.sum(z[1:] * z[:-1], axis=0) / np.sum(z * z, axis=0)
        np.testing.assert_array_less(np.abs(lag1), 4.5 / np.sqrt(n))


def test_process_starts_from_its_stationary_distribution():
    # 4000 independent first samples: their spread is σ (standard error of the std σ/√8000).
    wind = RandomWind(mean=0.0)
    rng = _rng(5)
    first = np.array([wind.sample([0.0, 0.01], rng)[0] for _ in range(4000)])
    np.testing.assert_array_less(np.abs(first.std(axis=0) / wind.std - 1), 4.5 / np.sqrt(8000))


def test_zero_std_channel_is_its_mean_and_scale_multiplies():
    wind = RandomWind(mean=THESIS_WIND_MEAN, std=[0.1, 0, 0, 0, 0, 0.2], scale=0.5)
    np.testing.assert_allclose(wind.mean, 0.5 * np.array(THESIS_WIND_MEAN))
    np.testing.assert_allclose(wind.std, [0.05, 0, 0, 0, 0, 0.1])
    d = wind.sample(np.linspace(0, 10, 101), _rng())
    np.testing.assert_array_equal(d[:, 1:5], np.tile(wind.mean[1:5], (101, 1)))
    assert np.std(d[:, 0]) > 0


def test_repeated_times_hold_the_value():
    d = RandomWind().sample([0.0, 1.0, 1.0, 2.0], _rng(3))
    np.testing.assert_array_equal(d[1], d[2])


def test_constant_step_and_gust_are_exact():
    t = np.array([0.0, 1.0, 1.999, 2.0, 3.0, 4.0, 5.0])
    value = np.arange(1.0, 7.0)
    np.testing.assert_array_equal(Constant(value=value).sample(t, _rng()), np.tile(value, (7, 1)))
    on = Step(value=value, t0=2.0, t1=4.0).sample(t, _rng())
    np.testing.assert_array_equal(on, np.outer([0, 0, 0, 1, 1, 0, 0], value))
    forever = Step(value=-1.5, t0=1.0).sample(t, _rng())
    np.testing.assert_array_equal(forever, np.outer([0, 1, 1, 1, 1, 1, 1], np.full(6, -1.5)))
    gust = Gust(value=value, t0=1.0, duration=2.0).sample(
        np.array([0.0, 1.0, 1.5, 2.0, 3.0, 4.0]), _rng()
    )
    np.testing.assert_allclose(gust, np.outer([0, 0, 0.5, 1, 0, 0], value), atol=1e-15)


def test_sum_adds_its_components_in_order():
    t = np.arange(0.0, 10.0, 0.05)
    wind, const = RandomWind(), Constant(value=0.25)
    total = Sum(components=[wind, const, {"kind": "step", "value": 1.0, "t0": 5.0}])
    expected = wind.sample(t, _rng(11)) + 0.25 + np.outer(t >= 5.0, np.ones(6))
    np.testing.assert_allclose(total.sample(t, _rng(11)), expected, rtol=0, atol=1e-15)
    assert "random-wind" in total.describe() and "step" in total.describe()


@pytest.mark.parametrize("kind", list(DISTURBANCE_KINDS))
def test_every_kind_gives_shape_n_by_6_and_a_one_line_description(kind):
    params = {"components": [{"kind": "constant"}]} if kind == "sum" else {}
    dist = make_disturbance(kind, **params)
    d = dist.sample(np.linspace(0.0, 10.0, 17), _rng())
    assert d.shape == (17, 6) and np.all(np.isfinite(d))
    assert dist.sample(np.zeros(0), _rng()).shape == (0, 6)
    text = dist.describe()
    assert text.startswith(kind + ":") and "\n" not in text


@pytest.mark.parametrize(
    ("kind", "params", "error", "name"),
    [
        ("random-wind", {"std": -0.1}, ParameterError, "std"),
        ("random-wind", {"correlation_time": 0.0}, ParameterError, "correlation_time"),
        (
            "random-wind",
            {"correlation_time": [1, 1, 1, 1, 1, -1]},
            ParameterError,
            "correlation_time",
        ),
        ("random-wind", {"scale": -1.0}, ParameterError, "scale"),
        ("random-wind", {"mean": [0.1, 0.2, 0.3]}, ShapeError, r"mean: .*shape \(6,\)"),
        ("random-wind", {"mean": [0.0, math.nan, 0, 0, 0, 0]}, NonFiniteError, "mean"),
        ("random-wind", {"std": math.inf}, NonFiniteError, "std"),
        ("constant", {"value": np.zeros((6, 1))}, ShapeError, "value"),
        ("step", {"t0": 3.0, "t1": 2.0}, ParameterError, "t1"),
        ("step", {"t0": math.nan}, NonFiniteError, "t0"),
        ("sinusoidal-gust", {"duration": -1.0}, ParameterError, "duration"),
        ("sum", {}, ParameterError, "components"),
        ("sum", {"components": []}, ParameterError, "components"),
        ("sum", {"components": [{"value": 1.0}]}, ParameterError, r"components\[0\]"),
        (
            "sum",
            {"components": [{"kind": "constant", "valu": 1.0}]},
            ParameterError,
            r"components\[0\]: constant: unknown parameter.*valu",
        ),
        ("dryden", {}, ParameterError, "unknown disturbance kind 'dryden'"),
        ("random-wind", {"sigma": 0.1}, ParameterError, "unknown parameter.*sigma.*allowed.*std"),
    ],
)
def test_bad_parameters_raise_naming_the_parameter(kind, params, error, name):
    with pytest.raises(error, match=name):
        make_disturbance(kind, **params)


@settings(max_examples=30, deadline=None)
@given(
    length=st.integers(1, 12).filter(lambda k: k != 6),
    field=st.sampled_from(["mean", "std", "correlation_time", "scale"]),
)
def test_wrong_channel_count_is_rejected(length, field):
    with pytest.raises(ShapeError, match=field):
        RandomWind(**{field: np.ones(length)})


def test_sample_rejects_bad_times_and_generators():
    wind = RandomWind()
    with pytest.raises(ParameterError, match="non-decreasing"):
        wind.sample([0.0, 1.0, 0.5], _rng())
    with pytest.raises(ShapeError, match="t"):
        wind.sample(np.zeros((3, 2)), _rng())
    with pytest.raises(NonFiniteError, match="t"):
        wind.sample([0.0, math.nan], _rng())
    with pytest.raises(ParameterError, match="rng"):
        wind.sample([0.0, 1.0], 42)
