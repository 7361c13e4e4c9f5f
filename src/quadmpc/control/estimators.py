"""Disturbance estimators as the quadrotor architectures use them (3.5, 4.6–4.7).

Each estimator turns measurements into the additive disturbance ``d`` of every MPC
loop's prediction model ``x⁺ = A x + B u + d`` (3.25, 4.38). Three kinds:

* :class:`NoEstimator` — ``d = cd``, the model's known affine term only (gravity).
* :class:`ESOEstimator` — one discrete second-order ESO per channel (4.35–4.37) at its own
  rate (0.01 s in the thesis). A channel's total disturbance f̂ is an acceleration; the
  part the loop model already contains (gravity for z) is subtracted, and the rest enters
  each loop as ``d = cd + Ed·â`` (ZOH of a held acceleration).
* :class:`LuenbergerEstimator` — a Luenberger observer on each loop's model augmented
  with a constant state disturbance (3.26–3.30) in the directions of the chosen channels
  (all of a SISO loop's states; a channel's position and velocity in the cascade loops),
  run at the loop's rate: ``d = cd + E·d̂``.

Every estimator also reports ``accel`` (6,), its estimate of the six plant disturbance
accelerations ``[ax, ay, az, αx, αy, αz]`` (NaN where not estimated), for logs and figures,
and counts in ``skipped`` the updates it skipped because a measurement was not finite
(it then keeps its last estimate).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from quadmpc.control.loops import MPCLoop, Schedule
from quadmpc.control.settings import EstimatorSettings
from quadmpc.estimation import (
    DiscreteESO,
    DiscreteLuenberger,
    DisturbanceObserver,
    settling_time_pole,
)
from quadmpc.model import DISTURBANCE_NAMES, STATE_NAMES, Quadrotor, subsystem

# channel → (measured state, its rate, disturbance acceleration it estimates, states it disturbs)
_CHANNELS = {
    "x": ("x", "vx", "ax", ("x", "vx")),
    "y": ("y", "vy", "ay", ("y", "vy")),
    "z": ("z", "vz", "az", ("z", "vz")),
    "phi": ("phi", "p", "alpha_x", ("phi", "p")),
    "theta": ("theta", "q", "alpha_y", ("theta", "q")),
    "psi": ("psi", "r", "alpha_z", ("psi", "r")),
}
_BODY_INPUT = {"z": 0, "phi": 1, "theta": 2, "psi": 3}
_RATES = ("vx", "vy", "vz", "p", "q", "r")


def channel_input(channel: str, x: np.ndarray, U: np.ndarray) -> float:
    """The input of a channel's model as applied to the plant.

    Body inputs for z, φ, θ, ψ; for x and y the tilt that drives them at the current
    heading (ẍ ≈ g·(θ cψ + φ sψ), ÿ ≈ −g·(φ cψ − θ sψ)), the inverse of
    :func:`quadmpc.control.architectures.yaw_rotate`.
    """
    if channel == "x":
        return x[7] * np.cos(x[8]) + x[6] * np.sin(x[8])
    if channel == "y":
        return x[6] * np.cos(x[8]) - x[7] * np.sin(x[8])
    return U[_BODY_INPUT[channel]]


class NoEstimator:
    """No disturbance estimation: the loops see their model's affine term only."""

    periods: tuple[float, ...] = ()

    def __init__(self) -> None:
        self.accel = np.full(6, np.nan)
        self.skipped = 0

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
    from 4.34, b0 from the channel's linear model: 1/m, 1/Ix, 1/Iy, 1/Iz, ±g) run as one
    block-diagonal observer, so a tick costs one small update whatever the channel count.
    """

    def __init__(self, quad: Quadrotor, cfg: EstimatorSettings, *, strict: bool = True) -> None:
        e = cfg.eso
        s_eso = e.k_eso * settling_time_pole(e.T_r)
        self.channels = cfg.channels
        self.schedule = Schedule(e.Ts, "the ESO bank", strict=strict)
        self.periods = (e.Ts,)
        self._meas = [STATE_NAMES.index(_CHANNELS[c][0]) for c in self.channels]
        self._rate = [STATE_NAMES.index(_CHANNELS[c][1]) for c in self.channels]
        self._acc = [DISTURBANCE_NAMES.index(_CHANNELS[c][2]) for c in self.channels]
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
        self._accel0 = np.zeros(6)
        self.skipped = 0

    def reset(self, t0: float, x: np.ndarray, U: np.ndarray) -> None:
        """Start every observer at the state ``x`` (value and rate of each channel) with the
        acceleration its model already knows (gravity for z) as total disturbance."""
        self.schedule.reset(t0)
        x_hat = np.zeros(3 * len(self.channels))
        x_hat[0::3] = x[self._meas]
        x_hat[1::3] = x[self._rate]
        x_hat[2::3] = self._known
        self._bank.reset(x_hat)
        self.accel = np.full(6, np.nan)
        self.accel[self._acc] = 0.0
        self._accel0 = np.zeros(6)  # the estimates with zeros where not estimated
        self.skipped = 0

    def update(self, t: float, x: np.ndarray, U: np.ndarray) -> None:
        """Run the ESOs if their tick is due, with the input applied since the last tick."""
        if not self.schedule.due(t):
            return
        y = x[self._meas]
        u = np.array([channel_input(c, x, U) for c in self.channels])
        if not math.isfinite(y.sum() + u.sum()):
            self.skipped += 1
            return
        est = self._bank.update_unchecked(y, u)
        self.accel[self._acc] = est[self._f_index] - self._known
        self._accel0[self._acc] = self.accel[self._acc]

    def loop_disturbance(self, loop: MPCLoop, x: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """``cd + Ed·â`` with the latest acceleration estimates (zero where not estimated)."""
        return loop.model.cd + loop.model.Ed @ self._accel0


class _LoopObserver:
    """One loop's disturbance observer and the constant maps around it."""

    def __init__(self, loop: MPCLoop, channels: tuple[str, ...], pole: float) -> None:
        model = loop.model
        n = len(model.states)
        rows = sorted(
            {model.states.index(s) for c in channels for s in _CHANNELS[c][3] if s in model.states}
        )
        self.E = np.eye(n)[:, rows]
        # The known affine term enters as an input column with a constant input of 1.
        B_aug = np.hstack([model.Bd, model.cd[:, None]])
        poles = np.linspace(pole, 0.5 * pole, n + len(rows))
        self.observer = DisturbanceObserver(
            model.Ad, B_aug, np.eye(n), self.E, poles=poles, form="prediction"
        )
        self.index = loop.state_index
        self.cd = model.cd
        # Acceleration channel of each estimated velocity-like state: a = d / Ed[row, ch].
        self.accel_map = [
            (k, col[0], model.Ed[r, col[0]])
            for k, r in enumerate(rows)
            if model.states[r] in _RATES and (col := np.flatnonzero(model.Ed[r])).size == 1
        ]


class LuenbergerEstimator:
    """Per-loop Luenberger observers on the disturbance-augmented models (3.26–3.30)."""

    periods: tuple[float, ...] = ()

    def __init__(self, cfg: EstimatorSettings, loops: dict[str, MPCLoop]) -> None:
        self._obs: dict[str, _LoopObserver] = {}
        for name, loop in loops.items():
            chosen = tuple(c for c in cfg.channels if c in _loop_channels(name))
            if chosen:
                self._obs[name] = _LoopObserver(loop, chosen, cfg.luenberger.pole)
        self.accel = np.full(6, np.nan)
        self.skipped = 0

    def reset(self, t0: float, x: np.ndarray, U: np.ndarray) -> None:
        """Start every observer at the measured state with ``d̂ = 0`` beyond the known term."""
        for lo in self._obs.values():
            lo.observer.reset(np.concatenate([x[lo.index], np.zeros(lo.E.shape[1])]))
            for _, ch, _ in lo.accel_map:
                self.accel[ch] = 0.0
        self.skipped = 0

    def update(self, t: float, x: np.ndarray, U: np.ndarray) -> None:
        """Observers run inside their loop's tick (:meth:`loop_disturbance`)."""

    def loop_disturbance(self, loop: MPCLoop, x: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """Update the loop's observer with its measurement and previous input; ``cd + E·d̂``."""
        lo = self._obs.get(loop.name)
        if lo is None:
            return loop.model.cd
        y = x[lo.index]
        if np.isfinite(y).all() and np.isfinite(u_prev).all():
            lo.observer.update(y, np.append(u_prev, 1.0))
        else:
            self.skipped += 1
        d_hat = lo.observer.disturbance
        for k, ch, gain in lo.accel_map:
            self.accel[ch] = d_hat[k] / gain
        return lo.cd + lo.E @ d_hat


def _loop_channels(loop_name: str) -> tuple[str, ...]:
    if loop_name == "outer":
        return ("x", "y")
    if loop_name == "inner":
        return ("z", "phi", "theta", "psi")
    return (loop_name,)


def make_estimator(
    quad: Quadrotor, cfg: EstimatorSettings, loops: dict[str, MPCLoop], *, strict: bool = True
) -> NoEstimator | ESOEstimator | LuenbergerEstimator:
    """The estimator ``cfg`` describes, wired to the controller's ``loops``."""
    if cfg.kind == "eso":
        return ESOEstimator(quad, cfg, strict=strict)
    if cfg.kind == "luenberger":
        return LuenbergerEstimator(cfg, loops)
    return NoEstimator()
