"""Per-tick compute time of the nonlinear MPC beside the linear central MPC (issue 13).

``python benchmarks/bench_baselines.py [--repeats 3] [--duration 10] [--scenario crazyflie-circle]``

Flies the scenario with ``controller.architecture`` ``mpc-central`` and ``nmpc`` in turn,
``--repeats`` times each, alternating, in one process (after a short warm-up flight of each
that fills the numba cache), and prints per controller the median over repeats of the run's
``solve_us_median`` and ``solve_us_p95`` (wall time of the law per control tick,
``time.perf_counter`` around it: reference, model, QP and all), its position RMSE, and the
ratio of the medians.
"""

from __future__ import annotations

import argparse
import os
import statistics

import quadmpc

KINDS = ("mpc-central", "nmpc")


def fly(scenario: str, kind: str, duration: float) -> dict[str, float]:
    """One flight's ``solve_us_median``, ``solve_us_p95`` and ``rmse_position``."""
    sc = quadmpc.load_scenario(scenario, {"duration": duration, "controller.architecture": kind})
    metrics = quadmpc.simulate_scenario(sc).metrics
    return {k: metrics[k] for k in ("solve_us_median", "solve_us_p95", "rmse_position")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--scenario", default="crazyflie-circle")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    for kind in KINDS:
        fly(args.scenario, kind, 0.2)
    runs: dict[str, list[dict[str, float]]] = {kind: [] for kind in KINDS}
    for _ in range(args.repeats):
        for kind in KINDS:
            runs[kind].append(fly(args.scenario, kind, args.duration))
    median = {
        kind: {key: statistics.median(r[key] for r in rs) for key in rs[0]}
        for kind, rs in runs.items()
    }
    for kind, m in median.items():
        print(
            f"{args.scenario} {args.duration:g} s, {kind}: per-tick solve median "
            f"{m['solve_us_median']:.0f} us, p95 {m['solve_us_p95']:.0f} us, "
            f"position RMSE {m['rmse_position']:.4f} m"
        )
    ratio = median["nmpc"]["solve_us_median"] / median["mpc-central"]["solve_us_median"]
    print(f"nmpc / mpc-central median solve time: {ratio:.1f}x")


if __name__ == "__main__":
    main()
