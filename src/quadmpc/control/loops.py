"""One MPC loop of an architecture: its subsystem, its MPC, its timing and its log.

A loop is built once from :class:`~quadmpc.control.settings.LoopSettings`: the subsystem
model is derived from the vehicle (:func:`quadmpc.model.subsystem`), discretized at the
loop's sample time, and handed to :class:`~quadmpc.mpc.LinearMPC` with the weights and
bounds of the settings. Inputs whose bounds the settings leave out get the vehicle's
physical limits (the thesis' Table 3.3 input rows: ±kf·l, [0, 4·kf], ±2·km for the "+"
layout, erratum 5 of docs/conventions.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from enum import StrEnum
from types import MappingProxyType
from typing import Protocol

import numba
import numpy as np
import scipy.linalg

from quadmpc.control.preview import PreviewCache
from quadmpc.control.settings import LoopSettings
from quadmpc.errors import ParameterError, TimingError
from quadmpc.model import (
    INPUT_NAMES,
    ROTOR_NAMES,
    STATE_NAMES,
    SUBSYSTEMS,
    Quadrotor,
    Subsystem,
    zoh,
)
from quadmpc.model import subsystem as make_subsystem
from quadmpc.mpc import LinearMPC

_TICK_EPS = 1e-9

LOOP_SUBSYSTEM: Mapping[str, str] = MappingProxyType(
    {
        "x": "x",
        "y": "y",
        "z": "z",
        "phi": "phi",
        "theta": "theta",
        "psi": "psi",
        "outer": "scheme1-outer",
        "inner": "scheme1-inner",
    }
)
"""The decoupled subsystem (:data:`quadmpc.model.SUBSYSTEMS`) each loop controls."""

LOOP_OUTPUTS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "x": ("x",),
        "y": ("y",),
        "z": ("z",),
        "phi": ("phi",),
        "theta": ("theta",),
        "psi": ("psi",),
        "outer": ("x", "y", "z"),
        "inner": ("vz", "phi", "theta", "psi"),
    }
)
"""The states each loop tracks (its MPC outputs)."""


def loop_model_names(loop: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``(states, inputs)`` of a loop's model."""
    return SUBSYSTEMS[LOOP_SUBSYSTEM[loop]]


def input_limits(quad: Quadrotor) -> dict[str, tuple[float, float]]:
    """Physical limits of the rotor commands and of ``[F, τx, τy, τz]`` over the rotor box.

    Each body input is a row of the mixing matrix; its extreme values over
    ``w ∈ [w_min, w_max]⁴`` are sums of the per-rotor extremes.
    """
    p = quad.params
    lo = np.minimum(quad.M * p.w_min, quad.M * p.w_max).sum(axis=1)
    hi = np.maximum(quad.M * p.w_min, quad.M * p.w_max).sum(axis=1)
    limits = {name: (p.w_min, p.w_max) for name in ROTOR_NAMES}
    limits.update({name: (float(lo[i]), float(hi[i])) for i, name in enumerate(INPUT_NAMES)})
    return limits


def check_loop(name: str, settings: LoopSettings, quad: Quadrotor) -> None:
    """Check a loop's settings against its model and the vehicle, without building it.

    Bound names must be states or inputs of the loop's model, rate bounds inputs; every
    virtual input (a state commanded to an inner loop) must have an explicit bound (possibly
    infinite); ``Q``/``R`` lists must have one weight per output / input; input bounds must
    overlap the vehicle's limits.

    Raises
    ------
    ParameterError
        Naming ``loops.<name>.<field>``.
    """
    if name not in LOOP_SUBSYSTEM:
        raise ParameterError(f"loops: unknown loop {name!r}; known: {', '.join(LOOP_SUBSYSTEM)}")
    states, inputs = loop_model_names(name)
    where = f"loops.{name}"
    for key in settings.bounds:
        if key not in states and key not in inputs:
            raise ParameterError(
                f"{where}.bounds: unknown name {key!r}; allowed: {', '.join(states + inputs)}"
            )
    for key in settings.rate_bounds:
        if key not in inputs:
            raise ParameterError(
                f"{where}.rate_bounds: unknown input {key!r}; allowed: {', '.join(inputs)}"
            )
    for key in inputs:
        if key in STATE_NAMES and key not in settings.bounds:
            raise ParameterError(
                f"{where}.bounds.{key}: required — {key} is a virtual input "
                "(a command to an inner loop) and has no physical limit; "
                "[-.inf, .inf] leaves it free"
            )
    for wname, weights, count in (
        ("Q", settings.Q, len(LOOP_OUTPUTS[name])),
        ("R", settings.R, len(inputs)),
    ):
        if isinstance(weights, tuple) and len(weights) != count:
            raise ParameterError(f"{where}.{wname}: expected {count} weights, got {len(weights)}")
    limits = input_limits(quad)
    for key, (lo, hi) in settings.bounds.items():
        if key in limits and (lo > limits[key][1] or hi < limits[key][0]):
            raise ParameterError(
                f"{where}.bounds.{key}: [{lo:g}, {hi:g}] lies outside the vehicle's limits "
                f"[{limits[key][0]:.6g}, {limits[key][1]:.6g}]"
            )


class Schedule:
    """Ticks at exactly ``t0 + k·period`` (integer counter from the time, no drift).

    Called at every tick time (or more often) it ticks at every ``k``. A call that finds
    ticks missed, or a tick served later than its time, is an incompatible call period: in
    ``strict`` mode it raises :class:`~quadmpc.errors.TimingError`; otherwise it ticks at
    the latest due ``k`` and counts the ticks it had to skip in :attr:`skipped`.

    Attributes
    ----------
    quiet_until : float
        A time before which :meth:`due` is surely false (``-inf`` far from ``t0``); read
        only.
    """

    quiet_until: float

    def __init__(self, period: float, owner: str, *, strict: bool = True) -> None:
        self.period = period
        self.owner = owner
        self.strict = strict
        self.reset(0.0)

    def reset(self, t0: float) -> None:
        """Restart the counter at ``t0``."""
        self.t0 = t0
        self.count = 0
        self.skipped = 0
        self.last_tick = t0
        self._quiet()

    def _quiet(self) -> None:
        """Set the time before which :meth:`due` is surely false: a thousandth of a
        period before the next tick, which the rounding :meth:`due` allows
        (``1e-9·max(1, |t|)`` of a period) cannot reach below ``|t| = 10⁵`` s."""
        quiet = self.t0 + (self.count - 1e-3) * self.period
        self.quiet_until = quiet if max(abs(self.t0), abs(quiet)) < 1e5 else -math.inf

    def on_tick(self, t: float) -> bool:
        """Whether ``t`` is the time of the last tick served, to the rounding :meth:`due`
        allows (``k·dt`` and ``t0 + j·period`` differ in their last bits): what a caller
        that ticks on time passes."""
        return abs(t - self.last_tick) <= _TICK_EPS * max(1.0, abs(t)) * self.period

    def due(self, t: float) -> bool:
        """True (and the tick is consumed) when a tick time not yet served has been reached."""
        if t < self.quiet_until:  # well before the next tick
            return False
        t0, period, count = self.t0, self.period, self.count
        phase = (t - t0) / period
        reach = phase + _TICK_EPS * max(1.0, abs(t))
        if reach < count:  # floor(reach) < count
            return False
        k = math.floor(reach)
        if k > count or phase - k > 1e-6:  # a tick missed, or served late
            if self.strict:
                raise TimingError(
                    f"{self.owner} (period {period:g} s) was due at t = {t0 + count * period:.6g}"
                    f" s but update() was called at t = {t:.6g} s: call update() at every "
                    "multiple of the controller's base_period (or a divisor of it), or build "
                    "the controller with timing='lenient'"
                )
            self.skipped += k - count
        self.count = k + 1
        self.last_tick = t0 + k * period
        self._quiet()
        return True


class SolveOutcome(Protocol):
    """The outcome attributes :meth:`LoopLog.record` reads: those of a :class:`LinearMPC`
    after :meth:`~LinearMPC.step`, or a baseline's tick outcome."""

    @property
    def status(self) -> StrEnum | None: ...
    @property
    def fallback(self) -> str | None: ...
    @property
    def iterations(self) -> int: ...
    @property
    def slack_max(self) -> float: ...


class LoopLog:
    """Per-solve record of one MPC loop, in blocks that are never copied while it grows.

    A log holds a few bytes per solve (56 for a single-input loop): the floats, and
    the status and fallback texts as codes into a table of the texts met, so a long flight's
    logs grow by that and nothing more (no doubling capacity, no copy when a block fills).
    Each block is twice as large as the one before it, up to ``_LARGEST`` records.

    Parameters
    ----------
    n_ref, n_u : int
        Widths of the logged reference and input.
    limit : int or None
        ``None`` keeps every record; ``0`` keeps none; ``n`` the latest ``n`` (older blocks
        are let go as new ones fill: at most ``n`` plus two blocks are held, twice ``n`` plus
        two blocks once the log has been read).
    """

    _FIRST = 256
    _LARGEST = 8192

    def __init__(self, n_ref: int, n_u: int, limit: int | None = None) -> None:
        self._n_ref, self._n_u, self.limit = n_ref, n_u, limit
        self.clear()

    def clear(self) -> None:
        """Forget every record."""
        self._full: list[tuple[np.ndarray, ...]] = []  # filled blocks, oldest first
        self._in_full = 0  # records in them
        self._texts: dict[str, int] = {"": 0}  # a status or fallback text -> its code
        self._start(0 if self.limit == 0 else self._FIRST)
        self._count = 0  # records written in total

    def _start(self, cap: int) -> None:
        """Begin a block of ``cap`` records."""
        self._i = 0
        self._t = np.empty(cap)
        self._ref = np.empty((cap, self._n_ref))
        self._u = np.empty((cap, self._n_u))
        self._status = np.empty(cap, dtype=np.int32)
        self._fallback = np.empty(cap, dtype=np.int32)
        self._solve_time = np.empty(cap)
        self._iterations = np.empty(cap, dtype=int)
        self._slack = np.empty(cap)

    def _block(self, n: int) -> tuple[np.ndarray, ...]:
        """The current block's first ``n`` records, as the internal column tuple."""
        return tuple(
            col[:n]
            for col in (
                self._t,
                self._ref,
                self._u,
                self._status,
                self._fallback,
                self._solve_time,
                self._iterations,
                self._slack,
            )
        )

    def _next_block(self) -> None:
        """Keep the filled current block, drop what the limit no longer keeps, begin the
        next block."""
        cap = self._t.size
        self._full.append(self._block(cap))
        self._in_full += cap
        while self.limit is not None and self._in_full - self._full[0][0].size >= self.limit:
            self._in_full -= self._full.pop(0)[0].size
        self._start(min(2 * cap, self._LARGEST))

    def record(
        self,
        t: float,
        ref: np.ndarray,
        mpc: SolveOutcome,
        u0: np.ndarray,
        solve_time: float,
    ) -> None:
        """Append one solve of ``mpc`` (its outcome attributes after :meth:`LinearMPC.step`),
        letting go of the oldest records the limit no longer keeps."""
        self._count += 1
        if self.limit == 0:
            return
        i = self._i
        if i == self._t.size:
            self._next_block()
            i = 0
        self._t[i] = t
        self._ref[i] = ref
        self._u[i] = u0
        assert mpc.status is not None  # a solve's outcome
        texts = self._texts  # a text's code, a new one for a text not met before
        self._status[i] = texts.setdefault(mpc.status, len(texts))  # a StrEnum: hashed as its value
        self._fallback[i] = texts.setdefault(mpc.fallback or "", len(texts))
        self._solve_time[i] = solve_time
        self._iterations[i] = mpc.iterations
        self._slack[i] = mpc.slack_max
        self._i = i + 1

    @property
    def total(self) -> int:
        """Solves recorded since the last :meth:`clear`, including any let go of."""
        return self._count

    def _kept(self) -> tuple[np.ndarray, ...]:
        """The kept records in chronological order, as the internal column tuple.

        Views of the current block while it is the only one (later records go after them);
        otherwise the kept records of the blocks are joined a column at a time into one
        block that replaces them, so that reading a log again copies nothing and a long log
        is never held twice.
        """
        if not self._full:
            kept = self._block(self._i)
            if self.limit is not None and self._i > self.limit:
                kept = tuple(col[self._i - self.limit :] for col in kept)
            return kept
        blocks = [*self._full, self._block(self._i)]
        skip = 0 if self.limit is None else max(0, self._in_full + self._i - self.limit)
        while skip >= blocks[0][0].size:  # blocks older than the limit keeps
            skip -= blocks.pop(0)[0].size
        blocks[0] = tuple(col[skip:] for col in blocks[0])
        columns = list(zip(*blocks, strict=True))
        del blocks
        self._full, joined = [], []  # the blocks are held by `columns` alone
        for c, parts in enumerate(columns):
            joined.append(np.concatenate(parts))
            columns[c] = ()  # let go of this column's blocks before joining the next
        kept = tuple(joined)
        self._full, self._in_full = [kept], kept[0].size
        self._start(self._t.size)
        return kept

    def arrays(self) -> dict[str, np.ndarray]:
        """The kept records as named arrays (chronological); ``status`` and ``fallback`` are
        arrays of ``str`` objects (one object per distinct text, shared by its solves)."""
        t, ref, u, status, fallback, solve_time, iterations, slack = self._kept()
        texts = np.empty(len(self._texts), dtype=object)
        texts[:] = [str(text) for text in self._texts]
        return {
            "t": t,
            "ref": ref,
            "u": u,
            "status": texts[status],
            "fallback": texts[fallback],
            "solve_time": solve_time,
            "iterations": iterations,
            "slack": slack,
        }


def with_actuator_lag(model: Subsystem, tau: float) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """The loop model with the rotor lag as a state: ``(Ad, Bd, lagged)`` at ``model.Ts``.

    Each physical input ``u_j`` (a body input or rotor command, not a virtual input) becomes
    a state that follows its command with the first-order lag ``u̇_j = (u_cmd,j − u_j)/τ``
    (the rotors' speed lag, linearized: docs/conventions.md); the command is the new input.
    The augmented continuous model ``[[A, B_lag], [0, −I/τ]]``, ``[B_virtual; I/τ]`` is
    discretized exactly (ZOH). The affine and disturbance terms do not reach the lag
    states, so their increments are the unaugmented model's padded with zeros.

    Returns
    -------
    Ad, Bd : numpy.ndarray
        Shapes ``(n + k, n + k)`` and ``(n + k, m)`` for ``k`` lagged inputs.
    lagged : list of int
        The indices of the lagged inputs, in the order of the appended states.
    """
    n, m = model.B.shape
    lagged = [j for j, u in enumerate(model.inputs) if u in INPUT_NAMES or u in ROTOR_NAMES]
    k = len(lagged)
    A = np.zeros((n + k, n + k))
    B = np.zeros((n + k, m))
    A[:n, :n] = model.A
    virtual = [j for j in range(m) if j not in lagged]
    B[:n, virtual] = model.B[:, virtual]
    for i, j in enumerate(lagged):
        A[:n, n + i] = model.B[:, j]
        A[n + i, n + i] = -1.0 / tau
        B[n + i, j] = 1.0 / tau
    Ad, Bd = zoh(A, B, model.Ts)
    return Ad, Bd, lagged


class MPCLoop:
    """An MPC on one decoupled subsystem, ticking at its own period.

    With ``actuator_tau > 0`` the prediction model carries the rotor lag of the loop's
    physical inputs as states (:func:`with_actuator_lag`), started each tick from what the
    controller's :class:`~quadmpc.control.actuators.RotorModel` says the rotors deliver.

    Attributes
    ----------
    name : str
        Loop name (``"x"``, ``"theta"``, ``"outer"``, …).
    settings : LoopSettings
    model : Subsystem
        The discretized subsystem (3.17–3.24).
    mpc : LinearMPC
    state_index : numpy.ndarray of int
        Where the loop's states sit in the 12-state plant vector.
    schedule : Schedule
    log : LoopLog
    """

    def __init__(
        self,
        name: str,
        settings: LoopSettings,
        quad: Quadrotor,
        *,
        log_limit: int | None = None,
        strict_timing: bool = True,
        actuator_tau: float = 0.0,
    ) -> None:
        check_loop(name, settings, quad)
        self.name = name
        self.settings = settings
        self.model: Subsystem = make_subsystem(quad, LOOP_SUBSYSTEM[name], settings.Ts)
        self.state_index = np.array(self.model.state_index(STATE_NAMES), dtype=np.intp)
        states, inputs = self.model.states, self.model.inputs
        self.outputs = LOOP_OUTPUTS[name]
        C = np.zeros((len(self.outputs), len(states)))
        for i, out in enumerate(self.outputs):
            C[i, states.index(out)] = 1.0
        limits = input_limits(quad)
        u_lo = np.array([limits.get(u, (-np.inf, np.inf))[0] for u in inputs])
        u_hi = np.array([limits.get(u, (-np.inf, np.inf))[1] for u in inputs])
        du_lo = np.full(len(inputs), -np.inf)
        du_hi = np.full(len(inputs), np.inf)
        x_lo = np.full(len(states), -np.inf)
        x_hi = np.full(len(states), np.inf)
        for key, (lo, hi) in settings.bounds.items():
            if key in inputs:
                j = inputs.index(key)
                u_lo[j], u_hi[j] = max(lo, u_lo[j]), min(hi, u_hi[j])
            else:
                j = states.index(key)
                x_lo[j], x_hi[j] = lo, hi
        for key, (lo, hi) in settings.rate_bounds.items():
            j = inputs.index(key)
            du_lo[j], du_hi[j] = lo, hi
        Q = np.diag(np.broadcast_to(np.asarray(settings.Q, dtype=float), (len(self.outputs),)))
        R = np.diag(np.broadcast_to(np.asarray(settings.R, dtype=float), (len(inputs),)))
        Ad, Bd = self.model.Ad, self.model.Bd
        self._lagged: list[int] = []
        if actuator_tau > 0:
            Ad, Bd, self._lagged = with_actuator_lag(self.model, actuator_tau)
            k = len(self._lagged)
            C = np.hstack([C, np.zeros((C.shape[0], k))])
            x_lo = np.concatenate([x_lo, np.full(k, -np.inf)])
            x_hi = np.concatenate([x_hi, np.full(k, np.inf)])
        n = len(states)
        # the loop's start state and disturbance: the plant's, then its lag states'
        self._start = np.zeros(n + len(self._lagged))
        self._lag_index = np.array(self._lagged, dtype=np.intp)
        self._d_full = np.zeros(n + len(self._lagged))
        N, P, Nu = settings.N, None, settings.Nu
        if settings.law == "lqr" or settings.terminal == "dare":
            # The infinite-horizon cost-to-go of the unconstrained loop (DARE).
            P = scipy.linalg.solve_discrete_are(Ad, Bd, C.T @ Q @ C, R)
        if settings.law == "lqr":
            # Saturated LQR baseline: one step with the DARE terminal weight is the
            # infinite-horizon LQR law (clipped to the input and rate bounds); no state bounds.
            N, Nu = 1, None
        state_bounds = settings.law != "lqr"
        self.horizon = N
        self.mpc = LinearMPC(
            Ad,
            Bd,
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
            x_min=x_lo if state_bounds else None,
            x_max=x_hi if state_bounds else None,
            soft=settings.soft,
            on_nonfinite="fallback",
        )
        # Where the inputs' applied values come from: a run of the body inputs (0), of the
        # rotor commands (1), or for virtual inputs (states commanded to an inner loop) of
        # the loop's own last command (2); every loop of the two schemes has one such run.
        sources = [
            (0, INPUT_NAMES.index(u))
            if u in INPUT_NAMES
            else (1, ROTOR_NAMES.index(u))
            if u in ROTOR_NAMES
            else (2, j)
            for j, u in enumerate(inputs)
        ]
        kind, start = sources[0]
        assert sources == [(kind, start + j) for j in range(len(sources))], inputs
        self._applied = (kind, slice(start, start + len(sources)))
        self._u_box = (u_lo, u_hi)  # the loop's own input bounds (physical and settings)
        self.schedule = Schedule(settings.Ts, f"loop {name!r}", strict=strict_timing)
        self.preview_offsets = settings.Ts * np.arange(1, N + 1)
        self.preview = PreviewCache(settings.Ts, N)
        self.log = LoopLog(len(self.outputs), len(inputs), log_limit)
        self.u0: np.ndarray | None = None  # the latest first input (None before a solve)

    def reset(self, t0: float) -> None:
        """Restart timing, MPC warm start and log."""
        self.schedule.reset(t0)
        self.preview.reset(t0)
        self.mpc.reset()
        self.log.clear()
        self.u0 = None

    def solve(
        self,
        t: float,
        x: np.ndarray,
        ref: np.ndarray,
        d: np.ndarray,
        delivered: np.ndarray | None = None,
    ) -> np.ndarray:
        """Solve at plant state ``x`` for the reference preview ``ref`` (N, p), log it, and
        return the first input (the lean path: :meth:`LinearMPC.step_gathered`, which takes
        the loop's states from ``x`` in the same compiled call, or :meth:`LinearMPC.step`
        for a disturbance sequence; the plan is kept for :meth:`plan_at`).

        ``d`` is the additive disturbance of the unaugmented model, ``(n,)`` or a sequence
        ``(N, n)`` (not for a loop with lag states); ``delivered`` the inputs the rotors
        deliver now (as :meth:`applied_input` returns them), the start of the lag states
        when the model has them. The log keeps ``ref[0]``, the reference for ``t + Ts``
        (the first predicted output).
        """
        c0 = time.perf_counter()
        if ref.dtype != np.float64 or not ref.flags.c_contiguous:
            ref = np.ascontiguousarray(ref, dtype=float)
        if self._lagged:
            assert delivered is not None  # a lagged loop is given the delivered inputs
        if d.ndim == 1:  # the start state and disturbance gathered in the solve's call
            extra = x if delivered is None else delivered  # (not read without lag states)
            u0 = self.mpc.step_gathered(
                x, self.state_index, extra, self._lag_index, d, ref, self._start, self._d_full
            )
        else:
            u0 = self.mpc.step(x[self.state_index], ref, d)
        self.u0 = u0.copy()
        self.log.record(t, ref[0], self.mpc, u0, time.perf_counter() - c0)
        return u0

    def set_input_bounds(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Bound the inputs of the next solves by ``[lo, hi]`` as well as by the loop's own
        bounds (what the rotors can deliver now: :mod:`quadmpc.control.allocation`).

        Where the two do not overlap the rotors' range wins, at its end nearest the loop's
        own bounds: the loop cannot plan an input the rotors do not deliver.
        """
        own_lo, own_hi = self._u_box
        new_lo, new_hi = np.maximum(lo, own_lo), np.minimum(hi, own_hi)
        apart = new_lo > new_hi
        if apart.any():
            near = np.where(hi < own_lo, hi, lo)
            new_lo, new_hi = np.where(apart, near, new_lo), np.where(apart, near, new_hi)
        self.mpc.set_input_bounds_unchecked(new_lo, new_hi)  # ordered, finite by construction

    def applied_input(self, U: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The input the loop's model saw over its last period: applied rotor/body inputs,
        or the loop's own last command for virtual inputs (tilts, climb rate)."""
        kind, part = self._applied
        if kind == 2:
            return (self.u0 if self.u0 is not None else self.model.u_trim)[part]
        return (U, w)[kind][part]  # a view

    def held_plan(self) -> tuple[np.ndarray, float, float]:
        """``(plan, start, Ts)``: the latest plan, applied from its tick ``start`` with the
        loop's period ``Ts`` (what :func:`held_rows` holds)."""
        plan = self.mpc.plan
        if self.u0 is None or plan is None:
            raise RuntimeError(f"loop {self.name}: no plan yet")
        return plan, self.schedule.last_tick, self.settings.Ts

    def plan_at(self, times: np.ndarray) -> np.ndarray:
        """The latest plan's inputs held (ZOH) at the given times, shape (len(times), m)."""
        return held_rows(*self.held_plan(), times)


@numba.njit(cache=True)
def held_rows(plan: np.ndarray, start: float, Ts: float, times: np.ndarray) -> np.ndarray:
    """Row ``k = floor((t − start)/Ts + 1e-9)`` of ``plan`` (clamped to its rows) at each
    time ``t`` of ``times``: the plan, applied from ``start`` with period ``Ts``, held
    (compiled: also called from other compiled code)."""
    out = np.empty((times.shape[0], plan.shape[1]))
    last = plan.shape[0] - 1
    for i in range(times.shape[0]):
        k = min(max(math.floor((times[i] - start) / Ts + 1e-9), 0), last)
        out[i] = plan[k]
    return out
