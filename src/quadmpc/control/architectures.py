"""The quadrotor control architectures of thesis Section 3.3.

* :class:`SISOController` — scheme 2 (3.3.2, Fig. 3.4): outer MPCs on x and y (3.19–3.20)
  produce the pitch and roll references of inner MPCs on θ and φ (3.21–3.22); inner MPCs
  on ψ (3.23) and z (3.24) track the trajectory's yaw and altitude. Their outputs
  ``[F, τx, τy, τz]`` are mixed into rotor commands (2.37).
* :class:`CascadeController` — scheme 1 (3.3.1, Fig. 3.3): an outer MPC on
  ``[x, ẋ, y, ẏ, z]`` (3.17) produces θ, φ and ż references for an inner MPC on
  ``[ż, φ, θ, ψ, φ̇, θ̇, ψ̇]`` (3.18) whose inputs are the rotor commands.

A controller does not depend on the simulator: ``reset(x0, t0)``, then
``update(t, x, reference)`` at every multiple of ``base_period`` (the largest period of
which every loop and observer period is a multiple; :func:`quadmpc.simulate` does so).
Each loop and estimator keeps its own timing from ``t`` and ticks at exactly
``t0 + k·Ts``; between ticks the last command is held. A call that misses a tick or serves
it late raises :class:`~quadmpc.errors.TimingError` (``timing="lenient"`` instead ticks at
the latest due time and counts the missed ticks in ``skipped_ticks``). Inner
loops receive the outer loops' plans, sampled on their own horizon, as reference preview;
outer loops receive the trajectory's preview.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import ClassVar

import numba
import numpy as np

from quadmpc._threads import one_blas_thread
from quadmpc.control.actuators import RotorModel
from quadmpc.control.allocation import RotorAllocation
from quadmpc.control.base import NOMINAL, Command, ControllerEvent, Health, LoopInfo, base_period
from quadmpc.control.estimators import make_estimator
from quadmpc.control.faults import FaultManager
from quadmpc.control.loops import MPCLoop, held_rows
from quadmpc.control.settings import ControllerSettings
from quadmpc.errors import NonFiniteError, ParameterError
from quadmpc.model import INPUT_NAMES, QuadParams, Quadrotor
from quadmpc.references import ReferenceLike


@numba.njit(cache=True)
def yaw_rotate(tilt_x: np.ndarray, tilt_y: np.ndarray, psi: float) -> tuple[np.ndarray, np.ndarray]:
    """Body pitch/roll that give the outer loops' world tilts at heading ψ (compiled: arrays
    or floats).

    The x and y models (ẍ = g·θ_x, ÿ = −g·φ_y) hold at ψ = 0; at heading ψ the linearized
    accelerations are ẍ = g(θ cψ + φ sψ), ÿ = g(θ sψ − φ cψ), solved here for (θ, φ).
    """
    c, s = math.cos(psi), math.sin(psi)
    return c * tilt_x - s * tilt_y, s * tilt_x + c * tilt_y


@numba.njit(cache=True)
def _tilt_references(
    x_plan: tuple[np.ndarray, float, float],
    y_plan: tuple[np.ndarray, float, float],
    times: np.ndarray,
    psi: float,
    compensate: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The SISO inner loops' pitch and roll reference previews (N, 1): the x and y loops'
    plans (:meth:`MPCLoop.held_plan`) held at ``times``, turned to the heading ψ
    (:func:`yaw_rotate`) when ``compensate``."""
    tx = held_rows(x_plan[0], x_plan[1], x_plan[2], times)
    ty = held_rows(y_plan[0], y_plan[1], y_plan[2], times)
    return yaw_rotate(tx, ty, psi) if compensate else (tx, ty)


@numba.njit(cache=True)
def _cascade_inner_reference(
    outer_plan: tuple[np.ndarray, float, float],
    times: np.ndarray,
    psi: float,
    compensate: bool,
    yaw: np.ndarray,
) -> np.ndarray:
    """The cascade inner loop's reference preview ``[ż, φ, θ, ψ]`` (N, 4): the outer plan's
    ``[θ, φ, ż]`` (:meth:`MPCLoop.held_plan`) held at the inner preview ``times``, its
    tilts turned to the heading ψ (:func:`yaw_rotate`) when ``compensate``, and the
    trajectory's yaw."""
    plan = held_rows(outer_plan[0], outer_plan[1], outer_plan[2], times)
    tx = np.ascontiguousarray(plan[:, 0])
    ty = np.ascontiguousarray(plan[:, 1])
    r = np.empty((plan.shape[0], 4))
    if compensate:
        rx, ry = yaw_rotate(tx, ty, psi)
        r[:, 1], r[:, 2] = ry, rx
    else:
        r[:, 1], r[:, 2] = ty, tx
    r[:, 0] = plan[:, 2]
    r[:, 3] = yaw
    return r


@numba.njit(cache=True)
def _clip_and_mix(
    w: np.ndarray, lo: float, hi: float, M: np.ndarray
) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray]:
    """Whether the rotor commands ``w`` are finite; ``M·w_c`` for ``w_c``, ``w`` clipped to
    ``[lo, hi]`` (mixing 2.37); ``w_c``; which rotors were clipped."""
    clipped = np.empty(4)
    for i in range(4):
        clipped[i] = min(max(w[i], lo), hi)
    return np.isfinite(w).all(), M @ clipped, clipped, clipped != w


class QuadController(ABC):
    """Shared machinery of the architectures: loops, estimator, timing, mixing, logs."""

    outer_names: tuple[str, ...] = ()
    inner_names: tuple[str, ...] = ()

    def __init__(self, quad: Quadrotor, settings: ControllerSettings) -> None:
        self.quad = quad
        self.settings = settings
        strict = settings.timing == "strict"
        self.rotors = RotorModel(quad)
        self.loops = {
            name: MPCLoop(
                name,
                loop,
                quad,
                log_limit=settings.log_limit,
                strict_timing=strict,
                actuator_tau=self.rotors.tau if settings.model_motor_lag else 0.0,
            )
            for name, loop in settings.loops.items()
        }
        self._inner = [self.loops[name] for name in self.inner_names]
        # The loops' schedules, and a time before which none of them is due (see update)
        self._schedules = [self.loops[n].schedule for n in (*self.outer_names, *self.inner_names)]
        self._loops_quiet = -math.inf
        self.estimator = make_estimator(quad, settings.estimator, self.loops, strict=strict)
        self.allocation = RotorAllocation(quad, settings.allocation)
        self.faults = (
            FaultManager(quad, settings.faults, self.allocation, self.rotors, strict=strict)
            if settings.faults.active
            else None
        )
        self.periods = [lp.settings.Ts for lp in self.loops.values()]
        self.periods += list(self.estimator.periods)
        self.periods += list(self.faults.periods if self.faults else ())
        self.base_period = base_period(self.periods)
        # whether some base ticks find no loop due (the loops are all slower than it)
        self._rests = all(s.period > self.base_period for s in self._schedules)
        self._w0 = quad.hover()[1]
        self._demand = self.quad.M @ self._w0  # the loops' latest body inputs
        self._hold(self._w0, 0.0)

    def _hold(self, w: np.ndarray, t: float) -> None:
        """Issue the rotor commands ``w`` (4,) clipped to the rotor limits."""
        p = self.quad.params
        finite, U, w_sat, saturated = _clip_and_mix(w, p.w_min, p.w_max, self.allocation.M)
        if not finite:
            raise NonFiniteError(f"rotor commands: contains NaN or infinity: {w}")
        self._issue(Command(t, U, w_sat, saturated))

    def _issue(self, command: Command) -> None:
        self.command = command
        self.rotors.command(command.w, command.t)

    @property
    def health(self) -> Health:
        """Nominal, or the degraded mode a rotor fault forced (:mod:`quadmpc.control.faults`)."""
        return self.faults.health if self.faults else NOMINAL

    @property
    def events(self) -> list[ControllerEvent]:
        """What the controller learned and decided about rotor faults, in time order."""
        return list(self.faults.events) if self.faults else []

    @property
    def disturbance_estimate(self) -> np.ndarray:
        """The estimator's six acceleration estimates (NaN where not estimated)."""
        return self.estimator.accel

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        """Restart every loop and estimator at time ``t0`` from the full state ``x0``
        (positions, velocities, angles and rates: an estimator starts from all of them)."""
        for loop in self.loops.values():
            loop.reset(t0)
        self._loops_quiet = -math.inf
        x0 = np.asarray(x0, dtype=float)
        self.rotors.reset(self._w0, t0)  # the rotors hold the hover command at the start
        if self.faults:
            self.faults.reset(t0, x0)
        self._demand = self.quad.M @ self._w0
        self._hold(self._w0, t0)
        self.estimator.reset(t0, x0, self.rotors.U)

    def _solve(self, loop: MPCLoop, t: float, x: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """Solve ``loop`` with its disturbance estimate, from what the rotors deliver;
        return its first input."""
        delivered = loop.applied_input(self.rotors.U, self.rotors.w)
        d = self.estimator.loop_disturbance(loop, x, delivered)
        return loop.solve(t, x, ref, d, delivered)

    def update(self, t: float, x: np.ndarray, reference: ReferenceLike) -> Command:
        """Run whatever is due at time ``t`` for the measured state ``x``; return the command."""
        x = np.asarray(x, dtype=float)
        self.rotors.advance(t)
        self.estimator.update(t, x, self.rotors.U)
        if self.faults:
            shift = self.faults.update(t, x)
            if shift is not None:
                self.estimator.shift_input(shift)
            reference = self.faults.reference(reference)
        if t < self._loops_quiet:  # no loop is due (most ticks of an observer-rate base)
            return self.command
        x = self.estimator.state(x)
        for name in self.outer_names:
            loop = self.loops[name]
            if loop.schedule.due(t):
                self._solve_outer(loop, t, x, reference)
        due = [loop for loop in self._inner if loop.schedule.due(t)]
        if due:
            self._solve_inner(due, t, x, reference)
        if self._rests:  # their schedules change only in due() and reset(): until the
            # earliest of their quiet times, every due() would return False at once
            self._loops_quiet = min([s.quiet_until for s in self._schedules])
        return self.command

    def quiet_until(self) -> float:
        """A time before which every update would only advance the observers: no loop
        due, no fault manager, a rotor model without lag (its input then holds);
        :meth:`observe` runs such updates at once."""
        if self.faults or self.rotors.tau != 0:
            return -math.inf
        return self._loops_quiet

    def observe(self, times: np.ndarray, states: np.ndarray, accel_out: np.ndarray) -> None:
        """:meth:`update` at each of the times (before :meth:`quiet_until`) at the
        measured states (rows): the observers advance (the estimate after each update in
        the rows of ``accel_out``), the command stays."""
        self.rotors.advance(float(times[-1]))  # no lag: only its clock
        self.estimator.observe(times, states, self.rotors.U, accel_out)

    def _times(self, t: float, loop: MPCLoop) -> np.ndarray:
        """Times of the loop's reference preview: its horizon, or ``t`` held without preview."""
        return t + loop.preview_offsets if self.settings.preview else np.full(loop.horizon, t)

    def _preview(
        self, ref: ReferenceLike, t: float, loop: MPCLoop, field: str, col: int | None = None
    ) -> np.ndarray:
        """A field (``pos``, ``yaw``, …) of the trajectory at the loop's preview times, or at
        ``t`` held over the horizon without preview (from its :class:`PreviewCache` when the
        loop ticks on its grid, as it does whenever ``update`` is called on time); with
        ``col``, that column of it as a contiguous ``(N, 1)`` array."""
        if loop.schedule.on_tick(t):
            k = loop.schedule.count - 1
            if self.settings.preview:
                return loop.preview.window_field(ref, k, field, col)
            return loop.preview.held(ref, k, field, col)
        sample: np.ndarray = getattr(ref.sample(self._times(t, loop)), field)
        return sample if col is None else np.ascontiguousarray(sample[:, col, None])

    @property
    def skipped_ticks(self) -> int:
        """Ticks of loops and estimators skipped because ``update`` was called too rarely."""
        scheds = [lp.schedule for lp in self.loops.values()]
        scheds += [s for s in (getattr(self.estimator, "schedule", None),) if s is not None]
        return sum(s.skipped for s in scheds)

    @abstractmethod
    def _solve_outer(self, loop: MPCLoop, t: float, x: np.ndarray, ref: ReferenceLike) -> None:
        """Solve an outer loop on the trajectory's preview."""

    @abstractmethod
    def _solve_inner(
        self, loops: list[MPCLoop], t: float, x: np.ndarray, ref: ReferenceLike
    ) -> None:
        """Solve the due inner loops and set the new command."""

    def logs(self) -> dict[str, dict[str, np.ndarray]]:
        """Per-loop solve logs as arrays (the kept records, see ``log_limit``)."""
        return {name: loop.log.arrays() for name, loop in self.loops.items()}

    def loop_info(self) -> dict[str, LoopInfo]:
        """Sample time, output and input names and explicit bounds of every loop."""
        return {
            name: LoopInfo(name, lp.settings.Ts, lp.outputs, lp.model.inputs, lp.settings.bounds)
            for name, lp in self.loops.items()
        }


class SISOController(QuadController):
    """Scheme 2: six SISO MPC loops (thesis 3.3.2, 3.19–3.24, Table 3.3)."""

    outer_names = ("x", "y")
    inner_names = ("theta", "phi", "psi", "z")
    _POS: ClassVar[dict[str, int]] = {"x": 0, "y": 1, "z": 2}
    _channel: ClassVar[dict[str, int]] = {
        "z": INPUT_NAMES.index("F"),
        "phi": INPUT_NAMES.index("tau_x"),
        "theta": INPUT_NAMES.index("tau_y"),
        "psi": INPUT_NAMES.index("tau_z"),
    }

    def _solve_outer(self, loop: MPCLoop, t: float, x: np.ndarray, ref: ReferenceLike) -> None:
        self._solve(loop, t, x, self._preview(ref, t, loop, "pos", self._POS[loop.name]))

    def _solve_inner(
        self, loops: list[MPCLoop], t: float, x: np.ndarray, ref: ReferenceLike
    ) -> None:
        U = self._demand.copy()
        # Tilt previews are shared by the loops that tick now on the same horizon grid.
        tilts: dict[tuple[float, int], tuple[np.ndarray, np.ndarray]] = {}

        def solve(loop: MPCLoop) -> None:
            key = (loop.settings.Ts, loop.horizon)
            if loop.name in ("theta", "phi"):
                if key not in tilts:
                    tilts[key] = self._tilt_preview(self._times(t, loop), x[8])
                r = tilts[key][0 if loop.name == "theta" else 1]
            elif loop.name == "psi":
                r = self._preview(ref, t, loop, "yaw")[:, None]
            else:
                r = self._preview(ref, t, loop, "pos", 2)
            U[self._channel[loop.name]] = self._solve(loop, t, x, r)[0]

        yaw_free = self.faults is not None and self.faults.yaw_free
        if self.settings.input_bounds == "rotor":
            self._solve_by_priority(loops, U, solve, yaw_free)
        else:
            for loop in loops:
                if not (yaw_free and loop.name == "psi"):
                    solve(loop)
        if yaw_free:  # give up yaw: the torque the rotors must produce, nearest zero
            lo, hi = self.allocation.channel_range(3, (0, 1, 2), U)
            U[3] = min(max(0.0, lo), hi)
        w, sat = self.allocation.mix(U, self.settings.mixer)
        self._demand = U
        self._issue(Command(t, self.allocation.M @ w, w, sat, U.copy()))

    def _solve_by_priority(
        self, loops: list[MPCLoop], U: np.ndarray, solve: Callable[[MPCLoop], None], yaw_free: bool
    ) -> None:
        """Solve the due loops level by level of the allocation priority, each level bounded
        by what the rotors deliver given the inputs of the levels above, those below free
        (:meth:`~quadmpc.control.allocation.RotorAllocation.level_bounds`); a loop that is
        not due keeps its input, fixed for the levels below."""
        due = {self._channel[lp.name]: lp for lp in loops if not (yaw_free and lp.name == "psi")}
        fixed: list[int] = []
        for level in self.allocation.levels:
            chans = [c for c in level if c in due]
            if chans:
                held = [c for c in level if c not in due]
                lo, hi = self.allocation.level_bounds(chans, fixed + held, U)
                for c, lo_c, hi_c in zip(chans, lo, hi, strict=True):
                    due[c].set_input_bounds(np.array([lo_c]), np.array([hi_c]))
                    solve(due[c])
            fixed += list(level)

    def _tilt_preview(self, times: np.ndarray, psi: float) -> tuple[np.ndarray, np.ndarray]:
        """Pitch and roll references (N, 1) from the x and y plans at the given times."""
        x_plan, y_plan = self.loops["x"].held_plan(), self.loops["y"].held_plan()
        return _tilt_references(x_plan, y_plan, times, psi, self.settings.yaw_compensation)


class CascadeController(QuadController):
    """Scheme 1: outer MPC (3.17, Table 3.1) and inner MPC on rotor commands (3.18, 3.2)."""

    outer_names = ("outer",)
    inner_names = ("inner",)

    def _solve_outer(self, loop: MPCLoop, t: float, x: np.ndarray, ref: ReferenceLike) -> None:
        self._solve(loop, t, x, self._preview(ref, t, loop, "pos"))

    def _solve_inner(
        self, loops: list[MPCLoop], t: float, x: np.ndarray, ref: ReferenceLike
    ) -> None:
        (loop,) = loops
        outer = self.loops["outer"].held_plan()  # columns θ, φ, ż
        yaw = self._preview(ref, t, loop, "yaw")
        r = _cascade_inner_reference(
            outer, self._times(t, loop), x[8], self.settings.yaw_compensation, yaw
        )
        self._hold(self._solve(loop, t, x, r), t)


def build_controller(
    vehicle: QuadParams | Quadrotor, settings: ControllerSettings | None = None
) -> QuadController:
    """The controller ``settings`` describe (default: the thesis' SISO scheme) for a vehicle.

    Parameters
    ----------
    vehicle : QuadParams or Quadrotor
        The vehicle the controller's models are derived from.
    settings : ControllerSettings, optional
        Architecture, loops, estimator; :meth:`ControllerSettings.thesis` gives the thesis'.

    Built with one BLAS thread (:func:`quadmpc._threads.one_blas_thread`): the same
    controller bit for bit whatever threads the caller's BLAS may use (OpenBLAS splits its
    larger products between threads, and on some CPUs the split moves their last bits).

    Examples
    --------
    >>> from quadmpc.model import QuadParams
    >>> ctrl = build_controller(QuadParams.preset("thesis"), ControllerSettings.thesis("siso"))
    >>> round(ctrl.base_period, 6)
    0.1
    """
    quad = vehicle if isinstance(vehicle, Quadrotor) else Quadrotor(vehicle)
    settings = ControllerSettings.thesis("siso") if settings is None else settings
    if not isinstance(settings, ControllerSettings):
        raise ParameterError(
            f"settings: expected ControllerSettings, got {type(settings).__name__}"
        )
    cls = SISOController if settings.architecture == "siso" else CascadeController
    with one_blas_thread():
        return cls(quad, settings)
