"""Disturbances: the random wind's statistics, reproducibility, exact kinds, validation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.signal import welch

import quadmpc
from quadmpc.errors import NonFiniteError, ParameterError, ShapeError
from quadmpc.model.dynamics import DISTURBANCE_NAMES
from quadmpc.simulation.disturbances import (
    DISTURBANCE_CHANNELS,
    DISTURBANCE_KINDS,
    THESIS_WIND_MEAN,
    THESIS_WIND_STD,
    Constant,
    Dryden,
    Gust,
    RandomWind,
    Step,
    Sum,
    make_disturbance,
)
from quadmpc.simulation.simulator import Termination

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
        ("von-karman", {}, ParameterError, "unknown disturbance kind 'von-karman'"),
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


# --- Dryden turbulence (MIL-F-8785C) -------------------------------------------------------
#
# The references below are written from the specification, independently of the module:
# one-sided spectra per rad/s, ∫₀^∞ Φ dω = σ², and the matching autocorrelations.

FT = 0.3048


def _dryden_phi(omega, sigma, length, airspeed, longitudinal):
    """MIL-F-8785C Dryden spectrum, one-sided per rad/s (Φ(Ω)/V at Ω = ω/V)."""
    x2 = (length * omega / airspeed) ** 2
    if longitudinal:
        return sigma**2 * 2 * length / (np.pi * airspeed) / (1 + x2)
    return sigma**2 * length / (np.pi * airspeed) * (1 + 3 * x2) / (1 + x2) ** 2


def _dryden_rho(lag, length, airspeed, longitudinal):
    """Autocorrelation coefficient at time lag(s) ``lag`` (s)."""
    a = airspeed * np.abs(lag) / length
    return np.exp(-a) if longitudinal else np.exp(-a) * (1 - a / 2)


def _rho_sq_sum(spacing, length, airspeed, longitudinal):
    """Σ_k ρ(k·spacing)² over all integers k: n / Σρ² is the effective sample size of a
    sample variance (and of a lag product mean, as an upper bound on its variance)."""
    reach = int(60 * length / (airspeed * spacing)) + 1  # ρ² < e^-100 beyond
    k = np.arange(-reach, reach + 1)
    return np.sum(_dryden_rho(k * spacing, length, airspeed, longitudinal) ** 2)


# A field crossed at V = 10 m/s at 5 m: L_u = L_v = 36.5 m, L_w = 5 m (correlation times 3.7 s
# and 0.5 s); unit drag and no mean wind make the accelerations the gust velocities themselves.
TURBULENCE = {"altitude": 5.0, "mean_wind_speed": 0.0, "vehicle_speed": 10.0, "drag_per_mass": 1.0}
LONGITUDINAL = (True, False, False)


@pytest.fixture(scope="module")
def long_gusts():
    """2^19 samples at 10 Hz (14.6 h) of the gust velocities u_g, v_g, w_g."""
    dist = make_disturbance("dryden", **TURBULENCE)
    t = 0.1 * np.arange(2**19)
    return dist, dist.sample(t, _rng(31))[:, :3]


def test_dryden_low_altitude_scale_lengths_and_intensities():
    # MIL-F-8785C in feet: at h = 1000 ft, 0.177 + 0.000823·h = 1, so L_u = L_v = L_w = h and
    # σ_u = σ_v = σ_w; at the default h = 20 ft the formulas are evaluated here in feet.
    top = Dryden(altitude=1000 * FT, wind_speed_20ft=10.0)
    np.testing.assert_allclose(top.scale_lengths, [1000 * FT] * 3, rtol=1e-12)
    np.testing.assert_allclose(top.intensities, [1.0] * 3, rtol=1e-12)
    default = Dryden()
    shape = 0.177 + 0.000823 * 20.0
    np.testing.assert_allclose(
        default.scale_lengths, FT * np.array([20 / shape**1.2, 20 / shape**1.2, 20.0]), rtol=1e-12
    )
    np.testing.assert_allclose(default.intensities, [0.5 / shape**0.4] * 2 + [0.5], rtol=1e-12)
    assert default.altitude == pytest.approx(6.096)
    assert default.mean_wind_speed == default.wind_speed_20ft == default.airspeed == 5.0
    assert Dryden(mean_wind_speed=3.0, vehicle_speed=4.0).airspeed == 7.0


def test_dryden_psd_is_the_one_sided_convention():
    dist = Dryden(**TURBULENCE)
    f = np.array([0.0, 0.01, 0.1, 1.0, 10.0])
    for i, (sigma, length, lon) in enumerate(
        zip(dist.intensities, dist.scale_lengths, LONGITUDINAL, strict=True)
    ):
        phi = _dryden_phi(2 * np.pi * f, sigma, length, 10.0, lon)
        np.testing.assert_allclose(dist.psd(f)[:, i], 2 * np.pi * phi, rtol=1e-12)
        total = quad(lambda ff, i=i: dist.psd([ff])[0, i], 0, np.inf, limit=400)[0]
        assert total == pytest.approx(sigma**2, rel=1e-6)  # ∫₀^∞ P(f) df = σ²


def test_dryden_seeded_reproducibility():
    t = np.arange(0.0, 20.0, 0.01)
    dist = Dryden(torque_per_gust=0.01)
    a = dist.sample(t, _rng(7))
    np.testing.assert_array_equal(a, dist.sample(t, _rng(7)))
    b = dist.sample(t, _rng(8))
    assert a.shape == (t.size, 6) and np.min(np.abs(a - b).max(axis=0)) > 1e-4


def test_dryden_stationary_standard_deviations(long_gusts):
    # Known zero mean: s² = mean(g²) has variance 2σ⁴·Σ_k ρ_k²/n (Gaussian process); s/σ then
    # has standard error half of that relative one. 4.5 standard errors per component.
    dist, g = long_gusts
    n = g.shape[0]
    for i, (sigma, length, lon) in enumerate(
        zip(dist.intensities, dist.scale_lengths, LONGITUDINAL, strict=True)
    ):
        se = 0.5 * np.sqrt(2 * _rho_sq_sum(0.1, length, 10.0, lon) / n)
        assert abs(np.sqrt(np.mean(g[:, i] ** 2)) / sigma - 1) < 4.5 * se, (i, se)


def test_dryden_sample_psd_matches_the_spectrum(long_gusts):
    # Welch, Hann windows of 1024 samples with 50 % overlap: K = 1023 segments, relative
    # variance ≈ 1.056/K per bin (Welch 1967); power in neighbouring Hann bins correlates by
    # 4/9 and 1/36, so the mean over m bins has relative variance ≈ 1.056·1.94/(K·m). The
    # expected spectrum of the sampled record is the continuous one folded at fs/2 (sum of
    # the aliases); the window's leakage bias on this smooth spectrum, computed from the
    # autocorrelation, is at most 0.6 % at these bands, hence the extra 1 %.
    dist, g = long_gusts
    fs = 10.0
    f, p = welch(g, fs=fs, nperseg=1024, axis=0)
    images = f[:, None] + fs * np.arange(-300, 301)[None, :]
    for i, (sigma, length, lon) in enumerate(
        zip(dist.intensities, dist.scale_lengths, LONGITUDINAL, strict=True)
    ):
        expected = 2 * np.pi * _dryden_phi(2 * np.pi * images, sigma, length, 10.0, lon).sum(1)
        for f0 in (0.1, 0.3, 1.0, 3.0):
            band = (f >= 0.9 * f0) & (f <= 1.1 * f0)
            m = int(band.sum())
            tol = 4.5 * np.sqrt(1.056 * 1.94 / (1023 * m)) + 0.01
            ratio = p[band, i].sum() / expected[band].sum()
            assert abs(ratio - 1) < tol, (i, f0, ratio, tol)


def test_dryden_longitudinal_autocorrelation_is_exponential(long_gusts):
    # u_g sampled every dt is AR(1) with ρ = exp(−V·dt/L_u); the lag-k sample autocorrelation
    # has Bartlett variance [(1 + ρ²)(1 − ρ^2k)/(1 − ρ²) − 2k·ρ^2k]/n.
    dist, g = long_gusts
    u, n = g[:, 0], g.shape[0]
    rho = np.exp(-10.0 * 0.1 / dist.scale_lengths[0])
    for k in (1, 10, 40, 100):
        r_k = np.sum(u[k:] * u[:-k]) / np.sum(u * u)
        var = ((1 + rho**2) * (1 - rho ** (2 * k)) / (1 - rho**2) - 2 * k * rho ** (2 * k)) / n
        assert abs(r_k - rho**k) < 4.5 * np.sqrt(var), (k, r_k, rho**k)


def test_dryden_non_uniform_grid_has_the_right_covariances():
    # Steps alternate 0.05 s / 0.15 s. For each step length δ, the mean of g(t_k)·g(t_k + δ)
    # over its pairs estimates R(δ) = σ²ρ(δ); its variance is at most 2σ⁴·Σ_j ρ(0.2 j)²/n_pairs
    # (pairs start every 0.2 s). The variances use the effective size at the mean step 0.1 s.
    n = 200_000
    steps = np.where(np.arange(n - 1) % 2 == 0, 0.05, 0.15)
    t = np.concatenate([[0.0], np.cumsum(steps)])
    dist = Dryden(**TURBULENCE)
    g = dist.sample(t, _rng(12))[:, :3]
    for i, (sigma, length, lon) in enumerate(
        zip(dist.intensities, dist.scale_lengths, LONGITUDINAL, strict=True)
    ):
        se_var = np.sqrt(2 * _rho_sq_sum(0.1, length, 10.0, lon) / n)
        assert abs(np.mean(g[:, i] ** 2) / sigma**2 - 1) < 4.5 * se_var
        for start, delta in ((0, 0.05), (1, 0.15)):
            pairs = g[start:-1:2, i] * g[start + 1 :: 2, i]
            se = np.sqrt(2 * _rho_sq_sum(0.2, length, 10.0, lon) / pairs.size)
            expected = _dryden_rho(delta, length, 10.0, lon)
            assert abs(pairs.mean() / sigma**2 - expected) < 4.5 * se, (i, delta)


def test_dryden_starts_from_its_stationary_distribution():
    # 2000 independent first samples: their spread is σ (standard error of the std σ/√4000).
    dist = Dryden(**TURBULENCE)
    rng = _rng(6)
    first = np.array([dist.sample([0.0], rng)[0, :3] for _ in range(2000)])
    np.testing.assert_array_less(
        np.abs(first.std(axis=0) / dist.intensities - 1), 4.5 / np.sqrt(4000)
    )


def test_dryden_repeated_times_hold_and_tiny_grids_work():
    dist = Dryden()
    d = dist.sample([0.0, 1.0, 1.0, 2.0], _rng(3))
    np.testing.assert_array_equal(d[1], d[2])
    assert dist.sample([5.0], _rng()).shape == (1, 6)
    assert dist.sample(np.zeros(0), _rng()).shape == (0, 6)


def test_dryden_mean_wind_gives_the_drag_acceleration_along_its_direction():
    # Without turbulence (W20 = 0) the acceleration is exactly drag_per_mass·W along χ.
    chi = math.radians(30.0)
    calm = Dryden(
        wind_speed_20ft=0.0,
        mean_wind_speed=8.0,
        wind_direction=chi,
        drag_per_mass=[0.1, 0.2, 0.3],
        torque_per_gust=1.0,
    )
    d = calm.sample(np.linspace(0.0, 10.0, 11), _rng())
    expected = [0.1 * 8 * math.cos(chi), 0.2 * 8 * math.sin(chi), 0, 0, 0, 0]
    np.testing.assert_allclose(d, np.tile(expected, (11, 1)), atol=1e-15)
    assert "mean wind 8 m/s to 30°" in calm.describe()
    # The default mean wind W = W20 = 5 m/s at 0.1 1/s: 0.5 m/s² along +x on average
    # (standard error of the mean from the spectrum at 0: sqrt(P(0)/(2T))·drag).
    default = Dryden()
    t = 0.05 * np.arange(400_000)
    mean = default.sample(t, _rng(4))[:, :3].mean(axis=0)
    se = 0.1 * np.sqrt(default.psd([0.0])[0] / (2 * t[-1]))
    np.testing.assert_array_less(np.abs(mean - [0.5, 0.0, 0.0]), 4.5 * se)


def test_dryden_gusts_rotate_with_the_wind_and_scale_per_axis():
    # The gust process does not depend on direction, drag or torque gains (same seed, same V):
    # rotating the mean wind rotates (u_g, v_g) and the gains only scale exactly.
    t = np.arange(0.0, 30.0, 0.01)
    base = Dryden(drag_per_mass=1.0).sample(t, _rng(5))
    g0 = base[:, :3] - [5.0, 0.0, 0.0]  # (u_g, v_g, w_g)
    assert np.all(base[:, 3:] == 0)
    chi, drag, torque = 2.0, np.array([0.1, 0.2, 0.3]), np.array([0.01, -0.02, 0.03])
    d = Dryden(wind_direction=chi, drag_per_mass=drag, torque_per_gust=torque).sample(t, _rng(5))
    c, s = math.cos(chi), math.sin(chi)
    g = np.column_stack([c * g0[:, 0] - s * g0[:, 1], s * g0[:, 0] + c * g0[:, 1], g0[:, 2]])
    np.testing.assert_allclose(d[:, :3], drag * (g + 5.0 * np.array([c, s, 0.0])), atol=1e-12)
    np.testing.assert_allclose(
        d[:, 3:], torque * np.column_stack([-g[:, 1], g[:, 0], g[:, 2]]), atol=1e-12
    )


@pytest.mark.parametrize(
    ("params", "error", "name"),
    [
        ({"wind_speed_20ft": -1.0}, ParameterError, "wind_speed_20ft"),
        ({"wind_speed_20ft": "strong"}, ParameterError, "wind_speed_20ft"),
        ({"mean_wind_speed": -0.5}, ParameterError, "mean_wind_speed"),
        ({"wind_direction": math.nan}, NonFiniteError, "wind_direction"),
        ({"wind_direction": [0.0, 1.0]}, ShapeError, "wind_direction"),
        ({"altitude": 0.0}, ParameterError, "altitude"),
        ({"altitude": 400.0}, ParameterError, "altitude: .*1000 ft"),
        ({"altitude": math.inf}, ParameterError, "altitude"),
        ({"vehicle_speed": -1.0}, ParameterError, "vehicle_speed"),
        ({"mean_wind_speed": 0.0}, ParameterError, "vehicle_speed: the airspeed"),
        ({"drag_per_mass": -0.1}, ParameterError, "drag_per_mass"),
        ({"drag_per_mass": [0.1, -0.1, 0.1]}, ParameterError, "drag_per_mass"),
        ({"drag_per_mass": [0.1, 0.1]}, ShapeError, r"drag_per_mass: .*shape \(3,\)"),
        ({"torque_per_gust": np.ones(6)}, ShapeError, r"torque_per_gust: .*shape \(3,\)"),
        ({"torque_per_gust": [0.0, math.nan, 0.0]}, NonFiniteError, "torque_per_gust"),
        ({"sigma_w": 1.0}, ParameterError, "unknown parameter.*sigma_w.*allowed.*wind_speed_20ft"),
    ],
)
def test_dryden_bad_parameters_raise_naming_the_parameter(params, error, name):
    with pytest.raises(error, match=name):
        make_disturbance("dryden", **params)


def test_dryden_in_a_scenario_closed_loop():
    scenario = quadmpc.load_scenario(
        "thesis-fig-4.13",
        {"duration": 3.0, "disturbances": [{"kind": "dryden", "wind_speed_20ft": 5.0}]},
    )
    r = quadmpc.simulate_scenario(scenario)
    assert r.termination == Termination.COMPLETED
    assert np.all(np.isfinite(r.x))
    assert 0.2 < r.d_true[:, 0].mean() < 0.8 and np.all(r.d_true[:, 3:] == 0)


@pytest.mark.parametrize(
    "spec",
    [
        {"kind": "random-wind"},
        {"kind": "dryden", "torque_per_gust": [0.1, 0.2, 0.05]},
        {"kind": "step", "t0": 0.37},
        {"kind": "sum", "components": [{"kind": "random-wind"}, {"kind": "sinusoidal-gust"}]},
    ],
)
def test_sampled_in_stretches_equals_sampled_at_once(spec):
    params = dict(spec)
    dist = make_disturbance(params.pop("kind"), **params)
    t = np.arange(3001) * 0.001
    whole = dist.sample(t, np.random.default_rng(3))
    sample = dist.chunks(np.random.default_rng(3))
    parts = [sample(t[a:b]) for a, b in ((0, 1), (1, 700), (700, 701), (701, 3001))]
    np.testing.assert_array_equal(np.vstack(parts), whole)


def test_a_sum_of_two_random_parts_is_sampled_at_once():
    both = make_disturbance("sum", components=[{"kind": "random-wind"}, {"kind": "dryden"}])
    assert both.chunks(np.random.default_rng(0)) is None
