"""One MPC loop of an architecture: its subsystem, its MPC, its timing and its log.

A loop is built once from a :class:`~quadmpc.scenario.LoopConfig`: the subsystem model is
derived from the vehicle (:func:`quadmpc.linearize.subsystem`), discretized at the loop's
sample time, and handed to :class:`~quadmpc.mpc.LinearMPC` with the weights and bounds of
the config. Inputs whose bounds the config leaves out get the vehicle's physical limits
(the thesis' Table 3.3 input rows: ±kf·l, [0, 4·kf], ±2·km for the "+" layout).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from quadmpc.io.scenario import LOOP_OUTPUTS, LOOP_SUBSYSTEM, LoopConfig
from quadmpc.model.dynamics import INPUT_NAMES, ROTOR_NAMES, STATE_NAMES, Quadrotor
from quadmpc.model.linearize import Subsystem, subsystem
from quadmpc.mpc import LinearMPC, MPCSolution

_TICK_EPS = 1e-9


def input_limits(quad: Quadrotor) -> dict[str, tuple[float, float]]:
    """Physical limits of the rotor commands and of ``[F, τx, τy, τz]`` over the rotor box.

    Each body input is a row of the mixing matrix; its extreme values over
    ``w ∈ [w_min, w_max]⁴`` are sums of the per-rotor extremes.
    """
    p = quad.params
    lo = np.minimum(quad.M * p.w_min, quad.M * p.w_max).sum(axis=1)
    hi = np.maximum(quad.M * p.w_min, quad.M * p.w_max).sum(axis=1)
    limits = {name: (p.w_min, p.w_max) for name in ROTOR_NAMES}
    limits.update({name: (lo[i], hi[i]) for i, name in enumerate(INPUT_NAMES)})
    return limits


class Schedule:
    """Ticks at exactly ``t0 + k·period`` (integer counter from the time, no drift).

    Called at least once per period it ticks at every ``k``; called less often it ticks
    at the latest due ``k`` and counts the ticks it had to skip in :attr:`skipped`.
    """

    def __init__(self, period: float) -> None:
        self.period = period
        self.reset(0.0)

    def reset(self, t0: float) -> None:
        """Restart the counter at ``t0``."""
        self.t0 = t0
        self.count = 0
        self.skipped = 0
        self.last_tick = t0

    def due(self, t: float) -> bool:
        """True (and the tick is consumed) when a tick time not yet served has been reached."""
        k = math.floor((t - self.t0) / self.period + _TICK_EPS * max(1.0, abs(t)))
        if k < self.count:
            return False
        self.skipped += k - self.count
        self.count = k + 1
        self.last_tick = self.t0 + k * self.period
        return True


@dataclass
class LoopLog:
    """Per-tick record of one MPC loop (lists, turned into arrays by the simulator)."""

    t: list[float] = field(default_factory=list)
    ref: list[np.ndarray] = field(default_factory=list)
    u: list[np.ndarray] = field(default_factory=list)
    status: list[str] = field(default_factory=list)
    fallback: list[str] = field(default_factory=list)
    solve_time: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    slack: list[float] = field(default_factory=list)

    def record(self, t: float, ref: np.ndarray, sol: MPCSolution) -> None:
        """Append one solve."""
        self.t.append(t)
        self.ref.append(ref)
        self.u.append(sol.u0)
        self.status.append(str(sol.status.value))
        self.fallback.append(sol.fallback or "")
        self.solve_time.append(sol.solve_time)
        self.iterations.append(sol.iterations)
        self.slack.append(float(np.max(sol.slack)) if sol.slack.size else 0.0)

    def arrays(self) -> dict[str, np.ndarray]:
        """The log as arrays."""
        return {
            "t": np.asarray(self.t, dtype=float),
            "ref": np.asarray(self.ref, dtype=float),
            "u": np.asarray(self.u, dtype=float),
            "status": np.asarray(self.status, dtype=str),
            "fallback": np.asarray(self.fallback, dtype=str),
            "solve_time": np.asarray(self.solve_time, dtype=float),
            "iterations": np.asarray(self.iterations, dtype=int),
            "slack": np.asarray(self.slack, dtype=float),
        }


class MPCLoop:
    """An MPC on one decoupled subsystem, ticking at its own period.

    Attributes
    ----------
    name : str
        Loop name (``"x"``, ``"theta"``, ``"outer"``, …).
    model : Subsystem
        The discretized subsystem (3.17–3.24).
    mpc : LinearMPC
    state_index : list of int
        Where the loop's states sit in the 12-state plant vector.
    schedule : Schedule
    log : LoopLog
    """

    def __init__(self, name: str, cfg: LoopConfig, quad: Quadrotor) -> None:
        self.name = name
        self.cfg = cfg
        self.model: Subsystem = subsystem(quad, LOOP_SUBSYSTEM[name], cfg.Ts)
        self.state_index = self.model.state_index(STATE_NAMES)
        states, inputs = self.model.states, self.model.inputs
        outputs = LOOP_OUTPUTS[name]
        C = np.zeros((len(outputs), len(states)))
        for i, out in enumerate(outputs):
            C[i, states.index(out)] = 1.0
        limits = input_limits(quad)
        u_lo = np.array([limits.get(u, (-np.inf, np.inf))[0] for u in inputs])
        u_hi = np.array([limits.get(u, (-np.inf, np.inf))[1] for u in inputs])
        du_lo = np.full(len(inputs), -np.inf)
        du_hi = np.full(len(inputs), np.inf)
        x_lo = np.full(len(states), -np.inf)
        x_hi = np.full(len(states), np.inf)
        for key, (lo, hi) in cfg.bounds.items():
            if key in inputs:
                j = inputs.index(key)
                u_lo[j], u_hi[j] = max(lo, u_lo[j]), min(hi, u_hi[j])
            else:
                j = states.index(key)
                x_lo[j], x_hi[j] = lo, hi
        for key, (lo, hi) in cfg.rate_bounds.items():
            j = inputs.index(key)
            du_lo[j], du_hi[j] = lo, hi
        Q = np.diag(np.broadcast_to(np.asarray(cfg.Q, dtype=float), (len(outputs),)))
        R = np.diag(np.broadcast_to(np.asarray(cfg.R, dtype=float), (len(inputs),)))
        N, P, Nu = cfg.N, None, cfg.Nu
        if cfg.law == "lqr" or cfg.terminal == "dare":
            # The infinite-horizon cost-to-go of the unconstrained loop (DARE).
            P = scipy.linalg.solve_discrete_are(self.model.Ad, self.model.Bd, C.T @ Q @ C, R)
        if cfg.law == "lqr":
            # Saturated LQR baseline: one step with the DARE terminal weight is the
            # infinite-horizon LQR law (clipped to the input and rate bounds); no state bounds.
            N, Nu = 1, None
            x_lo = x_hi = None
        self.horizon = N
        self.mpc = LinearMPC(
            self.model.Ad,
            self.model.Bd,
            C,
            N,
            Q,
            R,
            Nu=Nu,
            P=P,
            u_min=u_lo,
            u_max=u_hi,
            du_min=du_lo if np.isfinite(du_lo).any() else None,
            du_max=du_hi if np.isfinite(du_hi).any() else None,
            x_min=x_lo,
            x_max=x_hi,
            soft=cfg.soft,
            on_nonfinite="fallback",
        )
        # Where each input's applied value comes from: ("U"|"w", index), or None for a
        # virtual input (a state commanded to an inner loop: its own last command).
        self._applied = [
            ("U", INPUT_NAMES.index(u))
            if u in INPUT_NAMES
            else ("w", ROTOR_NAMES.index(u))
            if u in ROTOR_NAMES
            else None
            for u in inputs
        ]
        self.schedule = Schedule(cfg.Ts)
        self.preview_offsets = cfg.Ts * np.arange(1, N + 1)
        self.log = LoopLog()
        self.solution: MPCSolution | None = None

    def reset(self, t0: float) -> None:
        """Restart timing, MPC warm start and log."""
        self.schedule.reset(t0)
        self.mpc.reset()
        self.log = LoopLog()
        self.solution = None

    def solve(self, t: float, x: np.ndarray, ref: np.ndarray, d: np.ndarray) -> MPCSolution:
        """Solve at plant state ``x`` for the reference preview ``ref`` (N, p), log it.

        The log keeps ``ref[0]``, the reference for ``t + Ts`` (the first predicted output).
        """
        sol = self.mpc.solve(x[self.state_index], ref, d)
        self.solution = sol
        self.log.record(t, ref[0], sol)
        return sol

    def applied_input(self, U: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The input the loop's model saw over its last period: applied rotor/body inputs,
        or the loop's own last command for virtual inputs (tilts, climb rate)."""
        last = self.solution.u0 if self.solution is not None else self.model.u_trim
        return np.array(
            [
                last[j] if a is None else (U if a[0] == "U" else w)[a[1]]
                for j, a in enumerate(self._applied)
            ]
        )

    def plan_at(self, times: np.ndarray) -> np.ndarray:
        """The latest plan's inputs held (ZOH) at the given times, shape (len(times), m)."""
        sol = self.solution
        if sol is None:
            raise RuntimeError(f"loop {self.name}: no plan yet")
        k = np.floor((times - self.schedule.last_tick) / self.cfg.Ts + 1e-9).astype(int)
        return sol.u[np.clip(k, 0, sol.u.shape[0] - 1)]
