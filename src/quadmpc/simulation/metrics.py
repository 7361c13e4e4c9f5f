"""Figures of merit of a closed-loop run.

:func:`compute_metrics` returns a flat dict (JSON-ready floats, ints and strings):

* ``rmse_<axis>``, ``max_error_<axis>`` — tracking error of x, y, z (m) and ψ (rad);
  ``rmse_position`` — RMS of the 3-D position error;
* for step references, per stepped axis: ``overshoot_pct_<axis>`` and
  ``settling_time_<axis>`` (2 % band of the step, s after the step; ``inf`` if never);
* ``violation_<loop>_<name>`` — largest excursion beyond each bound of each MPC loop (0
  when respected): of the plant state for state bounds, of the loop's commanded input for
  input bounds; ``violation_rotor`` of the applied rotor commands beyond their limits;
* ``effort_w_rms`` — RMS deviation of the rotor commands from hover;
  ``saturation_fraction`` — share of plant steps with a clipped rotor;
* per loop: ``fallbacks_<loop>``, ``solves_<loop>``, ``solve_us_median_<loop>``,
  ``solve_us_p95_<loop>``, ``solve_us_max_<loop>``, ``slack_max_<loop>``;
  ``solve_us_median``, ``solve_us_p95`` — of the controller's compute time per control
  tick, the solve times of every loop that ticked at the same instant summed (comparable
  across architectures with one loop or six);
* ``disturbance_rmse_<channel>`` — error of the estimated disturbance accelerations;
* ``wall_time``, ``real_time_factor``, ``termination``, ``message``, ``duration``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from quadmpc.model import DISTURBANCE_NAMES, STATE_NAMES, Quadrotor

if TYPE_CHECKING:
    from quadmpc.simulation.result import SimResult

_AXES = ("x", "y", "z")


def step_response(t: np.ndarray, y: np.ndarray, r: np.ndarray) -> dict[str, float] | None:
    """Overshoot (%) and 2 % settling time of the last step of ``r`` in the signal ``y``.

    Returns ``None`` when ``r`` never changes.
    """
    changes = np.flatnonzero(np.abs(np.diff(r)) > 1e-12)
    if changes.size == 0:
        return None
    k = changes[-1] + 1
    before, final = r[k - 1], r[-1]
    amp = final - before
    after = slice(k, None)
    err = (y[after] - final) * np.sign(amp)
    overshoot = max(0.0, float(np.max(err) / abs(amp) * 100.0))
    outside = np.flatnonzero(np.abs(y[after] - final) > 0.02 * abs(amp))
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == len(err) - 1:
        settling = math.inf
    else:
        settling = float(t[after][outside[-1] + 1] - t[k])
    return {"overshoot_pct": overshoot, "settling_time": settling}


def _tick_solve_times(loops: dict[str, dict[str, np.ndarray]]) -> dict[str, float]:
    """``solve_us_median`` and ``solve_us_p95`` of the per-tick sums (module docstring)."""
    t = np.concatenate([log["t"] for log in loops.values()]) if loops else np.empty(0)
    if not t.size:
        return {}
    st = np.concatenate([log["solve_time"] for log in loops.values()]) * 1e6
    _, tick = np.unique(t, return_inverse=True)
    per_tick = np.bincount(tick, weights=st)
    return {
        "solve_us_median": float(np.median(per_tick)),
        "solve_us_p95": float(np.percentile(per_tick, 95)),
    }


def compute_metrics(result: SimResult) -> dict[str, Any]:
    """The figures of merit of ``result`` (see the module docstring)."""
    m: dict[str, Any] = {
        "scenario": result.name,
        "termination": str(result.termination.value),
        "message": result.message,
        "duration": float(result.t[-1]),
    }
    err = result.x[:, 0:3] - result.ref_pos
    for i, ax in enumerate(_AXES):
        m[f"rmse_{ax}"] = float(np.sqrt(np.mean(err[:, i] ** 2)))
        m[f"max_error_{ax}"] = float(np.max(np.abs(err[:, i])))
    yaw_err = np.angle(np.exp(1j * (result.x[:, 8] - result.ref_yaw)))
    m["rmse_psi"] = float(np.sqrt(np.mean(yaw_err**2)))
    m["max_error_psi"] = float(np.max(np.abs(yaw_err)))
    m["rmse_position"] = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    if result.reference_kind == "step":
        for i, ax in enumerate(_AXES):
            sr = step_response(result.t, result.x[:, i], result.ref_pos[:, i])
            if sr is not None:
                m[f"overshoot_pct_{ax}"] = sr["overshoot_pct"]
                m[f"settling_time_{ax}"] = sr["settling_time"]

    for loop, info in result.loop_info.items():
        for name, (lo, hi) in info.bounds.items():
            if name in STATE_NAMES and name not in info.inputs:
                v = result.x[:, STATE_NAMES.index(name)]
                m[f"violation_{loop}_{name}"] = float(max(0.0, np.max(v - hi), np.max(lo - v)))
        commanded = result.loops[loop]["u"] if loop in result.loops else np.empty((0, 0))
        for j, name in enumerate(info.inputs):
            if name in info.bounds and commanded.size:
                lo, hi = info.bounds[name]
                v = commanded[:, j]
                m[f"violation_{loop}_{name}"] = float(max(0.0, np.max(v - hi), np.max(lo - v)))
    p = result.params
    m["violation_rotor"] = float(max(0.0, np.max(result.w - p.w_max), np.max(p.w_min - result.w)))
    _, w0 = Quadrotor(p).hover()
    m["effort_w_rms"] = float(np.sqrt(np.mean((result.w - w0) ** 2)))
    m["saturation_fraction"] = float(np.mean(np.any(result.saturated, axis=1)))

    for loop, log in result.loops.items():
        st = log["solve_time"] * 1e6
        m[f"solves_{loop}"] = int(st.size)
        m[f"fallbacks_{loop}"] = int(np.count_nonzero(log["fallback"] != ""))
        if st.size:
            m[f"solve_us_median_{loop}"] = float(np.median(st))
            m[f"solve_us_p95_{loop}"] = float(np.percentile(st, 95))
            m[f"solve_us_max_{loop}"] = float(np.max(st))
            m[f"slack_max_{loop}"] = float(np.max(log["slack"]))
    m["fallbacks_total"] = int(sum(m[f"fallbacks_{loop}"] for loop in result.loops))
    m.update(_tick_solve_times(result.loops))

    for i, ch in enumerate(DISTURBANCE_NAMES):
        est = result.d_est[:, i]
        if np.all(np.isfinite(est)):
            m[f"disturbance_rmse_{ch}"] = float(np.sqrt(np.mean((est - result.d_true[:, i]) ** 2)))

    wall = result.timing.get("wall", math.nan)
    m["wall_time"] = float(wall)
    m["real_time_factor"] = float(m["duration"] / wall) if wall and wall > 0 else math.nan
    return m
