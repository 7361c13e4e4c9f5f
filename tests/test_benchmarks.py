"""The benchmark scripts run against the current API (issue 12), each with tiny sizes.

Their figures are measurements, quoted in ``benchmarks/README.md`` and the README, and not
checked here (timings do not belong in unit tests); what is checked is that every script
runs to its end and prints each of its lines, so that a change of the API cannot leave a
benchmark broken unnoticed.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
_NUMBER = r"\d+(\.\d+)?"


def _run(script: str, *args: str) -> str:
    proc = subprocess.run(
        [sys.executable, str(BENCH / script), *args],
        capture_output=True,
        text=True,
        timeout=900,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def _lines(out: str, patterns: list[str]) -> None:
    for pattern in patterns:
        assert re.search(pattern, out), (pattern, out)


#: What each part of ``run_all.py`` prints (``--only <part>``).
_RUN_ALL_LINES = {
    "steady": [
        rf"thesis-fig-4\.13: steady state {_NUMBER}x real time with one BLAS thread, "
        rf"{_NUMBER}x with the BLAS default",
        r"thesis-fig-3\.6: steady state",
        r"crazyflie-circle: steady state",
    ],
    "end_to_end": [
        rf"end to end \(figures, warm cache\): {_NUMBER} s; flown for 2 s: {_NUMBER} s, "
        rf"peak {_NUMBER} MiB",
    ],
    "memory": [
        rf"peak memory: 2 s {_NUMBER} MiB \(1\.00x\), 4 s {_NUMBER} MiB \({_NUMBER}x\); "
        rf"Parquet {_NUMBER} MiB per simulated min",
    ],
    "campaign": [
        rf"campaign of 4 runs .*: 1 worker {_NUMBER} s, 2 workers {_NUMBER} s .* runs/min"
    ],
    "mpc": [  # bench_mpc.py
        r"Fig\. 4\.13 circle, SISO loops \(all ticks\)",
        r"\nx +30 +30 +0/\d+ +\d",  # the x loop's row, with its number of calls
        r"x loop floors: kernel call with an empty body",
        r"Active-set path, square-wave reference",
        r"\nouter +30 +90 +\d+/200",
    ],
}


def test_every_part_of_run_all_is_run_here():
    spec = importlib.util.spec_from_file_location("run_all", BENCH / "run_all.py")
    run_all = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_all)
    # the baselines' part is bench_baselines.py, run on its own below
    assert set(run_all.PARTS) == {*_RUN_ALL_LINES, "baselines"}


@pytest.mark.slow
@pytest.mark.parametrize("part", sorted(_RUN_ALL_LINES))
def test_run_all_prints_every_figure_of_issue_12(part):
    """A part at a time, so that the parts can run beside each other."""
    _lines(_run("run_all.py", "--quick", "--only", part), _RUN_ALL_LINES[part])


@pytest.mark.slow
def test_the_other_benchmarks_run():
    _lines(
        _run("bench_sim.py", "--repeats", "1"),
        [r"real-time factor \d+x", r"naive loop .* real-time factor \d+x", r"ratio naive"],
    )
    _lines(
        _run("bench_baselines.py", "--repeats", "1", "--duration", "0.5"),
        [r"mpc-central: per-tick solve median \d+ us", r"nmpc / mpc-central median solve time"],
    )
    _lines(
        _run("bench_allocation.py", "--repeats", "1", "--demands", "20"),
        [r"\| healthy \| \d", r"\| rotor 1 at 50 % \| \d"],
    )
    src = str(BENCH.parent / "src")  # this tree against itself
    tiny = ["--duration", "0.3", "--repeats", "1", "--rounds", "2"]
    _lines(
        _run("side_by_side.py", src, "--preset", "thesis-fig-3.9", *tiny),
        [
            rf"thesis-fig-3\.9 \(0\.3 s\): this tree \d+x, the other \d+x real time; per round "
            rf"{_NUMBER}, {_NUMBER}; median ratio {_NUMBER}"
        ],
    )
