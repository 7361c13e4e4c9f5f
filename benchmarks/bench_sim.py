"""Real-time factor of a closed-loop run (issue 5 benchmark).

Runs ``thesis-fig-4.13`` (40 s, 1 ms plant step, SISO MPC + four ESOs, random wind) five
times through :func:`quadmpc.simulate_scenario` and reports the median wall time, the real-time
factor and the breakdown plant / controllers / logging. Beside it, in the same run, the
naive baseline: the same controller driven by a plain Python loop that steps the plant one
RK4 step at a time through the public ``Quadrotor.step`` API (per-step validation, no
batching), as a user without the simulator would write it.

Usage: ``python benchmarks/bench_sim.py [scenario] [--repeats N]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import quadmpc
from quadmpc.io.scenario import LogConfig, QuadrotorScenario
from quadmpc.model.dynamics import Quadrotor


def naive_run(scenario: QuadrotorScenario, d_true) -> float:
    """Wall time of the hand-written loop over the same scenario and disturbance."""
    t0 = time.perf_counter()
    quad = Quadrotor(scenario.vehicle.params())
    ctrl = scenario.make_controller()
    ref = scenario.make_reference()
    dt = scenario.plant.dt
    per_tick = round(ctrl.base_period / dt)
    x = quad.hover(ref.initial_position)[0]
    ctrl.reset(x, 0.0)
    for k in range(len(d_true) - 1):
        if k % per_tick == 0:
            cmd = ctrl.update(k * dt, x, ref)
        x = quad.step(x, cmd.w, dt, d_true[k])
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="thesis-fig-4.13")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    sc = quadmpc.load_scenario(args.scenario)
    quadmpc.simulate_scenario(quadmpc.load_scenario(args.scenario, {"duration": 1.0}))  # warm up
    runs = [quadmpc.simulate_scenario(sc) for _ in range(args.repeats)]
    # the wind at every plant step (the default log keeps the controller's rate only)
    wind = quadmpc.simulate_scenario(sc.model_copy(update={"log": LogConfig(rate="plant")})).d_true
    naive = [naive_run(sc, wind) for _ in range(max(1, args.repeats // 2))]
    med = {k: statistics.median(r.timing[k] for r in runs) for k in runs[0].timing}
    naive_med = statistics.median(naive)
    print(f"scenario {sc.name}: {sc.duration:g} s simulated at dt = {sc.plant.dt:g} s")
    print(
        f"simulate, median of {len(runs)}: wall {med['wall']:.3f} s, "
        f"real-time factor {sc.duration / med['wall']:.0f}x"
    )
    for part in ("setup", "plant", "controller", "logging"):
        print(f"  {part:<10} {med[part]:.3f} s ({100 * med[part] / med['wall']:.0f} %)")
    print(
        f"naive loop (Quadrotor.step per plant step), median of {len(naive)}: "
        f"wall {naive_med:.3f} s, real-time factor {sc.duration / naive_med:.0f}x"
    )
    print(f"ratio naive / simulate: {naive_med / med['wall']:.1f}x")


if __name__ == "__main__":
    main()
