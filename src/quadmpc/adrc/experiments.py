"""The thesis' Chapter 4 LADRC experiments: closed-loop runners, metrics and figures.

Runners are pure (parameters in, an :class:`LadrcResult` out, no files):

* :func:`continuous_example` — Fig. 4.3/4.4: continuous LADRC on the process (4.12) with
  K = D = T = 1, b0 = 1, T_r = 1 s, s_ESO = 10·s_CL (K_P = 36, K_D = 12 are computed).
* :func:`discrete_example` — Fig. 4.6/4.7: the same loop with the current-form discrete
  ESO, Ts = 0.01 s, k_ESO = 5 and the input disturbance from t = 10 s.
* :func:`robustness_family` — the fixed controller on processes with varied K, D or T
  (Herbst 2013, the thesis' ref. [14]).

The thesis gives no step times or amplitudes for Fig. 4.3/4.4 (its Fig. 4.6 only says the
disturbance acts from t = 10 s); this module's choices are a unit reference step at
t = 1 s and an input disturbance step d = 0.5 (output units, 4.13) at t = 5 s
(continuous) or t = 10 s (discrete).

An :class:`LadrcResult` holds one run, or several (a robustness family), and follows the
:class:`~quadmpc.result.RunResult` protocol like a quadrotor flight: columns, metrics,
figures (:mod:`quadmpc.adrc.figures`), termination.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, ClassVar, Literal

import numpy as np

from quadmpc._validate import positive
from quadmpc.adrc.controller import LADRC
from quadmpc.adrc.process import SecondOrderProcess
from quadmpc.errors import ParameterError
from quadmpc.estimation import ESO, DiscreteESO
from quadmpc.model.integrate import rk4_step
from quadmpc.result import Figures, Termination, drawn_by

Parameter = Literal["K", "D", "T"]

#: Process parameter values of :func:`robustness_family` by default.
ROBUSTNESS_VALUES: dict[str, tuple[float, ...]] = {
    "K": (0.2, 0.5, 1.0, 2.0, 5.0),
    "D": (0.1, 0.5, 1.0, 5.0, 10.0),
    "T": (0.5, 0.7, 1.0, 1.5, 2.0),
}

#: Columns of a run's time series (the fields of :class:`LadrcRun` after its name).
LADRC_COLUMNS = ("t", "r", "y", "y_hat", "u", "d", "f", "f_hat")
_BAND = 0.02  # 2 % settling band
_DIVERGENCE = 1e6  # a run stops once a state exceeds this times the largest step size

_FIGURES = "quadmpc.adrc.figures"


@dataclass(frozen=True, eq=False)
class LadrcRun:
    """Time series and figures of merit of one LADRC closed-loop run.

    Attributes
    ----------
    name : str
        Label of the run.
    t : numpy.ndarray
        Time (s).
    r, y, y_hat : numpy.ndarray
        Reference, process output and its estimate x̂_1 (output units).
    u : numpy.ndarray
        Applied (saturated) input.
    d : numpy.ndarray
        External input disturbance of (4.13) (output units).
    f, f_hat : numpy.ndarray
        True total disturbance ``f = ÿ − b0·u`` and its estimate x̂_3 (output units/s²).
        For a discrete run the true f is evaluated with the input and disturbance held over
        the previous sample period — the information the estimate at that sample is based on.
    process : SecondOrderProcess
        The controlled process.
    settings : dict
        Controller and scenario settings of the run (b0, T_r, k_eso, Ts, step times …).
    metrics : dict
        ``settling_time`` (s, 2 % band, after the reference step, ∞ if never settled),
        ``overshoot_pct``, ``iae`` (∫|r − y|dt), ``disturbance_peak`` (max |y − r| after
        the disturbance step), ``disturbance_recovery_time`` (s, back inside the 2 % band),
        ``estimate_error_rms`` (over the whole run, including the reference step, where f
        jumps with u if b ≠ b0) and ``estimate_error_final`` (|f − f̂|, output units/s²),
        ``output_estimate_error_max`` (max |y − ŷ|), and ``diverged`` (1.0 if a state
        exceeded 10⁶ times the largest step size; the run then stops, the remaining
        samples are NaN and every other metric is ∞).
    """

    name: str
    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    y_hat: np.ndarray
    u: np.ndarray
    d: np.ndarray
    f: np.ndarray
    f_hat: np.ndarray
    process: SecondOrderProcess
    settings: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)


def _settling(t: np.ndarray, err: np.ndarray, band: float, t0: float) -> float:
    """Time after ``t0`` from which ``|err|`` stays within ``band`` (∞ if it never does)."""
    outside = np.flatnonzero(np.abs(err) > band)
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == err.size - 1:
        return math.inf
    return float(t[last + 1] - t0)


_METRIC_KEYS = (
    "settling_time",
    "overshoot_pct",
    "iae",
    "disturbance_peak",
    "disturbance_recovery_time",
    "estimate_error_rms",
    "estimate_error_final",
    "output_estimate_error_max",
)


def loop_metrics(
    t: np.ndarray,
    r: np.ndarray,
    y: np.ndarray,
    f: np.ndarray,
    f_hat: np.ndarray,
    y_hat: np.ndarray,
    *,
    r_time: float,
    r_amp: float,
    d_time: float,
) -> dict[str, float]:
    """Figures of merit of a reference step at ``r_time`` followed by a disturbance step.

    The settling time and overshoot are measured on ``[r_time, d_time)`` against the
    2 % band ``0.02·|r_amp|`` around the final reference; the disturbance metrics on
    ``[d_time, end]`` against the same band. See :class:`LadrcRun` for the keys.
    """
    if np.any(np.isnan(y)):
        return dict.fromkeys(_METRIC_KEYS, math.inf) | {"diverged": 1.0}
    band = _BAND * abs(r_amp)
    step = (t >= r_time) & (t < d_time)
    after = t >= d_time
    sign = 1.0 if r_amp >= 0 else -1.0
    err = y - r
    return {
        "settling_time": _settling(t[step], err[step], band, r_time),
        "overshoot_pct": max(0.0, float(np.max(sign * err[step]))) / abs(r_amp) * 100.0,
        "iae": float(np.trapezoid(np.abs(err), t)),
        "disturbance_peak": float(np.max(np.abs(err[after]))),
        "disturbance_recovery_time": _settling(t[after], err[after], band, d_time),
        "estimate_error_rms": float(np.sqrt(np.mean((f - f_hat) ** 2))),
        "estimate_error_final": float(abs(f[-1] - f_hat[-1])),
        "output_estimate_error_max": float(np.max(np.abs(y - y_hat))),
        "diverged": 0.0,
    }


def simulate_loop(
    process: SecondOrderProcess,
    controller: LADRC,
    *,
    t_end: float,
    r_time: float,
    r_amp: float,
    d_time: float,
    d_amp: float,
    dt: float = 1e-3,
    name: str = "",
) -> LadrcRun:
    """Simulate LADRC on the process for a reference step and an input-disturbance step.

    A continuous controller is integrated jointly with the process by classical RK4 with
    step ``dt`` (reference and disturbance held over each step). A discrete controller runs
    at its sample time: at ``t_k = k·Ts`` it reads ``y(t_k)`` and outputs u(k), which the
    process receives through a zero-order hold (exact transition, 4.31); ``dt`` is unused.
    Step times are rounded to the time grid.

    Parameters
    ----------
    process : SecondOrderProcess
    controller : LADRC
        A controller of order 2 (reset here, so a controller can be reused).
    t_end : float
        Duration (s).
    r_time, r_amp : float
        Time (s) and size of the reference step (from 0).
    d_time, d_amp : float
        Time (s) and size of the input-disturbance step (from 0), after ``r_time``.
    dt : float
        Integration step of a continuous loop (s).
    name : str
        Label of the result.
    """
    if controller.observer.order != 2:
        raise ParameterError("controller: the process of (4.12) needs a second-order LADRC")
    if r_amp == 0 or not math.isfinite(r_amp):
        raise ParameterError(f"r_amp: the reference step must be finite and non-zero, got {r_amp}")
    controller.reset()
    if not 0.0 <= r_time < d_time < positive(t_end, "t_end"):
        raise ParameterError(
            f"need 0 ≤ r_time < d_time < t_end, got {r_time!r}, {d_time!r}, {t_end!r}"
        )
    observer = controller.observer
    h = observer.Ts if isinstance(observer, DiscreteESO) else positive(dt, "dt")
    t = np.arange(round(t_end / h) + 1) * h
    r = np.where(t >= round(r_time / h) * h - 0.5 * h, r_amp, 0.0)
    d = np.where(t >= round(d_time / h) * h - 0.5 * h, d_amp, 0.0)
    limit = _DIVERGENCE * max(1.0, abs(r_amp), abs(d_amp))
    run = _run_discrete if controller.discrete else _run_continuous
    y, y_hat, u, f, f_hat = run(process, controller, t, r, d, limit)
    u_min, u_max = controller.limits
    settings = {
        "b0": controller.observer.b0,
        "T_r": controller.settling_time,
        "K_P": float(controller.controller_gains[0]),
        "K_D": float(controller.controller_gains[1]),
        "s_eso": controller.observer_pole,
        "Ts": h if controller.discrete else 0.0,
        "dt": h,
        "u_min": u_min,
        "u_max": u_max,
        "r_time": r_time,
        "r_amp": r_amp,
        "d_time": d_time,
        "d_amp": d_amp,
    }
    metrics = loop_metrics(t, r, y, f, f_hat, y_hat, r_time=r_time, r_amp=r_amp, d_time=d_time)
    return LadrcRun(name, t, r, y, y_hat, u, d, f, f_hat, process, settings, metrics)


def _run_continuous(
    process: SecondOrderProcess,
    controller: LADRC,
    t: np.ndarray,
    r: np.ndarray,
    d: np.ndarray,
    limit: float,
) -> tuple[np.ndarray, ...]:
    observer = controller.observer
    assert isinstance(observer, ESO)  # a continuous controller
    h = float(t[1] - t[0])
    z = np.zeros(5)  # [y, ẏ, x̂_1, x̂_2, x̂_3], process and observer at rest
    log = np.full((t.size, 5), np.nan)
    u = np.full(t.size, np.nan)
    f = np.full(t.size, np.nan)

    def rhs(z: np.ndarray, rk: float, dk: float, _: None, out: np.ndarray) -> None:
        uk = controller.control(rk, z[2:])
        out[:2] = process.derivative(z[:2], uk, dk)
        out[2:] = observer.derivative(z[2:], z[0], uk)

    nxt = np.empty_like(z)
    stages = np.empty((5, z.size))

    for k in range(t.size):
        if not np.all(np.abs(z) < limit):
            break
        log[k] = z
        u[k] = controller.control(r[k], z[2:])
        f[k] = process.total_disturbance(z[:2], u[k], d[k], observer.b0)
        rk4_step(rhs, z, r[k], r[k], r[k], d[k], None, h, nxt, stages)
        z, nxt = nxt, z
    return log[:, 0], log[:, 2], u, f, log[:, 4]


def _run_discrete(
    process: SecondOrderProcess,
    controller: LADRC,
    t: np.ndarray,
    r: np.ndarray,
    d: np.ndarray,
    limit: float,
) -> tuple[np.ndarray, ...]:
    observer = controller.observer
    assert isinstance(observer, DiscreteESO)  # a discrete controller
    Ad, Bd = process.discretize(float(t[1] - t[0]))
    y, y_hat, u, f, f_hat = (np.full(t.size, np.nan) for _ in range(5))
    x = np.zeros(2)
    u_prev = d_prev = 0.0
    for k in range(t.size):
        if not np.all(np.abs(x) < limit):
            break
        y[k] = x[0]
        f[k] = process.total_disturbance(x, u_prev, d_prev, observer.b0)
        u[k] = controller.update(x[0], r[k])
        y_hat[k], f_hat[k] = observer.estimate[0], observer.disturbance
        x = Ad @ x + Bd @ np.array([u[k], d[k]])
        u_prev, d_prev = u[k], d[k]
    return y, y_hat, u, f, f_hat


@dataclass(frozen=True, eq=False)
class LadrcResult:
    """The runs of one LADRC experiment, as a :class:`~quadmpc.result.RunResult`.

    Attributes
    ----------
    name : str
    runs : tuple of LadrcRun
        One run, or a robustness family.
    meta : dict
        Plain data carried to files and figures (``figure``).
    """

    kind: ClassVar[str] = "ladrc"

    name: str
    runs: tuple[LadrcRun, ...]
    meta: dict[str, Any] = field(default_factory=dict)

    def named(self, name: str, *, figure: str | None = None) -> LadrcResult:
        """The same result under another name (and thesis figure label)."""
        return replace(self, name=name, meta={**self.meta, "figure": figure})

    @property
    def termination(self) -> Termination:
        """``DIVERGED`` if any run diverged, else ``COMPLETED``."""
        diverged = any(run.metrics.get("diverged", 0.0) for run in self.runs)
        return Termination.DIVERGED if diverged else Termination.COMPLETED

    @property
    def message(self) -> str:
        """Which runs diverged, or ``"completed"``."""
        bad = [run.name for run in self.runs if run.metrics.get("diverged", 0.0)]
        return f"diverged: {', '.join(bad)}" if bad else "completed"

    @property
    def metrics(self) -> dict[str, Any]:
        """The run's metrics; by run name if there are several."""
        if len(self.runs) == 1:
            return dict(self.runs[0].metrics)
        return {run.name: dict(run.metrics) for run in self.runs}

    def columns(self) -> dict[str, np.ndarray]:
        """Every run's samples stacked, with a ``run`` column naming the run."""
        cols: dict[str, np.ndarray] = {
            "run": np.concatenate(
                [np.full(run.t.size, run.name, dtype=object) for run in self.runs]
            )
        }
        for c in LADRC_COLUMNS:
            cols[c] = np.concatenate([getattr(run, c) for run in self.runs])
        return cols

    def units(self) -> dict[str, str]:
        """Units of the columns: seconds, and the process' own units for the signals."""
        units = {c: "process units" for c in LADRC_COLUMNS}
        units.update({"run": "", "t": "s", "f": "process units/s²", "f_hat": "process units/s²"})
        return units

    def to_pandas(self) -> Any:
        """:meth:`columns` as a :class:`pandas.DataFrame`."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def tables(self) -> dict[str, Any]:
        """No further tables."""
        return {}

    def table_parts(self) -> dict[str, Iterator[Any]]:
        """No further tables."""
        return {}

    def info(self) -> dict[str, Any]:
        """Each run's name, process and settings."""
        return {
            "name": self.name,
            "meta": dict(self.meta),
            "runs": [
                {
                    "name": run.name,
                    "process": {"K": run.process.K, "D": run.process.D, "T": run.process.T},
                    "settings": run.settings,
                }
                for run in self.runs
            ],
        }

    def figures(self) -> Figures:
        """Figs. 4.3/4.4 (4.6/4.7) for one run; the overlaid outputs for a family
        (:mod:`quadmpc.adrc.figures`)."""
        if len(self.runs) == 1:
            run = self.runs[0]
            return Figures(
                {
                    "outputs": drawn_by(_FIGURES, "plot_outputs", run),
                    "disturbances": drawn_by(_FIGURES, "plot_disturbances", run),
                }
            )
        return Figures({"robustness": drawn_by(_FIGURES, "plot_robustness", self.runs)})

    @classmethod
    def overlay(cls, results: Mapping[str, LadrcResult]) -> Figures:
        """Every run of every result overlaid, labelled by the mapping's keys."""
        runs: list[LadrcRun] = []
        for label, res in results.items():
            many = len(res.runs) > 1
            runs += [
                replace(run, name=f"{label}: {run.name}" if many else label) for run in res.runs
            ]
        title = f"Variants of {next(iter(results.values())).name}"
        return Figures({"outputs": drawn_by(_FIGURES, "plot_robustness", runs, title)})

    @classmethod
    def from_saved(
        cls,
        info: Mapping[str, Any],
        series: Any,
        tables: Mapping[str, Any],
        status: Mapping[str, Any],
    ) -> LadrcResult:
        """Rebuild a saved result (see :class:`~quadmpc.result.RunResult`)."""
        infos = info["runs"]
        metrics = status["metrics"]
        per_run = [metrics] if len(infos) == 1 else [metrics[i["name"]] for i in infos]
        runs = tuple(
            LadrcRun(
                i["name"],
                **{c: series.loc[series["run"] == i["name"], c].to_numpy() for c in LADRC_COLUMNS},
                process=SecondOrderProcess(**i["process"]),
                settings=i["settings"],
                metrics=run_metrics,
            )
            for i, run_metrics in zip(infos, per_run, strict=True)
        )
        return cls(str(info["name"]), runs, dict(info.get("meta", {})))


def continuous_example(
    *,
    K: float = 1.0,
    D: float = 1.0,
    T: float = 1.0,
    b0: float = 1.0,
    T_r: float = 1.0,
    k_eso: float = 10.0,
    t_end: float = 10.0,
    r_time: float = 1.0,
    r_amp: float = 1.0,
    d_time: float = 5.0,
    d_amp: float = 0.5,
    dt: float = 1e-3,
    u_min: float = -math.inf,
    u_max: float = math.inf,
) -> LadrcResult:
    """Fig. 4.3/4.4: continuous LADRC (4.17–4.23) on the process (4.12).

    Defaults are the thesis' nominal case (K = D = T = 1, b0 = 1, T_r = 1 s,
    s_ESO = 10·s_CL, hence K_P = 36, K_D = 12).
    """
    controller = LADRC(b0, T_r, k_eso, u_min=u_min, u_max=u_max)
    run = simulate_loop(
        SecondOrderProcess(K, D, T),
        controller,
        t_end=t_end,
        r_time=r_time,
        r_amp=r_amp,
        d_time=d_time,
        d_amp=d_amp,
        dt=dt,
        name="Fig. 4.3/4.4 continuous LADRC",
    )
    return LadrcResult("continuous-ladrc", (run,))


def discrete_example(
    *,
    K: float = 1.0,
    D: float = 1.0,
    T: float = 1.0,
    b0: float = 1.0,
    T_r: float = 1.0,
    k_eso: float = 5.0,
    Ts: float = 0.01,
    form: Literal["current", "prediction"] = "current",
    t_end: float = 20.0,
    r_time: float = 1.0,
    r_amp: float = 1.0,
    d_time: float = 10.0,
    d_amp: float = 0.5,
    u_min: float = -math.inf,
    u_max: float = math.inf,
) -> LadrcResult:
    """Fig. 4.6/4.7: discrete LADRC with the ZOH-discretized ESO (4.24–4.34).

    Defaults are the thesis' case (K = D = T = 1, b0 = 1, T_r = 1 s, k_ESO = 5,
    Ts = 0.01 s, current form, input disturbance from t = 10 s).
    """
    controller = LADRC(b0, T_r, k_eso, Ts=Ts, form=form, u_min=u_min, u_max=u_max)
    run = simulate_loop(
        SecondOrderProcess(K, D, T),
        controller,
        t_end=t_end,
        r_time=r_time,
        r_amp=r_amp,
        d_time=d_time,
        d_amp=d_amp,
        name=f"Fig. 4.6/4.7 discrete LADRC ({form} form)",
    )
    return LadrcResult("discrete-ladrc", (run,))


def robustness_family(
    parameter: Parameter,
    values: Sequence[float] | None = None,
    *,
    discrete: bool = False,
) -> LadrcResult:
    """The fixed nominal controller on processes with one of K, D, T varied (Herbst 2013).

    The controller is designed for K = D = T = 1 (b0 = 1, T_r = 1 s; k_ESO = 10
    continuous as in :func:`continuous_example`, or 5 discrete as in
    :func:`discrete_example`) and kept; only the process changes.

    Parameters
    ----------
    parameter : {"K", "D", "T"}
        Which process parameter to vary.
    values : sequence of float, optional
        Its values; :data:`ROBUSTNESS_VALUES` by default.
    discrete : bool
        Use the discrete loop instead of the continuous one.
    """
    if parameter not in ROBUSTNESS_VALUES:
        raise ParameterError(f"parameter: expected one of 'K', 'D', 'T', got {parameter!r}")
    runner: Callable[..., LadrcResult] = discrete_example if discrete else continuous_example
    runs = []
    for value in ROBUSTNESS_VALUES[parameter] if values is None else values:
        (run,) = runner(**{parameter: float(value)}).runs
        runs.append(replace(run, name=f"{parameter} = {value:g}"))
    return LadrcResult(f"ladrc-robustness-{parameter}", tuple(runs))


EXPERIMENTS: Mapping[str, Callable[..., LadrcResult]] = MappingProxyType(
    {
        "continuous": continuous_example,
        "discrete": discrete_example,
        "robustness": robustness_family,
    }
)
"""The experiments a scenario file can name (``experiment:``), by name."""
