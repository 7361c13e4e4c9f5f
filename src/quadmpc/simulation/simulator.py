"""Multi-rate closed-loop simulation of any plant, controller and reference.

:func:`simulate` runs parts that follow the documented protocols — a
:class:`~quadmpc.simulation.plant.Plant`, a :class:`~quadmpc.control.Controller`, a
:class:`~quadmpc.references.ReferenceLike`, disturbances with ``sample(t, rng)`` and a
:class:`~quadmpc.simulation.sensors.SensorSuite` — and builds nothing itself. The plant is
integrated by fixed-step RK4 (default 1 ms). The controller is called at its base period;
each of its loops ticks at exactly ``k·Ts`` inside it, and the command is held between
calls (zero-order hold). All plant steps between two calls run in one compiled call,
logging into preallocated arrays; the disturbances are sampled on the whole plant grid
before the run.

A run that produces a non-finite state, leaves its :class:`Envelope`, or whose controller
raises, stops with a :class:`~quadmpc.result.Termination` reason and keeps its partial log.
A controller with a ``health`` attribute (:class:`~quadmpc.control.base.Health`) may give up
its reference after a rotor fault: the envelope then measures the error from the position
it holds, the run ends ``landed`` when it reports so, and a run it finished in a degraded
mode ends ``degraded``, never ``completed``; its ``events`` go to the result.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from quadmpc._validate import as_array, integer_multiple, positive
from quadmpc.control import Controller
from quadmpc.control.base import NOMINAL
from quadmpc.errors import ParameterError
from quadmpc.model import QuadParams, Quadrotor
from quadmpc.references import ReferenceLike
from quadmpc.result import Termination
from quadmpc.simulation.plant import Plant
from quadmpc.simulation.result import SimResult
from quadmpc.simulation.sensors import SensorSuite


class DisturbanceLike(Protocol):
    """A disturbance: six accelerations on a time grid (:mod:`quadmpc.simulation.disturbances`)."""

    def sample(self, t: object, rng: np.random.Generator) -> np.ndarray:
        """Shape (n, 6) at the times ``t`` (n,); a pure function of ``t`` and ``rng``."""


@dataclass(frozen=True)
class Envelope:
    """Where a run may go: leaving it ends the run as diverged, with the reason.

    Attributes
    ----------
    max_error : float or None
        Largest distance from the reference (m), beyond the reference's own largest jump
        (a step reference starts that far off); ``None``: sized to the vehicle,
        ``max(1 m, 10·arm length)``.
    max_tilt : float
        Largest |roll| or |pitch| (rad).
    max_rate : float
        Largest |p|, |q| or |r| (rad/s).
    max_distance : float
        Largest distance from the origin (m).
    """

    max_error: float | None = None
    max_tilt: float = math.radians(60.0)
    max_rate: float = math.radians(720.0)
    max_distance: float = 1000.0

    def __post_init__(self) -> None:
        if self.max_error is not None:
            positive(self.max_error, "max_error")
        for name in ("max_tilt", "max_rate", "max_distance"):
            positive(getattr(self, name), name)

    def error_limit(self, params: QuadParams) -> float:
        """The tracking-error limit for a vehicle (m)."""
        return self.max_error if self.max_error is not None else max(1.0, 10 * params.arm_length)

    def check(self, x: np.ndarray, t: float, ref: np.ndarray, error_limit: float) -> str | None:
        """Why the state ``x`` at time ``t`` (reference position ``ref``) is outside the
        envelope, or None."""
        where = f"at t = {t:.3f} s: position {np.round(x[0:3], 2).tolist()} m"
        error = math.hypot(x[0] - ref[0], x[1] - ref[1], x[2] - ref[2])
        if error > error_limit:
            return f"diverged {where}, {error:.3g} m from the reference (limit {error_limit:.3g})"
        if math.hypot(x[0], x[1], x[2]) > self.max_distance:
            return f"diverged {where}, beyond {self.max_distance:g} m from the origin"
        if max(abs(x[6]), abs(x[7])) > self.max_tilt:
            return (
                f"diverged {where}: roll {np.degrees(x[6]):.1f}°, pitch "
                f"{np.degrees(x[7]):.1f}° beyond {np.degrees(self.max_tilt):.3g}°"
            )
        rate = max(abs(x[9]), abs(x[10]), abs(x[11]))
        if rate > self.max_rate:
            return (
                f"diverged {where}: body rate {np.degrees(rate):.0f}°/s beyond "
                f"{np.degrees(self.max_rate):.0f}°/s"
            )
        return None


def _steps(period: float, dt: float, name: str) -> int:
    try:
        return integer_multiple(period, dt, name)
    except ParameterError as exc:
        raise ParameterError(f"{exc} (plant step dt = {dt:g} s)") from None


def simulate(
    plant: Plant | QuadParams | Quadrotor,
    controller: Controller,
    reference: ReferenceLike,
    *,
    duration: float,
    dt: float = 0.001,
    disturbances: Sequence[DisturbanceLike] = (),
    sensors: SensorSuite | None = None,
    x0: object | None = None,
    seed: int | None = 0,
    envelope: Envelope | None = None,
    name: str = "run",
    meta: Mapping[str, Any] | None = None,
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Fly ``controller`` on ``plant`` along ``reference`` in closed loop; return the log.

    Parameters
    ----------
    plant
        The simulated vehicle (a :class:`Plant`, or parameters / a model without faults).
    controller
        Any :class:`~quadmpc.control.Controller`; it is reset at ``x0`` and ``t = 0`` and
        called at every multiple of its ``base_period``.
    reference
        Any :class:`~quadmpc.references.ReferenceLike`.
    duration
        Simulated time (s), a multiple of ``dt``.
    dt
        Plant RK4 step (s); the controller's base period must be a multiple of it.
    disturbances
        Added plant accelerations; disturbance ``i`` draws from child ``i`` of ``seed``.
    sensors
        What the controller measures; ``None`` gives it the true state.
    x0
        Initial 12-state; default at rest at the reference's start point and heading.
    seed
        Seed of the disturbances and the sensor noise.
    envelope
        Where the run may go (:class:`Envelope` defaults).
    name
        The run's name in its result.
    meta
        Plain data carried to the result (e.g. ``{"figure": "4.13"}``).
    progress
        Called with the completed fraction (0–1) about a hundred times during the run.

    Returns
    -------
    SimResult

    Raises
    ------
    ParameterError
        A period that is not a multiple of ``dt``, or a wrong ``x0``.
    """
    wall0 = time.perf_counter()
    plant = plant if isinstance(plant, Plant) else Plant(plant)
    dt = positive(dt, "dt")
    per_tick = _steps(controller.base_period, dt, "controller base period")
    for p in getattr(controller, "periods", ()):
        _steps(p, dt, "controller period")
    n_steps = _steps(duration, dt, "duration")
    envelope = envelope or Envelope()
    n = n_steps + 1
    t = np.arange(n) * dt
    # The reference at the controller calls, for the envelope's tracking-error check.
    ref_calls = reference.sample(t[0:n_steps:per_tick]).pos
    jump = float(np.max(np.linalg.norm(np.diff(ref_calls, axis=0), axis=1), initial=0.0))
    error_limit = envelope.error_limit(plant.params) + jump
    d_true = np.zeros((n, 6))
    seeds = np.random.SeedSequence(seed).spawn(len(disturbances) + 1)
    for dist, child in zip(disturbances, seeds, strict=False):
        d_true += dist.sample(t, np.random.default_rng(child))
    sampler = (
        None
        if sensors is None or sensors.ideal
        else sensors.sampler(dt, np.random.default_rng(seeds[len(disturbances)]))
    )

    x = np.empty((n, 12))
    if x0 is None:
        x[0] = 0.0
        x[0, 0:3] = reference.initial_position
        x[0, 8] = reference.initial_yaw
    else:
        x[0] = as_array(x0, "x0", (12,))
    U = np.zeros((n, 4))
    U_cmd = np.zeros((n, 4))
    w = np.zeros((n, 4))
    rotors = np.empty((n, 4))  # what each rotor delivers (its state), before any fault
    rotors[0] = plant.start(dt)
    sat = np.zeros((n, 4), dtype=bool)
    d_est = np.empty((n, 6))
    controller.reset(x[0].copy(), 0.0)
    setup = time.perf_counter() - wall0

    termination, message = Termination.COMPLETED, ""
    degraded = ""  # why the controller last left nominal flight
    t_plant = t_ctrl = 0.0
    report_every = max(1, n_steps // per_tick // 100)
    last = filled = 0  # index of the last valid state; rows with a command logged
    try:
        for j, k in enumerate(range(0, n_steps, per_tick)):
            c0 = time.perf_counter()
            try:
                measured = x[k] if sampler is None else sampler.measure(k, x)
                cmd = controller.update(k * dt, measured, reference)
                health = getattr(controller, "health", NOMINAL)
            except Exception as exc:  # any controller failure ends the run cleanly
                termination = Termination.CONTROLLER_ERROR
                message = f"controller raised at t = {k * dt:.3f} s: {type(exc).__name__}: {exc}"
                break
            c1 = time.perf_counter()
            if health.mode != "nominal":
                degraded = health.reason or health.mode
                if health.mode == "landed":
                    termination, message = Termination.LANDED, degraded
                    break
            steps = min(per_tick, n_steps - k)
            filled = k + steps  # rows [k, filled) carry this command
            w[k:filled] = cmd.w
            U_cmd[k:filled] = cmd.U if cmd.demand is None else cmd.demand
            sat[k:filled] = cmd.saturated
            d_est[k:filled] = controller.disturbance_estimate
            p0 = time.perf_counter()
            done = plant.advance(
                k * dt,
                x[k],
                rotors[k],
                cmd.w,
                d_true[k:filled],
                dt,
                x[k + 1 : filled + 1],
                rotors[k + 1 : filled + 1],
                U[k:filled],
            )
            p1 = time.perf_counter()
            t_ctrl += c1 - c0
            t_plant += p1 - p0
            last = k + done
            if done < steps:
                termination = Termination.NON_FINITE
                message = f"non-finite plant state at t = {(last + 1) * dt:.3f} s"
                break
            aim = ref_calls[j] if health.target is None else health.target
            reason = envelope.check(x[last], last * dt, aim, error_limit)
            if reason is not None:
                termination, message = Termination.DIVERGED, reason
                break
            if progress is not None and j % report_every == 0:
                progress(k / n_steps)
    except KeyboardInterrupt:  # Ctrl-C: stop cleanly and return what was simulated
        termination = Termination.INTERRUPTED
        message = f"interrupted at t = {last * dt:.3f} s"
    # The last state (no command acted on it, or the step that failed from it) repeats the
    # row before it; with no command at all the inputs stay zero.
    if termination is Termination.COMPLETED and degraded:
        termination, message = Termination.DEGRADED, degraded
    if last > 0:
        for arr in (U, U_cmd, w, sat, d_est):
            arr[last] = arr[last - 1]
    elif filled == 0:
        d_est[0] = np.nan
    keep = slice(0, last + 1)
    s = reference.sample(t[keep])
    if progress is not None:
        progress(1.0)
    wall = time.perf_counter() - wall0
    return SimResult(
        name=name,
        t=t[keep],
        x=x[keep],
        U=U[keep],
        U_cmd=U_cmd[keep],
        w=w[keep],
        saturated=sat[keep],
        d_true=d_true[keep],
        d_est=d_est[keep],
        ref_pos=s.pos,
        ref_yaw=s.yaw,
        loops=controller.logs(),
        loop_info=controller.loop_info(),
        params=plant.params,
        reference_kind=str(getattr(reference, "kind", "custom")),
        meta=dict(meta or {}),
        termination=termination,
        message=message or "completed",
        events=[e.to_dict() for e in getattr(controller, "events", ())],
        faults=[dataclasses.asdict(f) for f in plant.faults],
        timing={
            "wall": wall,
            "plant": t_plant,
            "controller": t_ctrl,
            "setup": setup,
            "logging": max(0.0, wall - setup - t_plant - t_ctrl),
        },
    )
