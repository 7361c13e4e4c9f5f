"""Multi-rate closed-loop simulation of a quadrotor scenario.

The plant is integrated by fixed-step RK4 (default 1 ms). The controller is called at its
base period (the largest period of which every loop and observer period is a multiple);
each loop ticks at exactly ``k·Ts`` inside it, and the command is held between ticks
(zero-order hold). All plant steps between two calls run in one compiled call
(:meth:`quadmpc.dynamics.Quadrotor.advance`), logging into preallocated arrays; the
disturbances are sampled on the whole plant grid before the run.

A run that produces a non-finite state, flies away or tilts past the limit, or whose
controller raises, stops with a :class:`Termination` reason and keeps its partial log.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from functools import cached_property
from typing import Any

import numpy as np

from quadmpc._validate import integer_multiple
from quadmpc.control import QuadController, build_controller
from quadmpc.errors import ConfigError, ParameterError
from quadmpc.io.scenario import MotorFault, QuadrotorScenario
from quadmpc.model.dynamics import (
    DISTURBANCE_NAMES,
    INPUT_NAMES,
    ROTOR_NAMES,
    STATE_NAMES,
    Quadrotor,
)
from quadmpc.model.params import QuadParams


class Termination(StrEnum):
    """Why a run ended."""

    COMPLETED = "completed"
    NON_FINITE = "non-finite state"
    DIVERGED = "diverged"
    CONTROLLER_ERROR = "controller error"
    INTERRUPTED = "interrupted"


@dataclass(eq=False)
class SimResult:
    """Everything a run logged, on the plant grid unless said otherwise.

    Attributes
    ----------
    scenario : QuadrotorScenario
        The fully resolved scenario that was run.
    t : numpy.ndarray (n,)
        Plant time grid (s).
    x : numpy.ndarray (n, 12)
        Plant state, order :data:`quadmpc.dynamics.STATE_NAMES`.
    U : numpy.ndarray (n, 4)
        Body inputs the plant received from ``t[k]`` on (``M·w``, less any motor fault).
    w : numpy.ndarray (n, 4)
        Rotor commands the controller sent from ``t[k]`` on.
    saturated : numpy.ndarray (n, 4) of bool
        Rotors the mixer clipped.
    d_true : numpy.ndarray (n, 6)
        Disturbance accelerations applied to the plant.
    d_est : numpy.ndarray (n, 6)
        The estimator's acceleration estimates, held between controller calls (NaN where
        a channel is not estimated).
    ref_pos : numpy.ndarray (n, 3), ref_yaw : numpy.ndarray (n,)
        The trajectory reference.
    loops : dict
        Per MPC loop: arrays ``t``, ``ref``, ``u``, ``status``, ``fallback``,
        ``solve_time``, ``iterations``, ``slack`` at that loop's ticks.
    termination : Termination
    message : str
    timing : dict
        Wall-clock seconds: ``wall`` (all of :func:`simulate`), ``setup`` (building the
        controller, sampling the disturbances), ``plant``, ``controller``, ``logging``
        (the rest: the per-tick bookkeeping and the final reference sample).
    """

    scenario: QuadrotorScenario
    t: np.ndarray
    x: np.ndarray
    U: np.ndarray
    w: np.ndarray
    saturated: np.ndarray
    d_true: np.ndarray
    d_est: np.ndarray
    ref_pos: np.ndarray
    ref_yaw: np.ndarray
    loops: dict[str, dict[str, np.ndarray]]
    termination: Termination = Termination.COMPLETED
    message: str = ""
    timing: dict[str, float] = field(default_factory=dict)

    @property
    def params(self) -> QuadParams:
        """The parameters of the simulated vehicle (with any ``plant.mismatch``)."""
        return self.scenario.plant_params()

    @cached_property
    def metrics(self) -> dict[str, Any]:
        """Figures of merit (see :func:`quadmpc.metrics.compute_metrics`)."""
        from quadmpc.simulation.metrics import compute_metrics

        return compute_metrics(self)

    def columns(self) -> dict[str, np.ndarray]:
        """The plant-rate time series as named columns."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        groups = (
            (STATE_NAMES, self.x, ""),
            (INPUT_NAMES, self.U, ""),
            (ROTOR_NAMES, self.w, ""),
            (ROTOR_NAMES, self.saturated, "sat_"),
            (DISTURBANCE_NAMES, self.d_true, "d_"),
            (DISTURBANCE_NAMES, self.d_est, "dhat_"),
            (("x", "y", "z"), self.ref_pos, "ref_"),
        )
        for names, arr, prefix in groups:
            for i, name in enumerate(names):
                cols[prefix + name] = arr[:, i]
        cols["ref_psi"] = self.ref_yaw
        return cols

    def to_pandas(self) -> Any:
        """The plant-rate time series as a :class:`pandas.DataFrame`."""
        import pandas as pd

        return pd.DataFrame(self.columns())


def _rotor_efficiency(faults: list[MotorFault], t: float) -> np.ndarray:
    """Fraction of its command each rotor delivers at time ``t``."""
    eff = np.ones(4)
    for f in faults:
        if f.active(t):
            eff[f.rotor - 1] *= f.efficiency
    return eff


def _check_timing(scenario: QuadrotorScenario, ctrl: QuadController) -> tuple[int, int]:
    dt = scenario.plant.dt
    try:
        for p in ctrl.periods:
            integer_multiple(p, dt, "controller period")
        per_tick = integer_multiple(ctrl.base_period, dt, "controller base period")
        n_steps = integer_multiple(scenario.duration, dt, "duration")
    except ParameterError as exc:
        raise ConfigError(f"{exc} (plant.dt = {dt})") from None
    return per_tick, n_steps


def simulate(
    scenario: QuadrotorScenario,
    *,
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Fly a quadrotor scenario in closed loop and return its log.

    Parameters
    ----------
    scenario
        A validated scenario (:func:`quadmpc.load_scenario`).
    progress
        Called with the completed fraction (0–1) about a hundred times during the run.
    """
    if not isinstance(scenario, QuadrotorScenario):
        raise ConfigError(
            f"simulate: needs a quadrotor scenario, got {type(scenario).__name__} "
            "(LADRC experiments run with quadmpc.adrc.experiments)"
        )
    wall0 = time.perf_counter()
    quad = Quadrotor(scenario.plant_params())
    ctrl = build_controller(scenario)
    ref = scenario.make_reference()
    dt = scenario.plant.dt
    per_tick, n_steps = _check_timing(scenario, ctrl)
    n = n_steps + 1
    t = np.arange(n) * dt
    d_true = np.zeros((n, 6))
    # Child i of the scenario's seed drives disturbance i; the next one the sensor noise.
    n_dist = len(scenario.disturbances)
    seeds = np.random.SeedSequence(scenario.seed).spawn(n_dist + 1)
    for dist, seed in zip(scenario.make_disturbances(), seeds, strict=False):
        d_true += dist.sample(t, np.random.default_rng(seed))
    noise_std = np.asarray(scenario.plant.noise.std())
    noise = (
        np.random.default_rng(seeds[n_dist]).standard_normal((n_steps // per_tick + 1, 12))
        * noise_std
        if noise_std.any()
        else None
    )

    x = np.empty((n, 12))
    x0 = np.zeros(12)
    x0[0:3] = (
        ref.initial_position if scenario.initial.position is None else scenario.initial.position
    )
    x0[8] = ref.initial_yaw if scenario.initial.yaw is None else scenario.initial.yaw
    x[0] = x0
    U = np.empty((n, 4))
    w = np.empty((n, 4))
    sat = np.zeros((n, 4), dtype=bool)
    d_est = np.empty((n, 6))
    ctrl.reset(x0, 0.0)
    setup = time.perf_counter() - wall0

    faults = scenario.faults
    termination, message = Termination.COMPLETED, ""
    t_plant = t_ctrl = 0.0
    max_dist, max_tilt = scenario.plant.max_distance, scenario.plant.max_tilt
    report_every = max(1, n_steps // per_tick // 100)
    last = filled = 0  # index of the last valid state; rows with a command logged
    try:
        for j, k in enumerate(range(0, n_steps, per_tick)):
            c0 = time.perf_counter()
            try:
                cmd = ctrl.update(k * dt, x[k] if noise is None else x[k] + noise[j], ref)
            except Exception as exc:  # any controller failure ends the run cleanly
                termination = Termination.CONTROLLER_ERROR
                message = f"controller raised at t = {k * dt:.3f} s: {type(exc).__name__}: {exc}"
                break
            c1 = time.perf_counter()
            steps = min(per_tick, n_steps - k)
            filled = k + steps  # rows [k, filled) carry this command
            U_plant = cmd.U if not faults else quad.M @ (cmd.w * _rotor_efficiency(faults, k * dt))
            U[k : k + steps] = U_plant
            w[k : k + steps] = cmd.w
            sat[k : k + steps] = cmd.saturated
            d_est[k : k + steps] = ctrl.estimator.accel
            p0 = time.perf_counter()
            done = quad.advance(x[k], U_plant, d_true[k : k + steps], dt, x[k + 1 : k + 1 + steps])
            p1 = time.perf_counter()
            t_ctrl += c1 - c0
            t_plant += p1 - p0
            last = k + done
            if done < steps:
                termination = Termination.NON_FINITE
                message = f"non-finite plant state at t = {(last + 1) * dt:.3f} s"
                break
            xe = x[last]
            if math.hypot(xe[0], xe[1], xe[2]) > max_dist or max(abs(xe[6]), abs(xe[7])) > max_tilt:
                termination = Termination.DIVERGED
                pos = np.round(xe[0:3], 2).tolist()
                message = (
                    f"diverged at t = {last * dt:.3f} s: position {pos} m, "
                    f"roll {np.degrees(xe[6]):.1f}°, pitch {np.degrees(xe[7]):.1f}°"
                )
                break
            if progress is not None and j % report_every == 0:
                progress(k / n_steps)
    except KeyboardInterrupt:  # Ctrl-C: stop cleanly and return what was simulated
        termination = Termination.INTERRUPTED
        message = f"interrupted at t = {last * dt:.3f} s"
    # A last state no command acted on repeats the one before it (or the initial hold).
    if 0 < last and last >= filled:
        for arr in (U, w, sat, d_est):
            arr[last] = arr[last - 1]
    elif last == 0:
        U[0], w[0], sat[0] = ctrl.command.U, ctrl.command.w, ctrl.command.saturated
        d_est[0] = ctrl.estimator.accel
    keep = slice(0, last + 1)
    s = ref.sample(t[keep])
    if progress is not None:
        progress(1.0)
    wall = time.perf_counter() - wall0
    return SimResult(
        scenario=scenario,
        t=t[keep],
        x=x[keep],
        U=U[keep],
        w=w[keep],
        saturated=sat[keep],
        d_true=d_true[keep],
        d_est=d_est[keep],
        ref_pos=s.pos,
        ref_yaw=s.yaw,
        loops=ctrl.logs(),
        termination=termination,
        message=message or "completed",
        timing={
            "wall": wall,
            "plant": t_plant,
            "controller": t_ctrl,
            "setup": setup,
            "logging": max(0.0, wall - setup - t_plant - t_ctrl),
        },
    )
