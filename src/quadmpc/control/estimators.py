"""Disturbance estimators as the quadrotor architectures use them (3.5, 4.6–4.7).

Each estimator turns measurements into the additive disturbance ``d`` of every MPC
loop's prediction model ``x⁺ = A x + B u + d`` (3.25, 4.38). Three kinds:

* :class:`NoEstimator` — ``d = cd``, the model's known affine term only (gravity).
* :class:`ChannelEstimator` — one observer per channel at its own rate (0.01 s in the
  thesis): the thesis' discrete ESO (4.35–4.37), a velocity-fed ESO, or a Kalman filter. A
  channel's total disturbance f̂ is an acceleration; the part the loop model already
  contains (gravity for z, drag) is not in it, and it enters each loop as
  ``d = cd + Ed·â`` (ZOH of a held acceleration). Its filtered state may also start the
  loops' predictions (``use_state``).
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
from collections.abc import Mapping
from typing import Any

import numba
import numpy as np

from quadmpc.control.loops import MPCLoop, Schedule
from quadmpc.control.settings import EstimatorSettings, KalmanSettings
from quadmpc.estimation import (
    ChannelModel,
    DisturbanceKalmanFilter,
    DisturbanceObserver,
    ObserverBank,
)
from quadmpc.estimation._observer import fused_update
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

    def observe(
        self, times: np.ndarray, states: np.ndarray, U: np.ndarray, accel_out: np.ndarray
    ) -> None:
        """:meth:`update` at each time and state (rows), the estimate after it in the rows
        of ``accel_out``: the estimate stays."""
        accel_out[:] = self.accel

    def shift_input(self, dU: np.ndarray) -> None:
        """Nothing to shift."""

    def loop_disturbance(self, loop: MPCLoop, x: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """The loop model's known affine term."""
        return loop.model.cd

    def state(self, x: np.ndarray) -> np.ndarray:
        """The measured state (no estimate of it)."""
        return x


class ChannelEstimator:
    """A bank of per-channel observers: the thesis' ESOs (4.35–4.39) or Kalman filters.

    Each estimated channel is the double integrator of its SISO model,
    ``ÿ = −(c/m)·ẏ + b·u + f`` with the drag the MPC models carry and ``b`` from the
    channel's linear model (1/m, 1/Ix, 1/Iy, 1/Iz, ±g), so f̂ counts neither the drag nor
    the gravity the loop models already have. Per kind:

    * ``eso`` fed the position (angle): the thesis' second-order discrete ESO, gains from
      (4.34) at the channel's bandwidth (:meth:`ESOSettings.channel_bandwidth`);
    * ``eso`` fed the velocity (rate): the first-order ESO on the measured rate;
    * ``kalman``: a steady-state Kalman filter fusing position and velocity (angle and rate)
      with the sensors' noise (:class:`~quadmpc.estimation.DisturbanceKalmanFilter`).

    The observers run as one block-diagonal bank at their own rate, fed the input the
    rotors deliver (:class:`~quadmpc.control.actuators.RotorModel`), so a tick costs one
    small update whatever the channel count. The disturbances of the ``loops`` it is built
    with are formed together, once per new estimate (one product for all of them).
    """

    def __init__(
        self,
        quad: Quadrotor,
        cfg: EstimatorSettings,
        *,
        strict: bool = True,
        loops: Mapping[str, MPCLoop] | None = None,
    ) -> None:
        self.channels = cfg.channels
        own = cfg.eso if cfg.kind == "eso" else cfg.kalman
        Ts, form = own.Ts, own.form
        self.schedule = Schedule(Ts, f"the {cfg.kind} estimator", strict=strict)
        self.periods = (Ts,)
        members = []
        meas: list[int] = []
        states: list[int] = []
        known, gains = [], []
        for c in self.channels:
            position, rate, _, _ = _CHANNELS[c]
            model = subsystem(quad, c, Ts)  # the channel's own double integrator
            b, drag = model.B[1, 0], -model.A[1, 1]
            known.append(model.c[1])  # acceleration the loop model already has
            gains.append(b)
            if cfg.kind == "eso":
                fed = [position] if cfg.eso.measure == "position" else [rate]
                channel = ChannelModel(b, cfg.eso.channel_bandwidth(c), drag, cfg.eso.measure)
                members.append(channel.observer(Ts, form))
                estimated = [position, rate] if cfg.eso.measure == "position" else [rate]
            else:
                fed = estimated = [position, rate]
                members.append(self._kalman(cfg.kalman, c, b, drag, quad))
            meas += [STATE_NAMES.index(s) for s in fed]
            states += [STATE_NAMES.index(s) for s in estimated]
        self._bank = ObserverBank(members)
        self._meas = np.array(meas, dtype=np.intp)
        self._states = np.array(states)  # plant-state index of each state estimate
        self._state_index = self._bank.state_index
        self._f_index = self._bank.disturbance_index
        self._acc = np.array(
            [DISTURBANCE_NAMES.index(_CHANNELS[c][2]) for c in self.channels], dtype=np.intp
        )
        self._known = np.array(known, dtype=float)
        # channels driven by a body input: their index in the bank and in [F, τx, τy, τz]
        driven = [k for k, c in enumerate(self.channels) if c in _BODY_INPUT]
        self._driven = np.array(driven, dtype=int)
        self._driven_u = np.array([_BODY_INPUT[self.channels[k]] for k in driven], dtype=int)
        self._driven_b = np.array(gains)[self._driven] if driven else np.zeros(0)
        self._use_state = cfg.use_state
        # each channel's input (see channel_inputs): its body input, or a tilt (x, y)
        self._u_index = np.array([_BODY_INPUT.get(c, 0) for c in self.channels], dtype=np.intp)
        # (channel, 1 for x / 0 for y) of each channel driven by a tilt
        self._tilts = np.array(
            [(k, c == "x") for k, c in enumerate(self.channels) if c in ("x", "y")],
            dtype=np.intp,
        ).reshape(-1, 2)
        self._new_estimates(np.full(6, np.nan))
        self.skipped = 0
        # cd + Ed·â of every loop, stacked (made again when stale), and each loop's view of it
        loops = loops or {}
        models = [loop.model for loop in loops.values()]
        ends = np.cumsum([0] + [m.cd.size for m in models])
        self._loop_cd = np.concatenate([m.cd for m in models] or [np.zeros(0)])
        self._loop_Ed = np.vstack([m.Ed for m in models] or [np.zeros((0, 6))])
        self._loop_d = np.zeros(self._loop_cd.size)
        self._loop_Ed_a = np.zeros(self._loop_cd.size)  # Ed·â
        spans = zip(loops.values(), ends[:-1], ends[1:], strict=True)
        self._loop_views = {loop: self._loop_d[a:b] for loop, a, b in spans}
        self._loop_stale = True

    def channel_inputs(self, x: np.ndarray, U: np.ndarray) -> np.ndarray:
        """The input of each channel's model as applied to the plant: the body input for
        z, φ, θ, ψ; for x and y the tilt that drives them at the current heading
        (ẍ ≈ g·(θ cψ + φ sψ), ÿ ≈ −g·(φ cψ − θ sψ)), the inverse of
        :func:`quadmpc.control.architectures.yaw_rotate`; NaN for x and y at a non-finite
        heading."""
        u = np.empty(len(self.channels))
        _channel_inputs_into(x, U, self._u_index, self._tilts, u)
        return u

    @staticmethod
    def _kalman(k: KalmanSettings, channel: str, b: float, drag: float, quad: Quadrotor) -> Any:
        angular = channel in ("phi", "theta", "psi")
        p = quad.params
        default = 0.3 * (p.kf * p.arm_length / p.Ix if angular else 1.0)
        return DisturbanceKalmanFilter.for_channel(
            k.Ts,
            b,
            drag=drag,
            position_std=k.angle_std if angular else k.position_std,
            velocity_std=k.rate_std if angular else k.velocity_std,
            disturbance_rate_std=k.disturbance_rate.get(channel, default),
            form=k.form,
        )

    def reset(self, t0: float, x: np.ndarray, U: np.ndarray) -> None:
        """Start every observer at the state ``x`` (value and rate of each channel) with the
        acceleration its model already knows (gravity for z) as total disturbance."""
        self.schedule.reset(t0)
        x_hat = np.zeros(self._bank.estimate.size)
        x_hat[self._state_index] = x[self._states]
        x_hat[self._f_index] = self._known
        self._bank.reset(x_hat)
        accel = np.full(6, np.nan)
        accel[self._acc] = 0.0
        self._new_estimates(accel)
        self._loop_stale = True
        self.skipped = 0

    def _new_estimates(self, accel: np.ndarray) -> None:
        """Start the estimates at ``accel`` (NaN where not estimated), and what a primed
        tick's compiled call reads and writes: the bank's arrays (its own for its
        lifetime) and the estimates'."""
        self.accel = accel
        self._accel0 = np.nan_to_num(accel, nan=0.0)  # with zeros where not estimated
        self._tick_args = (
            self._meas, self._u_index, self._tilts, *self._bank.kernel_state(),
            self._f_index, self._known, self._acc, self.accel, self._accel0,
        )  # fmt: skip

    def update(self, t: float, x: np.ndarray, U: np.ndarray) -> None:
        """Run the observers if their tick is due, with the input applied since the last."""
        if not self.schedule.due(t):
            return
        if self._bank.primed:  # the usual tick: one compiled call
            if not _bank_tick(x, U, *self._tick_args):
                self.skipped += 1
                return
        else:
            y, u = x[self._meas], self.channel_inputs(x, U)
            if not (np.isfinite(y).all() and np.isfinite(u).all()):
                self.skipped += 1
                return
            f = self._bank.update_unchecked(y, u)[self._f_index] - self._known
            self.accel[self._acc] = f
            self._accel0[self._acc] = f
        self._loop_stale = True

    def observe(
        self, times: np.ndarray, states: np.ndarray, U: np.ndarray, accel_out: np.ndarray
    ) -> None:
        """:meth:`update` at each time and state (rows) with the input ``U`` held, the
        estimate after each in the rows of ``accel_out``: the primed ticks in one compiled
        call, the same arithmetic as tick by tick."""
        if not self._bank.primed:  # before its first tick: one at a time
            for r, t in enumerate(times):
                self.update(t, states[r], U)
                accel_out[r] = self.accel
            return
        due = np.array([self.schedule.due(t) for t in times.tolist()], dtype=bool)  # floats
        self.skipped += _bank_ticks(states, due, U, self._tick_args, accel_out)
        self._loop_stale = True

    def shift_input(self, dU: np.ndarray) -> None:
        """The input the observers are told the rotors deliver changes by ``dU`` (4,)
        while the plant does not (a rotor fault the observers had absorbed is now known):
        move each body-input channel's ``f̂`` by ``−b·dU`` so that the estimated total
        acceleration ``b·u + f̂`` stays the same (bumpless reconfiguration)."""
        if not self._driven.size:
            return
        x_hat = self._bank.estimate.copy()
        x_hat[self._f_index[self._driven]] -= self._driven_b * dU[self._driven_u]
        self._bank.reset(x_hat)
        self.accel[self._acc] = x_hat[self._f_index] - self._known
        self._accel0[self._acc] = self.accel[self._acc]
        self._loop_stale = True

    def state(self, x: np.ndarray) -> np.ndarray:
        """``x`` with the estimated channels' states replaced by their estimates
        (``use_state``), or ``x`` itself."""
        if not self._use_state:
            return x
        out = x.copy()
        out[self._states] = self._bank.estimate[self._state_index]
        return out

    def loop_disturbance(self, loop: MPCLoop, x: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """``cd + Ed·â`` with the latest acceleration estimates (zero where not estimated);
        for a loop the estimator was built with, a view valid until the next estimate
        (those of all its loops made at once, when the first is asked for)."""
        view = self._loop_views.get(loop)
        if view is None:
            return loop.model.cd + loop.model.Ed @ self._accel0
        if self._loop_stale:
            Ed_a = np.matmul(self._loop_Ed, self._accel0, out=self._loop_Ed_a)
            np.add(self._loop_cd, Ed_a, out=self._loop_d)
            self._loop_stale = False
        return view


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

    def observe(
        self, times: np.ndarray, states: np.ndarray, U: np.ndarray, accel_out: np.ndarray
    ) -> None:
        """:meth:`update` at each time and state (rows), the estimate after it in the rows
        of ``accel_out``: between loop ticks the estimate stays."""
        accel_out[:] = self.accel

    def shift_input(self, dU: np.ndarray) -> None:
        """Not shifted: the loop observers are fed the loops' own inputs, and their
        disturbance estimates unwind a fault's reconfiguration at their poles."""

    def state(self, x: np.ndarray) -> np.ndarray:
        """The measured state (the loop observers' state estimates are not fed back)."""
        return x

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
) -> NoEstimator | ChannelEstimator | LuenbergerEstimator:
    """The estimator ``cfg`` describes, wired to the controller's ``loops``."""
    if cfg.kind in ("eso", "kalman"):
        return ChannelEstimator(quad, cfg, strict=strict, loops=loops)
    if cfg.kind == "luenberger":
        return LuenbergerEstimator(cfg, loops)
    return NoEstimator()


@numba.njit(cache=True)
def _channel_inputs_into(
    x: np.ndarray, U: np.ndarray, u_index: np.ndarray, tilts: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """Each channel's input (:meth:`ChannelEstimator.channel_inputs`) into ``out``: body
    input ``U[u_index[k]]``, or for a tilt channel ``(k, along_x)`` the tilt at heading ψ."""
    for k in range(u_index.shape[0]):
        out[k] = U[u_index[k]]
    if tilts.shape[0]:
        c, s = math.cos(x[8]), math.sin(x[8])  # NaN for a non-finite heading
        for i in range(tilts.shape[0]):
            k = tilts[i, 0]
            out[k] = x[7] * c + x[6] * s if tilts[i, 1] else x[6] * c - x[7] * s


@numba.njit(cache=True)
def _bank_tick(
    x: np.ndarray,
    U: np.ndarray,
    meas: np.ndarray,
    u_index: np.ndarray,
    tilts: np.ndarray,
    fused: np.ndarray,
    x_hat: np.ndarray,
    innovation: np.ndarray,
    C: np.ndarray,
    current: bool,
    f_index: np.ndarray,
    known: np.ndarray,
    acc: np.ndarray,
    accel: np.ndarray,
    accel0: np.ndarray,
) -> bool:  # pragma: no cover - compiled
    """A primed tick of :class:`ChannelEstimator`: measurements ``x[meas]``, the channels'
    inputs, the bank's update in place (:func:`~quadmpc.estimation._observer.fused_update`)
    and each channel's ``f̂`` less what its model knows into ``accel`` and ``accel0``;
    ``False`` (nothing changed) if a measurement or an input is not finite."""
    y = np.empty(meas.shape[0])
    for j in range(meas.shape[0]):
        y[j] = x[meas[j]]
    u = np.empty(u_index.shape[0])
    _channel_inputs_into(x, U, u_index, tilts, u)
    for v in y:
        if not math.isfinite(v):
            return False
    for v in u:
        if not math.isfinite(v):
            return False
    fused_update(fused, x_hat, innovation, C, current, u, y)
    for k in range(f_index.shape[0]):
        f = x_hat[f_index[k]] - known[k]
        accel[acc[k]] = f
        accel0[acc[k]] = f
    return True


@numba.njit(cache=True)
def _bank_ticks(
    states: np.ndarray, due: np.ndarray, U: np.ndarray, bank: tuple, accel_out: np.ndarray
) -> int:  # pragma: no cover - compiled
    """:func:`_bank_tick` at each state (row) where ``due``, with ``U`` and ``bank``, its
    other arguments (``accel`` and ``accel0`` last), ``accel`` after each row in ``accel_out``;
    returns how many due ticks were skipped (not finite)."""
    skipped = 0
    for r in range(states.shape[0]):
        if due[r]:
            skipped += not _bank_tick(states[r], U, *bank)
        accel_out[r] = bank[-2]
    return skipped
