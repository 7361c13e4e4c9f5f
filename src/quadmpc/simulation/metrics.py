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
* ``shortfall_rms_<input>``, ``shortfall_max_<input>`` — commanded (by the loops) minus
  delivered (by the rotors, after any fault and motor lag) body inputs ``F, τx, τy, τz``:
  RMS and largest absolute value (when the run logged its commanded inputs);
* with plant rotor faults: ``detection_delay`` — seconds from the first fault's onset to
  the controller knowing of it (told: 0; detected: the detector's delay; ``inf``: never),
  ``false_detections`` — detections of a rotor not (yet) at fault; after a degraded
  mode (yaw given up, position held): ``hold_time`` — how long the position was held
  before landing or the end, ``hold_error_max`` — largest distance from it (m), and
  ``hold_yaw_rate_max`` — largest |r| meanwhile (rad/s);
* per loop: ``fallbacks_<loop>``, ``solves_<loop>``, ``solve_us_median_<loop>``,
  ``solve_us_p95_<loop>``, ``solve_us_max_<loop>``, ``slack_max_<loop>``;
* ``disturbance_rmse_<channel>`` — error of the estimated disturbance accelerations;
* ``wall_time``, ``real_time_factor``, ``termination``, ``message``, ``duration``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from quadmpc.model import DISTURBANCE_NAMES, INPUT_NAMES, STATE_NAMES, Quadrotor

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

    if result.U_cmd is not None:
        short = result.U_cmd - result.U
        for i, name in enumerate(INPUT_NAMES):
            m[f"shortfall_rms_{name}"] = float(np.sqrt(np.mean(short[:, i] ** 2)))
            m[f"shortfall_max_{name}"] = float(np.max(np.abs(short[:, i])))
    if result.faults:
        m.update(fault_metrics(result))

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

    for i, ch in enumerate(DISTURBANCE_NAMES):
        est = result.d_est[:, i]
        if np.all(np.isfinite(est)):
            m[f"disturbance_rmse_{ch}"] = float(np.sqrt(np.mean((est - result.d_true[:, i]) ** 2)))

    wall = result.timing.get("wall", math.nan)
    m["wall_time"] = float(wall)
    m["real_time_factor"] = float(m["duration"] / wall) if wall and wall > 0 else math.nan
    return m


def fault_metrics(result: SimResult) -> dict[str, float]:
    """``detection_delay``, ``false_detections`` and, after a degraded mode, ``hold_time``,
    ``hold_error_max``, ``hold_yaw_rate_max`` (see the module docstring)."""
    first = min(result.faults, key=lambda f: f["t0"])
    learned = [
        e["t"]
        for e in result.events
        if e["kind"] in ("fault-known", "fault-detected")
        and e.get("rotor") == first["rotor"]
        and e["t"] >= first["t0"]
    ]
    wrong = [
        e
        for e in result.events
        if e["kind"] == "fault-detected"
        and not any(f["rotor"] == e.get("rotor") and e["t"] >= f["t0"] for f in result.faults)
    ]
    m = {
        "detection_delay": float(learned[0] - first["t0"]) if learned else math.inf,
        "false_detections": float(len(wrong)),
    }
    held = [e for e in result.events if e["kind"] in ("degraded", "hover-impossible")]
    if held:
        start = held[0]["t"]
        ends = [e["t"] for e in result.events if e["kind"] == "landing" and e["t"] >= start]
        end = ends[0] if ends else float(result.t[-1])
        span = (result.t >= start) & (result.t <= end)
        dist = np.linalg.norm(result.x[span, 0:3] - np.asarray(held[0]["position"]), axis=1)
        m["hold_time"] = float(end - start)
        m["hold_error_max"] = float(np.max(dist, initial=0.0))
        m["hold_yaw_rate_max"] = float(np.max(np.abs(result.x[span, 11]), initial=0.0))
    return m
