"""Disturbance estimators as the quadrotor architectures use them (3.5, 4.6–4.7).

Each estimator turns measurements into the additive disturbance ``d`` of every MPC
loop's prediction model ``x⁺ = A x + B u + d`` (3.25, 4.38). Three kinds:

* :class:`NoEstimator` — ``d`` is the model's known affine term only (gravity).
* :class:`ESOEstimator` — one discrete second-order ESO per channel (4.35–4.37) at its own
  rate (0.01 s in the thesis). A channel's total disturbance f̂ is an acceleration; the
  part the loop model already contains (gravity for z) is subtracted, and the rest enters
  each loop as ``d = cd + Ed·â`` (ZOH of a held acceleration).
* :class:`LuenbergerEstimator` — a Luenberger observer on each chosen loop's model
  augmented with a constant state disturbance (3.26–3.30), run at the loop's rate; its
  ``d̂`` is the loop's ``d`` directly.

Every estimator also reports ``accel`` (6,), its estimate of the six plant disturbance
accelerations ``[ax, ay, az, αx, αy, αz]`` (NaN where not estimated), for logs and figures.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from quadmpc.control.loops import MPCLoop, Schedule
from quadmpc.dynamics import DISTURBANCE_NAMES, INPUT_NAMES, ROTOR_NAMES, STATE_NAMES, Quadrotor
from quadmpc.estimation import (
    DiscreteESO,
    DiscreteLuenberger,
    DisturbanceObserver,
    settling_time_pole,
)
from quadmpc.linearize import subsystem
from quadmpc.scenario import EstimatorConfig

# channel → (measured state, disturbance acceleration it estimates)
_CHANNELS = {
    "x": ("x", "ax"),
    "y": ("y", "ay"),
    "z": ("z", "az"),
    "phi": ("phi", "alpha_x"),
    "theta": ("theta", "alpha_y"),
    "psi": ("psi", "alpha_z"),
}


def channel_input(channel: str, x: np.ndarray, U: np.ndarray) -> float:
    """The input of a channel's model as applied to the plant.

    Body inputs for z, φ, θ, ψ; for x and y the tilt that drives them at the current
    heading (ẍ ≈ g·(θ cψ + φ sψ), ÿ ≈ −g·(φ cψ − θ sψ)).
    """
    if channel == "x":
        return x[7] * np.cos(x[8]) + x[6] * np.sin(x[8])
    if channel == "y":
        return x[6] * np.cos(x[8]) - x[7] * np.sin(x[8])
    return U[("z", "phi", "theta", "psi").index(channel)]


class NoEstimator:
    """No disturbance estimation: the loops see their model's affine term only."""

    accel = np.full(6, np.nan)
    periods: tuple[float, ...] = ()

    def reset(self, t0: float, x: np.ndarray, U: np.ndarray) -> None:
        """Nothing to reset."""

    def update(self, t: float, x: np.ndarray, U: np.ndarray) -> None:
        """Nothing to update."""

    def loop_disturbance(self, loop: MPCLoop, x: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """The loop model's known affine term."""
        return loop.model.cd


class ESOEstimator:
    """A bank of discrete ESOs, one per channel (thesis 4.35–4.39).

    The channels' second-order ESOs (:class:`~quadmpc.estimation.DiscreteESO`, gains
    from 4.34) are run as one block-diagonal observer, so a tick costs one small update
    whatever the number of channels.
    """

    def __init__(self, quad: Quadrotor, cfg: EstimatorConfig) -> None:
        e = cfg.eso
        s_eso = e.k_eso * settling_time_pole(e.T_r)
        self.channels = cfg.channels
        self.schedule = Schedule(e.Ts)
        self.periods = (e.Ts,)
        self._meas = [STATE_NAMES.index(_CHANNELS[c][0]) for c in self.channels]
        self._acc = [DISTURBANCE_NAMES.index(_CHANNELS[c][1]) for c in self.channels]
        blocks: list[tuple[np.ndarray, ...]] = []
        known = []
        for c in self.channels:
            model = subsystem(quad, c, e.Ts)  # the channel's own double integrator
            known.append(model.c[1])  # acceleration the loop model already has
            eso = DiscreteESO(2, model.B[1, 0], e.Ts, s_eso=s_eso, form=e.form)
            blocks.append((*eso.matrices, eso.gains[:, None]))
        A, B, C, L = (scipy.linalg.block_diag(*parts) for parts in zip(*blocks, strict=True))
        self._bank = DiscreteLuenberger(A, B, C, L, e.form, None)
        self._known = np.array(known)
        self._f_index = 3 * np.arange(len(self.channels)) + 2
        self.accel = np.full(6, np.nan)

    def reset(self, t0: float, x: np.ndarray, U: np.ndarray) -> None:
        """Start every observer at the measured value, at rest, with the known acceleration."""
        self.schedule.reset(t0)
        x_hat = np.zeros(3 * len(self.channels))
        x_hat[0::3] = x[self._meas]
        x_hat[2::3] = self._known
        self._bank.reset(x_hat)
        self.accel = np.full(6, np.nan)
        self.accel[self._acc] = 0.0

    def update(self, t: float, x: np.ndarray, U: np.ndarray) -> None:
        """Run the ESOs if their tick is due, with the input applied since the last tick."""
        if not self.schedule.due(t):
            return
        u = [channel_input(c, x, U) for c in self.channels]
        est = self._bank.update(x[self._meas], u)
        self.accel[self._acc] = est[self._f_index] - self._known

    def loop_disturbance(self, loop: MPCLoop, x: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """``cd + Ed·â`` with the latest acceleration estimates (zero where not estimated)."""
        a = np.nan_to_num(self.accel, nan=0.0)
        return loop.model.cd + loop.model.Ed @ a


class LuenbergerEstimator:
    """Per-loop Luenberger observers on the disturbance-augmented models (3.26–3.30)."""

    def __init__(self, quad: Quadrotor, cfg: EstimatorConfig, loops: dict[str, MPCLoop]) -> None:
        self.periods: tuple[float, ...] = ()
        self._obs: dict[str, DisturbanceObserver] = {}
        self._chosen = [name for name in loops if _loop_channels(name) & set(cfg.channels)]
        self.pole = cfg.luenberger.pole
        for name in self._chosen:
            model = loops[name].model
            n = len(model.states)
            poles = np.linspace(self.pole, 0.5 * self.pole, 2 * n)
            self._obs[name] = DisturbanceObserver(
                model.Ad, model.Bd, np.eye(n), np.eye(n), poles=poles, form="prediction"
            )
        self._loops = loops
        self.accel = np.full(6, np.nan)

    def reset(self, t0: float, x: np.ndarray, U: np.ndarray) -> None:
        """Start every observer at the measured state with ``d̂`` = the known affine term."""
        for name, obs in self._obs.items():
            loop = self._loops[name]
            obs.reset(np.concatenate([x[loop.state_index], loop.model.cd]))
        self.accel = np.full(6, np.nan)

    def update(self, t: float, x: np.ndarray, U: np.ndarray) -> None:
        """Observers run inside their loop's tick (:meth:`loop_disturbance`)."""

    def loop_disturbance(self, loop: MPCLoop, x: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """Update the loop's observer with its measurement and previous input; return d̂."""
        obs = self._obs.get(loop.name)
        if obs is None:
            return loop.model.cd
        obs.update(x[loop.state_index], u_prev)
        d_hat = obs.disturbance
        model = loop.model
        excess = d_hat - model.cd
        for row, state in enumerate(model.states):
            col = np.flatnonzero(np.abs(model.Ed[row]) > 0)
            if state in ("vx", "vy", "vz", "p", "q", "r") and col.size == 1:
                self.accel[col[0]] = excess[row] / model.Ed[row, col[0]]
        return d_hat


def _loop_channels(loop_name: str) -> set[str]:
    if loop_name == "outer":
        return {"x", "y"}
    if loop_name == "inner":
        return {"z", "phi", "theta", "psi"}
    return {loop_name}


def applied_loop_input(loop: MPCLoop, U: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The input a loop's model saw over its last period: applied rotor/body inputs,
    or the loop's own last command for virtual inputs (tilts, climb rate)."""
    last = loop.solution.u0 if loop.solution is not None else loop.model.u_trim
    out = np.array(last, dtype=float)
    for j, name in enumerate(loop.model.inputs):
        if name in INPUT_NAMES:
            out[j] = U[INPUT_NAMES.index(name)]
        elif name in ROTOR_NAMES:
            out[j] = w[ROTOR_NAMES.index(name)]
    return out


def make_estimator(
    quad: Quadrotor, cfg: EstimatorConfig, loops: dict[str, MPCLoop]
) -> NoEstimator | ESOEstimator | LuenbergerEstimator:
    """The estimator a scenario's ``controller.estimator`` asks for."""
    if cfg.kind == "eso":
        return ESOEstimator(quad, cfg)
    if cfg.kind == "luenberger":
        return LuenbergerEstimator(quad, cfg, loops)
    return NoEstimator()
