"""The controller comparison of the README: every controller on four cases over 10 seeds.

Runs the four campaigns next to this file (the thesis' Fig. 4.13 circle in random wind,
the same circle in Dryden turbulence, a 2 m step with the tilt bound at 10°, and the
motor-fault circle) into ``runs/compare/<campaign>`` — rerunning resumes, so only missing
runs are flown — and prints one Markdown table per case: how many runs completed, the
means over seeds of the position RMSE, of the largest position error and of the rotor
saturation and effort, the largest tilt of any seed, and the medians over seeds of the
per-tick solve time (p50, p95). The best value of each column is in bold.

    python examples/compare/table.py [--workers 2] [--out runs/compare]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import pandas as pd

from quadmpc.io.campaign import load_campaign, run_campaign

HERE = Path(__file__).resolve().parent
CASES = ("thesis-circle", "dryden-circle", "tight-tilt-step", "motor-fault")
#: (heading, how one run's value is made, how the seeds are combined, best is the lowest)
COLUMNS = {
    "completed": ("completed", None, "sum", False),
    "rmse_position": ("position RMSE (m)", None, "mean", True),
    "rmse_position_after_fault": ("RMSE after the fault (m)", None, "mean", True),
    "max_error": ("max error (m)", "max_error_[xyz]", "mean", True),
    "tilt_max": ("max tilt (°)", None, "max", True),
    "saturation_fraction": ("saturated (%)", None, "mean", True),
    "effort_w_rms": ("effort (w rms)", None, "mean", True),
    "solve_us_median": ("solve p50 (µs)", None, "median", True),
    "solve_us_p95": ("solve p95 (µs)", None, "median", True),
}


def case_table(table: pd.DataFrame) -> pd.DataFrame:
    """Per controller (variant), one value per column of :data:`COLUMNS` present."""
    runs = table.copy()
    runs["completed"] = (runs["termination"] == "completed").astype(int)
    runs["max_error"] = runs[[c for c in runs if c.startswith("max_error_")]].max(axis=1)
    if "tilt_max" in runs:
        runs["tilt_max"] = runs["tilt_max"].map(math.degrees)
    if "saturation_fraction" in runs:
        runs["saturation_fraction"] = 100.0 * runs["saturation_fraction"]
    present = [c for c in COLUMNS if c in runs]
    how = {c: COLUMNS[c][2] for c in present}
    return runs.groupby("variant", sort=False)[present].agg(how)


def markdown(summary: pd.DataFrame, runs_per: int) -> str:
    """The table in Markdown, the best value of each column in bold."""
    head = ["controller", *(COLUMNS[c][0] for c in summary.columns)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    best = {c: (summary[c].min() if COLUMNS[c][3] else summary[c].max()) for c in summary.columns}
    for name, row in summary.iterrows():
        cells = [str(name)]
        for c, v in row.items():
            text = f"{int(v)}/{runs_per}" if c == "completed" else _number(float(v))
            cells.append(f"**{text}**" if v == best[c] else text)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _number(v: float) -> str:
    if not math.isfinite(v):
        return str(v)
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--out", type=Path, default=Path("runs/compare"))
    args = parser.parse_args()
    for case in CASES:
        camp = load_campaign(HERE / f"{case}.yaml")
        table = run_campaign(camp, args.out / camp.name, workers=args.workers)
        seeds = len(camp.spec.seed_list())
        print(f"\n{camp.spec.description}\n")
        print(markdown(case_table(table), seeds))


if __name__ == "__main__":
    main()
