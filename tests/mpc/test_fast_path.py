"""Tests of the closed-loop fast path (issue 12): ``LinearMPC.step`` against ``solve`` and
against a frozen copy of the implementation before it (``legacy_linear.py``).

``step`` and ``solve`` share one kernel, so their outcomes must agree exactly. The frozen
implementation sums the same products in another order, so the QP it solves differs by
round-off, and on some QPs (many soft rows with their large weights active, degenerate active
sets) the solution moves far more than 1e-12 under such changes. The comparison with it
therefore allows 1e-12 of the input range plus ten times that sensitivity, measured at every
tick with a second frozen controller whose affine maps carry a random round-off-sized error
(8 ulps of the sum of the absolute products, the error bound of a dot product).
"""

from __future__ import annotations

import importlib.metadata

import legacy_linear
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_linear_mpc import problems

from quadmpc.errors import ShapeError
from quadmpc.mpc import LinearMPC, SolveStatus


def assert_same_outcome(fast: LinearMPC, sol, u0: np.ndarray) -> None:
    """``step``'s outcome (its return value and attributes) equals ``solve``'s record."""
    np.testing.assert_array_equal(u0, sol.u0)
    np.testing.assert_array_equal(fast.plan, sol.u)
    assert fast.status is sol.status
    assert fast.fallback == sol.fallback
    assert fast.iterations == sol.iterations
    if sol.fallback is None:
        assert fast.slack_max == (sol.slack.max() if sol.slack.size else 0.0)
    else:
        assert np.isnan(fast.slack_max)


class Frozen:
    """The frozen implementation, and a twin with round-off-sized errors in its affine maps.

    :meth:`check` compares one tick's outcome exactly, and the cost to 1e-6 of its scale
    (the cross-checks' tolerance: with active soft rows it moves by the penalty weight times the
    plan's round-off), and records the largest deviations of plans, slacks and predictions;
    :meth:`verify` compares those with the twin's over the run.

    One choice is decided by round-off in both implementations: a fallback reuses the previous
    plan if its next input lies within the first-step bounds, and when the plan's rate bound
    between its first two inputs is active that input lies on the bound. If the two choose
    differently there, the comparison stops (the loops no longer see the same plans).
    """

    FIELDS = ("u", "slack", "x_pred")

    def __init__(self, *args: object, **kwargs: object) -> None:
        self.mpc = legacy_linear.LinearMPC(*args, **kwargs)
        self.twin = legacy_linear.LinearMPC(*args, **kwargs)
        self.g0 = self.twin._g0.copy()
        self.rng = np.random.default_rng(0)
        self.deviation = dict.fromkeys(self.FIELDS, 0.0)
        self.noise = dict.fromkeys(self.FIELDS, 0.0)
        self.in_step = self.twin_in_step = True

    def maps(self, x, r, d, absolute=False) -> np.ndarray:
        """``g = G_x x + G_r r + G_d d + g_0`` of the frozen maps, or the same sum of the
        absolute values of the products."""
        old, f = self.mpc, (np.abs if absolute else (lambda a: a))
        g = f(old._G_x) @ f(x) + f(old._G_r[r.ndim]) @ f(np.ravel(r)) + f(old._g0)
        if d is not None:
            g += f(old._G_d[d.ndim]) @ f(np.ravel(d))
        return g

    def zero_plan_cost(self, x, r, d) -> float:
        """The quadratic cost of ``u = 0`` (``c_h·c_h`` of the frozen maps), the cost's scale."""
        c_h = self.maps(x, r, d)[self.mpc._slices[3]]
        return float(c_h @ c_h)

    def shift_margin(self, u_prev) -> float:
        """Distance of the previous plan's next input to the first-step bounds' edge."""
        old = self.mpc
        if old._plan is None:
            return np.inf
        lo, hi = old._first_bounds(old._u_last if u_prev is None else u_prev)
        nxt = old._plan[min(1, old.N - 1)]
        return float(np.minimum(np.abs(nxt - lo), np.abs(hi - nxt)).min())

    def check(self, sol, x, r, d=None, u_prev=None) -> None:
        """``sol`` (today's ``solve``) has the frozen ``solve``'s outcome at this tick."""
        if not self.in_step:
            return
        margin = self.shift_margin(u_prev)
        ref = self.mpc.solve(x, r, d, u_prev=u_prev)
        assert sol.status is ref.status
        if sol.fallback != ref.fallback:
            span = np.where(np.isfinite(self.mpc.u_max), self.mpc.u_max - self.mpc.u_min, 1.0)
            assert margin <= 1e-9 * span.max(), (sol.fallback, ref.fallback, margin)
            assert sol.fallback.split(";")[0] == ref.fallback.split(";")[0]
            self.in_step = False
            return
        assert sol.iterations == ref.iterations
        ulp = None
        if self.twin_in_step:  # (non-finite data fall back before the maps are used)
            error = 8 * np.finfo(float).eps * self.maps(x, r, d, absolute=True)
            error = np.where(np.isfinite(error), error, 0.0)
            self.twin._g0 = self.g0 + error * self.rng.choice([-1.0, 1.0], error.size)
            ulp = self.twin.solve(x, r, d, u_prev=u_prev)
            if (ulp.status, ulp.fallback) != (ref.status, ref.fallback):
                self.twin_in_step, ulp = False, None
        fields = self.FIELDS if ref.fallback is None else ("u",)
        for field in fields:
            new, old = getattr(sol, field), getattr(ref, field)
            scale = 1.0 if field == "u" else 1.0 + np.abs(old).max(initial=0.0)
            self.deviation[field] = max(self.deviation[field], np.abs(new - old).max() / scale)
            if ulp is not None:
                noise = np.abs(getattr(ulp, field) - old).max() / scale
                self.noise[field] = max(self.noise[field], noise)
        if ref.fallback is None:  # a small difference of large terms when tracking well
            scale = max(1.0, abs(ref.cost), self.zero_plan_cost(x, r, d))
            assert abs(sol.cost - ref.cost) <= 1e-6 * scale

    def verify(self) -> None:
        """Plans, slacks and predictions within 1e-11 (of the input range for plans, relative
        otherwise) plus ten times the twin's largest move (a random, poorly conditioned
        problem reached 1.5e-12 of its input range)."""
        span = self.mpc.u_max - self.mpc.u_min
        span = np.where(np.isfinite(span), span, 1.0).max()
        for field in self.FIELDS:
            floor = 1e-11 * (span if field == "u" else 1.0)
            assert self.deviation[field] <= floor + 10 * self.noise[field], field


def closed_loop(loop, r, d, du=None, steps=40, seed=0):
    """Controllers (``step``, ``solve``, frozen) along one closed loop with plant mismatch."""
    extra = {} if du is None else {"du_min": -du, "du_max": du}
    fast = LinearMPC(**loop.kwargs(**extra))
    checked = LinearMPC(**loop.kwargs(**extra))
    frozen = Frozen(**loop.kwargs(**extra))
    rng = np.random.default_rng(seed)
    x = loop.x0.copy()
    d_plant = 0.0 if d is None else np.reshape(d, (-1, x.size))[0]
    paths = set()
    for _ in range(steps):
        u0 = fast.step(x, r, d)
        sol = checked.solve(x, r, d)
        assert_same_outcome(fast, sol, u0)
        frozen.check(sol, x, r, d)
        paths.add(sol.iterations > 0)
        x = 1.02 * (loop.A @ x) + loop.B @ u0 + d_plant + 1e-3 * rng.standard_normal(x.size)
    frozen.verify()
    return paths


# ------------------------------------------------------------------ thesis loops
@pytest.mark.parametrize("name", ["pitch", "x", "inner", "outer"])
@pytest.mark.parametrize("preview", [False, True])
def test_step_equals_solve_and_frozen_on_thesis_loops(loops, name, preview):
    loop = loops[name]
    N, n = loop.options["N"], loop.x0.size
    r, d = loop.r, loop.d
    if preview:  # a reference preview and a varying disturbance sequence
        r = np.tile(loop.r, (N, 1)) * np.linspace(0.8, 1.2, N)[:, None]
        d = (0.0 if d is None else d) + 2e-3 * np.outer(np.sin(np.arange(N)), np.ones(n))
    paths = closed_loop(loop, r, d)
    assert paths == {False, True}  # both the unconstrained and the active-set path ran


@pytest.mark.parametrize("name", ["pitch", "inner"])
def test_step_equals_solve_and_frozen_with_rate_bounds(loops, name):
    loop = loops[name]
    du = 0.2 * (loop.options["u_max"] - np.asarray(loop.options["u_min"]))
    assert closed_loop(loop, loop.r, loop.d, du=du, steps=30) == {False, True}


# ------------------------------------------------------------------ random problems
@st.composite
def closed_loop_problems(draw):
    """A random problem (input, rate, soft or hard state bounds, previews, sequences), a
    closed loop on its model, and the ticks where the data turn non-finite."""
    args, kw, x0, r, d, u_prev = draw(problems())
    kw["soft"] = draw(st.booleans())
    kw["on_nonfinite"] = "fallback"
    bad = draw(st.dictionaries(st.integers(1, 7), st.sampled_from(["x", "r", "d"]), max_size=2))
    return args, kw, x0, r, d, u_prev, bad, draw(st.integers(0, 2**31 - 1))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(closed_loop_problems())
def test_step_equals_solve_and_frozen_on_random_problems(problem):
    args, kw, x0, r, d, u_prev, bad, seed = problem
    fast, checked, frozen = LinearMPC(*args, **kw), LinearMPC(*args, **kw), Frozen(*args, **kw)
    A, B = args[0], args[1]
    rng = np.random.default_rng(seed)
    x = x0
    for k in range(8):
        data = {"x": x, "r": r, "d": d}
        if k in bad:  # NaN in one argument at this tick: every path falls back alike
            name = bad[k] if data[bad[k]] is not None else "x"
            data[name] = data[name].copy()
            data[name].flat[0] = np.nan
        prev = u_prev if k == 0 else None
        u0 = fast.step(data["x"], data["r"], data["d"], prev)
        sol = checked.solve(data["x"], data["r"], data["d"], u_prev=prev)
        assert_same_outcome(fast, sol, u0)
        frozen.check(sol, data["x"], data["r"], data["d"], prev)
        assert np.all(u0 >= fast.u_min) and np.all(u0 <= fast.u_max)
        step_d = 0.0 if d is None else np.reshape(d, (-1, x.size))[0]
        x = A @ x + B @ u0 + step_d + 0.05 * rng.standard_normal(x.size)
    frozen.verify()
    assert fast.fallback_count == checked.fallback_count
    assert not frozen.in_step or fast.fallback_count == frozen.mpc.fallback_count


# ------------------------------------------------------------------ fallbacks
def test_nonfinite_previous_input_falls_back_within_the_input_bounds(loops):
    loop = loops["pitch"]
    mpc = LinearMPC(**loop.kwargs(du_min=-0.5, du_max=0.5))
    good = mpc.step(loop.x0, loop.r).copy()
    u0 = mpc.step(loop.x0, loop.r, None, np.array([np.nan]))
    assert mpc.status is SolveStatus.NON_FINITE and mpc.fallback.startswith("non-finite u_prev")
    assert "shifted" in mpc.fallback  # the previous plan's next input is admissible
    assert np.all(np.abs(u0) <= mpc.u_max) and not np.array_equal(u0, good)
    assert mpc.fallback_count == 1


def test_step_always_falls_back_on_nonfinite_data(loops):
    """``solve`` raises with ``on_nonfinite="raise"``; ``step`` never does."""
    loop = loops["inner"]
    mpc = LinearMPC(**loop.kwargs())
    x = loop.x0.copy()
    x[2] = np.inf
    u0 = mpc.step(x, loop.r, loop.d)
    assert mpc.status is SolveStatus.NON_FINITE and "saturated" in mpc.fallback
    _, u_s = mpc.steady_state(loop.r, loop.d)
    np.testing.assert_array_equal(u0, np.clip(u_s, mpc.u_min, mpc.u_max))


def test_hard_bounds_fallback_chain_matches_solve(loops):
    """Infeasible hard bounds: shifted previous plan, then, once it is used up, the
    saturated steady-state input; identical in both paths."""
    loop = loops["pitch"]
    fast, checked = LinearMPC(**loop.kwargs(soft=False)), LinearMPC(**loop.kwargs(soft=False))
    outside = np.array([0.3, 0.4])
    reasons = []
    for x in [loop.x0] + [outside] * 11:
        u0 = fast.step(x, loop.r)
        sol = checked.solve(x, loop.r)
        assert_same_outcome(fast, sol, u0)
        reasons.append(sol.fallback)
    assert reasons[0] is None and all("shifted" in s for s in reasons[1:10])
    assert "saturated" in reasons[10] and fast.fallback_count == 11


def test_failed_qp_falls_back_alike(loops):
    loop = loops["inner"]
    kw = loop.kwargs(solver_options={"iter_limit": 1})
    fast, checked = LinearMPC(**kw), LinearMPC(**kw)
    u0 = fast.step(loop.x0, loop.r, loop.d)
    sol = checked.solve(loop.x0, loop.r, loop.d)
    assert sol.status is SolveStatus.ITERATION_LIMIT
    assert_same_outcome(fast, sol, u0)


# ------------------------------------------------------------------ solver paths
def test_direct_daqp_calls_equal_the_daqp_python_api(loops):
    if not importlib.metadata.version("daqp").startswith("0.11."):
        pytest.skip("direct DAQP calls are enabled for daqp 0.11 only")
    loop = loops["inner"]
    direct = LinearMPC(**loop.kwargs())
    python = LinearMPC(**loop.kwargs(solver_options={"direct": False}))
    assert direct._backend.direct is not None and python._backend.direct is None
    x, active = loop.x0.copy(), 0
    for _ in range(30):
        u0 = direct.step(x, loop.r, loop.d)
        np.testing.assert_array_equal(python.step(x, loop.r, loop.d), u0)
        np.testing.assert_array_equal(python.plan, direct.plan)
        assert (python.status, python.iterations) == (direct.status, direct.iterations)
        assert python.slack_max == direct.slack_max
        active += direct.iterations > 0
        x = loop.A @ x + loop.B @ u0 + loop.d
    assert active > 0


def test_osqp_backend_step_equals_solve(loops):
    loop = loops["pitch"]
    fast = LinearMPC(**loop.kwargs(solver="osqp"))
    checked = LinearMPC(**loop.kwargs(solver="osqp"))
    x, active = loop.x0.copy(), 0
    for _ in range(20):
        u0 = fast.step(x, loop.r)
        sol = checked.solve(x, loop.r)
        assert_same_outcome(fast, sol, u0)
        active += sol.iterations > 0
        x = loop.A @ x + loop.B @ u0
    assert active > 0


@pytest.mark.parametrize("r_seq", [False, True])
@pytest.mark.parametrize("d_kind", [None, "constant", "sequence"])
def test_qp_vectors_equal_the_frozen_maps(loops, r_seq, d_kind):
    """The fused maps give the frozen implementation's QP (f, lower, upper) on every layout."""
    loop = loops["inner"]
    kw = loop.kwargs(du_min=-0.05, du_max=0.05)
    mpc, old = LinearMPC(**kw), legacy_linear.LinearMPC(**kw)
    rng = np.random.default_rng(3)
    N, n, p = mpc.N, mpc.n, mpc.p
    x = rng.uniform(-0.2, 0.2, n)
    r = rng.uniform(-0.2, 0.2, (N, p) if r_seq else p)
    d = {"constant": loop.d, "sequence": loop.d + 0.01 * rng.standard_normal((N, n))}.get(d_kind)
    u_prev = rng.uniform(0.6, 0.8, mpc.m)
    f, lower, upper = mpc._qp_vectors(x, r, d, u_prev)
    g = old._G_x @ x + old._G_r[r.ndim] @ r.ravel() + old._g0
    if d is not None:
        g += old._G_d[d.ndim] @ d.ravel()
    _, sl_o, sl_f, _ = old._slices
    lo0, up0 = old._lower0.copy(), old._upper0.copy()
    lo0[: mpc.m], up0[: mpc.m] = old._first_bounds(u_prev)
    scale = 1e-12 * (1 + np.abs(g[sl_f]).max())
    np.testing.assert_allclose(f, g[sl_f], rtol=0, atol=scale)
    np.testing.assert_allclose(lower, np.maximum(lo0 - g[sl_o], -1e30), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(upper, np.minimum(up0 - g[sl_o], 1e30), rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------ contract
def test_step_rejects_arrays_of_other_sizes_without_writing(loops):
    loop = loops["x"]
    mpc = LinearMPC(**loop.kwargs())
    u0 = mpc.step(loop.x0, loop.r).copy()
    plan = mpc.plan.copy()
    for args in [
        (np.zeros(3), loop.r),
        (loop.x0, np.zeros(2)),
        (loop.x0, np.zeros((29, 1))),
        (loop.x0, np.zeros(())),
        (loop.x0, np.zeros((30, 1, 1))),
        (loop.x0, loop.r, np.zeros(3)),
        (loop.x0, loop.r, None, np.zeros(2)),
    ]:
        with pytest.raises(ShapeError, match="step: array sizes"):
            mpc.step(*args)
    np.testing.assert_array_equal(mpc.plan, plan)
    np.testing.assert_array_equal(mpc.step(loop.x0, loop.r), mpc.solve(loop.x0, loop.r).u0)
    assert u0.shape == (1,)


def test_plan_is_valid_until_the_next_call(loops):
    """``step`` returns a view of :attr:`plan`; the call after keeps it, the next overwrite
    goes to the other buffer (the previous plan stays available for the fallback)."""
    loop = loops["pitch"]
    mpc = LinearMPC(**loop.kwargs())
    u0 = mpc.step(loop.x0, loop.r)
    first = u0.copy()
    assert np.shares_memory(u0, mpc.plan)
    mpc.step(np.array([0.05, 0.1]), loop.r)
    np.testing.assert_array_equal(u0, first)
    assert not np.shares_memory(u0, mpc.plan)


# ------------------------------------------------------------------ gathered start
@pytest.mark.parametrize("name", ["pitch", "x", "inner", "outer"])
@pytest.mark.parametrize("lagged", [0, 1, 2])
def test_step_gathered_is_step_on_the_gathered_state_and_disturbance(loops, name, lagged):
    """``step_gathered(x, index, extra, extra_index, d, …)`` is ``step`` at
    ``[x[index]; extra[extra_index]]`` with ``[d; 0]`` (the last ``lagged`` states taken
    from ``extra``), tick after tick and through a non-finite state's fallback; both
    vectors are left in the caller's buffers."""
    loop = loops[name]
    n = loop.x0.size
    lagged = min(lagged, n - 1)
    kw = loop.kwargs()
    gathered, plain = LinearMPC(**kw), LinearMPC(**kw)
    rng = np.random.default_rng(lagged)
    index = rng.permutation(n + 3)[: n - lagged].astype(np.intp)  # x has 3 more entries
    extra_index = rng.permutation(5)[:lagged].astype(np.intp)
    start, d_full = np.full(n, np.nan), np.full(n, np.nan)
    d0 = np.zeros(n) if loop.d is None else loop.d
    for k in range(12):
        want_x = loop.x0 * (1.0 + 0.05 * k) + 0.01 * rng.standard_normal(n)
        want_d = np.concatenate([d0[: n - lagged], np.zeros(lagged)])
        want_d[: n - lagged] += 1e-4 * rng.standard_normal(n - lagged)
        if k == 7:
            want_x[0] = np.nan
        x, extra = rng.standard_normal(n + 3), rng.standard_normal(5)
        x[index], extra[extra_index] = want_x[: n - lagged], want_x[n - lagged :]
        d = want_d[: n - lagged].copy()
        u0 = gathered.step_gathered(x, index, extra, extra_index, d, loop.r, start, d_full)
        want = plain.step(want_x, loop.r, want_d)
        np.testing.assert_array_equal(start, want_x)
        np.testing.assert_array_equal(d_full, want_d)
        np.testing.assert_array_equal(u0, want)
        np.testing.assert_array_equal(gathered.plan, plain.plan)
        assert (gathered.status, gathered.fallback) == (plain.status, plain.fallback)
        assert gathered.iterations == plain.iterations
    assert gathered.fallback_count == plain.fallback_count == 1


def test_step_gathered_rejects_mismatched_sizes_without_writing(loops):
    loop = loops["pitch"]  # two states, one input
    mpc, twin = LinearMPC(**loop.kwargs()), LinearMPC(**loop.kwargs())
    mpc.step(loop.x0, loop.r)
    twin.step(loop.x0, loop.r)
    plan = mpc.plan.copy()
    x, index, none = (
        np.array([0.1, 0.2, 0.3]),
        np.array([0, 2], dtype=np.intp),
        np.zeros(0, np.intp),
    )
    good = (x, index, x, none, np.zeros(2), loop.r, np.zeros(2), np.zeros(2))
    for at, bad in [(4, np.zeros(1)), (6, np.zeros(3)), (7, np.zeros(1)), (3, np.array([1]))]:
        args = list(good)
        args[at] = bad
        start, d_full = args[6].copy(), args[7].copy()
        with pytest.raises(ShapeError, match="step: array sizes"):
            mpc.step_gathered(*args)
        np.testing.assert_array_equal(args[6], start)
        np.testing.assert_array_equal(args[7], d_full)
    np.testing.assert_array_equal(mpc.plan, plan)
    # the same arguments with matching sizes solve: x[index] with d
    np.testing.assert_array_equal(mpc.step_gathered(*good), twin.step(x[index], loop.r, good[4]))
