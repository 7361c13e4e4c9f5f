"""Per-tick time of the rotor allocation (issue 11): the rotor-feasible bounds and the mixers.

Run ``python benchmarks/bench_allocation.py [--repeats 5] [--demands 2000]``. On the thesis
vehicle, healthy and with rotor 1 at 50 %, for random body-input demands up to 1.5× beyond
the rotors' range, it times (``time.perf_counter`` around each call, median per repeat, the
median over repeats):

* the bounds a SISO tick computes with the default priority — thrust range, the roll/pitch
  box given the thrust, the yaw range given both (:meth:`RotorAllocation.level_bounds`);
* the mixers: ``clip``, ``priority`` and the centralized ``qp``
  (:meth:`RotorAllocation.mix`);
* the same allocation QP through CVXPY with parameters, compiled once, by Clarabel, with
  the largest difference of its rotor commands from DAQP's.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import cvxpy as cp
import numpy as np

from quadmpc.control.allocation import RotorAllocation
from quadmpc.control.settings import AllocationSettings
from quadmpc.model import QuadParams, Quadrotor


def _median_us(fn: Callable[[np.ndarray], object], demands: np.ndarray, repeats: int) -> float:
    per_repeat = []
    for _ in range(repeats):
        times = []
        for U in demands:
            t0 = time.perf_counter()
            fn(U)
            times.append(time.perf_counter() - t0)
        per_repeat.append(statistics.median(times))
    return 1e6 * statistics.median(per_repeat)


def _tick_bounds(a: RotorAllocation) -> Callable[[np.ndarray], object]:
    def tick(U: np.ndarray) -> None:
        U = U.copy()
        lo, hi = a.level_bounds((0,), (), U)
        U[0] = min(max(U[0], lo[0]), hi[0])
        lo, hi = a.level_bounds((1, 2), (0,), U)
        U[1:3] = np.clip(U[1:3], lo, hi)
        a.level_bounds((3,), (0, 1, 2), U)

    return tick


def _cvxpy(a: RotorAllocation) -> Callable[[np.ndarray], np.ndarray]:
    w = cp.Variable(4)
    U = cp.Parameter(4)
    W = a.settings.channel_weights() / (2 * a._half) ** 2
    cost = cp.sum(cp.multiply(W, cp.square(a.M @ w - U)))
    cost += a.settings.regularization * cp.sum_squares(w - a._w_pref)
    prob = cp.Problem(cp.Minimize(cost), [w >= a.lo, w <= a.hi])

    def solve(demand: np.ndarray) -> np.ndarray:
        U.value = demand
        prob.solve(solver=cp.CLARABEL)
        return np.asarray(w.value)

    return solve


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--demands", type=int, default=2000)
    args = ap.parse_args()
    quad = Quadrotor(QuadParams.preset("thesis"))
    rng = np.random.default_rng(0)
    print("| rotors | bounds µs | clip µs | priority µs | qp µs | CVXPY µs | max |Δw| |")
    print("|---|---|---|---|---|---|---|")
    for label, eff in (("healthy", (1, 1, 1, 1)), ("rotor 1 at 50 %", (0.5, 1, 1, 1))):
        a = RotorAllocation(quad, AllocationSettings())
        a.set_efficiency(np.array(eff, dtype=float))
        demands = a.trim + rng.uniform(-1.5, 1.5, (args.demands, 4)) * a._half
        _tick_bounds(a)(demands[0])  # build the cached range maps outside the timing
        cells = [_median_us(_tick_bounds(a), demands, args.repeats)]
        for mixer in ("clip", "priority", "qp"):
            cells.append(_median_us(lambda U, m=mixer, a=a: a.mix(U, m), demands, args.repeats))
        ref = _cvxpy(a)
        few = demands[:: max(1, len(demands) // 100)]
        cells.append(_median_us(ref, few, 1))
        diff = max(float(np.max(np.abs(a.allocate_qp(U) - ref(U)))) for U in few)
        print(f"| {label} | " + " | ".join(f"{c:.1f}" for c in cells) + f" | {diff:.1e} |")


if __name__ == "__main__":
    main()
