"""Steady-state real-time factors of two source trees measured at the same time, one core each.

``python benchmarks/side_by_side.py OTHER_SRC [--preset thesis-fig-3.6] [--duration 5]
[--repeats 5] [--rounds 8]``

``OTHER_SRC`` is the ``src`` folder of another checkout (``git worktree add /tmp/old
<commit>`` gives ``/tmp/old/src``). Each round runs this tree's and the other tree's
``simulate`` (as ``run_all.py``'s steady part does: a 1-s warm-up, then ``--repeats``
flights) in two processes at once, each on one core, the cores swapped every round. This
machine's speed drifts by tens of percent over seconds, so runs made one after the other
compare the moments as much as the code; two runs at the same moment share the drift. Prints
each round's ratio of medians (this tree over the other) and the median of those ratios.
Needs two cores.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from run_all import _STEADY

SRC = Path(__file__).resolve().parents[1] / "src"


def _start(src: Path, cpu: int, preset: str, repeats: int, duration: float) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(src)}
    pin = f"import os; os.sched_setaffinity(0, {{{cpu}}}); exec({_STEADY!r})"
    args = [preset, str(repeats), "1", json.dumps(duration)]
    return subprocess.Popen(
        [sys.executable, "-c", pin, *args], env=env, stdout=subprocess.PIPE, text=True
    )


def _rtfs(proc: subprocess.Popen) -> list[float]:
    out, _ = proc.communicate()
    if proc.returncode != 0:
        raise SystemExit(f"a measurement failed (exit status {proc.returncode})")
    values: list[float] = json.loads(out.strip().splitlines()[-1])
    return values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("other", type=Path, help="the other tree's src folder")
    parser.add_argument("--preset", default="thesis-fig-3.6")
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=8)
    args = parser.parse_args()
    if not (args.other / "quadmpc").is_dir():
        parser.error(f"other: no quadmpc package in {args.other}")
    if len(os.sched_getaffinity(0)) < 2:
        parser.error("needs two cores")
    ratios, mine, theirs = [], [], []
    for k in range(args.rounds):
        cpus = (0, 1) if k % 2 == 0 else (1, 0)
        here = _start(SRC, cpus[0], args.preset, args.repeats, args.duration)
        there = _start(args.other, cpus[1], args.preset, args.repeats, args.duration)
        a, b = _rtfs(here), _rtfs(there)
        mine += a
        theirs += b
        ratios.append(statistics.median(a) / statistics.median(b))
    print(
        f"{args.preset} ({args.duration:g} s): this tree {statistics.median(mine):.0f}x, the "
        f"other {statistics.median(theirs):.0f}x real time; per round "
        f"{', '.join(f'{r:.2f}' for r in ratios)}; median ratio {statistics.median(ratios):.2f}"
    )


if __name__ == "__main__":
    main()
