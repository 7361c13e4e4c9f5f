"""The RK4 step of :mod:`quadmpc.model.integrate`: its order against an analytic solution,
and its caller-owned stage buffers: the same results bit for bit whatever they held, fresh
at every step or reused over many, in Python and compiled."""

from __future__ import annotations

import itertools
import math

import numba
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmpc.model.integrate import rk4_step


def _oscillator(x, u, d, omega, out):
    """``ẍ = −ω²x + u + d`` as a first-order system."""
    out[0] = x[1]
    out[1] = -omega * omega * x[0] + u + d


_compiled = numba.njit(_oscillator)


@numba.njit
def _steps_allocating(x, omega, dt, n):
    out = np.empty(2)
    for _ in range(n):
        rk4_step(_compiled, x, 0.0, 0.0, 0.0, 0.0, omega, dt, out, np.zeros((5, 2)))
        x = out.copy()
    return x


@numba.njit
def _steps_in_buffers(x, omega, dt, n, stages):
    out = np.empty(2)
    for _ in range(n):
        rk4_step(_compiled, x, 0.0, 0.0, 0.0, 0.0, omega, dt, out, stages)
        x = out.copy()
    return x


def _final_error(h: float) -> float:
    omega, x = 2.0, np.array([1.0, 0.0])
    n = round(1.0 / h)
    out, stages = np.empty(2), np.empty((5, 2))
    for _ in range(n):
        rk4_step(_oscillator, x, 0.0, 0.0, 0.0, 0.0, omega, h, out, stages)
        x = out.copy()
    return abs(x[0] - math.cos(omega * n * h))


def test_rk4_is_fourth_order_on_the_harmonic_oscillator():
    errors = [_final_error(h) for h in (0.04, 0.02, 0.01)]
    ratios = [a / b for a, b in itertools.pairwise(errors)]
    assert all(14.0 < r < 18.0 for r in ratios), ratios  # 2⁴ = 16


@settings(max_examples=40, deadline=None)
@given(
    x0=st.lists(st.floats(-10, 10), min_size=2, max_size=2),
    omega=st.floats(0.1, 20.0),
    dt=st.floats(1e-4, 0.05),
    u=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)),
    d=st.floats(-5, 5),
)
def test_what_the_stage_buffers_held_before_does_not_matter(x0, omega, dt, u, d):
    x = np.array(x0)
    want, got = np.empty(2), np.empty(2)
    rk4_step(_oscillator, x, *u, d, omega, dt, want, np.zeros((5, 2)))
    rk4_step(_oscillator, x, *u, d, omega, dt, got, np.full((5, 2), np.nan))
    assert np.array_equal(got, want)
    np.testing.assert_array_equal(x, x0)  # the start state is only read


def test_compiled_stage_buffers_reused_over_many_steps_give_fresh_buffers_steps():
    x0 = np.array([0.3, -1.2])
    want = _steps_allocating(x0, 3.0, 1e-3, 500)
    got = _steps_in_buffers(x0, 3.0, 1e-3, 500, np.full((5, 2), np.nan))
    assert np.array_equal(got, want)
