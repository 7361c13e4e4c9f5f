"""Steady-state disturbance Kalman filter: noise model, statistics, comparison, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize
from observer_stats import variance_tolerance

from quadmpc.errors import ObservabilityError, ParameterError, ShapeError
from quadmpc.estimation import (
    DiscreteESO,
    DisturbanceKalmanFilter,
    disturbance_bandwidth,
    van_loan,
)

G = 9.81


def integrated_random_walk_covariance(q: float, Ts: float) -> np.ndarray:
    """Per-sample noise of ``[y, ẏ, f]`` with ``ḟ`` white of intensity q (textbook result).

    ``Q_d = q·[[T⁵/20, T⁴/8, T³/6], [T⁴/8, T³/3, T²/2], [T³/6, T²/2, T]]``.
    """
    T = Ts
    return q * np.array(
        [[T**5 / 20, T**4 / 8, T**3 / 6], [T**4 / 8, T**3 / 3, T**2 / 2], [T**3 / 6, T**2 / 2, T]]
    )


@pytest.mark.parametrize("Ts", [0.002, 0.01, 0.05])
def test_disturbance_noise_is_a_continuous_intensity(Ts):
    """W follows Ts as the integrated random walk does; the disturbance part is σ_f²·Ts."""
    sigma_f = 1.7
    kf = DisturbanceKalmanFilter.for_channel(
        Ts, G, position_std=0.01, velocity_std=0.02, disturbance_rate_std=sigma_f
    )
    W, R = kf.noise
    np.testing.assert_allclose(W, integrated_random_walk_covariance(sigma_f**2, Ts), rtol=1e-9)
    np.testing.assert_allclose(R, np.diag([0.01**2, 0.02**2]), rtol=1e-15)


def test_van_loan_transition_and_covariance():
    F = np.array([[0.0, 1.0], [-4.0, -0.6]])
    Q_c = np.array([[0.1, 0.02], [0.02, 0.5]])
    Ts = 0.3
    Phi, Q_d = van_loan(F, Q_c, Ts)
    np.testing.assert_allclose(Phi, scipy.linalg.expm(F * Ts), rtol=1e-12)
    # Trapezoidal quadrature of ∫ e^(Fτ) Q_c e^(Fᵀτ) dτ on a fine grid.
    tau = np.linspace(0.0, Ts, 4001)
    vals = np.array([scipy.linalg.expm(F * t) @ Q_c @ scipy.linalg.expm(F.T * t) for t in tau])
    np.testing.assert_allclose(Q_d, np.trapezoid(vals, tau, axis=0), rtol=1e-6)


def test_predictor_is_the_time_update_of_the_filter():
    """x̂(k+1|k) = A_a·x̂(k|k) + B_a·u(k), the filter's time update: the two forms agree."""
    rng = np.random.default_rng(4)
    kw = {"position_std": 0.01, "velocity_std": 0.02, "disturbance_rate_std": 0.5, "drag": 0.2}
    cur = DisturbanceKalmanFilter.for_channel(0.01, G, form="current", **kw)
    pred = DisturbanceKalmanFilter.for_channel(0.01, G, form="prediction", **kw)
    A, B, _ = cur.matrices
    ys, us = rng.normal(size=(40, 2)), rng.normal(size=(40, 1))
    x_cur = cur.update(ys[0], us[0])
    pred.update(ys[0], us[0])
    for k in range(1, 40):
        x_pred = pred.update(ys[k], us[k - 1])
        np.testing.assert_allclose(x_pred, A @ x_cur + B @ us[k - 1], atol=1e-12)
        x_cur = cur.update(ys[k], us[k - 1])


def test_posterior_covariance_is_the_error_covariance_under_the_model_noise():
    """On the filter's own stochastic model, the measured error covariance is P(k|k)."""
    Ts = 0.01
    kf = DisturbanceKalmanFilter.for_channel(
        Ts, G, drag=0.3, position_std=0.01, velocity_std=0.02,
        disturbance_rate_std=1.0, velocity_rate_std=0.05,
    )  # fmt: skip
    A, B, C = kf.matrices
    W, R = kf.noise
    w_eig, w_vec = np.linalg.eigh(W)
    W_half = w_vec * np.sqrt(np.clip(w_eig, 0.0, None))
    rng = np.random.default_rng(8)
    burn, steps = 2000, 60_000
    x = np.array([0.0, 0.0, 0.3])
    kf.reset(x)
    err = np.empty((burn + steps, 3))
    u_prev = np.zeros(1)
    for k in range(burn + steps):
        y = C @ x + rng.normal(size=2) * np.sqrt(np.diag(R))
        err[k] = x - kf.update_unchecked(y, u_prev)
        u_prev = rng.normal(size=1)
        x = A @ x + B @ u_prev + W_half @ rng.normal(size=3)
    P = kf.posterior_covariance
    tol = variance_tolerance(kf.error_matrix, P, steps)
    assert np.all(tol < 0.3 * np.diag(P))
    np.testing.assert_array_less(np.abs(np.var(err[burn:], axis=0) - np.diag(P)), tol)


def test_kalman_filter_passes_less_noise_than_the_thesis_eso_at_equal_bandwidth():
    """Noisy double integrator (an x channel, b = 9.81 m/s² per rad of tilt, Ts = 0.01 s).

    The thesis ESO (k_ESO = 5, T_r = 2 s → s_ESO = −15 rad/s) fed 1 cm position noise has a
    disturbance-tracking bandwidth (−3 dB of d̂/d) of 7.65 rad/s. The Kalman filter fed the
    same position plus 0.02 m/s velocity noise is tuned (σ_f = 0.113 m/s²/√s) to the same
    bandwidth. Measured over 60 000 samples: std of f̂ − f is 0.376 m/s² for the ESO and
    0.0243 m/s² for the filter (Lyapunov predictions 0.376 and 0.0243), 15× less. (A
    velocity ESO at that bandwidth, ω_o = 11.9 rad/s, passes 0.041 m/s².)
    """
    Ts, f0 = 0.01, 0.4
    eso = DiscreteESO(2, G, Ts, s_eso=-15.0)
    bandwidth = disturbance_bandwidth(eso, Ts)

    def kalman(sigma_f: float) -> DisturbanceKalmanFilter:
        return DisturbanceKalmanFilter.for_channel(
            Ts, G, position_std=0.01, velocity_std=0.02, disturbance_rate_std=sigma_f
        )

    sigma_f = scipy.optimize.brentq(
        lambda s: disturbance_bandwidth(kalman(s), Ts) - bandwidth, 1e-3, 10.0, xtol=1e-12
    )
    kf = kalman(sigma_f)
    assert disturbance_bandwidth(kf, Ts) == pytest.approx(bandwidth, rel=1e-6)

    Ad = np.array([[1.0, Ts], [0.0, 1.0]])  # exact ZOH of the double integrator
    Bd = np.array([Ts**2 / 2, Ts])
    rng = np.random.default_rng(21)
    burn, steps = 3000, 60_000
    x = np.zeros(2)
    f_err = np.empty((burn + steps, 2))
    u_prev = np.zeros(1)
    for k in range(burn + steps):
        y = x + rng.normal(size=2) * [0.01, 0.02]
        f_err[k, 0] = f0 - eso.update_unchecked(y[:1], u_prev)[2]
        f_err[k, 1] = f0 - kf.update_unchecked(y, u_prev)[2]
        u = rng.normal(size=1)
        x = Ad @ x + Bd * (G * u[0] + f0)
        u_prev = u
    std_eso, std_kf = np.std(f_err[burn:], axis=0)
    assert abs(np.mean(f_err[burn:, 1])) < 3 * std_kf / np.sqrt(steps / 50)  # unbiased
    assert std_kf < std_eso / 10.0


def test_velocity_only_channel_has_no_position_state():
    kf = DisturbanceKalmanFilter.for_channel(0.01, G, velocity_std=0.02, disturbance_rate_std=1.0)
    assert kf.state.shape == (1,)
    assert kf.disturbance.shape == (1,)
    assert kf.gain.shape == (2, 1)


def test_bad_input():
    kw = {"position_std": 0.01, "disturbance_rate_std": 1.0}
    with pytest.raises(ParameterError, match="position_std, velocity_std"):
        DisturbanceKalmanFilter.for_channel(0.01, G, disturbance_rate_std=1.0)
    with pytest.raises(ParameterError, match=r"^b: "):
        DisturbanceKalmanFilter.for_channel(0.01, 0.0, **kw)
    with pytest.raises(ParameterError, match=r"^drag: "):
        DisturbanceKalmanFilter.for_channel(0.01, G, drag=-0.1, **kw)
    with pytest.raises(ParameterError, match=r"^Ts: "):
        DisturbanceKalmanFilter.for_channel(0.0, G, **kw)
    with pytest.raises(ParameterError, match=r"^position_std: "):
        DisturbanceKalmanFilter.for_channel(0.01, G, position_std=0.0, disturbance_rate_std=1.0)
    with pytest.raises(ParameterError, match=r"^velocity_std: "):
        DisturbanceKalmanFilter.for_channel(0.01, G, velocity_std=-1.0, disturbance_rate_std=1.0)
    with pytest.raises(ParameterError, match=r"^disturbance_rate_std: "):
        DisturbanceKalmanFilter.for_channel(0.01, G, position_std=0.01, disturbance_rate_std=0)
    with pytest.raises(ParameterError, match=r"^form: "):
        DisturbanceKalmanFilter.for_channel(0.01, G, form="filtered", **kw)

    A = np.array([[1.0, 0.01], [0.0, 1.0]])
    B = np.array([[0.0], [0.01]])
    C = np.array([[1.0, 0.0]])
    E = np.array([[0.0], [0.01]])
    W = np.diag([0.0, 0.0, 1e-4])
    DisturbanceKalmanFilter(A, B, C, E, W=W, R=1e-4)  # valid
    with pytest.raises(ShapeError, match=r"^W: "):
        DisturbanceKalmanFilter(A, B, C, E, W=np.eye(2), R=1e-4)
    with pytest.raises(ParameterError, match=r"^W: a covariance must be symmetric"):
        DisturbanceKalmanFilter(A, B, C, E, W=W + np.eye(3, k=1) * 1e-3, R=1e-4)
    with pytest.raises(ParameterError, match=r"^W: must be positive semi-definite"):
        DisturbanceKalmanFilter(A, B, C, E, W=-W, R=1e-4)
    with pytest.raises(ParameterError, match=r"^R: must be positive definite"):
        DisturbanceKalmanFilter(A, B, C, E, W=W, R=0.0)
    with pytest.raises(ParameterError, match=r"^W: the Riccati equation"):
        DisturbanceKalmanFilter(A, B, C, E, W=np.zeros((3, 3)), R=1e-4)  # d never drifts
    with pytest.raises(ObservabilityError, match="not observable"):
        # Velocity measured, position a state: position is invisible.
        DisturbanceKalmanFilter(A, B, np.array([[0.0, 1.0]]), E, W=W, R=1e-4)
    with pytest.raises(ShapeError, match=r"^A: "):
        DisturbanceKalmanFilter.from_continuous(
            np.ones((2, 3)), B, C, E, 0.01, disturbance_psd=1.0, R=1e-4
        )
    with pytest.raises(ParameterError, match=r"^disturbance_psd: "):
        DisturbanceKalmanFilter.from_continuous(
            np.zeros((2, 2)), B, C, E, 0.01, disturbance_psd=-1.0, R=1e-4
        )
    with pytest.raises(ParameterError, match=r"^Q_c: "):
        van_loan(np.zeros((2, 2)), np.array([[1.0, 2.0], [0.0, 1.0]]), 0.1)
