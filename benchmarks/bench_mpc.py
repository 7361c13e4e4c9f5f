"""Per-solve time of LinearMPC: the fast path ``step`` beside ``solve`` and CVXPY (issue 12).

Run ``python benchmarks/bench_mpc.py [--repeats 3] [--cvxpy-states 40]``. Two parts:

1. **Fig. 4.13 SISO loops.** ``thesis-fig-4.13`` (circle in wind, four ESOs, thesis weights)
   is flown once through the public API (the scenario's controller, ``Quadrotor.step`` at
   1 ms, the wind of a ``simulate_scenario`` run logged at the plant rate) while every call
   of each loop's ``LinearMPC.step`` (the closed loop's path) is recorded. Each loop's
   calls are then replayed from a reset controller: all of them through ``step``, all
   through ``solve``, and an evenly spaced subset through CVXPY.
   Beside it, for the x loop, two floors measured in the same run: the kernel's call
   overhead (a compiled function with an empty body taking the same arguments) and one
   matrix-vector product with the fused matrix (``numpy.dot`` into a preallocated vector).
2. **Active-set path.** The x loop (N = 30), the cascade outer loop (N = 30) and the cascade
   inner loop (N = 10) of ``tests/mpc/thesis_loops.py`` in closed loop on their model under
   a square-wave reference that saturates them at every switch; times are over the ticks
   whose QP has an active constraint (DAQP called).

Each repeat times every call (``time.perf_counter`` around the call) and takes the median;
the table shows the median over repeats. CVXPY solves the same condensed QP (soft rows
included) with ``cp.Parameter`` for ``f``, ``lower``, ``upper``, compiled once, by Clarabel,
in the same run; the last column is the largest difference of its ``u_0`` from ``step``'s
(relative to the input range; Clarabel's default tolerances). "DAQP solve" is DAQP's own
``solve_time`` (C, ``daqp_solve`` only, without ``daqp_update_ldp``) on the timed ticks;
"via Model" is ``step`` of the same controller with ``solver_options={"direct": False}``
(DAQP called through ``daqp.Model.update`` and ``.solve`` from Python).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cvxpy as cp
import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "mpc"))
from thesis_loops import thesis_loops

import quadmpc
from quadmpc.io.scenario import LogConfig
from quadmpc.model.dynamics import Quadrotor
from quadmpc.mpc import LinearMPC
from quadmpc.mpc.backends import RESULT

Call = tuple[np.ndarray, np.ndarray, np.ndarray | None]


def cvxpy_condensed(mpc: LinearMPC) -> Callable[[np.ndarray, np.ndarray, np.ndarray], tuple]:
    """The same condensed QP in CVXPY, parameters f, lower, upper; returns a solve function
    giving ``(seconds, z)``."""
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

    def solve(f_v: np.ndarray, lo_v: np.ndarray, up_v: np.ndarray) -> tuple[float, np.ndarray]:
        f.value, lo.value, up.value = f_v, np.clip(lo_v, -1e9, 1e9), np.clip(up_v, -1e9, 1e9)
        t0 = time.perf_counter()
        prob.solve(solver=cp.CLARABEL)
        return time.perf_counter() - t0, np.asarray(z.value)

    return solve


def record_fig_4_13(duration: float | None = None) -> dict[str, tuple[LinearMPC, list[Call]]]:
    """Fly thesis-fig-4.13 (for ``duration`` seconds, or its own) through the public API;
    every loop's MPC and the calls it got."""
    sc = quadmpc.load_scenario(
        "thesis-fig-4.13", {} if duration is None else {"duration": duration}
    )
    # the wind at every plant step (the default log keeps the controller's rate only)
    wind = quadmpc.simulate_scenario(sc.model_copy(update={"log": LogConfig(rate="plant")})).d_true
    quad = Quadrotor(sc.vehicle.params())
    ctrl = sc.make_controller()
    calls: dict[str, list[Call]] = {name: [] for name in ctrl.loops}
    for name, loop in ctrl.loops.items():

        def recorder(*args, _step=loop.mpc.step_gathered, _calls=calls[name]):
            u0 = _step(*args)  # the closed loop's path: the state and disturbance gathered
            start, r, d_full = args[6], args[5], args[7]  # into start and d_full, then solved
            _calls.append((start.copy(), np.array(r, float), d_full.copy()))
            return u0

        loop.mpc.step_gathered = recorder
    ref = sc.make_reference()
    dt = sc.plant.dt
    per_tick = round(ctrl.base_period / dt)
    x = quad.hover(ref.initial_position)[0]
    ctrl.reset(x, 0.0)
    for k in range(len(wind) - 1):
        if k % per_tick == 0:
            cmd = ctrl.update(k * dt, x, ref)
        x = quad.step(x, cmd.w, dt, wind[k])
    for loop in ctrl.loops.values():
        del loop.mpc.step_gathered  # back to the class's method
    return {name: (loop.mpc, calls[name]) for name, loop in ctrl.loops.items()}


def square_wave_calls(
    name: str, steps: int = 200, period: int = 25
) -> tuple[LinearMPC, LinearMPC, list[Call]]:
    """A thesis loop in closed loop on its model, reference switching sign every ``period``;
    its controller, the same calling DAQP through ``daqp.Model``, and the calls."""
    loop = thesis_loops()[name]
    mpc = LinearMPC(**loop.kwargs())
    python = LinearMPC(**loop.kwargs(solver_options={"direct": False}))
    x, calls = loop.x0.copy(), []
    for k in range(steps):
        r = loop.r * (1.0 if (k // period) % 2 == 0 else -1.0)
        calls.append((x, r, loop.d))
        u0 = mpc.step(x, r, loop.d)
        x = loop.A @ x + loop.B @ u0 + (0.0 if loop.d is None else loop.d)
    mpc.reset()
    return mpc, python, calls


def per_call(fn: Callable, calls: list[Call]) -> np.ndarray:
    """Seconds of each call of ``fn(x, r, d)``."""
    out = np.empty(len(calls))
    clock = time.perf_counter
    for i, (x, r, d) in enumerate(calls):
        t0 = clock()
        fn(x, r, d)
        out[i] = clock() - t0
    return out


def measure(
    mpc: LinearMPC,
    calls: list[Call],
    repeats: int,
    n_cvxpy: int,
    active_only: bool,
    python: LinearMPC | None = None,
) -> dict[str, float]:
    """Median-of-medians per-call times of step, solve and CVXPY (over active ticks if asked)
    and of ``python.step`` (the same controller calling DAQP through ``daqp.Model``)."""
    mpc.reset()
    active = np.zeros(len(calls), dtype=bool)
    vectors, u0, c_time = [], [], []
    for i, (x, r, d) in enumerate(calls):  # the QP of each tick, and which ticks called DAQP
        vectors.append(mpc._qp_vectors(x, r, d))
        u0.append(mpc.step(x, r, d).copy())
        active[i] = mpc.iterations > 0
        if active[i] and mpc._backend.direct is not None:  # DAQPResult.solve_time
            c_time.append(mpc._backend.direct.handles.view(np.float64)[RESULT + 6])
    pick = np.flatnonzero(active) if active_only else np.arange(len(calls))
    if pick.size == 0:
        raise RuntimeError("no tick of this scenario reaches the active-set path")
    sub = pick[np.linspace(0, pick.size - 1, min(n_cvxpy, pick.size)).astype(int)]
    cvx = cvxpy_condensed(mpc)
    cvx(*vectors[sub[0]])  # compile once
    m = mpc.m
    span = np.where(np.isfinite(mpc.u_max - mpc.u_min), mpc.u_max - mpc.u_min, 1.0)
    med: dict[str, list[float]] = {"step": [], "solve": [], "cvxpy": [], "model": []}
    gap = 0.0
    for _ in range(repeats):
        mpc.reset()
        med["step"].append(np.median(per_call(mpc.step, calls)[pick]))
        mpc.reset()
        med["solve"].append(np.median(per_call(mpc.solve, calls)[pick]))
        if python is not None:
            python.reset()
            med["model"].append(np.median(per_call(python.step, calls)[pick]))
        runs = [cvx(*vectors[i]) for i in sub]
        med["cvxpy"].append(np.median([t for t, _ in runs]))
        for (_, z), i in zip(runs, sub, strict=True):
            gap = max(gap, float(np.max(np.abs(z[:m] - u0[i]) / span)))
    out = {k: statistics.median(v) * 1e6 if v else float("nan") for k, v in med.items()}
    out.update(qp=int(active.sum()), total=len(calls), gap=gap)
    out["daqp"] = float(np.median(c_time)) * 1e6 if c_time else float("nan")
    return out


@numba.njit(cache=True)
def _empty(x, r, d, u_prev, has_prev, Gt, k, floats, ints, qp, daqp, force_qp):
    """The kernel's signature with nothing inside: the cost of calling it."""
    return 0, 0, 0.0


def floors(mpc: LinearMPC, calls: list[Call], repeats: int) -> dict[str, float]:
    """Median-of-medians µs of the call overhead and of one fused matvec, on ``calls``."""
    x0, r0, d0 = calls[0]
    Gt = mpc._map_of(r0, d0).Gt
    G, v, out = np.ascontiguousarray(Gt.T), np.ones(Gt.shape[0]), np.empty(Gt.shape[1])
    args = (mpc._no_prev, False, Gt, 0, *mpc._buffers, False)
    _empty(x0, r0, d0, *args)
    med: dict[str, list[float]] = {"call": [], "matvec": []}
    for _ in range(repeats):
        med["call"].append(np.median(per_call(lambda x, r, d: _empty(x, r, d, *args), calls)))
        med["matvec"].append(np.median(per_call(lambda x, r, d: np.dot(G, v, out=out), calls)))
    return {k: statistics.median(v) * 1e6 for k, v in med.items()}


def print_table(title: str, rows: dict[str, dict[str, float]], active_only: bool) -> None:
    """One table: medians (µs) and ratios."""
    print(f"\n{title}")
    what = "timed ticks" if active_only else "QP ticks"
    daqp = f" {'DAQP solve µs':>13s} {'via Model µs':>12s}" if active_only else ""
    print(
        f"{'loop':8s} {'N':>3s} {'nz':>4s} {what:>12s} {'step µs':>8s}{daqp} {'solve µs':>9s} "
        f"{'solve/step':>10s} {'CVXPY µs':>9s} {'CVXPY/step':>10s} {'CVXPY |Δu0|':>11s}"
    )
    for name, (mpc, res) in rows.items():
        count = f"{res['qp']}/{res['total']}"
        daqp = f" {res['daqp']:13.1f} {res['model']:12.1f}" if active_only else ""
        print(
            f"{name:8s} {mpc.N:3d} {mpc.Nu * mpc.m:4d} {count:>12s} {res['step']:8.1f}{daqp} "
            f"{res['solve']:9.1f} {res['solve'] / res['step']:9.1f}× {res['cvxpy']:9.0f} "
            f"{res['cvxpy'] / res['step']:9.0f}× {res['gap']:11.1e}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cvxpy-states", type=int, default=40)
    parser.add_argument("--duration", type=float, default=None, help="of the 4.13 flight (s)")
    args = parser.parse_args()
    versions = {p: importlib.metadata.version(p) for p in ("numpy", "numba", "daqp", "cvxpy")}
    print(", ".join(f"{k} {v}" for k, v in versions.items()))

    recorded = record_fig_4_13(args.duration)
    siso = {
        name: (mpc, measure(mpc, calls, args.repeats, args.cvxpy_states, active_only=False))
        for name, (mpc, calls) in recorded.items()
    }
    direct = all(mpc._backend.direct is not None for mpc, _ in siso.values())
    print(f"DAQP called directly from the kernel: {direct}")
    print_table("Fig. 4.13 circle, SISO loops (all ticks)", siso, active_only=False)
    low = floors(*recorded["x"], args.repeats)
    print(
        f"x loop floors: kernel call with an empty body {low['call']:.1f} µs, "
        f"one fused matvec {low['matvec']:.1f} µs"
    )

    active = {}
    for name in ("x", "outer", "inner"):
        mpc, python, calls = square_wave_calls(name)
        res = measure(mpc, calls, args.repeats, args.cvxpy_states, True, python)
        active[name] = (mpc, res)
    print_table("Active-set path, square-wave reference (ticks calling DAQP)", active, True)


if __name__ == "__main__":
    main()
