"""Estimate-noise (Lyapunov) and disturbance-bandwidth analysis, and the bandwidth rule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc.errors import ParameterError, ShapeError
from quadmpc.estimation import (
    DiscreteESO,
    DisturbanceKalmanFilter,
    disturbance_bandwidth,
    disturbance_response,
    estimate_noise_covariance,
    estimate_noise_std,
    noise_limited_bandwidth,
)

G = 9.81


def _series(F: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Σ_k F^k·Q·(F^k)ᵀ, summed until the terms vanish."""
    total, term = np.zeros_like(Q), Q.copy()
    while np.max(np.abs(term)) > 1e-30 * np.max(np.abs(total + term)):
        total += term
        term = F @ term @ F.T
    return total


@pytest.mark.parametrize("form", ["current", "prediction"])
def test_noise_covariance_equals_the_series(form):
    """Σ = Σ_k F^k·L·R·Lᵀ·(F^k)ᵀ, summed directly, for a correlated R."""
    kf = DisturbanceKalmanFilter.for_channel(
        0.01, G, position_std=0.01, velocity_std=0.02, disturbance_rate_std=0.7, form=form
    )
    R = np.array([[1e-4, 2e-5], [2e-5, 4e-4]])
    F, L = kf.error_matrix, kf.gain
    np.testing.assert_allclose(estimate_noise_covariance(kf, R), _series(F, L @ R @ L.T), rtol=1e-9)
    np.testing.assert_allclose(
        estimate_noise_std(kf, [0.01, 0.02]) ** 2,
        np.diag(estimate_noise_covariance(kf, np.diag([1e-4, 4e-4]))),
        rtol=1e-12,
    )


@pytest.mark.filterwarnings("error")  # no ill-conditioning warning from the solver either
@pytest.mark.parametrize("omega", [0.5, 15.0, 300.0])
def test_noise_covariance_of_slow_and_nearly_deadbeat_esos(omega):
    """Triple poles from z = 0.995 to z = 0.05 (state scales 1 to 1/Ts²) stay accurate."""
    eso = DiscreteESO(2, G, 0.01, s_eso=-omega)
    F, L = eso.error_matrix, eso.gain
    np.testing.assert_allclose(
        estimate_noise_covariance(eso, 1e-4), _series(F, 1e-4 * L @ L.T), rtol=1e-9
    )


def test_continuous_limit_of_the_eso_noise():
    """Small Ts: std(f̂) → σ·sqrt(Ts·c·ω^k), the integral of |H(jΩ)|²/(2π) of the continuous ESO.

    Position ESO, ``f̂/y = ω³s²/(s+ω)³``: ``∫|H|²dΩ/2π = 3ω⁵/16``; velocity ESO,
    ``f̂/ẏ = ω²s/(s+ω)²``: ``ω³/4``. Hence the ω^2.5 and ω^1.5 laws of the module docstring.
    """
    Ts, sigma = 1e-4, 0.01
    for w in (10.0, 20.0):
        pos = estimate_noise_std(DiscreteESO(2, 1.0, Ts, s_eso=-w), sigma)[-1]
        vel = estimate_noise_std(DiscreteESO(1, 1.0, Ts, s_eso=-w), sigma)[-1]
        assert pos == pytest.approx(sigma * math.sqrt(Ts * 3 * w**5 / 16), rel=0.02)
        assert vel == pytest.approx(sigma * math.sqrt(Ts * w**3 / 4), rel=0.02)


def test_bandwidth_of_the_eso_approaches_the_continuous_value():
    Ts, w = 1e-3, 15.0
    pos = DiscreteESO(2, 1.0, Ts, s_eso=-w)
    vel = DiscreteESO(1, 1.0, Ts, s_eso=-w, drag=0.5)
    assert disturbance_bandwidth(pos, Ts) == pytest.approx(
        w * math.sqrt(2 ** (1 / 3) - 1), rel=0.01
    )
    assert disturbance_bandwidth(vel, Ts) == pytest.approx(
        w * math.sqrt(math.sqrt(2) - 1), rel=0.01
    )


@pytest.mark.parametrize("form", ["current", "prediction"])
def test_disturbance_response_matches_a_simulated_sinusoid(form):
    """Steady-state amplitude and phase of f̂ for f(k) = sin(Ω·k·Ts) on the plant."""
    Ts, Omega, b = 0.01, 6.0, 0.5
    eso = DiscreteESO(2, b, Ts, s_eso=-12.0, form=form)
    Ad = np.array([[1.0, Ts], [0.0, 1.0]])
    Ed = np.array([Ts**2 / 2, Ts])
    x = np.zeros(2)
    steps = 3000
    f = np.sin(Omega * Ts * np.arange(steps))
    f_hat = np.empty(steps)
    for k in range(steps):
        f_hat[k] = eso.update_unchecked(x[:1], np.zeros(1))[2]
        x = Ad @ x + Ed * f[k]
    H = disturbance_response(eso, Ts, Omega)
    pred = np.imag(H * np.exp(1j * Omega * Ts * np.arange(steps)))
    np.testing.assert_allclose(f_hat[-500:], pred[-500:], atol=1e-9)


def test_noise_limited_bandwidth_meets_the_target():
    Ts, sigma, f_max = 0.01, 0.02, 0.5

    def build(w: float) -> DiscreteESO:
        return DiscreteESO(1, G, Ts, s_eso=-w)

    w = noise_limited_bandwidth(build, sigma, disturbance=f_max, fraction=0.1, bounds=(1.0, 300.0))
    assert estimate_noise_std(build(w), sigma)[-1] == pytest.approx(0.1 * f_max, rel=1e-8)
    assert estimate_noise_std(build(1.05 * w), sigma)[-1] > 0.1 * f_max
    # A Kalman filter is tuned by its drift intensity with the same rule.
    q = noise_limited_bandwidth(
        lambda s: DisturbanceKalmanFilter.for_channel(
            Ts, G, position_std=0.01, velocity_std=sigma, disturbance_rate_std=s
        ),
        [0.01, sigma],
        disturbance=f_max,
        bounds=(1e-3, 100.0),
    )
    kf = DisturbanceKalmanFilter.for_channel(
        Ts, G, position_std=0.01, velocity_std=sigma, disturbance_rate_std=q
    )
    assert estimate_noise_std(kf, [0.01, sigma])[-1] == pytest.approx(0.1 * f_max, rel=1e-8)
    # Target out of reach / always met.
    with pytest.raises(ParameterError, match="even ω"):
        noise_limited_bandwidth(build, sigma, disturbance=1e-6, bounds=(1.0, 300.0))
    assert noise_limited_bandwidth(build, sigma, disturbance=1e6, bounds=(1.0, 30.0)) == 30.0


def test_bad_input():
    eso = DiscreteESO(2, 1.0, 0.01, s_eso=-15.0)
    with pytest.raises(ShapeError, match=r"^measurement_std: "):
        estimate_noise_std(eso, [0.01, 0.02])
    with pytest.raises(ParameterError, match=r"^measurement_std: "):
        estimate_noise_std(eso, -0.01)
    with pytest.raises(ParameterError, match=r"^R: "):
        kf = DisturbanceKalmanFilter.for_channel(
            0.01, G, position_std=0.01, velocity_std=0.02, disturbance_rate_std=1.0
        )
        estimate_noise_covariance(kf, [[1.0, 0.5], [0.0, 1.0]])
    with pytest.raises(ParameterError, match=r"^index: "):
        disturbance_bandwidth(eso, 0.01, index=3)
    with pytest.raises(ParameterError, match=r"^Ts: "):
        disturbance_bandwidth(eso, 0.0)
    with pytest.raises(ParameterError, match=r"^bounds: "):
        noise_limited_bandwidth(lambda w: eso, 0.01, disturbance=1.0, bounds=(5.0, 1.0))
    with pytest.raises(ParameterError, match=r"^fraction: "):
        noise_limited_bandwidth(lambda w: eso, 0.01, disturbance=1.0, fraction=0, bounds=(1, 5))
