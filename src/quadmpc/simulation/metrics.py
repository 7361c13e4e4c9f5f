"""Figures of merit of a closed-loop run.

:func:`compute_metrics` returns a flat dict (JSON-ready floats, ints and strings):

* ``rmse_<axis>``, ``max_error_<axis>`` — tracking error of x, y, z (m) and ψ (rad);
  ``rmse_position`` — RMS of the 3-D position error;
* for step references, per stepped axis: ``overshoot_pct_<axis>`` and
  ``settling_time_<axis>`` (2 % band of the step, s after the step; ``inf`` if never);
* for path references (:class:`~quadmpc.references.PathLike`, either way it is followed):
  ``cross_track_rms``, ``cross_track_max`` — distance (m) from the vehicle to the nearest
  point of the geometric path (not to the scheduled point); ``path_progress`` — fraction
  of the path's length completed at the end; ``progress_lag_rms``, ``progress_lag_max`` —
  the scheduled arc length minus the vehicle's progress (m; negative when ahead), the
  progress being the monotone closest-point search of :func:`~quadmpc.references.advance`;
* ``violation_<loop>_<name>`` — largest excursion beyond each bound of each MPC loop (0
  when respected): of the plant state for state bounds, of the loop's commanded input for
  input bounds; ``violation_rotor`` of the applied rotor commands beyond their limits;
* ``tilt_max`` — largest tilt of the body z axis from the vertical, ``arccos(cos φ cos θ)``
  (rad), of every controller alike (the comparison's constraint column);
* ``effort_w_rms`` — RMS deviation of the rotor commands from hover;
  ``saturation_fraction`` — share of plant steps with a clipped rotor;
* ``shortfall_rms_<input>``, ``shortfall_max_<input>`` — commanded (by the loops) minus
  delivered (by the rotors, after any fault and motor lag) body inputs ``F, τx, τy, τz``:
  RMS and largest absolute value (when the run logged its commanded inputs);
* with plant rotor faults: ``rmse_position_after_fault`` — RMS position error (m) of the
  logged samples from the first fault's onset on (a fault of efficiency 1 measures a
  fault-free run over the same window), ``detection_delay`` — seconds from its onset to
  the controller knowing of it (told: 0; detected: the detector's delay; ``inf``: never),
  ``false_detections`` — detections of a rotor not (yet) at fault; after a degraded
  mode (yaw given up, position held): ``hold_time`` — how long the position was held
  before landing or the end, ``hold_error_max`` — largest distance from it (m), and
  ``hold_yaw_rate_max`` — largest |r| meanwhile (rad/s);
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
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numba
import numpy as np

from quadmpc.model import (
    DISTURBANCE_NAMES,
    INPUT_NAMES,
    STATE_NAMES,
    QuadParams,
    Quadrotor,
    wrap_angle,
)
from quadmpc.references import PathLike, advance

if TYPE_CHECKING:
    from quadmpc.simulation.result import SimResult

_AXES = ("x", "y", "z")


class _StepTracker:
    """Overshoot and 2 % settling time of the last step of one axis, fed in time order.

    Fed the whole run at once or chunk by chunk, it gives the same figures: the last step is
    the last change of the reference by more than 1e-12; its amplitude is measured from the
    reference before the change to the reference after it (constant from then on); the
    settling time runs from the step to the sample after the last one outside the band
    (``inf`` if the run ends outside it).
    """

    def __init__(self) -> None:
        self._prev: float | None = None  # the reference at the last sample seen
        self._amp = 0.0  # amplitude of the last step; 0: no step yet
        self._final = self._t_step = 0.0
        self._peak = -math.inf  # largest error past the final value, signed by the step
        self._outside = False  # any sample outside the band since the step
        self._pending = False  # the last sample seen was outside the band
        self._t_settled = 0.0  # time of the sample after the last one outside the band

    def add(self, t: np.ndarray, y: np.ndarray, r: np.ndarray) -> None:
        """Samples ``t``, ``y`` (the axis), ``r`` (its reference), continuing the last ones."""
        if t.size == 0:
            return
        before = r if self._prev is None else np.concatenate([[self._prev], r])
        changes = np.flatnonzero(np.abs(np.diff(before)) > 1e-12)
        if changes.size:
            k = changes[-1] + (0 if self._prev is not None else 1)
            self._amp = float(r[k] - before[changes[-1]])
            self._final, self._t_step = float(r[k]), float(t[k])
            self._peak, self._outside, self._pending = -math.inf, False, False
            t, y = t[k:], y[k:]
        self._prev = float(r[-1])
        if self._amp == 0.0:
            return
        self._peak = max(self._peak, float(np.max((y - self._final) * np.sign(self._amp))))
        outside = np.flatnonzero(np.abs(y - self._final) > 0.02 * abs(self._amp))
        if outside.size:
            self._outside = True
            self._pending = outside[-1] == y.size - 1
            if not self._pending:
                self._t_settled = float(t[outside[-1] + 1])
        elif self._pending:
            self._pending, self._t_settled = False, float(t[0])

    def result(self) -> dict[str, float] | None:
        """``{"overshoot_pct", "settling_time"}``, or ``None`` when the reference never
        changed."""
        if self._amp == 0.0:
            return None
        overshoot = max(0.0, self._peak / abs(self._amp) * 100.0)
        if not self._outside:
            settling = 0.0
        elif self._pending:
            settling = math.inf
        else:
            settling = self._t_settled - self._t_step
        return {"overshoot_pct": overshoot, "settling_time": settling}


class _PathTracker:
    """Cross-track error and progress along a path, fed the plant steps in time order."""

    _BLOCK = 2000  # points measured against every piece of the path at once

    def __init__(self, path: PathLike) -> None:
        self._path = path
        self._s = 0.0  # progress reached
        self._n = 0
        self._cross_sq = self._cross_max = self._lag_sq = 0.0
        self._lag_max = -math.inf

    def add(self, t: np.ndarray, pos: np.ndarray) -> None:
        """Times ``t`` (n,) and positions ``pos`` (n, 3), continuing the last ones."""
        cross = np.concatenate(
            [self._path.project(pos[i : i + self._BLOCK])[1] for i in range(0, len(t), self._BLOCK)]
        )
        progress = advance(self._path, pos, self._s)
        self._s = float(progress[-1])
        lag = self._path.arc_length(t) - progress
        self._n += t.size
        self._cross_sq += float(np.sum(cross**2))
        self._cross_max = max(self._cross_max, float(np.max(cross)))
        self._lag_sq += float(np.sum(lag**2))
        self._lag_max = max(self._lag_max, float(np.max(lag)))

    def metrics(self) -> dict[str, float]:
        """``cross_track_rms``, ``cross_track_max``, ``path_progress``, ``progress_lag_rms``,
        ``progress_lag_max`` (module docstring)."""
        return {
            "cross_track_rms": math.sqrt(self._cross_sq / self._n),
            "cross_track_max": self._cross_max,
            "path_progress": self._s / self._path.length,
            "progress_lag_rms": math.sqrt(self._lag_sq / self._n),
            "progress_lag_max": self._lag_max,
        }


def step_response(t: np.ndarray, y: np.ndarray, r: np.ndarray) -> dict[str, float] | None:
    """Overshoot (%) and 2 % settling time of the last step of ``r`` in the signal ``y``.

    Returns ``None`` when ``r`` never changes.
    """
    tracker = _StepTracker()
    tracker.add(np.asarray(t), np.asarray(y), np.asarray(r))
    return tracker.result()


class PlantRateMetrics:
    """The figures of merit that need every plant step, accumulated chunk by chunk.

    :func:`~quadmpc.simulate` feeds it each stretch of the plant grid as the run goes, so
    the metrics do not depend on the rate the run is logged at; :func:`compute_metrics`
    feeds a whole logged result at once. Sums of squares, maxima and the step trackers
    give the same figures either way (up to the order of floating-point additions).

    Parameters
    ----------
    params : QuadParams
        The vehicle (rotor limits, hover speed).
    loop_info : mapping of LoopInfo
        The controller's loops, for the bounds on plant states.
    step : bool
        The reference is a step: also overshoot and settling time per axis.
    path : PathLike, optional
        The reference is a path: also cross-track error and progress along it.
    """

    #: The arguments of :meth:`add`, in order: :class:`~quadmpc.simulation.SimResult` fields.
    FIELDS = ("x", "ref_pos", "ref_yaw", "w", "saturated", "d_true", "d_est", "U", "U_cmd")

    def __init__(
        self,
        params: QuadParams,
        loop_info: Mapping[str, Any],
        *,
        step: bool,
        path: PathLike | None = None,
    ) -> None:
        self._path = None if path is None else _PathTracker(path)
        self._w0 = Quadrotor(params).hover()[1]
        self._state_bounds = [
            (f"violation_{loop}_{name}", STATE_NAMES.index(name), lo, hi)
            for loop, info in loop_info.items()
            for name, (lo, hi) in info.bounds.items()
            if name in STATE_NAMES and name not in info.inputs
        ]
        bounds = self._state_bounds
        self._bound_col = np.array([col for _, col, _, _ in bounds], dtype=np.int64)
        self._bound_lo = np.array([lo for _, _, lo, _ in bounds], dtype=float)
        self._bound_hi = np.array([hi for _, _, _, hi in bounds], dtype=float)
        self._steps = [_StepTracker() for _ in _AXES] if step else []
        self._n = 0
        self._t_end = math.nan
        self._w_limits = np.array([params.w_min, params.w_max])
        self._sq = np.zeros(4)  # x, y, z, ψ
        self._peak = np.zeros(4)
        self._violation = np.full(len(self._state_bounds), -np.inf)
        # the largest rotor command beyond its limits, the sum of squared command deviations
        # from hover, the cos of the largest tilt, the plant steps with a clipped rotor
        self._totals = np.array([-np.inf, 0.0, 1.0, 0.0])
        self._dist_sq = np.zeros(len(DISTURBANCE_NAMES))
        self._dist_finite = np.ones(len(DISTURBANCE_NAMES), dtype=np.bool_)
        self._short_sq, self._short_peak, self._short_n = np.zeros(4), np.zeros(4), 0
        self._no_cmd = np.empty((0, 4))

    def add(
        self,
        t: np.ndarray,
        x: np.ndarray,
        ref_pos: np.ndarray,
        ref_yaw: np.ndarray,
        w: np.ndarray,
        saturated: np.ndarray,
        d_true: np.ndarray,
        d_est: np.ndarray,
        U: np.ndarray,
        U_cmd: np.ndarray | None,
    ) -> None:
        """The next plant steps (arrays as in :class:`~quadmpc.simulation.SimResult`;
        ``U_cmd`` None when the loops' demands were not logged)."""
        if t.size == 0:
            return
        self._n += t.size
        self._t_end = float(t[-1])
        for tracker, i in zip(self._steps, range(3), strict=False):
            tracker.add(t, x[:, i], ref_pos[:, i])
        if self._path is not None:
            self._path.add(t, x[:, 0:3])
        _accumulate(
            _floats(x),
            _floats(ref_pos),
            _floats(wrap_angle(x[:, 8] - ref_yaw)),
            _floats(w),
            np.ascontiguousarray(saturated, dtype=np.bool_),
            _floats(d_true),
            _floats(d_est),
            _floats(U),
            self._no_cmd if U_cmd is None else _floats(U_cmd),
            (self._bound_col, self._bound_lo, self._bound_hi),
            (self._w0, self._w_limits),
            (self._sq, self._peak, self._violation, self._totals),
            (self._dist_sq, self._dist_finite, self._short_sq, self._short_peak),
        )
        if U_cmd is not None:
            self._short_n += t.size

    def metrics(self) -> dict[str, Any]:
        """The duration, tracking, state-bound, rotor, effort and disturbance-estimate
        figures (see the module docstring)."""
        n = self._n
        rms = np.sqrt(self._sq / n)
        m: dict[str, Any] = {"duration": self._t_end}
        for i, ax in enumerate(_AXES):
            m[f"rmse_{ax}"] = float(rms[i])
            m[f"max_error_{ax}"] = float(self._peak[i])
        m["rmse_psi"] = float(rms[3])
        m["max_error_psi"] = float(self._peak[3])
        m["rmse_position"] = float(np.sqrt(np.sum(self._sq[0:3]) / n))
        for tracker, ax in zip(self._steps, _AXES, strict=False):
            sr = tracker.result()
            if sr is not None:
                m[f"overshoot_pct_{ax}"] = sr["overshoot_pct"]
                m[f"settling_time_{ax}"] = sr["settling_time"]
        if self._path is not None:
            m.update(self._path.metrics())
        for (name, *_), v in zip(self._state_bounds, self._violation, strict=True):
            m[name] = float(max(0.0, v))
        rotor_violation, effort_sq, tilt_cos, saturated = self._totals.tolist()
        m["violation_rotor"] = float(max(0.0, rotor_violation))
        m["tilt_max"] = float(np.arccos(np.clip(tilt_cos, -1.0, 1.0)))
        m["effort_w_rms"] = float(np.sqrt(effort_sq / (4 * n)))
        m["saturation_fraction"] = int(saturated) / n
        for i, ch in enumerate(DISTURBANCE_NAMES):
            if self._dist_finite[i]:
                m[f"disturbance_rmse_{ch}"] = float(np.sqrt(self._dist_sq[i] / n))
        if self._short_n:
            for i, name in enumerate(INPUT_NAMES):
                m[f"shortfall_rms_{name}"] = float(np.sqrt(self._short_sq[i] / self._short_n))
                m[f"shortfall_max_{name}"] = float(self._short_peak[i])
        return m


def _floats(a: np.ndarray) -> np.ndarray:
    """``a`` as a C-contiguous float64 array (itself when it is one): one compiled
    signature for every chunk."""
    return np.ascontiguousarray(a, dtype=np.float64)


@numba.njit(cache=True)
def _accumulate(
    x: np.ndarray,
    ref_pos: np.ndarray,
    yaw_err: np.ndarray,
    w: np.ndarray,
    saturated: np.ndarray,
    d_true: np.ndarray,
    d_est: np.ndarray,
    U: np.ndarray,
    U_cmd: np.ndarray,
    bounds: tuple[np.ndarray, np.ndarray, np.ndarray],
    rotors: tuple[np.ndarray, np.ndarray],
    tracking: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    estimates: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """Fold plant steps into :class:`PlantRateMetrics`' accumulators, in one pass.

    ``bounds``: the state columns bounded and their lower and upper bounds; ``rotors``: the
    hover command and ``[w_min, w_max]``; ``tracking``: the sums of squared and the largest
    errors of x, y, z, ψ (``yaw_err`` already wrapped), the largest violation of each state
    bound, and the totals ``[largest rotor command beyond its limits, sum of squared
    command deviations from hover, cos of the largest tilt, steps with a clipped rotor]``;
    ``estimates``: the sums of squared disturbance-estimate errors, whether each estimate
    was finite throughout, and the sums of squared and the largest body-input shortfalls
    (``U_cmd − U``; ``U_cmd`` with no rows when not logged).

    A NaN error sticks in its largest error (as ``numpy.maximum``); NaN states are ignored
    by the bounds and the tilt, NaN commands by the rotor limits.
    """
    cols, lo, hi = bounds
    w0, limits = rotors
    sq, peak, violation, totals = tracking
    dist_sq, dist_finite, short_sq, short_peak = estimates
    with_cmd = U_cmd.shape[0] == x.shape[0]
    rotor_violation, effort_sq, tilt_cos, clipped = totals[0], totals[1], totals[2], totals[3]
    for k in range(x.shape[0]):
        for i in range(4):
            e = yaw_err[k] if i == 3 else x[k, i] - ref_pos[k, i]
            sq[i] += e * e
            e = abs(e)
            if peak[i] == peak[i] and not peak[i] >= e:  # NaN included
                peak[i] = e
        for j in range(cols.shape[0]):  # NaN: no comparison holds
            v = x[k, cols[j]]
            if v - hi[j] > violation[j]:
                violation[j] = v - hi[j]
            if lo[j] - v > violation[j]:
                violation[j] = lo[j] - v
        any_clipped = False
        for i in range(4):
            if w[k, i] - limits[1] > rotor_violation:
                rotor_violation = w[k, i] - limits[1]
            if limits[0] - w[k, i] > rotor_violation:
                rotor_violation = limits[0] - w[k, i]
            effort_sq += (w[k, i] - w0[i]) ** 2
            any_clipped = any_clipped or saturated[k, i]
        if any_clipped:
            clipped += 1.0
        c = math.cos(x[k, 6]) * math.cos(x[k, 7])
        if c < tilt_cos:
            tilt_cos = c
        for i in range(d_est.shape[1]):
            e = d_est[k, i]
            dist_finite[i] = dist_finite[i] and math.isfinite(e)
            dist_sq[i] += (e - d_true[k, i]) ** 2
        if with_cmd:
            for i in range(4):
                e = U_cmd[k, i] - U[k, i]
                short_sq[i] += e * e
                e = abs(e)
                if short_peak[i] == short_peak[i] and not short_peak[i] >= e:
                    short_peak[i] = e
    totals[0], totals[1], totals[2], totals[3] = rotor_violation, effort_sq, tilt_cos, clipped


_MEDIAN_P95 = np.array([0.5, 0.95])


def median_p95(values: np.ndarray) -> tuple[float, float]:
    """The median and the 95th percentile of the finite ``values`` (at least one), as
    :func:`numpy.median` and :func:`numpy.percentile` give them (linear interpolation
    between order statistics), from one sort: those two take about 70 µs each, which made
    the solve-time figures most of a short run's metrics."""
    ordered = np.sort(values)
    median, p95 = np.interp(_MEDIAN_P95 * (ordered.size - 1), np.arange(ordered.size), ordered)
    return float(median), float(p95)


def _tick_solve_times(loops: dict[str, dict[str, np.ndarray]]) -> dict[str, float]:
    """``solve_us_median`` and ``solve_us_p95`` of the per-tick sums (module docstring).

    The ticks are summed a window of ``_TICK_WINDOW`` ticks of the busiest loop at a time
    (each loop's ``t`` increases, as logged), so a long flight's logs are never copied whole.
    """
    logs = [log for log in loops.values() if log["t"].size]
    if not logs:
        return {}
    busiest = max(logs, key=lambda log: log["t"].size)["t"]
    sums, start = [], [0] * len(logs)
    for edge in [*busiest[_TICK_WINDOW::_TICK_WINDOW], np.inf]:
        stop = [int(np.searchsorted(log["t"], edge)) for log in logs]
        t = np.concatenate([log["t"][a:b] for log, a, b in zip(logs, start, stop, strict=True)])
        st = [log["solve_time"][a:b] * 1e6 for log, a, b in zip(logs, start, stop, strict=True)]
        _, tick = np.unique(t, return_inverse=True)
        sums.append(np.bincount(tick, weights=np.concatenate(st)))
        start = stop
    median, p95 = median_p95(np.concatenate(sums))
    return {"solve_us_median": median, "solve_us_p95": p95}


#: Ticks of the busiest loop summed at a time by :func:`_tick_solve_times`.
_TICK_WINDOW = 1 << 14


def compute_metrics(result: SimResult) -> dict[str, Any]:
    """The figures of merit of ``result`` (see the module docstring): the plant-rate ones
    from ``result.plant_metrics`` when the simulator accumulated them over every plant step,
    otherwise from the logged arrays."""
    m: dict[str, Any] = {
        "scenario": result.name,
        "termination": str(result.termination.value),
        "message": result.message,
    }
    plant = result.plant_metrics
    if plant is None:
        acc = PlantRateMetrics(
            result.params, result.loop_info, step=result.reference_kind == "step"
        )
        acc.add(result.t, *(getattr(result, f) for f in acc.FIELDS))
        plant = acc.metrics()
    m.update(plant)
    for loop, info in result.loop_info.items():
        commanded = result.loops[loop]["u"] if loop in result.loops else np.empty((0, 0))
        for j, name in enumerate(info.inputs):
            if name in info.bounds and commanded.size:
                lo, hi = info.bounds[name]
                v = commanded[:, j]
                m[f"violation_{loop}_{name}"] = float(max(0.0, np.max(v - hi), np.max(lo - v)))
    if result.faults:
        m.update(fault_metrics(result))
    for loop, log in result.loops.items():
        st = log["solve_time"] * 1e6
        m[f"solves_{loop}"] = int(st.size)
        m[f"fallbacks_{loop}"] = int(np.count_nonzero(log["fallback"] != ""))
        if st.size:
            m[f"solve_us_median_{loop}"], m[f"solve_us_p95_{loop}"] = median_p95(st)
            m[f"solve_us_max_{loop}"] = float(np.max(st))
            m[f"slack_max_{loop}"] = float(np.max(log["slack"]))
    m["fallbacks_total"] = int(sum(m[f"fallbacks_{loop}"] for loop in result.loops))
    m.update(_tick_solve_times(result.loops))

    timing = result.timing
    m["wall_time"] = float(timing.get("wall", math.nan))
    m["real_time_factor"] = _ratio(m["duration"], m["wall_time"])
    m["real_time_factor_steady"] = _ratio(
        timing.get("steady_simulated", math.nan), timing.get("steady", math.nan)
    )
    return m


def _ratio(simulated: float, wall: float) -> float:
    return float(simulated / wall) if wall > 0 else math.nan


def fault_metrics(result: SimResult) -> dict[str, float]:
    """``rmse_position_after_fault``, ``detection_delay``, ``false_detections`` and, after a
    degraded mode, ``hold_time``, ``hold_error_max``, ``hold_yaw_rate_max`` (see the module
    docstring)."""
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
        and not any(
            f["rotor"] == e.get("rotor") and e["t"] >= f["t0"] and f["efficiency"] < 1.0
            for f in result.faults
        )
    ]
    after = result.t >= first["t0"]
    err = result.x[after, 0:3] - result.ref_pos[after]
    m = {
        "rmse_position_after_fault": float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
        if after.any()
        else math.nan,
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
