"""Extended state observers: thesis gains (4.39), pole placement, convergence, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from quadmpc.errors import NonFiniteError, ParameterError, ShapeError
from quadmpc.estimation import (
    ESO,
    DiscreteESO,
    discrete_eso_gains,
    discrete_eso_gains_closed_form,
    discrete_eso_model,
    eso_gains,
    settling_time_pole,
    thesis_quadrotor_esos,
)
from quadmpc.model.params import QuadParams

# A common root of multiplicity m moves by about (rounding error)^(1/m) when the matrix is
# perturbed at machine precision: (1e-16)^(1/3) ≈ 5e-7 relative for the triple pole, so the
# eigenvalue checks use 1e-5 while the characteristic polynomial is checked to 1e-12.
TRIPLE_POLE_TOL = 1e-5


def error_matrix(eso: DiscreteESO) -> np.ndarray:
    """Error matrix rebuilt from the observer's model and gains, as written in 4.25/4.28."""
    Ad, _, Cd = eso.matrices
    beta = eso.gains
    if eso.form == "current":
        return Ad - np.outer(beta, Cd[0] @ Ad)
    return Ad - np.outer(beta, Cd[0])


def test_thesis_gains_4_39():
    esos = thesis_quadrotor_esos(QuadParams.preset("thesis"))
    assert list(esos) == ["z", "phi", "theta", "psi"]
    for eso in esos.values():
        np.testing.assert_allclose(eso.gains, [0.3624, 5.4153, 27.0258], atol=1e-4)
        assert eso.Ts == 0.01
    np.testing.assert_allclose(
        [e.b0 for e in esos.values()], [1 / 8, 1 / 10, 1 / 10, 1 / 15], rtol=1e-12
    )


def test_zoh_model_matches_4_32():
    Ts, b0 = 0.01, 0.125
    Ad, Bd, Cd = discrete_eso_model(2, b0, Ts)
    np.testing.assert_allclose(Ad, [[1, Ts, Ts**2 / 2], [0, 1, Ts], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(Bd[:, 0], [b0 * Ts**2 / 2, b0 * Ts, 0], atol=1e-15)
    np.testing.assert_array_equal(Cd, [[1, 0, 0]])


@pytest.mark.parametrize("form", ["current", "prediction"])
def test_discrete_error_eigenvalues_equal_z_eso(form):
    Ts = 0.01
    s_eso = 5 * settling_time_pole(2.0)
    z = np.exp(s_eso * Ts)
    eso = DiscreteESO(2, 0.1, Ts, s_eso=s_eso, form=form)
    M = error_matrix(eso)
    np.testing.assert_allclose(M, eso.error_matrix, atol=1e-14)
    np.testing.assert_allclose(np.poly(M), np.poly([z, z, z]), atol=1e-12)
    np.testing.assert_allclose(np.linalg.eigvals(M), z, atol=TRIPLE_POLE_TOL)


def test_prediction_and_current_gains_differ():
    # Same poles, different error matrices (4.25 vs 4.28) → different gains.
    cur = DiscreteESO(2, 1.0, 0.01, s_eso=-15.0, form="current").gains
    pred = DiscreteESO(2, 1.0, 0.01, s_eso=-15.0, form="prediction").gains
    assert not np.allclose(cur, pred, rtol=1e-3)


def test_continuous_gains_and_eigenvalues():
    s = -15.0
    eso = ESO(2, 1.0, s)
    np.testing.assert_allclose(eso.gains, [-3 * s, 3 * s**2, -(s**3)], rtol=1e-14)
    A, _, C = eso.matrices
    M = A - np.outer(eso.gains, C[0])
    np.testing.assert_allclose(np.poly(M), np.poly([s, s, s]), rtol=1e-12)
    # Triple-root sensitivity relative to |s| (see TRIPLE_POLE_TOL).
    np.testing.assert_allclose(np.linalg.eigvals(M), s, atol=TRIPLE_POLE_TOL * abs(s))


@pytest.mark.parametrize("Ts", [0.001, 0.01, 0.05])
@pytest.mark.parametrize("s_eso", [-5.0, -15.0, -60.0])
def test_closed_form_equals_numeric_placement(Ts, s_eso):
    z = np.exp(s_eso * Ts)
    np.testing.assert_allclose(
        discrete_eso_gains(2, Ts, z, "current"),
        discrete_eso_gains_closed_form(z, Ts),
        rtol=1e-9,
    )


@pytest.mark.parametrize("order", [1, 3, 4])
@pytest.mark.parametrize("form", ["current", "prediction"])
def test_numeric_placement_any_order(order, form):
    Ts = 0.01
    z = np.exp(-20.0 * Ts)
    eso = DiscreteESO(order, 2.0, Ts, z_poles=z, form=form)
    assert eso.gains.shape == (order + 1,)
    np.testing.assert_allclose(np.poly(error_matrix(eso)), np.poly([z] * (order + 1)), atol=1e-10)


def test_numeric_placement_distinct_and_complex_poles():
    Ts = 0.02
    poles = [0.5, 0.6 + 0.2j, 0.6 - 0.2j, 0.7]
    eso = DiscreteESO(3, 1.0, Ts, z_poles=poles)
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(error_matrix(eso))), np.sort_complex(poles), atol=1e-9
    )


@pytest.mark.parametrize("order", [1, 2, 3])
def test_continuous_gains_any_order(order):
    poles = -np.arange(1.0, order + 2.0) * 4.0
    beta = eso_gains(order, poles)
    A, _, C = ESO(order, 1.0, poles).matrices
    np.testing.assert_allclose(
        np.sort(np.linalg.eigvals(A - np.outer(beta, C[0])).real), np.sort(poles), rtol=1e-9
    )


def _double_integrator_run(eso: DiscreteESO, f0: float, steps: int) -> np.ndarray:
    """Exact ZOH double integrator ÿ = b0·u + f0 with a known input; returns f̂(k)."""
    Ts, b0 = eso.Ts, eso.b0
    Ad, Bd = discrete_eso_model(2, b0, Ts)[:2]
    x = np.array([0.3, -0.2, f0])  # plant as an ESO model: f is a constant third state
    f_hat = np.empty(steps)
    u_prev = 0.0
    for k in range(steps):
        eso.update(x[0], u_prev)
        f_hat[k] = eso.disturbance
        u = np.sin(0.7 * k * Ts)
        x = Ad @ x + Bd[:, 0] * u
        u_prev = u
    return f_hat


@pytest.mark.parametrize("form", ["current", "prediction"])
def test_discrete_total_disturbance_converges(form):
    Ts, s_eso, f0 = 0.01, -15.0, -2.5
    eso = DiscreteESO(2, 0.1, Ts, s_eso=s_eso, form=form)
    settle = 6.0 / abs(s_eso)  # observer settling time by the rule of 4.22
    k_conv = round(5 * settle / Ts)
    f_hat = _double_integrator_run(eso, f0, k_conv + 20)
    assert abs(f_hat[5] - f0) > 0.1  # it starts wrong …
    np.testing.assert_allclose(f_hat[k_conv:], f0, atol=1e-3 * abs(f0))  # … and converges


def test_continuous_total_disturbance_converges():
    s_eso, b0, f0, h = -30.0, 2.0, 1.5, 1e-3
    eso = ESO(2, b0, s_eso)
    settle = 6.0 / abs(s_eso)

    def rhs(z: np.ndarray, t: float) -> np.ndarray:
        u = np.cos(3.0 * t)
        plant = np.array([z[1], b0 * u + f0])
        return np.concatenate((plant, eso.derivative(z[2:], z[0], u)))

    z = np.array([0.1, 0.0, 0.0, 0.0, 0.0])
    n = round(5 * settle / h)
    for k in range(n):
        t = k * h
        k1 = rhs(z, t)
        k2 = rhs(z + h / 2 * k1, t + h / 2)
        k3 = rhs(z + h / 2 * k2, t + h / 2)
        k4 = rhs(z + h * k3, t + h)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert abs(z[4] - f0) < 1e-3 * abs(f0)
    assert abs(z[2] - z[0]) < 1e-6


def test_update_matches_thesis_equations():
    """Current form equals the one-line (4.27); prediction form equals (4.24)."""
    rng = np.random.default_rng(1)
    Ts, b0 = 0.01, 0.5
    ys, us = rng.normal(size=30), rng.normal(size=30)
    cur = DiscreteESO(2, b0, Ts, s_eso=-20.0, form="current")
    pred = DiscreteESO(2, b0, Ts, s_eso=-20.0, form="prediction")
    Ad, Bd, Cd = cur.matrices
    bc, bp = cur.gains, pred.gains
    A_eso = Ad - np.outer(bc, Cd[0] @ Ad)
    B_eso = Bd[:, 0] - bc * (Cd[0] @ Bd[:, 0])
    x_c = cur.update(ys[0], 0.0)  # first sample: correction of the zero prior
    x_p = pred.update(ys[0], 0.0)
    np.testing.assert_allclose(x_c, bc * ys[0])
    np.testing.assert_allclose(x_p, 0.0)
    for k in range(1, 30):
        x_c_ref = A_eso @ x_c + B_eso * us[k - 1] + bc * ys[k]
        x_p_ref = Ad @ x_p + Bd[:, 0] * us[k - 1] + bp * (ys[k - 1] - x_p[0])
        x_c, x_p = cur.update(ys[k], us[k - 1]), pred.update(ys[k], us[k - 1])
        np.testing.assert_allclose(x_c, x_c_ref, atol=1e-12)
        np.testing.assert_allclose(x_p, x_p_ref, atol=1e-12)


def test_reset_restarts():
    eso = DiscreteESO(2, 1.0, 0.01, s_eso=-20.0, x0=[1.0, 0.0, 0.0])
    first = eso.update(0.5, 0.0)
    eso.update(0.7, 1.0)
    eso.reset()
    np.testing.assert_array_equal(eso.update(0.5, 0.0), first)
    eso.reset([0.0, 0.0, 3.0])
    assert eso.disturbance == 3.0


def test_state_disturbance_is_the_mpc_increment():
    """d = A_d[:2, 2]·f̂ reproduces the true per-step increment of x(k+1) = A x + B u + d."""
    Ts, b0, f0, g = 0.01, 0.125, -0.8, -9.81
    eso = DiscreteESO(2, b0, Ts, s_eso=-15.0)
    _double_integrator_run(eso, f0, 400)
    A2 = np.array([[1.0, Ts], [0.0, 1.0]])
    B2 = b0 * np.array([Ts**2 / 2, Ts])
    x, u = np.array([1.0, 0.5]), 2.0
    # True ZOH step of ÿ = b0·u + f0 over one period.
    x_next = A2 @ x + B2 * u + f0 * np.array([Ts**2 / 2, Ts])
    np.testing.assert_allclose(A2 @ x + B2 * u + eso.state_disturbance(), x_next, atol=1e-8)
    np.testing.assert_allclose(eso.state_disturbance(), B2 / b0 * eso.disturbance, rtol=1e-12)
    # A known part (e.g. gravity in the MPC's affine term) is removed before converting.
    np.testing.assert_allclose(
        eso.state_disturbance(known_acceleration=g),
        np.array([Ts**2 / 2, Ts]) * (eso.disturbance - g),
        rtol=1e-12,
    )


def test_bad_input():
    with pytest.raises(ParameterError, match="Ts"):
        DiscreteESO(2, 1.0, 0.0, s_eso=-10.0)
    with pytest.raises(ParameterError, match="Ts"):
        DiscreteESO(2, 1.0, -0.01, s_eso=-10.0)
    with pytest.raises(ParameterError, match="b0"):
        DiscreteESO(2, 0.0, 0.01, s_eso=-10.0)
    with pytest.raises(ParameterError, match="b0"):
        ESO(2, 0.0, -10.0)
    with pytest.raises(ParameterError, match="T_r"):
        settling_time_pole(0.0)
    with pytest.raises(ParameterError, match="T_r"):
        thesis_quadrotor_esos(QuadParams.preset("thesis"), T_r=-1.0)
    with pytest.raises(ParameterError, match="exactly one"):
        DiscreteESO(2, 1.0, 0.01, s_eso=-10.0, z_poles=0.5)
    with pytest.raises(ParameterError, match="unit circle"):
        DiscreteESO(2, 1.0, 0.01, z_poles=1.0)
    with pytest.raises(ParameterError, match="negative real"):
        ESO(2, 1.0, 5.0)
    with pytest.raises(ParameterError, match="form"):
        DiscreteESO(2, 1.0, 0.01, s_eso=-10.0, form="kalman")
    with pytest.raises(ParameterError, match="order"):
        ESO(0, 1.0, -1.0)
    with pytest.raises(ShapeError, match="poles"):
        ESO(2, 1.0, [-1.0, -2.0])
    with pytest.raises(ParameterError, match="conjugate"):
        eso_gains(1, [-1.0 + 1.0j, -2.0])
    eso = DiscreteESO(2, 1.0, 0.01, s_eso=-10.0)
    with pytest.raises(NonFiniteError, match="y"):
        eso.update(float("nan"), 0.0)
    with pytest.raises(NonFiniteError, match="u_prev"):
        eso.update(0.0, float("inf"))
    with pytest.raises(ShapeError, match="y"):
        eso.update([1.0, 2.0], 0.0)


def _drag_plant_run(
    eso: DiscreteESO, a: float, f0: float, u: float, steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH of ÿ = −a·ẏ + b0·u + f0 under a constant input; returns the ESO estimates."""
    M = np.zeros((4, 4))
    M[0, 1], M[1, 1], M[1, 2], M[1, 3] = 1.0, -a, eso.b0, 1.0
    Phi = scipy.linalg.expm(M * eso.Ts)
    x = np.zeros(2)
    est = np.empty((steps, eso.order + 1))
    for k in range(steps):
        y = x[0] if eso.order == 2 else x[1]
        est[k] = eso.update(y, u if k else 0.0)
        x = Phi[:2, :2] @ x + Phi[:2, 2] * u + Phi[:2, 3] * f0
    return est, x


@pytest.mark.parametrize("order", [1, 2])
def test_drag_in_the_model_removes_the_drag_from_f(order):
    """Issue 10: an ESO without the drag estimates f − (c/m)·v; with it, f itself."""
    Ts, a, b0, f0, u = 0.01, 0.4, 2.0, -0.3, 0.5
    with_drag = DiscreteESO(order, b0, Ts, s_eso=-15.0, drag=a)
    est, x = _drag_plant_run(with_drag, a, f0, u, 4000)
    np.testing.assert_allclose(est[-1, -1], f0, atol=1e-6)
    without = DiscreteESO(order, b0, Ts, s_eso=-15.0)
    est, x = _drag_plant_run(without, a, f0, u, 4000)
    v = x[1]
    assert abs(v) > 1.0  # the plant is moving: the drag matters
    np.testing.assert_allclose(est[-1, -1], f0 - a * v, atol=1e-3 * a * abs(v))


def test_drag_gains_still_place_the_poles():
    Ts, z = 0.01, math.exp(-15.0 * 0.01)
    eso = DiscreteESO(2, 1.0, Ts, z_poles=z, drag=0.5)
    assert not np.allclose(eso.gains, discrete_eso_gains_closed_form(z, Ts), rtol=1e-6)
    np.testing.assert_allclose(np.poly(error_matrix(eso)), np.poly([z, z, z]), atol=1e-12)
    with pytest.raises(ParameterError, match=r"^drag: "):
        DiscreteESO(2, 1.0, Ts, z_poles=z, drag=-0.1)
