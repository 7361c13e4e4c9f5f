"""Rotor-feasible body-input bounds and the centralized allocator
(:mod:`quadmpc.control.allocation`), against independent solvers: CVXPY with Clarabel for
the allocation QP, SciPy's HiGHS linear programs for the ranges of the rotor polytope."""

from __future__ import annotations

import itertools

import cvxpy as cp
import numpy as np
import pytest
import scipy.optimize
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmpc.control.allocation import RotorAllocation
from quadmpc.control.settings import AllocationSettings
from quadmpc.errors import ParameterError
from quadmpc.model import QuadParams, Quadrotor

QUADS = {name: Quadrotor(QuadParams.preset(name)) for name in ("thesis", "crazyflie")}


def _alloc(name: str = "thesis", efficiency=(1.0, 1.0, 1.0, 1.0), **kw) -> RotorAllocation:
    a = RotorAllocation(QUADS[name], AllocationSettings(**kw))
    a.set_efficiency(np.array(efficiency))
    return a


def _random_demand(a: RotorAllocation, rng: np.random.Generator) -> np.ndarray:
    """Body inputs up to 1.5× beyond the rotors' range in every channel."""
    return a.trim + rng.uniform(-1.5, 1.5, 4) * a._half


def _clarabel_allocation(a: RotorAllocation, U: np.ndarray) -> np.ndarray:
    """The allocation QP of :meth:`RotorAllocation.allocate_qp`, written out from its
    docstring and solved by Clarabel."""
    w = cp.Variable(4)
    W = a.settings.channel_weights() / (2 * a._half) ** 2
    cost = cp.sum(cp.multiply(W, cp.square(a.M @ w - U)))
    cost += a.settings.regularization * cp.sum_squares(w - a._w_pref)
    prob = cp.Problem(cp.Minimize(cost), [w >= a.lo, w <= a.hi])
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-14, tol_gap_rel=1e-14, tol_feas=1e-12)
    assert prob.status == cp.OPTIMAL
    return np.asarray(w.value)


@pytest.mark.parametrize(
    ("name", "efficiency"),
    [("thesis", (1, 1, 1, 1)), ("thesis", (0.5, 1, 1, 1)), ("crazyflie", (1, 0.7, 1, 1))],
)
def test_qp_allocator_equals_clarabel_on_random_demands(name, efficiency):
    a = _alloc(name, efficiency)
    rng = np.random.default_rng(11)
    for _ in range(20):
        U = _random_demand(a, rng)
        np.testing.assert_allclose(a.allocate_qp(U), _clarabel_allocation(a, U), atol=1e-6)


def test_qp_allocator_honours_priorities():
    """Beyond the polytope, the error lands on the lowest level: yaw before thrust."""
    a = _alloc()
    U = a.trim + np.array([0.0, 0.0, 0.0, 1.2 * a._half[3]])  # more yaw than deliverable
    w = a.allocate_qp(U)
    err = a.M @ w - U
    assert abs(err[0]) < 1e-3 * a._half[0] and np.all(np.abs(err[1:3]) < 1e-3 * a._half[1:3])
    assert abs(err[3]) > 0.1 * a._half[3]
    # with yaw first and thrust last the roles swap
    b = _alloc(priority=(("tau_z",), ("tau_x", "tau_y"), ("F",)))
    err_b = b.M @ b.allocate_qp(U) - U
    assert abs(err_b[3]) < abs(err[3]) and abs(err_b[0]) > abs(err[0])


def _linprog_range(a: RotorAllocation, chan: int, fixed, U) -> tuple[float, float] | None:
    """min and max of ``(M_e w)[chan]`` over the box with ``(M_e w)[fixed] = U[fixed]``."""
    fixed = list(fixed)
    out = []
    for sign in (1.0, -1.0):
        res = scipy.optimize.linprog(
            sign * a.M[chan],
            A_eq=a.M[fixed] if fixed else None,
            b_eq=U[fixed] if fixed else None,
            bounds=[(a.lo, a.hi)] * 4,
            method="highs",
        )
        if res.status != 0:
            return None
        out.append(float(a.M[chan] @ res.x))
    return out[0], out[1]


@pytest.mark.parametrize("efficiency", [(1, 1, 1, 1), (0.6, 1, 1, 1), (1, 0.3, 0.8, 1)])
def test_channel_ranges_equal_linear_programs(efficiency):
    a = _alloc(efficiency=efficiency)
    rng = np.random.default_rng(3)
    for _ in range(12):
        w = rng.uniform(a.lo, a.hi, 4)
        U = a.M @ w  # deliverable, so that every slice is non-empty
        for fixed, chan in [((), 3), ((0,), 1), ((0, 1, 2), 3), ((0, 3), 2), ((1, 2), 0)]:
            want = _linprog_range(a, chan, fixed, U)
            got = a.channel_range(chan, fixed, U)
            scale = a._half[chan]
            assert want is not None
            np.testing.assert_allclose(got, want, atol=1e-9 * scale)


def _deliverable(a: RotorAllocation, U: np.ndarray, chans) -> bool:
    """Some rotor box point gives ``U[chans]`` exactly (a feasibility LP)."""
    chans = list(chans)
    res = scipy.optimize.linprog(
        np.zeros(4), A_eq=a.M[chans], b_eq=U[chans], bounds=[(a.lo, a.hi)] * 4, method="highs"
    )
    return res.status == 0


@pytest.mark.parametrize("efficiency", [(1, 1, 1, 1), (0.8, 1, 1, 1), (0.5, 1, 1, 1)])
def test_every_corner_of_a_level_box_is_deliverable(efficiency):
    """The roll/pitch box given the thrust: all its corners (so all of it, by convexity)
    come from rotor commands in the box, and it cannot grow along its shape."""
    a = _alloc(efficiency=efficiency)
    for F in a.trim[0] * np.array([0.6, 1.0, 1.2]):
        U = np.array([F, 0.0, 0.0, 0.0])
        lo, hi = a.level_bounds((1, 2), (0,), U)
        assert np.all(hi >= lo)
        if not _deliverable(a, U, (0, 1, 2)):  # no level flight at F: each its own range
            for j, c in enumerate((1, 2)):
                for end in (lo[j], hi[j]):
                    assert _deliverable(a, np.array([F, end, end, 0.0]), (0, c))
            continue
        for corner in itertools.product(*zip(lo, hi, strict=True)):
            assert _deliverable(a, np.array([F, *corner, 0.0]), (0, 1, 2)), (F, corner)
        grown = 1.0 + 1e-3
        c = a.trim[1:3]
        big = c + grown * (hi - c)
        assert not all(
            _deliverable(a, np.array([F, *corner, 0.0]), (0, 1, 2))
            for corner in itertools.product(*zip(2 * c - big, big, strict=True))
        )


def test_mix_is_exact_inside_the_polytope_for_every_mixer():
    a = _alloc(efficiency=(0.7, 1, 1, 1))
    rng = np.random.default_rng(5)
    for mixer in ("clip", "priority", "qp"):
        w = rng.uniform(a.lo + 0.01, a.hi - 0.01, 4)
        got, sat = a.mix(a.M @ w, mixer)
        np.testing.assert_allclose(got, w, atol=1e-12)
        assert not sat.any() and sat.shape == (4,) and sat.dtype == bool
        with pytest.raises(ValueError, match="read-only"):  # one array shared by every
            sat[0] = True  # exact mix: nobody may change it


def test_hover_check_follows_the_rotor_arithmetic():
    """Thesis vehicle ('+' layout, hover at w = 0.7 = w_max·0.7): zero roll and pitch torque
    need e₁w₁ = w₃ and w₂ = w₄, zero yaw torque e₁w₁ + w₃ = w₂ + w₄, so full-attitude hover
    needs e₁ ≥ 0.7; hover at all needs 2·w_max + 2·e₁·w_max ≥ 2.8, e₁ ≥ 0.4."""
    for e, full, some in ((0.75, True, True), (0.65, False, True), (0.41, False, True)):
        check = _alloc(efficiency=(e, 1, 1, 1)).hover_check()
        assert (check.full_attitude, check.yaw_free) == (full, some), (e, check.reason)
    lost = _alloc(efficiency=(0.39, 1, 1, 1)).hover_check()
    assert not lost.yaw_free and "impossible" in lost.reason


@given(
    st.lists(st.sampled_from(["F", "tau_x", "tau_y", "tau_z", "thrust"]), max_size=5),
    st.floats(allow_nan=True, allow_infinity=True),
)
@settings(max_examples=50, deadline=None)
def test_bad_allocation_settings_are_refused(names, reg):
    good = sorted(names) == sorted(["F", "tau_x", "tau_y", "tau_z"])
    try:
        AllocationSettings(priority=(tuple(names),), regularization=reg)
    except ParameterError:
        assert not good or not (np.isfinite(reg) and reg > 0)
    else:
        assert good and np.isfinite(reg) and reg > 0


def test_new_input_bounds_act_like_a_controller_built_with_them():
    """``LinearMPC.set_input_bounds`` (the per-tick rotor bounds) gives the plans of a
    controller constructed with those bounds, with rate bounds and warm starts."""
    from quadmpc.mpc import LinearMPC

    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.005], [0.1]])
    C = np.array([[1.0, 0.0]])
    common = dict(Q=np.eye(1) * 10, R=np.eye(1) * 0.1, du_min=[-0.4], du_max=[0.4])
    moved = LinearMPC(A, B, C, 10, u_min=[-5.0], u_max=[5.0], **common)
    rng = np.random.default_rng(2)
    x, u = np.zeros(2), np.zeros(1)
    for k in range(40):
        lo = rng.uniform(-2.0, -0.2, 1)
        hi = rng.uniform(0.2, 2.0, 1)
        moved.set_input_bounds(lo, hi)
        fresh = LinearMPC(A, B, C, 10, u_min=lo, u_max=hi, **common)
        r = np.array([1.0 if k < 20 else -1.0])
        got, want = moved.solve(x, r, u_prev=u), fresh.solve(x, r, u_prev=u)
        np.testing.assert_allclose(got.u, want.u, atol=1e-8)
        assert lo - 1e-12 <= got.u[0, 0] <= hi + 1e-12
        u = got.u[0]
        x = A @ x + B @ u
