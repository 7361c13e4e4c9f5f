"""The one classical Runge–Kutta (RK4) step of the package.

:func:`rk4_step` integrates ``ẋ = f(x, u(t), d, params)`` over one step with ``d`` held
and ``u`` known at the three RK4 stage times (start, middle, end of the step). It serves
both kinds of caller from one source:

* compiled code: the quadrotor kernels of :mod:`quadmpc.model.dynamics` call it with their
  rigid-body derivative, and numba compiles it into them (``register_jitable``; the
  derivative is a jitable plain function, so the kernels stay cacheable, which a numba
  dispatcher passed as an argument would not allow);
* Python code: the LADRC process and experiments of :mod:`quadmpc.adrc` call it with
  Python derivatives, and it runs as plain Python.

The update is written element by element, in the order of the textbook formula, so the
Python callers get the same floating-point results as the vectorised formula. Its stage
buffers are the caller's: a compiled kernel that takes many steps allocates them once (an
allocation per buffer per step cost about a third of the quadrotor's step).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numba.extending import register_jitable

Derivative = Callable[[np.ndarray, Any, Any, Any, np.ndarray], None]
"""``f(x, u, d, params, out)``: writes ``ẋ`` into ``out``."""


@register_jitable(inline="always")
def rk4_step(
    f: Derivative,
    x: np.ndarray,
    u0: Any,
    uh: Any,
    u1: Any,
    d: Any,
    params: Any,
    dt: float,
    out: np.ndarray,
    stages: np.ndarray,
) -> None:
    """One classical RK4 step of ``ẋ = f(x, u(t), d, params)``, written into ``out``.

    Parameters
    ----------
    f : callable
        ``f(x, u, d, params, out)`` writes the derivative at ``x`` into ``out``.
    x : numpy.ndarray, shape (n,)
        State at the start of the step.
    u0, uh, u1
        Input at the start, the middle and the end of the step (the same object for an
        input held over the step).
    d, params
        Held over the step and passed to ``f`` as they are.
    dt : float
        Step (s).
    out : numpy.ndarray, shape (n,)
        Receives the state at the end of the step (may not be ``x``).
    stages : numpy.ndarray, shape (5, n)
        Work buffers, overwritten (the four slopes and the stage state; what they held
        before does not matter); shared with neither ``x`` nor ``out``.
    """
    n = x.size
    k1, k2, k3, k4, tmp = stages[0], stages[1], stages[2], stages[3], stages[4]
    f(x, u0, d, params, k1)
    for i in range(n):
        tmp[i] = x[i] + 0.5 * dt * k1[i]
    f(tmp, uh, d, params, k2)
    for i in range(n):
        tmp[i] = x[i] + 0.5 * dt * k2[i]
    f(tmp, uh, d, params, k3)
    for i in range(n):
        tmp[i] = x[i] + dt * k3[i]
    f(tmp, u1, d, params, k4)
    for i in range(n):
        out[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


__all__ = ["rk4_step"]
