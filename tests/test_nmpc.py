"""The nonlinear MPC baseline (real-time iteration): its discrete model against the plant's
own integrator, its QP against an independent CVXPY + Clarabel solution, agreement with the
linear central MPC near hover (first input and a short flight), and a flight of the
Crazyflie circle beside the central MPC. The contract, bounds and step-response checks
shared by every baseline are in tests/test_baselines.py."""

from __future__ import annotations

import math
from functools import cache

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmpc import simulate
from quadmpc.control.baselines import BaselineSettings, build_baseline
from quadmpc.control.baselines.base import desired_angles, desired_attitude, euler
from quadmpc.model import QuadParams, Quadrotor
from quadmpc.references import make_reference

OFFSET = np.array([0.02, -0.01, 0.01, 0.05, -0.03, 0.02, 0.02, -0.015, 0.01, 0.05, -0.04, 0.03])
"""A state offset from hover: 2 cm, 5 cm/s, 0.02 rad, 0.05 rad/s at most."""


def _hover(psi: float = 0.0):
    return make_reference(
        "step", start=(0.0, 0.0, 1.0), target=(0.0, 0.0, 1.0), start_yaw=psi, target_yaw=psi
    )


@cache
def _controller(vehicle: str, kind: str):
    """One controller per vehicle and kind (the central MPC takes ~1 s to build); every
    use resets it."""
    return build_baseline(QuadParams.preset(vehicle), BaselineSettings(kind))


def _first_inputs(vehicle: str, x: np.ndarray, reference) -> dict[str, np.ndarray]:
    out = {}
    for kind in ("mpc-central", "nmpc"):
        ctrl = _controller(vehicle, kind)
        ctrl.reset(x, 0.0)
        out[kind] = ctrl.update(0.0, x, reference).w
    return out


@pytest.mark.parametrize("vehicle", ["thesis", "x500"])
@pytest.mark.parametrize("psi", [0.0, 0.7])
def test_first_input_agrees_with_the_linear_mpc_near_hover(vehicle, psi):
    """From hover plus :data:`OFFSET` (at headings 0 and 0.7 rad) the first rotor commands
    of the NMPC and the central MPC differ by less than 1.5 % of the central MPC's
    correction from hover (measured 0.5–1.2 % on the thesis vehicle, 0.2–0.6 % on the
    X500 with its motor lag, for a quarter and half of the offset), and the difference is
    the nonlinearity's: it grows with the square of the offset (ratio 4 ± 0.4 from a
    quarter of the offset to half of it; measured 3.98–4.04)."""
    w0 = Quadrotor(QuadParams.preset(vehicle)).hover()[1]
    diffs = []
    for scale in (0.25, 0.5):
        x = np.zeros(12)
        x[2], x[8] = 1.0, psi
        x += scale * OFFSET
        w = _first_inputs(vehicle, x, _hover(psi))
        diff = np.abs(w["nmpc"] - w["mpc-central"]).max()
        assert diff < 0.015 * np.abs(w["mpc-central"] - w0).max()
        diffs.append(diff)
    assert diffs[1] / diffs[0] == pytest.approx(4.0, abs=0.4)


def test_at_a_hover_point_the_first_input_equals_the_linear_mpcs():
    """With only position and heading offsets the linearization is the hover model's
    (rotated), so the two MPCs solve the same QP: equal inputs to round-off."""
    x = np.zeros(12)
    x[0:3], x[8] = [0.02, -0.01, 1.01], 0.3
    w = _first_inputs("x500", x, _hover(0.3))
    np.testing.assert_allclose(w["nmpc"], w["mpc-central"], rtol=0, atol=1e-12)


def test_a_short_flight_agrees_with_the_linear_mpc():
    """A 10 cm step in x and 5 cm in z on the Crazyflie (motor lag), 2 s: the positions
    flown by the NMPC and the central MPC differ by at most 3 % of the x step (measured
    1.2 mm)."""
    params = QuadParams.preset("crazyflie")
    ref = make_reference("step", start=(0.0, 0.0, 1.0), target=(0.1, 0.0, 1.05), time=0.2)
    runs = {
        kind: simulate(params, _controller("crazyflie", kind), ref, duration=2.0, dt=0.005)
        for kind in ("mpc-central", "nmpc")
    }
    gap = np.abs(runs["nmpc"].x[:, 0:3] - runs["mpc-central"].x[:, 0:3]).max()
    assert gap < 0.03 * 0.1


def test_the_discrete_model_is_the_plants_step():
    """Without motor lag (thesis vehicle), ``A_k ξ̄_k + B_k ū_k + e_k`` of the 12 rigid-body
    states is the plant's own RK4 step (:meth:`~quadmpc.model.Quadrotor.step`) from the
    linearization point, and ``A_k``, ``B_k`` are the central differences of that step to
    first order in ``Ts`` (inexact-Jacobian RTI: within 2 %·Ts of the largest entry)."""
    params = QuadParams.preset("thesis")
    quad = Quadrotor(params)
    ctrl = build_baseline(params, BaselineSettings("nmpc"))
    ref = make_reference("step", start=(0.0, 0.0, 1.0), target=(0.5, 0.2, 1.0), time=0.0)
    x = np.zeros(12)
    x[2] = 1.0
    ctrl.reset(x, 0.0)
    for k in range(30):  # a tilted, turning trajectory to linearize along
        ctrl.update(k * ctrl.Ts, x, ref)
        x = quad.step(x, ctrl.command.w, ctrl.Ts)
    xs, us = ctrl.nodes
    A, B, e = ctrl.A, ctrl.B, ctrl.e
    for k in (0, ctrl.N // 2):
        nxt = A[k] @ xs[k] + B[k] @ us[k] + e[k]
        np.testing.assert_allclose(nxt[:12], quad.step(xs[k, :12], us[k], ctrl.Ts), atol=1e-12)
        h = 1e-6
        step = lambda x: quad.step(x, us[k], ctrl.Ts)  # noqa: B023, E731
        J = np.column_stack(
            [(step(xs[k, :12] + h * d) - step(xs[k, :12] - h * d)) / (2 * h) for d in np.eye(12)]
        )
        assert np.abs(A[k][:12, :12] - J).max() < 0.02 * ctrl.Ts * np.abs(J).max()


_COMPONENT = st.floats(-20.0, 20.0)


@given(
    st.lists(st.tuples(_COMPONENT, _COMPONENT, _COMPONENT, st.floats(-7.0, 7.0)), min_size=1,
             max_size=8),
)  # fmt: skip
@settings(max_examples=60, deadline=None)
def test_reference_angles_of_a_horizon_are_the_laws(rows):
    """The stacked reference attitudes the NMPC reads its horizon with are the per-tick
    laws' :func:`desired_attitude` read by :func:`euler`, zero and horizontal forces
    included."""
    data = np.array(rows)
    data[::3, 0:3] = 0.0  # no force: the vertical
    force, yaw = data[:, 0:3], data[:, 3]
    expected = np.array([euler(desired_attitude(f, y)) for f, y in zip(force, yaw, strict=True)])
    np.testing.assert_allclose(desired_angles(force, yaw), expected, atol=1e-9)


def _cvxpy_plan(ctrl) -> np.ndarray:
    """The QP of the latest RTI step, stated on the uncondensed model (states and inputs
    as variables) with explicit slacks, solved by Clarabel."""
    N, n = ctrl.N, ctrl.n
    p = ctrl.quad.params
    xi0 = ctrl.xi0
    X = cp.Variable((N + 1, n))
    U = cp.Variable((N, 4))
    S = cp.Variable((N, 2), nonneg=True)
    w_lin, w_quad = ctrl.soft_weight
    psi = float(xi0[8])
    c, s = math.cos(psi), math.sin(psi)
    T = np.eye(n)
    for a in (0, 3, n - 4):
        T[a : a + 2, a : a + 2] = [[c, s], [-s, c]]
    P = T.T @ ctrl.P @ T
    P = 0.5 * (P + P.T)
    cost = 0
    cons = [X[0] == xi0, U >= p.w_min, U <= p.w_max]
    for k in range(N):
        cons.append(X[k + 1] == ctrl.A[k] @ X[k] + ctrl.B[k] @ U[k] + ctrl.e[k])
        cons += [cp.abs(X[k + 1, 6:8]) <= ctrl.max_tilt + S[k]]
        cost += cp.sum(cp.multiply(ctrl.R, cp.square(U[k] - ctrl.u_ref[k])))
        d = X[k + 1] - ctrl.xi_ref[k + 1]
        cost += cp.quad_form(d, P) if k == N - 1 else cp.sum(cp.multiply(ctrl.Q, cp.square(d)))
    cost += w_lin * cp.sum(S) + w_quad * cp.sum_squares(S)
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    assert prob.status == cp.OPTIMAL
    return U.value


@pytest.mark.parametrize(
    ("vehicle", "roll_rate", "active"), [("thesis", 0.2, "rotor"), ("crazyflie", 0.5, "tilt")]
)
def test_the_rti_qp_is_solved_exactly(vehicle, roll_rate, active):
    """A 1 m step at once from a roll near the tilt bound, rolling further: on the thesis
    vehicle the rotor bounds are active over the horizon, on the Crazyflie the tilt bound;
    the plan DAQP applies at the third RTI step equals the independent solution to 1e-6
    (rotor commands; measured 2e-11 and 3e-12)."""
    params = QuadParams.preset(vehicle)
    quad = Quadrotor(params)
    ctrl = build_baseline(params, BaselineSettings("nmpc"))
    ref = make_reference("step", start=(0.0, 0.0, 1.0), target=(1.0, -0.5, 1.3), time=0.0)
    x = np.zeros(12)
    x[2], x[6], x[9] = 1.0, 0.9 * ctrl.max_tilt, roll_rate
    ctrl.reset(x, 0.0)
    for k in range(3):  # a few ticks: the trajectory is the previous plan, shifted
        ctrl.update(k * ctrl.Ts, x, ref)
        x = quad.step(x, ctrl.command.w, ctrl.Ts)
    plan = ctrl.plan.copy()
    assert ctrl.log.arrays()["status"][-1] == "optimal"
    if active == "tilt":
        assert np.abs(ctrl.predicted[:, 6:8]).max() >= ctrl.max_tilt - 1e-9
    else:
        assert np.mean((plan <= params.w_min + 1e-9) | (plan >= params.w_max - 1e-9)) > 0.5
    np.testing.assert_allclose(plan, _cvxpy_plan(ctrl), atol=1e-6)


def test_it_flies_the_crazyflie_circle():
    """``quadmpc run crazyflie-circle --set controller.architecture=nmpc --set duration=6``:
    completes (motor lag, sensors, wind) with a position RMSE below 0.2 m (measured
    0.106 m, the central MPC's 0.123 m on the same seed) and no rotor-bound violation; same
    seed, same flight."""
    from quadmpc.io.scenario import load_scenario

    def scenario(duration: float):
        overrides = {"duration": duration, "controller.architecture": "nmpc"}
        return load_scenario("crazyflie-circle", overrides)

    res = scenario(6.0).run()
    assert res.termination.value == "completed", res.message
    assert res.metrics["rmse_position"] < 0.2
    assert res.metrics["violation_rotor"] == 0.0
    short = scenario(0.3)
    np.testing.assert_array_equal(short.run().x, short.run().x)
