"""Tests of the linear MPC engine (issue 3): exactness, constraints, fallbacks, errors."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from thesis_loops import DEG

from conftest import reference_solve
from quadmpc.errors import NonFiniteError, ParameterError, ShapeError
from quadmpc.mpc import LinearMPC, SolveStatus


def random_model(rng: np.random.Generator, n: int, m: int, p: int):
    A = rng.standard_normal((n, n))
    A *= rng.uniform(0.5, 1.05) / max(1e-9, np.abs(np.linalg.eigvals(A)).max())
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n))


def simulate(mpc, loop, steps, **solve_kw):
    """Closed loop on the model itself; yields (state, solution) per step."""
    x = loop.x0.copy()
    for _ in range(steps):
        sol = mpc.solve(x, loop.r, loop.d, **solve_kw)
        yield x, sol
        x = loop.A @ x + loop.B @ sol.u0 + (0.0 if loop.d is None else loop.d)


# ------------------------------------------------------------------ unconstrained exactness
@pytest.mark.parametrize("seed", range(4))
def test_unconstrained_equals_closed_form_3_11(seed):
    rng = np.random.default_rng(seed)
    n, m, p, N = 3, 2, 2, 6
    A, B, C = random_model(rng, n, m, p)
    Q = np.diag(rng.uniform(0.5, 2.0, p))
    R = np.diag(rng.uniform(0.1, 1.0, m))
    x0, r = rng.standard_normal(n), rng.standard_normal(p)
    # thesis (3.6)–(3.11) written out: Y = α x + γ U over y_1 … y_N, cost ||Y−Γ||²_Q + ||U||²_R
    alpha = np.vstack([C @ np.linalg.matrix_power(A, k + 1) for k in range(N)])
    gamma = np.zeros((N * p, N * m))
    for k in range(N):
        for j in range(k + 1):
            gamma[k * p : (k + 1) * p, j * m : (j + 1) * m] = (
                C @ np.linalg.matrix_power(A, k - j) @ B
            )
    Qb, Rb = np.kron(np.eye(N), Q), np.kron(np.eye(N), R)
    E = np.tile(r, N) - alpha @ x0
    U = np.linalg.solve(gamma.T @ Qb @ gamma + Rb, gamma.T @ Qb @ E)
    sol = LinearMPC(A, B, C, N, Q, R, u_ref=0.0).solve(x0, r)
    assert sol.status is SolveStatus.OPTIMAL
    np.testing.assert_allclose(sol.u.ravel(), U, rtol=0, atol=1e-9 * max(1.0, np.abs(U).max()))
    J = np.sum((alpha @ x0 + gamma @ U - np.tile(r, N)) ** 2 * np.diag(Qb)) + U @ Rb @ U
    assert sol.cost == pytest.approx(J, rel=1e-9)


@pytest.mark.parametrize("N", [1, 2, 5, 20])
def test_dare_terminal_weight_gives_lqr_input(N, loops):
    loop = loops["outer"]
    A, B, C = loop.A, loop.B, loop.C
    Q, R = np.diag([1.0, 1.0, 50.0]), 100.0 * np.eye(3)
    Qx = C.T @ Q @ C
    P = sla.solve_discrete_are(A, B, Qx, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    mpc = LinearMPC(A, B, C, N, Q, R, P=P)
    rng = np.random.default_rng(N)
    for _ in range(3):
        x, r = rng.standard_normal(5), rng.standard_normal(3)
        x_s, u_s = mpc.steady_state(r)
        u_lqr = u_s - K @ (x - x_s)
        np.testing.assert_allclose(mpc.solve(x, r).u0, u_lqr, rtol=0, atol=1e-9)


def test_steady_state_holds_reference_under_disturbance(loops):
    loop = loops["inner"]
    mpc = LinearMPC(**loop.kwargs())
    x_s, u_s = mpc.steady_state(loop.r, loop.d)
    np.testing.assert_allclose(loop.A @ x_s + loop.B @ u_s + loop.d, x_s, atol=1e-12)
    np.testing.assert_allclose(loop.C @ x_s, loop.r, atol=1e-12)
    # hover: equal rotor commands carrying the weight (DESIGN.md: w = m g / (4 kf))
    np.testing.assert_allclose(u_s, np.full(4, 8.0 * 9.8 / (4 * 28.0)), rtol=1e-12)


# ------------------------------------------------------------------ constrained exactness
@st.composite
def problems(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    n, m, p = draw(st.integers(1, 4)), draw(st.integers(1, 2)), draw(st.integers(1, 2))
    N = draw(st.integers(2, 8))
    Nu = draw(st.integers(1, N))
    A, B, C = random_model(rng, n, m, p)
    kw = {
        "Nu": Nu,
        "u_min": -rng.uniform(0.2, 1.0, m),
        "u_max": rng.uniform(0.2, 1.0, m),
        "x_min": -rng.uniform(0.5, 2.0, n),
        "x_max": rng.uniform(0.5, 2.0, n),
    }
    if draw(st.booleans()):
        kw["du_min"], kw["du_max"] = -0.3, 0.3
    if draw(st.booleans()):
        kw["y_min"], kw["y_max"] = -1.5, 1.5
    if draw(st.booleans()):
        L = rng.standard_normal((n, n))
        kw["P"] = L @ L.T
    Q = np.diag(rng.uniform(0.1, 5.0, p))
    R = np.diag(rng.uniform(0.05, 1.0, m))
    x0 = rng.uniform(-1.5, 1.5, n)
    r = rng.uniform(-1.0, 1.0, (N, p) if draw(st.booleans()) else p)
    d = (
        rng.uniform(-0.1, 0.1, (N, n) if draw(st.booleans()) else n)
        if draw(st.booleans())
        else None
    )
    u_prev = rng.uniform(-0.2, 0.2, m) if draw(st.booleans()) else None
    return (A, B, C, N, Q, R), kw, x0, r, d, u_prev


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problems())
def test_constrained_equals_cvxpy_on_random_problems(problem):
    args, kw, x0, r, d, u_prev = problem
    mpc = LinearMPC(*args, **kw)
    sol = mpc.solve(x0, r, d, u_prev=u_prev)
    assert sol.status is SolveStatus.OPTIMAL and sol.fallback is None
    U_ref, J_ref = reference_solve(mpc, x0, r, d, u_prev)
    span = mpc.u_max - mpc.u_min
    assert np.all(np.abs(sol.u0 - U_ref[0]) <= 1e-5 * span)
    assert sol.cost == pytest.approx(J_ref, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("name", ["pitch", "x", "inner", "outer"])
def test_thesis_loops_equal_cvxpy_along_closed_loop(name, loops):
    loop = loops[name]
    mpc = LinearMPC(**loop.kwargs())
    span = mpc.u_max - mpc.u_min
    active = 0
    for k, (x, sol) in enumerate(simulate(mpc, loop, 30)):
        assert sol.status is SolveStatus.OPTIMAL and sol.fallback is None
        active += sol.iterations > 0
        if k % 5 == 0 or sol.iterations > 0:
            U_ref, J_ref = reference_solve(mpc, x, loop.r, loop.d)
            assert np.all(np.abs(sol.u0 - U_ref[0]) <= 1e-5 * span), k
            assert sol.cost == pytest.approx(J_ref, rel=1e-6, abs=1e-9), k
    assert active > 0  # the scenario does exercise the constraints


def test_osqp_backend_agrees_with_daqp(loops):
    """OSQP's polished solutions are DAQP's. With its default tolerances (1e-8) ADMM
    needs up to 40 000 iterations on these ticks on one CPU and more than its default
    limit of 100 000 on another (an AMD EPYC); at 1e-6 it needs about 33 000 there."""
    loop = loops["pitch"]
    osqp = {"eps_abs": 1e-6, "eps_rel": 1e-6, "iter_limit": 400_000}
    fast = LinearMPC(**loop.kwargs())
    slow = LinearMPC(**loop.kwargs(solver="osqp", solver_options=osqp))
    span = fast.u_max - fast.u_min
    for x, sol in simulate(fast, loop, 25):
        other = slow.solve(x, loop.r, loop.d)
        assert other.status is SolveStatus.OPTIMAL
        assert np.all(np.abs(other.u0 - sol.u0) <= 1e-5 * span)


def test_soft_penalty_is_exact_when_hard_problem_is_feasible(loops):
    """From starts where the hard state bounds are active, the soft plan is the hard plan."""
    loop = loops["pitch"]
    soft, hard = LinearMPC(**loop.kwargs()), LinearMPC(**loop.kwargs(soft=False))
    rng = np.random.default_rng(7)
    compared = active = 0
    for _ in range(80):
        x = rng.uniform(0.95 * hard.x_min, 0.95 * hard.x_max)
        r = rng.uniform(-12, 12, size=1) * DEG  # references beyond the ±10° bound, too
        exact = hard.solve(x, r)
        hard.reset()
        if exact.fallback is not None:  # no admissible plan from this start
            continue
        sol = soft.solve(x, r)
        soft.reset()
        compared += 1
        at_bound = np.isclose(exact.x_pred[1:], hard.x_max, atol=1e-9) | np.isclose(
            exact.x_pred[1:], hard.x_min, atol=1e-9
        )
        active += bool(at_bound.any())
        assert np.abs(sol.slack).max() <= 1e-9
        np.testing.assert_allclose(sol.u, exact.u, atol=1e-7)
    assert compared >= 40 and active >= 10, (compared, active)


# ------------------------------------------------------------------ bounds along closed loops
@pytest.mark.parametrize("name", ["pitch", "inner"])
def test_input_and_rate_bounds_never_violated(name, loops):
    loop = loops[name]
    du = 0.1 * (loop.options["u_max"] - np.asarray(loop.options["u_min"]))
    mpc = LinearMPC(**loop.kwargs(du_min=-du, du_max=du))
    prev = None
    rng = np.random.default_rng(1)
    x = loop.x0.copy()
    for _ in range(60):
        sol = mpc.solve(x, loop.r, loop.d)
        assert np.all(sol.u >= mpc.u_min - 1e-9) and np.all(sol.u <= mpc.u_max + 1e-9)
        if prev is not None:
            step = sol.u0 - prev
            assert np.all(step >= -du - 1e-9) and np.all(step <= du + 1e-9)
        prev = sol.u0
        # plant with mismatch: the controller keeps meeting changed situations
        x = 1.02 * (loop.A @ x) + loop.B @ sol.u0 + (0 if loop.d is None else loop.d)
        x += 1e-3 * rng.standard_normal(x.size)


def test_rate_bound_uses_previous_input_and_reset_forgets_it(loops):
    loop = loops["pitch"]
    mpc = LinearMPC(**loop.kwargs(du_min=-0.5, du_max=0.5))
    first = mpc.solve(loop.x0, loop.r)
    assert first.u0[0] > 0.5  # no rate bound on the first step without a previous input
    second = mpc.solve(loop.x0, loop.r)
    assert abs(second.u0[0] - first.u0[0]) <= 0.5 + 1e-9
    explicit = mpc.solve(loop.x0, loop.r, u_prev=[-5.0])
    assert explicit.u0[0] <= -4.5 + 1e-9
    mpc.reset()
    assert mpc.solve(loop.x0, loop.r).u0[0] == pytest.approx(first.u0[0], abs=1e-12)


def test_reset_rebuilds_the_solver_only_once_it_has_solved(loops):
    # a loop whose solves all took the unconstrained fast path keeps its solver workspace
    # through a reset (rebuilding it is most of a reset); one that solved a QP gets a new
    # one, and then gives exactly what a new controller gives
    loop = loops["pitch"]
    r = np.atleast_1d(np.asarray(loop.r, float))
    mpc = LinearMPC(**loop.kwargs())
    x_s, _ = mpc.steady_state(r, None)
    for dx in (0.0, 0.01, -0.01):  # near the target: nothing active
        mpc.step(x_s + dx, r)
        assert mpc._unconstrained and mpc.iterations == 0
    backend = mpc._backend
    mpc.reset()
    assert mpc._backend is backend
    states = [np.zeros(2), x_s + 0.01, np.array([0.3, -0.2]), np.zeros(2)]
    first = [mpc.step(x, r).copy() for x in states]  # the first from rest: a QP (6 iterations)
    mpc.reset()
    assert mpc._backend is not backend
    fresh = LinearMPC(**loop.kwargs())
    for x, u in zip(states, first, strict=True):
        np.testing.assert_array_equal(mpc.step(x, r), fresh.step(x, r))
        np.testing.assert_array_equal(fresh.plan[0], u)


# ------------------------------------------------------------------ soft / hard start outside
def test_soft_state_bounds_started_outside(loops):
    loop = loops["pitch"]
    mpc = LinearMPC(**loop.kwargs())
    x = np.array([0.3, 0.4])  # 17° and 23 °/s: outside |θ| <= 10°, |θ̇| <= 15°/s
    sol = mpc.solve(x, loop.r)
    assert sol.status is SolveStatus.OPTIMAL and sol.fallback is None
    assert sol.slack.shape == (10, 2) and sol.slack.max() > 1e-3
    assert np.all(np.abs(sol.u) <= mpc.u_max + 1e-12)
    assert mpc.fallback_count == 0


def test_hard_state_bounds_started_outside_fall_back(loops):
    loop = loops["pitch"]
    mpc = LinearMPC(**loop.kwargs(soft=False))
    x = np.array([0.3, 0.4])
    sol = mpc.solve(x, loop.r)
    assert sol.status is SolveStatus.INFEASIBLE
    assert "infeasible" in sol.fallback and "saturated" in sol.fallback
    assert mpc.fallback_count == 1
    assert np.isfinite(sol.u0).all() and np.all(np.abs(sol.u) <= mpc.u_max + 1e-12)


def test_osqp_stopped_by_its_iteration_limit_reports_it(loops):
    """Whether OSQP calls it "maximum iterations reached" or "solved inaccurate" (within
    its relaxed tolerances only), a solve stopped by the limit is an iteration limit."""
    loop = loops["pitch"]
    mpc = LinearMPC(**loop.kwargs(solver="osqp", solver_options={"iter_limit": 25}))
    states = [x for x, _ in simulate(LinearMPC(**loop.kwargs()), loop, 10)]
    statuses = [mpc.solve(x, loop.r, loop.d).status for x in states]
    assert SolveStatus.ITERATION_LIMIT in statuses, statuses
    assert set(statuses) <= {SolveStatus.OPTIMAL, SolveStatus.ITERATION_LIMIT}, statuses


def test_fallback_applies_previous_plan_shifted(loops):
    loop = loops["pitch"]
    mpc = LinearMPC(**loop.kwargs(soft=False))
    good = mpc.solve(loop.x0, loop.r)
    bad = mpc.solve(np.array([0.3, 0.4]), loop.r)
    assert "shifted" in bad.fallback
    np.testing.assert_array_equal(bad.u0, good.u[1])
    np.testing.assert_array_equal(bad.u[:-1], good.u[1:])
    assert mpc.fallback_count == 1


def test_iteration_limit_falls_back(loops):
    loop = loops["inner"]
    mpc = LinearMPC(**loop.kwargs(solver_options={"iter_limit": 1}))
    sol = mpc.solve(loop.x0, loop.r, loop.d)
    assert sol.status is SolveStatus.ITERATION_LIMIT
    assert "iteration_limit" in sol.fallback and mpc.fallback_count == 1
    _, u_s = mpc.steady_state(loop.r, loop.d)
    np.testing.assert_allclose(sol.u0, np.clip(u_s, 0.0, 1.0))


def test_nonfinite_data_raise_or_fall_back(loops):
    loop = loops["pitch"]
    x_bad = np.array([np.nan, 0.0])
    with pytest.raises(NonFiniteError, match="x"):
        LinearMPC(**loop.kwargs()).solve(x_bad, loop.r)
    with pytest.raises(NonFiniteError, match="d"):
        LinearMPC(**loop.kwargs()).solve(loop.x0, loop.r, d=[0.0, np.inf])
    mpc = LinearMPC(**loop.kwargs(on_nonfinite="fallback", du_min=-1.0, du_max=1.0))
    mpc.solve(loop.x0, loop.r)
    sol = mpc.solve(x_bad, [np.nan])
    assert sol.status is SolveStatus.NON_FINITE and "non-finite x, r" in sol.fallback
    assert np.isfinite(sol.u0).all() and np.all(np.abs(sol.u0) <= 5.6)
    assert mpc.fallback_count == 1


# ------------------------------------------------------------------ offset-free tracking
def test_offset_free_with_known_constant_disturbance(loops):
    loop = loops["inner"]
    mpc = LinearMPC(**loop.kwargs(Q=np.diag([50.0, 150.0, 150.0, 10.0])))
    d = loop.d + np.array([0.0, 0.0, 0.0, 0.0, 0.01, -0.02, 0.005])  # gravity + torques
    x = loop.x0.copy()
    for _ in range(300):
        x = loop.A @ x + loop.B @ mpc.solve(x, loop.r, d).u0 + d
    assert np.abs(loop.C @ x - loop.r).max() < 1e-6
    # the thesis' ||u||² cost (u_ref = 0) leaves an offset against gravity (erratum 7)
    thesis = LinearMPC(**loop.kwargs(u_ref=0.0))
    x = loop.x0.copy()
    for _ in range(300):
        x = loop.A @ x + loop.B @ thesis.solve(x, loop.r, d).u0 + d
    assert np.abs(loop.C @ x - loop.r).max() > 1e-2


def test_preview_reference_matches_constant_reference(loops):
    loop = loops["x"]
    mpc = LinearMPC(**loop.kwargs())
    a = mpc.solve(loop.x0, loop.r)
    b = mpc.solve(loop.x0, np.tile(loop.r, (30, 1)), d=np.zeros((30, 2)))
    np.testing.assert_allclose(a.u, b.u, atol=1e-10)
    assert a.x_pred.shape == (31, 2) and a.y_pred.shape == (31, 1) and a.u.shape == (30, 1)


# ------------------------------------------------------------------ errors
def test_errors_name_expected_and_actual_shapes():
    A, B, C = np.eye(2), np.ones((2, 1)), np.array([[1.0, 0.0]])
    with pytest.raises(ShapeError, match=r"expected shape \(2, 2\), got \(2, 3\)"):
        LinearMPC(np.ones((2, 3)), B, C, 5, 1.0, 1.0)
    with pytest.raises(ShapeError, match=r"B: expected shape \(2, any\), got \(3, 1\)"):
        LinearMPC(A, np.ones((3, 1)), C, 5, 1.0, 1.0)
    with pytest.raises(ShapeError, match=r"Q: expected shape \(1, 1\)"):
        LinearMPC(A, B, C, 5, np.eye(2), 1.0)
    with pytest.raises(ShapeError, match=r"u_min: expected shape \(1\), got \(2,\)"):
        LinearMPC(A, B, C, 5, 1.0, 1.0, u_min=[0.0, 0.0])
    mpc = LinearMPC(A, B, C, 5, 1.0, 1.0)
    with pytest.raises(ShapeError, match=r"x: expected shape \(2\), got \(3,\)"):
        mpc.solve(np.zeros(3), 0.0)
    with pytest.raises(ShapeError, match=r"r: expected shape \(1\) or \(5, 1\), got \(4, 1\)"):
        mpc.solve(np.zeros(2), np.zeros((4, 1)))


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"R": 0.0}, ParameterError, "R: must be positive definite"),
        ({"R": [[1.0, 2.0], [2.0, 1.0]]}, ParameterError, "R: must be positive definite"),
        ({"Q": -1.0}, ParameterError, "Q: must be positive semidefinite"),
        ({"A": [[np.nan]]}, NonFiniteError, "A"),
        ({"u_min": [0.0, 1.0], "u_max": -0.5}, ParameterError, r"u_min\[0\] = 0.0 is above u_max"),
        ({"x_min": [np.nan]}, NonFiniteError, "x_min"),
        ({"du_min": 0.1}, ParameterError, "du_min <= 0 <= du_max"),
        ({"N": 0}, ParameterError, "N: expected 1 <= N"),
        ({"Nu": 6}, ParameterError, "Nu: expected 1 <= Nu <= 5"),
        ({"solver": "quadprog"}, ParameterError, "solver: expected one of"),
        ({"solver_options": {"nonsense": 1}}, ParameterError, "solver_options"),
        ({"on_nonfinite": "ignore"}, ParameterError, "on_nonfinite"),
    ],
)
def test_invalid_construction_is_rejected(kwargs, error, match):
    base = {"A": [[1.0]], "B": [[1.0, 0.5]], "C": [[1.0]], "N": 5, "Q": 1.0, "R": np.eye(2)}
    base.update(kwargs)
    with pytest.raises(error, match=match):
        LinearMPC(**base)


@pytest.mark.parametrize("u_prev", [-50.0, -6.5, 6.5, 50.0])
def test_previous_input_beyond_the_bounds_still_gives_an_admissible_input(loops, u_prev):
    loop = loops["pitch"]
    mpc = LinearMPC(**loop.kwargs(du_min=-0.5, du_max=0.5))
    sol = mpc.solve(loop.x0, loop.r, u_prev=[u_prev])
    edge = np.clip(u_prev, mpc.u_min, mpc.u_max)
    np.testing.assert_allclose(sol.u0, edge)  # the input bound nearest the rate-limited move
    for _ in range(30):  # and the loop never leaves the box afterwards
        sol = mpc.solve(loop.x0, loop.r)
        assert np.all(sol.u >= mpc.u_min) and np.all(sol.u <= mpc.u_max)


def test_infinite_bound_on_the_wrong_side_rejected(loops):
    loop = loops["pitch"]
    with pytest.raises(ParameterError, match="u_min"):
        LinearMPC(**loop.kwargs(u_min=np.inf, u_max=np.inf))
    with pytest.raises(ParameterError, match="x_max"):
        LinearMPC(**loop.kwargs(x_max=[-np.inf, 1.0]))


def test_solution_plan_is_not_shared_with_the_controller(loops):
    loop = loops["pitch"]
    mpc = LinearMPC(**loop.kwargs())
    sol = mpc.solve(loop.x0, loop.r)
    sol.u[:] = 1e6  # a caller scribbling on the record must not change the fallback plan
    assert np.all(np.abs(mpc.plan) <= mpc.u_max)
