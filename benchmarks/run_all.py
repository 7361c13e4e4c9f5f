"""Every issue-12 figure in one command, each beside its reference measured in the same run.

``python benchmarks/run_all.py [--repeats 3] [--long 7200] [--skip-mpc] [--skip-baselines]
[--quick] [--only steady,end_to_end,memory,campaign,mpc,baselines]``

Each part runs in its own process (so its peak memory, ``VmHWM``, is its own) and prints
one line; medians over ``--repeats`` runs. The commands timed whole (``quadmpc run``, the
campaigns) start as they do after the quick start's ``pip install .``, with quadmpc's
modules byte-compiled (:func:`_byte_compile`):

* ``simulate`` steady-state real-time factor of thesis-fig-4.13, thesis-fig-3.6 and
  crazyflie-circle, with one BLAS thread (the default) against the same run with the BLAS
  libraries' own thread count (the reference);
* ``quadmpc run thesis-fig-4.13`` end to end with figures, warm cache, and the same for a
  1-hour flight (wall time and peak memory);
* peak memory and Parquet size of thesis-fig-4.13 flown for 10 min, 1 h and ``--long``
  seconds at the default log rate, each against the 10-minute flight (flat in duration:
  ratios near 1);
* a campaign of 100 runs (thesis-fig-3.9, 2 s each) with 1 and 2 workers, alternately
  ``--repeats`` times: wall times, the throughput between the first and the last recorded
  run, and the fixed overhead (a campaign of 2 runs);
* the MPC per-solve figures of :mod:`bench_mpc` (against CVXPY), unless ``--skip-mpc``;
* the nonlinear MPC's per-tick time beside the central linear MPC's
  (:mod:`bench_baselines`), unless ``--skip-baselines``.

``--only`` runs the parts named, in that order. ``--quick`` makes every part tiny (short
flights, a few runs, one repeat): a check that the script runs, not a measurement.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
PRESETS = ("thesis-fig-4.13", "thesis-fig-3.6", "crazyflie-circle")

_STEADY = """
import json, sys, quadmpc
import quadmpc.io.scenario, quadmpc.simulation.simulator
from threadpoolctl import threadpool_limits
name, repeats, pinned = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1"
duration = json.loads(sys.argv[4])  # null: the preset's own
if not pinned:  # the reference: BLAS left at its own thread count inside the run
    for module in (quadmpc.io.scenario, quadmpc.simulation.simulator):
        module.one_blas_thread = lambda: threadpool_limits(None)
sc = quadmpc.load_scenario(name, {} if duration is None else {"duration": duration})
quadmpc.simulate_scenario(quadmpc.load_scenario(name, {"duration": 1.0}))
print(json.dumps([quadmpc.simulate_scenario(sc).metrics["real_time_factor_steady"]
                  for _ in range(repeats)]))
"""

_LONG = """
import json, sys, tempfile, pathlib, quadmpc
from quadmpc.io import save_result
sc = quadmpc.load_scenario("thesis-fig-4.13", {"duration": float(sys.argv[1])})
with tempfile.TemporaryDirectory() as d:  # as quadmpc run does: the series streamed there
    r = quadmpc.simulate_scenario(sc, series_file=pathlib.Path(d, "timeseries.parquet"))
    save_result(r, pathlib.Path(d))
    size = sum(p.stat().st_size for p in pathlib.Path(d).glob("*.parquet"))
hwm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM"))
print(json.dumps({"peak_mib": hwm / 1024, "parquet_mib": size / 2**20}))
"""

# runs its arguments as a command; prints the wall time and the command's peak memory (MiB)
_TIMED = """
import resource, subprocess, sys, time
t0 = time.perf_counter()
subprocess.run(sys.argv[1:], check=True, capture_output=True)
wall = time.perf_counter() - t0
print(wall, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024)
"""


def _python(code: str, *args: str, cwd: str | Path | None = None) -> str:
    proc = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, check=True, cwd=cwd
    )
    return proc.stdout.strip().splitlines()[-1]


def steady(repeats: int, duration: float | None) -> None:
    for name in PRESETS:
        runs = [_python(_STEADY, name, str(repeats), pin, json.dumps(duration)) for pin in "10"]
        pinned, free = (statistics.median(json.loads(r)) for r in runs)
        print(
            f"{name}: steady state {pinned:.0f}x real time with one BLAS thread, "
            f"{free:.0f}x with the BLAS default ({pinned / free:.2f}x)"
        )


def _quadmpc_run(cwd: str, out: str, duration: float | None) -> tuple[float, float]:
    """Wall time (s) and peak memory (MiB) of ``quadmpc run thesis-fig-4.13`` with figures."""
    extra = [] if duration is None else ["--set", f"duration={duration:g}"]
    command = [sys.executable, "-m", "quadmpc", "run", "thesis-fig-4.13", "--out", out, *extra]
    wall, peak = _python(_TIMED, *command, cwd=cwd).split()
    return float(wall), float(peak)


def _byte_compile() -> None:
    """Byte-compile quadmpc's modules (into their ``__pycache__`` folders, beside the numba
    cache), as ``pip install .`` (the quick start) leaves them: the commands timed whole
    then start as a user's do. An editable install where ``PYTHONDONTWRITEBYTECODE`` is set
    would otherwise compile every module of quadmpc at every start (0.3 s here)."""
    import quadmpc

    package = str(Path(quadmpc.__file__).parent)
    subprocess.run([sys.executable, "-m", "compileall", "-q", package], check=True)


def end_to_end(repeats: int, duration: float | None, hour: float) -> None:
    _byte_compile()
    with tempfile.TemporaryDirectory() as tmp:
        # the first run fills the numba cache
        walls = [_quadmpc_run(tmp, f"r{i}", duration)[0] for i in range(repeats + 1)]
        wall, peak = _quadmpc_run(tmp, "hour", hour)
    print(
        f"quadmpc run thesis-fig-4.13 end to end (figures, warm cache): "
        f"{statistics.median(walls[1:]):.2f} s; flown for {hour:g} s: {wall:.1f} s, "
        f"peak {peak:.0f} MiB"
    )


def memory(durations: list[float]) -> None:
    found = [json.loads(_python(_LONG, str(d))) for d in durations]
    first = found[0]["peak_mib"]
    peaks = ", ".join(
        f"{d:g} s {f['peak_mib']:.0f} MiB ({f['peak_mib'] / first:.2f}x)"
        for d, f in zip(durations, found, strict=True)
    )
    per_minute = found[-1]["parquet_mib"] / (durations[-1] / 60)
    print(f"thesis-fig-4.13 peak memory: {peaks}; Parquet {per_minute:.3f} MiB per simulated min")


def _campaign(folder: Path, runs: int, workers: int) -> tuple[float, float]:
    """Wall time (s) of a campaign of ``runs`` 2-s runs, and the seconds between its first
    and its last recorded run."""
    folder.mkdir()
    spec = f"name: scaling\nscenario: thesis-fig-3.9\nduration: 2.0\nseeds: {{count: {runs}}}\n"
    (folder / "c.yaml").write_text(spec)
    command = [sys.executable, "-m", "quadmpc", "campaign", "c.yaml", "--out", "out"]
    wall = float(_python(_TIMED, *command, "--workers", str(workers), cwd=folder).split()[0])
    done = sorted(p.stat().st_mtime for p in (folder / "out" / "results").glob("*.json"))
    return wall, done[-1] - done[0]


def campaign(runs: int, repeats: int) -> None:
    """1 and 2 workers alternately, ``repeats`` times each (this machine's speed drifts
    over tens of seconds), medians."""
    _byte_compile()
    walls: dict[int, list[float]] = {1: [], 2: []}
    rates: dict[int, list[float]] = {1: [], 2: []}
    with tempfile.TemporaryDirectory() as tmp:
        fixed, _ = _campaign(Path(tmp, "fixed"), 2, 2)
        for i in range(repeats):
            for workers in (1, 2) if i % 2 == 0 else (2, 1):
                wall, span = _campaign(Path(tmp, f"{workers}-{i}"), runs, workers)
                walls[workers].append(wall)
                rates[workers].append(60 * (runs - 1) / span)
    wall = {w: statistics.median(v) for w, v in walls.items()}
    rate = {w: statistics.median(v) for w, v in rates.items()}
    print(
        f"campaign of {runs} runs (thesis-fig-3.9, 2 s each), medians of {repeats}: 1 worker "
        f"{wall[1]:.1f} s, 2 workers {wall[2]:.1f} s ({wall[1] / wall[2]:.2f}x); between the "
        f"first and the last run {rate[1]:.0f} and {rate[2]:.0f} runs/min "
        f"({rate[2] / rate[1]:.2f}x); fixed overhead (2 runs) {fixed:.1f} s"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--long", type=float, default=7200.0)
    parser.add_argument("--skip-mpc", action="store_true")
    parser.add_argument("--skip-baselines", action="store_true")
    parser.add_argument("--quick", action="store_true", help="tiny sizes: a check, not figures")
    parser.add_argument("--only", help="comma-separated parts: " + ",".join(PARTS))
    args = parser.parse_args()
    quick = args.quick
    repeats = 1 if quick else args.repeats
    parts = [p for p in PARTS if not (args.skip_mpc and p == "mpc")]
    parts = [p for p in parts if not (args.skip_baselines and p == "baselines")]
    if args.only:
        parts = args.only.split(",")
        if unknown := set(parts) - set(PARTS):
            parser.error(f"--only: unknown part(s) {', '.join(sorted(unknown))}")
    print(f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    run = {
        "steady": lambda: steady(repeats, 1.0 if quick else None),
        "end_to_end": lambda: end_to_end(repeats, 1.0 if quick else None, 2.0 if quick else 3600.0),
        "memory": lambda: memory([2.0, 4.0] if quick else [600.0, 3600.0, args.long]),
        "campaign": lambda: campaign(4 if quick else 100, repeats),
        "mpc": lambda: _script(
            "bench_mpc.py", repeats, ["--duration", "2", "--cvxpy-states", "2"] if quick else []
        ),
        "baselines": lambda: _script(
            "bench_baselines.py", repeats, ["--duration", "0.5"] if quick else []
        ),
    }
    for part in parts:
        run[part]()


PARTS = ("steady", "end_to_end", "memory", "campaign", "mpc", "baselines")


def _script(name: str, repeats: int, extra: list[str]) -> None:
    subprocess.run(
        [sys.executable, str(HERE / name), "--repeats", str(repeats), *extra], check=True
    )


if __name__ == "__main__":
    main()
