"""What every baseline controller shares: one tick schedule, the rotor model, the mixer,
one solve log, and the geometry of thrust and attitude.

A baseline follows the :class:`~quadmpc.control.Controller` contract of the MPC
architectures (``reset(x0, t0)``, ``update(t, x, reference)`` at every multiple of
``base_period``, ``logs()``, ``loop_info()``): :class:`BaselineController` holds that
machinery and a subclass writes one method, :meth:`BaselineController._compute`, the control
law of one tick from the measured state to the rotor commands.

Every tick is logged as one record of a loop named after the controller (``pid``, ``se3``,
…): the reference it tracked (its :attr:`~BaselineController.outputs`), the rotor commands,
the wall time of the law (``solve_time``: the baselines' solve times are measured like the
MPC's), and, for an optimising law, the solver's status. The tilt bound a baseline is told
(``max_tilt``) is reported as the loop's ``phi`` and ``theta`` bounds, so the metrics judge
every controller against the same bound (``violation_<loop>_phi``, …) whether or not its law
can respect it.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from quadmpc.control.actuators import RotorModel
from quadmpc.control.base import Command, LoopInfo, base_period
from quadmpc.control.estimators import make_estimator
from quadmpc.control.loops import LoopLog, Schedule, input_limits
from quadmpc.control.preview import PreviewCache
from quadmpc.model import ROTOR_NAMES, Quadrotor
from quadmpc.references import ReferenceLike, ReferenceSample

if TYPE_CHECKING:
    from quadmpc.control.baselines.gains import BaselineDesign
    from quadmpc.control.baselines.settings import BaselineSettings


class LawStatus(StrEnum):
    """Status of a tick of a law that solves nothing (PID, SE(3), LQR, ADRC)."""

    EXPLICIT = "explicit"
    """The law is a formula: it always has an answer."""


@dataclass(frozen=True)
class TickOutcome:
    """What :class:`~quadmpc.control.loops.LoopLog` records of a tick besides its data."""

    status: StrEnum
    fallback: str | None = None
    iterations: int = 0
    slack_max: float = 0.0


EXPLICIT = TickOutcome(LawStatus.EXPLICIT)


def rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body → world ``R = Rz(ψ)·Ry(θ)·Rx(φ)`` of scalar angles (the convention of
    :func:`quadmpc.model.frames.euler_to_matrix`, written out for a per-tick law)."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return np.array(
        [
            [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
            [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
            [-st, sf * ct, cf * ct],
        ]
    )


def euler(R: np.ndarray) -> np.ndarray:
    """ZYX angles ``(φ, θ, ψ)`` of a rotation matrix away from gimbal lock (the inverse of
    :func:`rotation`)."""
    return np.array(
        [
            math.atan2(R[2, 1], R[2, 2]),
            -math.asin(min(max(R[2, 0], -1.0), 1.0)),
            math.atan2(R[1, 0], R[0, 0]),
        ]
    )


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` of two 3-vectors."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def vee(S: np.ndarray) -> np.ndarray:
    """The vector of a skew-symmetric matrix (inverse of the hat map), Lee et al. 2010."""
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def attitude_error(R: np.ndarray, Rd: np.ndarray) -> np.ndarray:
    """``e_R = ½·vee(Rdᵀ R − Rᵀ Rd)``, the attitude error on SO(3) (Lee, Leok & McClamroch
    2010, eq. 10), in the body frame; ≈ the small rotation from ``Rd`` to ``R``."""
    return 0.5 * vee(Rd.T @ R - R.T @ Rd)


def limit_tilt(force: np.ndarray, max_tilt: float | None) -> tuple[np.ndarray, bool]:
    """The world force ``force`` with its angle from the vertical at most ``max_tilt``.

    The horizontal part is scaled down, the vertical part kept (PX4's ``limitTilt``); a
    force pointing down is made vertical. Returns the force and whether it was limited.
    """
    if max_tilt is None:
        return force, False
    horizontal = math.hypot(force[0], force[1])
    room = max(force[2], 0.0) * math.tan(max_tilt)
    if horizontal <= room:
        return force, False
    scale = room / horizontal
    return np.array([force[0] * scale, force[1] * scale, max(force[2], 0.0)]), True


def desired_attitude(force: np.ndarray, yaw: float) -> np.ndarray:
    """The body → world rotation whose thrust axis is along ``force`` and whose heading is
    ``yaw``: ``b3 = force/‖force‖``, ``b2 = b3 × b1c/‖…‖`` with ``b1c = (cos ψ, sin ψ, 0)``,
    ``b1 = b2 × b3`` (Lee et al. 2010, Section III-B)."""
    norm = math.sqrt(force @ force)
    b3 = force / norm if norm > 1e-12 else np.array([0.0, 0.0, 1.0])
    b1c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    b2 = cross(b3, b1c)
    n2 = math.sqrt(b2 @ b2)
    b2 = b2 / n2 if n2 > 1e-9 else np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    return np.column_stack([cross(b2, b3), b2, b3])


def desired_angles(force: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """ZYX angles ``(N, 3)`` of the attitudes :func:`desired_attitude` gives ``N`` forces
    ``(N, 3)`` and headings ``(N,)`` (the same construction on stacks, for a law that
    reads a whole horizon of references; the angles as :func:`euler` reads them)."""
    fx, fy, fz = force.T
    norm = np.sqrt(fx * fx + fy * fy + fz * fz)
    ok = norm > 1e-12
    scale = 1.0 / np.where(ok, norm, 1.0)
    b3x, b3y = np.where(ok, fx * scale, 0.0), np.where(ok, fy * scale, 0.0)
    b3z = np.where(ok, fz * scale, 1.0)
    c, s = np.cos(yaw), np.sin(yaw)
    # b2 = b3 × (cos ψ, sin ψ, 0), normalized (or the heading's side axis if parallel)
    b2x, b2y, b2z = b3y * 0.0 - b3z * s, b3z * c - b3x * 0.0, b3x * s - b3y * c
    n2 = np.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
    ok = n2 > 1e-9
    inv = 1.0 / np.where(ok, n2, 1.0)
    b2x, b2y = np.where(ok, b2x * inv, -s), np.where(ok, b2y * inv, c)
    b2z = np.where(ok, b2z * inv, 0.0)
    # b1 = b2 × b3
    b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
    return np.column_stack(
        [np.arctan2(b2z, b3z), -np.arcsin(np.clip(b1z, -1.0, 1.0)), np.arctan2(b1y, b1x)]
    )


class BaselineController(ABC):
    """Shared machinery of the baselines: timing, estimator, rotor model, mixing, solve log.

    Parameters
    ----------
    quad : Quadrotor
        The controller's model of the vehicle.
    design : BaselineDesign
        The vehicle's bandwidths and limits
        (:func:`~quadmpc.control.baselines.gains.baseline_design`).
    settings : BaselineSettings
        Sample time, tilt bound (default the design's largest tilt: reported as the loop's
        ``phi`` and ``theta`` bounds; what the law does with it is the subclass's), mixer
        (``clip`` clips each rotor, ``priority`` gives up yaw torque first,
        :meth:`~quadmpc.model.Quadrotor.mix_prioritized`), log size, timing (as the MPC
        architectures: a missed or late tick raises or is counted) and the estimator whose
        filtered state the law reads (the MPC architectures' per-channel ESOs or Kalman
        filters, :class:`~quadmpc.control.estimators.ChannelEstimator`, fed the input the
        rotors deliver).
    """

    name: ClassVar[str]
    outputs: ClassVar[tuple[str, ...]] = ("phi", "theta", "psi")
    """State names of the logged reference (by default the attitude setpoint)."""
    preview_first: ClassVar[int] = 0
    """The first tick of the reference window a tick reads, relative to it."""
    preview_length: int = 1
    """Ticks in the window (:meth:`window`); a law may set its own before ``__init__``."""

    def __init__(self, quad: Quadrotor, design: BaselineDesign, settings: BaselineSettings) -> None:
        self.quad = quad
        self.design = design
        self.settings = settings
        self.Ts = settings.Ts
        self.max_tilt = design.max_tilt if settings.max_tilt is None else settings.max_tilt
        strict = settings.timing == "strict"
        self.rotors = RotorModel(quad)
        self.estimator = make_estimator(quad, settings.estimator, {}, strict=strict)
        self.schedule = Schedule(self.Ts, f"the {self.name} controller", strict=strict)
        self.periods = [self.Ts, *self.estimator.periods]
        self.base_period = base_period(self.periods)
        self.log = LoopLog(len(self.outputs), len(ROTOR_NAMES), settings.log_limit)
        self.preview = PreviewCache(self.Ts, self.preview_length)
        tilt = (-self.max_tilt, self.max_tilt)
        self.bounds: dict[str, tuple[float, float]] = {"phi": tilt, "theta": tilt}
        self.thrust_range = input_limits(quad)["F"]
        self._w0 = quad.hover()[1]
        self._issue(self._w0, 0.0)

    # -- the contract ------------------------------------------------------------------------
    @property
    def disturbance_estimate(self) -> np.ndarray:
        """The estimator's six acceleration estimates (NaN where not estimated)."""
        return self.estimator.accel

    @property
    def skipped_ticks(self) -> int:
        """Ticks of the law and the estimator skipped because ``update`` was called too
        rarely (``timing="lenient"``)."""
        own = getattr(self.estimator, "schedule", None)
        return self.schedule.skipped + (0 if own is None else own.skipped)

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        """Restart at time ``t0`` from the full state ``x0``; the rotors hold the hover
        command until the first tick."""
        x0 = np.asarray(x0, dtype=float)
        self.schedule.reset(t0)
        self.preview.reset(t0)
        self.rotors.reset(self._w0, t0)
        self.log.clear()
        self._issue(self._w0, t0)
        self.estimator.reset(t0, x0, self.rotors.U)
        self._reset(x0, t0)

    def update(self, t: float, x: np.ndarray, reference: ReferenceLike) -> Command:
        """Run the law if its tick is due at ``t`` for the measured state ``x``."""
        x = np.asarray(x, dtype=float)
        self.rotors.advance(t)
        self.estimator.update(t, x, self.rotors.U)
        x = self.estimator.state(x)
        if self.schedule.due(t):
            c0 = time.perf_counter()
            w, logged, outcome = self._compute(t, x, reference)
            self._issue(w, t)
            self.log.record(t, logged, outcome, self.command.w, time.perf_counter() - c0)
        return self.command

    def logs(self) -> dict[str, dict[str, np.ndarray]]:
        """The tick log, as arrays, under the controller's name."""
        return {self.name: self.log.arrays()}

    def loop_info(self) -> dict[str, LoopInfo]:
        """The one loop: sample time, logged reference names, rotor inputs, tilt bounds."""
        return {self.name: LoopInfo(self.name, self.Ts, self.outputs, ROTOR_NAMES, self.bounds)}

    # -- for subclasses ----------------------------------------------------------------------
    def window(self, reference: ReferenceLike, t: float) -> ReferenceSample:
        """The reference at the ticks ``t + Ts·(preview_first + j)``, ``j < preview_length``
        (from the :class:`~quadmpc.control.preview.PreviewCache` when ``t`` is on the tick
        grid, as it is whenever :meth:`update` is called on time)."""
        if self.schedule.on_tick(t):
            return self.preview.window(reference, self.schedule.count - 2 + self.preview_first)
        offsets = self.preview_first + np.arange(self.preview_length)
        return reference.sample(t + self.Ts * offsets)

    def mix(self, U: np.ndarray) -> np.ndarray:
        """Rotor commands for body inputs ``U`` by the controller's mixer (within limits)."""
        if self.settings.mixer == "priority":
            return self.quad.mix_prioritized(U)[0]
        return self.quad.mix(U)

    def thrust_vector(
        self, accel: np.ndarray, R: np.ndarray, yaw: float
    ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """The collective thrust and attitude setpoint for a wanted world acceleration.

        The force ``F = m·(accel + g·e₃)`` is tilt-limited (:func:`limit_tilt`), the attitude
        setpoint has its z axis along it and the heading ``yaw`` (:func:`desired_attitude`),
        and the thrust is its projection on the body z axis of ``R``, within the rotors'
        range. Returns the thrust, the setpoint, ``F`` and the force achieved (the limited
        force scaled by the clipped thrust), whose difference tells which way ``F`` was cut.
        """
        p = self.quad.params
        force = p.mass * (accel + np.array([0.0, 0.0, p.g]))
        limited, _ = limit_tilt(force, self.max_tilt)
        along = float(limited @ R[:, 2])
        thrust = min(max(along, self.thrust_range[0]), self.thrust_range[1])
        achieved = limited * (thrust / along) if along > 0 else limited
        return thrust, desired_attitude(limited, yaw), force, achieved

    def _issue(self, w: np.ndarray, t: float) -> None:
        w_sat, sat = self.quad.saturate(w)
        self.command = Command(t, self.quad.M @ w_sat, w_sat, sat)
        self.rotors.command(w_sat, t)

    @abstractmethod
    def _reset(self, x0: np.ndarray, t0: float) -> None:
        """Restart the law's own state (integrators, observers, warm starts)."""

    @abstractmethod
    def _compute(
        self, t: float, x: np.ndarray, reference: ReferenceLike
    ) -> tuple[np.ndarray, np.ndarray, TickOutcome]:
        """The rotor commands of a tick, the reference to log (:attr:`outputs`) and the
        tick's outcome."""
