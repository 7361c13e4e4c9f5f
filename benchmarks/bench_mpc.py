"""Per-solve time of LinearMPC on the thesis' four loops, against CVXPY with parameters.

Run ``python benchmarks/bench_mpc.py``. For each loop: a 200-step closed loop on the model,
timing every ``LinearMPC.solve`` (median, p95), and in the same run the same QP (condensed
form, soft bounds included) through CVXPY with ``cp.Parameter`` for the state-dependent
vectors, compiled once, solved by Clarabel at each of the same states.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import cvxpy as cp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "mpc"))
from thesis_loops import thesis_loops

from quadmpc.mpc import LinearMPC

STEPS = 200
CVXPY_STEPS = 40  # CVXPY is ~1000× slower; its median over fewer states is enough


def cvxpy_condensed(mpc: LinearMPC):
    """The same condensed QP in CVXPY: parameters f, lower, upper; returns a solve function."""
    qp = mpc._qp
    nz, nr = qp.H.shape[0], qp.A.shape[0]
    z = cp.Variable(nz)
    f, lo, up = cp.Parameter(nz), cp.Parameter(nz + nr), cp.Parameter(nz + nr)
    s = cp.Variable(nr, nonneg=True)
    soft = qp.soft.astype(float)
    rows = cp.hstack([z, qp.A @ z])
    slack = cp.hstack([np.zeros(nz), cp.multiply(soft, s)])
    w_lin, w_quad = mpc.soft_weight
    cost = 0.5 * cp.quad_form(z, cp.psd_wrap(qp.H)) + f @ z + w_lin * cp.sum(s)
    cost += w_quad * cp.sum_squares(s)
    prob = cp.Problem(cp.Minimize(cost), [rows >= lo - slack, rows <= up + slack])

    def solve(f_v, lo_v, up_v):
        f.value, lo.value, up.value = f_v, np.clip(lo_v, -1e9, 1e9), np.clip(up_v, -1e9, 1e9)
        t0 = time.perf_counter()
        prob.solve(solver=cp.CLARABEL)
        return time.perf_counter() - t0

    return solve


def qp_vectors(mpc: LinearMPC, x, r, d):
    """f, lower, upper of the condensed QP at (x, r, d), from the engine's affine maps."""
    g = mpc._G_x @ x + mpc._G_r[r.ndim] @ r + mpc._g0
    if d is not None:
        g += mpc._G_d[d.ndim] @ d
    _, sl_o, sl_f, _ = mpc._slices
    return g[sl_f], mpc._lower0 - g[sl_o], mpc._upper0 - g[sl_o]


def main() -> None:
    print(
        f"{'loop':8s} {'median µs':>10s} {'p95 µs':>8s} {'QP solves':>9s} "
        f"{'CVXPY median µs':>16s} {'ratio':>7s}"
    )
    for name, loop in thesis_loops().items():
        mpc = LinearMPC(**loop.kwargs())
        x = loop.x0.copy()
        times, states, qp_count = [], [], 0
        for _ in range(STEPS):
            t0 = time.perf_counter()
            sol = mpc.solve(x, loop.r, loop.d)
            times.append(time.perf_counter() - t0)
            qp_count += sol.iterations > 0
            states.append(x)
            x = loop.A @ x + loop.B @ sol.u0 + (0.0 if loop.d is None else loop.d)
        solve = cvxpy_condensed(mpc)
        solve(*qp_vectors(mpc, states[0], loop.r, loop.d))  # compile once
        idx = np.linspace(0, STEPS - 1, CVXPY_STEPS).astype(int)
        ref = [solve(*qp_vectors(mpc, states[i], loop.r, loop.d)) for i in idx]
        med, p95 = np.median(times) * 1e6, np.percentile(times, 95) * 1e6
        ref_med = np.median(ref) * 1e6
        print(
            f"{name:8s} {med:10.1f} {p95:8.1f} {qp_count:9d} {ref_med:16.0f} {ref_med / med:6.0f}×"
        )


if __name__ == "__main__":
    main()
