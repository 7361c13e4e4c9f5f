"""Luenberger disturbance observer (3.25–3.30): convergence, observability, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from quadmpc.errors import NonFiniteError, ObservabilityError, ParameterError, ShapeError
from quadmpc.estimation import DisturbanceObserver
from quadmpc.model.linearize import zoh


def _run(obs: DisturbanceObserver, A, B, C, E, d, steps: int, rng) -> np.ndarray:
    """Simulate x(k+1) = A x + B u + E d, y = C x with random inputs; return d̂(k)."""
    n = A.shape[0]
    x = rng.normal(size=n)
    u_prev = np.zeros(B.shape[1])
    d_hat = np.empty((steps, E.shape[1]))
    for k in range(steps):
        obs.update(C @ x, u_prev)
        d_hat[k] = obs.disturbance
        u = rng.normal(size=B.shape[1])
        x = A @ x + B @ u + E @ d
        u_prev = u
    return d_hat


@st.composite
def observable_systems(draw):
    n = draw(st.integers(1, 4))
    p = draw(st.integers(1, 3))
    nd = draw(st.integers(1, p))
    m = draw(st.integers(1, 2))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    A *= draw(st.floats(0.2, 0.95)) / max(np.max(np.abs(np.linalg.eigvals(A))), 1e-9)
    B = rng.normal(size=(n, m))
    C = rng.normal(size=(p, n))
    E = rng.normal(size=(n, nd))
    d = rng.normal(size=nd) * 3.0
    return A, B, C, E, d, rng


def _sigma_min(M: np.ndarray) -> float:
    s = np.linalg.svd(M, compute_uv=False)
    return float(s[-1]) if M.shape[0] >= M.shape[1] else 0.0


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(observable_systems(), st.sampled_from(["prediction", "current"]))
def test_constant_disturbance_converges_on_random_observable_systems(system, form):
    A, B, C, E, d, rng = system
    n, nd = E.shape
    # Keep only systems that are observable with margin (independent check of 3.27's pair).
    Aa = np.block([[A, E], [np.zeros((nd, n)), np.eye(nd)]])
    Ca = np.hstack([C, np.zeros((C.shape[0], nd))])
    O = np.vstack([Ca @ np.linalg.matrix_power(Aa, i) for i in range(n + nd)])
    assume(_sigma_min(O) > 1e-2)
    assume(form == "prediction" or _sigma_min(A) > 1e-2)
    poles = np.linspace(0.2, 0.6, n + nd)
    obs = DisturbanceObserver(A, B, C, E, poles=poles, form=form)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(obs.error_matrix).real), poles, atol=1e-6)
    d_hat = _run(obs, A, B, C, E, d, 200, rng)
    np.testing.assert_allclose(d_hat[-1], d, atol=1e-6 * (1 + np.max(np.abs(d))))


def test_thesis_style_identity_disturbance_full_state():
    """(3.27): E = I, y = x, on a discretized double integrator (as the SISO inner loops)."""
    Ts = 0.1
    A, B = zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [0.1]]), Ts)
    C = np.eye(2)
    d = np.array([0.002, -0.03])
    obs = DisturbanceObserver(A, B, C, poles=[0.5, 0.5, 0.6, 0.6])
    d_hat = _run(obs, A, B, C, np.eye(2), d, 60, np.random.default_rng(0))
    np.testing.assert_allclose(d_hat[-1], d, atol=1e-9)
    np.testing.assert_allclose(obs.state.shape, (2,))


def test_input_disturbance_from_position_only():
    Ts = 0.05
    A, B = zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [2.0]]), Ts)
    C = np.array([[1.0, 0.0]])
    obs = DisturbanceObserver(A, B, C, B, bandwidth=10.0, Ts=Ts, form="current")
    z = obs.poles
    np.testing.assert_allclose(z, np.exp(-10.0 * (1 + np.arange(3) / 3) * Ts))
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(obs.error_matrix).real), np.sort(z))
    d_hat = _run(obs, A, B, C, B, np.array([0.7]), 150, np.random.default_rng(2))
    np.testing.assert_allclose(d_hat[-1], [0.7], atol=1e-8)


def test_unobservable_disturbance_is_named():
    A = np.diag([0.5, 0.8])
    C = np.array([[1.0, 0.0]])
    # d enters only the second state, which never reaches y.
    with pytest.raises(ObservabilityError, match=r"disturbance direction d ∝ \[1\]"):
        DisturbanceObserver(A, np.ones((2, 1)), C, np.array([[0.0], [1.0]]), poles=[0.1, 0.2, 0.3])


def test_too_many_disturbances_for_the_outputs():
    A = np.array([[0.9, 0.1], [0.0, 0.8]])
    C = np.array([[1.0, 0.0]])
    with pytest.raises(ObservabilityError, match="need at least 2 independent outputs"):
        DisturbanceObserver(A, np.ones((2, 1)), C, poles=[0.1, 0.2, 0.3, 0.4])


def test_unobservable_state_is_reported():
    A = np.diag([0.5, 0.7])
    C = np.array([[1.0, 0.0]])
    with pytest.raises(ObservabilityError, match=r"\(A, C\) is not observable"):
        DisturbanceObserver(A, np.ones((2, 1)), C, np.array([[1.0], [0.0]]), poles=[0.1, 0.2, 0.3])


def test_current_form_needs_invertible_A():
    A = np.array([[0.0, 1.0], [0.0, 0.0]])  # a pure delay chain
    C = np.array([[1.0, 0.0]])
    E = np.array([[1.0], [0.0]])
    DisturbanceObserver(A, np.ones((2, 1)), C, E, poles=[0.1, 0.2, 0.3])  # prediction: fine
    with pytest.raises(ObservabilityError, match="form='prediction'"):
        DisturbanceObserver(A, np.ones((2, 1)), C, E, poles=[0.1, 0.2, 0.3], form="current")


def test_bad_input():
    A, B, C = np.array([[0.9]]), np.array([[1.0]]), np.array([[1.0]])
    with pytest.raises(ParameterError, match="exactly one"):
        DisturbanceObserver(A, B, C)
    with pytest.raises(ParameterError, match="exactly one"):
        DisturbanceObserver(A, B, C, poles=[0.1, 0.2], bandwidth=3.0, Ts=0.1)
    with pytest.raises(ParameterError, match="Ts"):
        DisturbanceObserver(A, B, C, bandwidth=3.0)
    with pytest.raises(ParameterError, match="Ts"):
        DisturbanceObserver(A, B, C, bandwidth=3.0, Ts=0.0)
    with pytest.raises(ParameterError, match="unit circle"):
        DisturbanceObserver(A, B, C, poles=[0.5, 1.5])
    with pytest.raises(ShapeError, match="poles"):
        DisturbanceObserver(A, B, C, poles=[0.5, 0.4, 0.3])
    with pytest.raises(ShapeError, match="C"):
        DisturbanceObserver(A, B, np.ones((1, 2)), poles=[0.1, 0.2])
    with pytest.raises(NonFiniteError, match="A"):
        DisturbanceObserver([[np.nan]], B, C, poles=[0.1, 0.2])
    # place_poles cannot repeat a pole more often than rank(C).
    with pytest.raises(ParameterError, match="pole placement failed"):
        DisturbanceObserver(np.diag([0.9, 0.8]), np.eye(2), np.eye(2), poles=0.3)
    obs = DisturbanceObserver(A, B, C, poles=[0.1, 0.2])
    with pytest.raises(NonFiniteError, match="y"):
        obs.update([np.nan], [0.0])
    with pytest.raises(ShapeError, match="u_prev"):
        obs.update([1.0], [0.0, 1.0])


def test_poorly_observable_pair_is_refused_not_misplaced():
    """Passes the rank test, yet no reasonable gain places the poles: an error, not bad poles."""
    A = np.diag([0.5, 0.5 + 1e-8])
    B = np.zeros((2, 1))
    C = np.array([[1.0, 1.0]])
    with pytest.raises(ObservabilityError, match="poorly observable"):
        DisturbanceObserver(A, B, C, E=np.array([[1.0], [0.0]]), poles=[0.1, 0.2, 0.3])
