"""Fixtures of the MPC tests: the thesis loops and an independent CVXPY reference."""

from __future__ import annotations

import sys
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from thesis_loops import Loop, thesis_loops

from quadmpc.mpc import LinearMPC


@pytest.fixture(scope="session")
def loops() -> dict[str, Loop]:
    return thesis_loops()


def reference_solve(
    mpc: LinearMPC,
    x0: np.ndarray,
    r: np.ndarray,
    d: np.ndarray | None = None,
    u_prev: np.ndarray | None = None,
) -> tuple[np.ndarray, float]:
    """Solve the MPC problem stated directly in states and inputs with CVXPY + Clarabel.

    Independent of the condensed matrices: the dynamics are equality constraints, the cost
    and the soft bounds (one slack per bound and step, penalty ``w s + q s²``) are written
    out. The input targets come from :meth:`LinearMPC.steady_state` (tested on its own).
    Returns the input sequence ``(N, m)`` and the optimal cost.
    """
    n, m, N, Nu = mpc.n, mpc.m, mpc.N, mpc.Nu
    R_seq = np.broadcast_to(r, (N, mpc.p))
    D_seq = np.zeros((N, n)) if d is None else np.broadcast_to(d, (N, n))
    X = cp.Variable((N + 1, n))
    U = cp.Variable((N, m))
    cons = [X[0] == x0]
    cost = 0
    w_lin, w_quad = mpc.soft_weight
    for k in range(N):
        cons.append(X[k + 1] == mpc.A @ X[k] + mpc.B @ U[k] + D_seq[k])
        if k >= Nu:
            cons.append(U[k] == U[Nu - 1])
        x_s, u_s = mpc.steady_state(R_seq[k], D_seq[k])
        u_t = u_s if mpc.u_ref is None else mpc.u_ref
        cost += cp.quad_form(U[k] - u_t, mpc.R)
        if k < N - 1 or mpc.P is None:
            cost += cp.quad_form(mpc.C @ X[k + 1] - R_seq[k], mpc.Q)
        else:
            cost += cp.quad_form(X[N] - x_s, mpc.P)
        for lo, hi in ((mpc.u_min, mpc.u_max),):
            for j in range(m):
                if np.isfinite(lo[j]):
                    cons.append(U[k, j] >= lo[j])
                if np.isfinite(hi[j]):
                    cons.append(U[k, j] <= hi[j])
        prev = U[k - 1] if k > 0 else u_prev
        if prev is not None and k < Nu:
            for j in range(m):
                if np.isfinite(mpc.du_min[j]):
                    cons.append(U[k, j] - prev[j] >= mpc.du_min[j])
                if np.isfinite(mpc.du_max[j]):
                    cons.append(U[k, j] - prev[j] <= mpc.du_max[j])
        for expr, lo, hi in (
            (X[k + 1], mpc.x_min, mpc.x_max),
            (mpc.C @ X[k + 1], mpc.y_min, mpc.y_max),
        ):
            for j in range(lo.size):
                if not (np.isfinite(lo[j]) or np.isfinite(hi[j])):
                    continue
                s = cp.Variable(nonneg=True) if mpc.soft else 0.0
                if mpc.soft:
                    cost += w_lin * s + w_quad * cp.square(s)
                if np.isfinite(lo[j]):
                    cons.append(expr[j] >= lo[j] - s)
                if np.isfinite(hi[j]):
                    cons.append(expr[j] <= hi[j] + s)
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(
        solver=cp.CLARABEL,
        tol_gap_abs=1e-12,
        tol_gap_rel=1e-12,
        tol_feas=1e-12,
        tol_ktratio=1e-10,
        max_iter=500,
    )
    assert prob.status == cp.OPTIMAL, prob.status
    return np.asarray(U.value), float(prob.value)
