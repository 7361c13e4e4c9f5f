"""Conformance suite: every estimator kind passes the same checks.

Kinds: the thesis' position ESO (4.24–4.34) in both forms, the velocity ESO (first-order
ESO on the measured velocity, with drag), the Luenberger disturbance observer (3.25–3.30)
in the thesis' E = I shape and with an input disturbance, and the steady-state Kalman
filter on position + velocity and on velocity alone. Each is run on a discrete plant built
here from the continuous channel ``ÿ = −a·ẏ + b·u + f`` with scipy's matrix exponential,
not from the observer's own matrices. Checks:

(i) the error matrix is the one of the design: stable, eigenvalues at the placed poles
    (ESO, Luenberger) or, for the Kalman filter, gain and error matrix equal to those of
    scipy's discrete Riccati solution for noise covariances integrated here by quadrature;
(ii) a constant disturbance is estimated without bias (error < 1e-6 after settling);
(iii) under white measurement noise of known std, the measured covariance of the estimate
    error over a long run matches :func:`estimate_noise_covariance` within a statistical
    tolerance computed from the error's own autocorrelation;
(iv) non-finite or wrong-shape measurements and inputs raise named errors and leave the
    estimate untouched;
(v) reset restarts the observer exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from observer_stats import variance_tolerance

from quadmpc.errors import NonFiniteError, ShapeError
from quadmpc.estimation import (
    DiscreteESO,
    DiscreteLuenberger,
    DisturbanceKalmanFilter,
    DisturbanceObserver,
    estimate_noise_covariance,
)

TS = 0.01
G = 9.81
# A triple root moves by ~(machine eps)^(1/3) relative under rounding: see test_eso.py.
MULTIPLE_POLE_TOL = 1e-5


def channel_plant(a: float, b: float, Ts: float = TS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact ZOH of ``[ẏ, ÿ] = [[0, 1], [0, −a]]·x + [0, b]·u + [0, 1]·f`` (u, f held)."""
    M = np.zeros((4, 4))
    M[0, 1], M[1, 1], M[1, 2], M[1, 3] = 1.0, -a, b, 1.0
    Phi = scipy.linalg.expm(M * Ts)
    return Phi[:2, :2], Phi[:2, 2:3], Phi[:2, 3:4]


@dataclass
class Case:
    """One estimator on its plant.

    ``rows`` are the plant states the observer estimates, in its order; ``meas`` the plant
    states it measures; the plant is ``x⁺ = Ad·x + Bd·u + Ed·d0``; the observer's full
    estimate should be ``[x[rows]; d0]``.
    """

    make: Callable[[], DiscreteLuenberger]
    Ad: np.ndarray
    Bd: np.ndarray
    Ed: np.ndarray
    d0: np.ndarray
    rows: list[int]
    meas: list[int]
    noise_std: np.ndarray
    poles: np.ndarray | None = None  # promised eigenvalues of the error matrix
    kf_noise: tuple[np.ndarray, np.ndarray] | None = None  # (continuous F, Q_c) for a KF


def _thesis_eso(form: str) -> Case:
    b = 1.0 / 8.0  # z channel of the thesis vehicle: b = 1/m
    Ad, Bd, Ed = channel_plant(0.0, b)
    return Case(
        make=lambda: DiscreteESO(2, b, TS, s_eso=-15.0, form=form),
        Ad=Ad, Bd=Bd, Ed=Ed, d0=np.array([-0.8]), rows=[0, 1], meas=[0],
        noise_std=np.array([0.01]),
        poles=np.full(3, math.exp(-15.0 * TS)),
    )  # fmt: skip


def _velocity_eso() -> Case:
    a = 0.3
    Ad, Bd, Ed = channel_plant(a, G)
    return Case(
        make=lambda: DiscreteESO(1, G, TS, s_eso=-20.0, drag=a),
        Ad=Ad, Bd=Bd, Ed=Ed, d0=np.array([0.6]), rows=[1], meas=[1],
        noise_std=np.array([0.02]),
        poles=np.full(2, math.exp(-20.0 * TS)),
    )  # fmt: skip


def _luenberger_identity() -> Case:
    """Thesis (3.27): E = I, y = x, a per-step disturbance on every state."""
    Ad, Bd, _ = channel_plant(0.0, G, Ts=0.1)
    poles = np.array([0.5, 0.55, 0.6, 0.65])
    return Case(
        make=lambda: DisturbanceObserver(Ad, Bd, np.eye(2), poles=poles),
        Ad=Ad, Bd=Bd, Ed=np.eye(2), d0=np.array([0.002, -0.03]), rows=[0, 1], meas=[0, 1],
        noise_std=np.array([0.01, 0.02]), poles=poles,
    )  # fmt: skip


def _luenberger_input() -> Case:
    Ad, Bd, Ed = channel_plant(0.2, G)
    z = np.exp(-10.0 * (1 + np.arange(3) / 3) * TS)  # the documented bandwidth rule
    return Case(
        make=lambda: DisturbanceObserver(
            Ad, Bd, np.array([[1.0, 0.0]]), Ed, bandwidth=10.0, Ts=TS, form="current"
        ),
        Ad=Ad, Bd=Bd, Ed=Ed, d0=np.array([0.4]), rows=[0, 1], meas=[0],
        noise_std=np.array([0.01]), poles=z,
    )  # fmt: skip


def _kalman(velocity_only: bool, form: str) -> Case:
    a, sigma_f, sigma_v = 0.3, 2.0, 0.05
    Ad, Bd, Ed = channel_plant(a, G)
    if velocity_only:
        F = np.array([[-a, 1.0], [0.0, 0.0]])
        Qc = np.diag([sigma_v**2, sigma_f**2])
        rows, meas, std = [1], [1], np.array([0.02])
        kw = {"velocity_std": 0.02}
    else:
        F = np.array([[0.0, 1.0, 0.0], [0.0, -a, 1.0], [0.0, 0.0, 0.0]])
        Qc = np.diag([0.0, sigma_v**2, sigma_f**2])
        rows, meas, std = [0, 1], [0, 1], np.array([0.01, 0.02])
        kw = {"position_std": 0.01, "velocity_std": 0.02}
    return Case(
        make=lambda: DisturbanceKalmanFilter.for_channel(
            TS, G, drag=a, disturbance_rate_std=sigma_f, velocity_rate_std=sigma_v,
            form=form, **kw,
        ),
        Ad=Ad, Bd=Bd, Ed=Ed, d0=np.array([-0.5]), rows=rows, meas=meas, noise_std=std,
        kf_noise=(F, Qc),
    )  # fmt: skip


CASES = {
    "thesis-eso-current": lambda: _thesis_eso("current"),
    "thesis-eso-prediction": lambda: _thesis_eso("prediction"),
    "velocity-eso": _velocity_eso,
    "luenberger-identity": _luenberger_identity,
    "luenberger-input": _luenberger_input,
    "kalman-position-velocity": lambda: _kalman(False, "current"),
    "kalman-velocity-prediction": lambda: _kalman(True, "prediction"),
}


@pytest.fixture(params=list(CASES))
def case(request) -> Case:
    return CASES[request.param]()


def augmented(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """The plant's own augmented (A_a, C_a) restricted to the observer's states (3.27)."""
    r = case.rows
    n, nd = len(r), case.d0.size
    A_a = np.block([[case.Ad[np.ix_(r, r)], case.Ed[r]], [np.zeros((nd, n)), np.eye(nd)]])
    C_a = np.zeros((len(case.meas), n + nd))
    for i, m in enumerate(case.meas):
        C_a[i, r.index(m)] = 1.0
    return A_a, C_a


def run(case: Case, obs: DiscreteLuenberger, steps: int, noise: bool, seed: int) -> np.ndarray:
    """Simulate the plant with random inputs; return the estimate error x_true − x̂ per step.

    Uses the hot-path ``update_unchecked`` (the checked ``update`` is exercised by (iv)).
    """
    rng = np.random.default_rng(seed)
    x = rng.normal(size=2)
    us = rng.normal(size=(steps, 1))
    v = rng.normal(size=(steps, len(case.meas))) * case.noise_std * float(noise)
    drift = case.Ed @ case.d0
    truth = np.empty((steps, len(case.rows)))
    est = np.empty((steps, len(case.rows) + case.d0.size))
    u_prev = np.zeros(1)
    for k in range(steps):
        truth[k] = x[case.rows]
        est[k] = obs.update_unchecked(x[case.meas] + v[k], u_prev)
        x = case.Ad @ x + case.Bd @ us[k] + drift
        u_prev = us[k]
    return np.hstack([truth, np.broadcast_to(case.d0, (steps, case.d0.size))]) - est


def spectral_radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


# (i) ----------------------------------------------------------------------------------


def test_error_matrix_is_the_designed_one(case: Case) -> None:
    obs = case.make()
    A_a, C_a = augmented(case)
    A, _, C = obs.matrices
    np.testing.assert_allclose(A, A_a, atol=1e-12)  # the observer models this plant
    np.testing.assert_allclose(C, C_a, atol=0.0)
    F = obs.error_matrix
    L = obs.gain
    F_ref = A_a - L @ C_a @ A_a if obs.form == "current" else A_a - L @ C_a
    np.testing.assert_allclose(F, F_ref, atol=1e-12)
    assert spectral_radius(F) < 1.0
    if case.poles is not None:
        np.testing.assert_allclose(np.poly(F), np.poly(case.poles), atol=1e-10)
        np.testing.assert_allclose(
            np.sort(np.linalg.eigvals(F).real), np.sort(case.poles), atol=MULTIPLE_POLE_TOL
        )
        return
    # Kalman filter: W integrated by quadrature, the Riccati solution computed here.
    Fc, Qc = case.kf_noise
    W = scipy.integrate.quad_vec(
        lambda t: scipy.linalg.expm(Fc * t) @ Qc @ scipy.linalg.expm(Fc.T * t),
        0.0,
        TS,
        epsabs=1e-16,
        epsrel=1e-12,
    )[0]
    R = np.diag(case.noise_std**2)
    P = scipy.linalg.solve_discrete_are(A_a.T, C_a.T, W, R)
    K = P @ C_a.T @ np.linalg.inv(C_a @ P @ C_a.T + R)
    np.testing.assert_allclose(obs.kalman_gain, K, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(obs.prior_covariance, P, rtol=1e-7, atol=1e-18)
    L_ref = K if obs.form == "current" else A_a @ K
    np.testing.assert_allclose(L, L_ref, rtol=1e-7, atol=1e-12)
    F_kf = A_a - K @ C_a @ A_a if obs.form == "current" else A_a - A_a @ K @ C_a
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(F)), np.sort_complex(np.linalg.eigvals(F_kf)), atol=1e-9
    )


# (ii) ---------------------------------------------------------------------------------


def test_constant_disturbance_is_estimated_without_bias(case: Case) -> None:
    obs = case.make()
    rho = spectral_radius(obs.error_matrix)
    settle = math.ceil(35.0 / -math.log(rho))  # rho^k = e^-35 ≈ 6e-16, room for k² factors
    err = run(case, obs, settle + 20, noise=False, seed=3)
    d_err = err[:, len(case.rows) :]
    assert np.max(np.abs(d_err[:5])) > 1e-2  # it starts wrong …
    assert np.max(np.abs(d_err[-20:])) < 1e-6  # … and ends unbiased
    assert np.max(np.abs(err[-20:, : len(case.rows)])) < 1e-6


# (iii) --------------------------------------------------------------------------------


def test_noise_variance_matches_the_lyapunov_prediction(case: Case) -> None:
    obs = case.make()
    Sigma = estimate_noise_covariance(obs, np.diag(case.noise_std**2))
    F = obs.error_matrix
    burn = math.ceil(35.0 / -math.log(spectral_radius(F)))
    steps = 60_000
    err = run(case, obs, burn + steps, noise=True, seed=11)[burn:]
    var = np.var(err, axis=0)
    diag = np.diag(Sigma)
    tol = variance_tolerance(F, Sigma, steps)
    assert np.all(tol < 0.25 * diag)  # the check has teeth: a 25 % error would fail
    np.testing.assert_array_less(np.abs(var - diag), tol)


# (iv) ---------------------------------------------------------------------------------


def test_bad_measurements_raise_named_errors(case: Case) -> None:
    obs = case.make()
    p = len(case.meas)
    y_ok, u_ok = np.full(p, 0.1), np.zeros(1)
    obs.update(y_ok, u_ok)
    before = obs.estimate
    y_nan = y_ok.copy()
    y_nan[-1] = np.nan
    with pytest.raises(NonFiniteError, match=r"^y: "):
        obs.update(y_nan, u_ok)
    with pytest.raises(NonFiniteError, match=r"^y: "):
        obs.update(np.full(p, np.inf), u_ok)
    with pytest.raises(NonFiniteError, match=r"^u_prev: "):
        obs.update(y_ok, np.array([np.inf]))
    with pytest.raises(ShapeError, match=r"^y: expected shape"):
        obs.update(np.zeros(p + 1), u_ok)
    with pytest.raises(ShapeError, match=r"^u_prev: expected shape"):
        obs.update(y_ok, np.zeros(2))
    with pytest.raises(ShapeError, match=r"^y: "):
        obs.update("not a number", u_ok)
    np.testing.assert_array_equal(obs.estimate, before)  # rejected updates change nothing


# (v) ----------------------------------------------------------------------------------


def test_reset_restarts_exactly(case: Case) -> None:
    obs = case.make()
    first = run(case, obs, 50, noise=True, seed=5)
    obs.reset()
    np.testing.assert_array_equal(obs.estimate, obs.initial_estimate)
    np.testing.assert_array_equal(run(case, obs, 50, noise=True, seed=5), first)
    x0 = np.arange(1.0, obs.estimate.size + 1.0)
    obs.reset(x0)
    np.testing.assert_array_equal(obs.estimate, x0)
    with pytest.raises(ShapeError, match=r"^x0: "):
        obs.reset(np.zeros(x0.size + 1))
    with pytest.raises(NonFiniteError, match=r"^x0: "):
        obs.reset(np.full(x0.size, np.nan))
