"""Regenerate the golden runs on purpose: ``python tests/golden/regenerate.py [preset ...]``.

Each preset's run is stored downsampled (:data:`EVERY` seconds) with its metrics, so that
a change that moves a reproduced thesis figure fails ``tests/test_golden.py`` loudly. Run
this only when such a change is intended, and say so in the commit message.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

import quadmpc

HERE = Path(__file__).resolve().parent
EVERY = 0.2  # s between stored samples
#: The stored signals: a flight's state, rotor commands and estimates; an LADRC run's
#: output, its estimate, the input and the disturbance estimate.
KEY = (
    *("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r"),
    *("w1", "w2", "w3", "w4"),
    *("dhat_ax", "dhat_ay", "dhat_az", "dhat_alpha_x", "dhat_alpha_y", "dhat_alpha_z"),
    *("y_hat", "u", "f_hat"),
)
#: Metrics that measure the machine, not the flight.
VOLATILE = ("solve_us_", "wall_time", "real_time_factor")


def stable_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    """The metrics without the timing ones, nested run metrics flattened with a dot."""
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        if isinstance(value, dict):
            out.update({f"{key}.{k}": v for k, v in stable_metrics(value).items()})
        elif not any(key.startswith(v) for v in VOLATILE):
            out[key] = value
    return out


def samples(result: Any) -> dict[str, np.ndarray]:
    """The :data:`KEY` columns of the time series at multiples of :data:`EVERY` seconds."""
    cols = result.columns()
    t = np.asarray(cols["t"], dtype=float)
    keep = np.isclose(np.mod(t + 1e-9, EVERY), 0.0, atol=1e-6)
    return {name: np.asarray(cols[name], dtype=float)[keep] for name in KEY if name in cols}


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


def main(names: list[str]) -> None:
    names = names or [s["name"] for s in quadmpc.list_scenarios()]
    for name in names:
        result = quadmpc.simulate_scenario(quadmpc.load_scenario(name))
        np.savez_compressed(HERE / f"{name}.npz", **samples(result))
        metrics = {k: _jsonable(v) for k, v in stable_metrics(result.metrics).items()}
        (HERE / f"{name}.json").write_text(json.dumps(metrics, indent=1, sort_keys=True) + "\n")
        print(f"{name}: {result.termination.value}, {len(metrics)} metrics")


if __name__ == "__main__":
    main(sys.argv[1:])
