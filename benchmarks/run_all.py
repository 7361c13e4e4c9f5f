"""Every issue-12 figure in one command, each beside its reference measured in the same run.

``python benchmarks/run_all.py [--repeats 3] [--long 3600] [--skip-mpc] [--skip-baselines]``

Each part runs in its own process (so its peak memory, ``VmHWM``, is its own) and prints
one line; medians over ``--repeats`` runs:

* ``simulate`` steady-state real-time factor of thesis-fig-4.13, thesis-fig-3.6 and
  crazyflie-circle, with one BLAS thread (the default) against the same run with the BLAS
  libraries' own thread count (the reference);
* ``quadmpc run thesis-fig-4.13`` end to end with figures, warm cache;
* peak memory and Parquet size of thesis-fig-4.13 flown for ``--long`` seconds at the
  default log rate, against the same flight for a sixth of that (flat in duration: ratio
  near 1);
* the MPC per-solve figures of :mod:`bench_mpc` (against CVXPY), unless ``--skip-mpc``;
* the nonlinear MPC's per-tick time beside the central linear MPC's
  (:mod:`bench_baselines`), unless ``--skip-baselines``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PRESETS = ("thesis-fig-4.13", "thesis-fig-3.6", "crazyflie-circle")

_STEADY = """
import json, sys, quadmpc
import quadmpc.io.scenario, quadmpc.simulation.simulator
from threadpoolctl import threadpool_limits
name, repeats, pinned = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1"
if not pinned:  # the reference: BLAS left at its own thread count inside the run
    for module in (quadmpc.io.scenario, quadmpc.simulation.simulator):
        module.one_blas_thread = lambda: threadpool_limits(None)
sc = quadmpc.load_scenario(name)
quadmpc.simulate_scenario(quadmpc.load_scenario(name, {"duration": 1.0}))
print(json.dumps([quadmpc.simulate_scenario(sc).metrics["real_time_factor_steady"]
                  for _ in range(repeats)]))
"""

_LONG = """
import json, sys, tempfile, pathlib, quadmpc
from quadmpc.io import save_result
sc = quadmpc.load_scenario("thesis-fig-4.13", {"duration": float(sys.argv[1])})
r = quadmpc.simulate_scenario(sc)
with tempfile.TemporaryDirectory() as d:
    save_result(r, pathlib.Path(d))
    size = sum(p.stat().st_size for p in pathlib.Path(d).glob("*.parquet"))
hwm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM"))
print(json.dumps({"peak_mib": hwm / 1024, "parquet_mib": size / 2**20}))
"""


def _python(code: str, *args: str) -> str:
    proc = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, check=True
    )
    return proc.stdout.strip().splitlines()[-1]


def steady(repeats: int) -> None:
    for name in PRESETS:
        pinned = statistics.median(json.loads(_python(_STEADY, name, str(repeats), "1")))
        free = statistics.median(json.loads(_python(_STEADY, name, str(repeats), "0")))
        print(
            f"{name}: steady state {pinned:.0f}x real time with one BLAS thread, "
            f"{free:.0f}x with the BLAS default ({pinned / free:.2f}x)"
        )


def end_to_end(repeats: int) -> None:
    walls = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats + 1):  # the first fills the numba cache
            t0 = time.perf_counter()
            subprocess.run(
                [sys.executable, "-m", "quadmpc", "run", "thesis-fig-4.13", "--out", f"r{i}"],
                cwd=tmp,
                capture_output=True,
                check=True,
            )
            walls.append(time.perf_counter() - t0)
    print(
        f"quadmpc run thesis-fig-4.13 end to end (figures, warm cache): "
        f"{statistics.median(walls[1:]):.2f} s"
    )


def memory(long: float) -> None:
    short = long / 6
    a = json.loads(_python(_LONG, str(short)))
    b = json.loads(_python(_LONG, str(long)))
    print(
        f"thesis-fig-4.13 for {long:g} s: peak {b['peak_mib']:.0f} MiB, against "
        f"{a['peak_mib']:.0f} MiB for {short:g} s ({b['peak_mib'] / a['peak_mib']:.2f}x); "
        f"Parquet {b['parquet_mib'] / (long / 60):.3f} MiB per simulated minute"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--long", type=float, default=3600.0)
    parser.add_argument("--skip-mpc", action="store_true")
    parser.add_argument("--skip-baselines", action="store_true")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    steady(args.repeats)
    end_to_end(args.repeats)
    memory(args.long)
    if not args.skip_mpc:
        subprocess.run(
            [sys.executable, str(HERE / "bench_mpc.py"), "--repeats", str(args.repeats)],
            check=True,
        )
    if not args.skip_baselines:
        subprocess.run(
            [sys.executable, str(HERE / "bench_baselines.py"), "--repeats", str(args.repeats)],
            check=True,
        )


if __name__ == "__main__":
    main()
