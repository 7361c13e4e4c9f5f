"""Full-state LQR on the 12-state hover model with integral action.

The model is the linearization of the plant at hover (:meth:`~quadmpc.model.Quadrotor.linearize`,
ψ = 0) in deviations ``δx = x − x_ref``, ``δw = w − w₀``, augmented with

* the delivered rotor commands when the vehicle has a motor lag τ (``ẇ = (w_cmd − w)/τ``,
  the linearization of :class:`~quadmpc.control.actuators.RotorModel` at hover; the
  controller's rotor model gives their value), and
* four integrators of the x, y, z and ψ errors (``ė_I = C δx``: offset-free against a
  constant force or torque),

and discretized by ZOH at ``Ts``; the input is the rotor command. ``K`` solves the discrete
algebraic Riccati equation (``scipy.linalg.solve_discrete_are``) for Bryson's weights
(:func:`~quadmpc.control.baselines.gains.bryson_weights`) with the integrators weighted by
the inverse square of ``s/(ε·ω)``, the integral of the loop's sized excursion ``s`` over
its integrator's time constant. The law is ``w = w_ff − K z`` with ``w_ff`` the rotor
commands of the reference's thrust ``m‖a_ref + g e₃‖``.

The x/y position, velocity and integral errors are rotated into the heading frame
(``Rz(ψ)ᵀ``) so the model linearized at ψ = 0 holds at any heading. The reference's attitude
is that of its acceleration and heading (:func:`~quadmpc.control.baselines.base.desired_attitude`).
The law does not know the tilt bound (it is reported only); the integrators stop while a
rotor is saturated (conditional integration).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from quadmpc.control.baselines.base import (
    EXPLICIT,
    BaselineController,
    TickOutcome,
    desired_attitude,
    euler,
)
from quadmpc.control.baselines.gains import BaselineDesign, bryson_weights, state_scales
from quadmpc.control.baselines.settings import BaselineSettings
from quadmpc.model import STATE_NAMES, Quadrotor, zoh
from quadmpc.references import ReferenceLike, ReferenceSample

TRACKED = ("x", "y", "z", "psi")
"""The integrated errors."""
TRACKED_INDEX = [STATE_NAMES.index(s) for s in TRACKED]
"""Their indices in the 12-state."""


def hover_model(quad: Quadrotor, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH ``(Ad, Bd)`` of the augmented hover model (module docstring): states
    ``[δx (12), δw (4, if τ > 0), e_I (4)]``, input ``δw_cmd``."""
    x0, w0 = quad.hover()
    A, B = quad.linearize(x0, w0)
    tau = quad.params.motor_time_constant
    lag = 4 if tau > 0 else 0
    n = 12 + lag + len(TRACKED)
    Ac = np.zeros((n, n))
    Bc = np.zeros((n, 4))
    Ac[:12, :12] = A
    if lag:
        Ac[:12, 12:16] = B
        Ac[12:16, 12:16] = -np.eye(4) / tau
        Bc[12:16] = np.eye(4) / tau
    else:
        Bc[:12] = B
    Ac[12 + lag :, TRACKED_INDEX] = np.eye(len(TRACKED))
    return zoh(Ac, Bc, Ts)


def lqr_weights(design: BaselineDesign, ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal ``(Q, R)`` of the augmented model (module docstring)."""
    Qx, R = bryson_weights(design)
    scales = state_scales(design)
    bw = design.bandwidth
    integral = [
        scales[i] / (ratio * bw[name]) for i, name in zip(TRACKED_INDEX, TRACKED, strict=True)
    ]
    lag = 4 if design.vehicle.motor_time_constant > 0 else 0
    return np.concatenate([Qx, np.zeros(lag), 1.0 / np.square(integral)]), R


def lqr_gain(
    Ad: np.ndarray, Bd: np.ndarray, Q: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(K, P)`` of the infinite-horizon discrete LQR with diagonal weights."""
    P = scipy.linalg.solve_discrete_are(Ad, Bd, np.diag(Q), np.diag(R))
    K = np.linalg.solve(np.diag(R) + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    return K, P


class IntegralLQR(BaselineController):
    """The LQR with integral action of the module docstring."""

    name = "lqr"

    def __init__(self, quad: Quadrotor, design: BaselineDesign, settings: BaselineSettings) -> None:
        super().__init__(quad, design, settings)
        self.Ad, self.Bd = hover_model(quad, self.Ts)
        self.Q, self.R = lqr_weights(design, settings.integral_ratio)
        self.K, self.P = lqr_gain(self.Ad, self.Bd, self.Q, self.R)
        self.lag = quad.params.motor_time_constant > 0
        self.integral = np.zeros(len(TRACKED))
        self._saturated = False
        self._mg = np.array([0.0, 0.0, quad.params.mass * quad.params.g])

    def _reset(self, x0: np.ndarray, t0: float) -> None:
        self.integral = np.zeros(len(TRACKED))
        self._saturated = False

    def reference_state(self, s: ReferenceSample, j: int) -> tuple[np.ndarray, np.ndarray]:
        """The reference's 12-state at window index ``j`` (its attitude from its
        acceleration and heading, rates zero but the yaw rate) and that attitude."""
        m = self.quad.params.mass
        force = self._mg + m * s.acc[j]
        Rd = desired_attitude(force, float(s.yaw[j]))
        att = euler(Rd)
        xr = np.concatenate([s.pos[j], s.vel[j], att, [0.0, 0.0, float(s.yaw_rate[j])]])
        return xr, force

    @staticmethod
    def deviation(x: np.ndarray, xr: np.ndarray, psi: float) -> np.ndarray:
        """``x − x_ref`` with the heading wrapped and x/y quantities in the frame of the
        heading ``psi``."""
        dx = x - xr
        dx[8] = math.remainder(dx[8], 2 * math.pi)
        c, s = math.cos(psi), math.sin(psi)
        for i in (0, 3):
            dx[i], dx[i + 1] = c * dx[i] + s * dx[i + 1], -s * dx[i] + c * dx[i + 1]
        return dx

    def augmented(self, dx: np.ndarray, psi: float) -> np.ndarray:
        """``z = [δx, δw, e_I]`` at heading ``psi`` (the integrators' x/y in its frame)."""
        c, s = math.cos(psi), math.sin(psi)
        e = self.integral.copy()
        e[0], e[1] = c * e[0] + s * e[1], -s * e[0] + c * e[1]
        parts = [dx, self.rotors.w - self._w0] if self.lag else [dx]
        return np.concatenate([*parts, e])

    def _integrate(self, x: np.ndarray, xr: np.ndarray) -> None:
        """Advance the world-frame integrators by ``Ts·error`` unless a rotor saturated."""
        if self._saturated:
            return
        err = x[TRACKED_INDEX] - xr[TRACKED_INDEX]
        err[3] = math.remainder(err[3], 2 * math.pi)
        self.integral += self.Ts * err

    def _feedforward(self, force: np.ndarray) -> np.ndarray:
        return self.quad.mix(np.array([math.sqrt(force @ force), 0.0, 0.0, 0.0]))

    def _finish(self, w: np.ndarray) -> np.ndarray:
        p = self.quad.params
        self._saturated = bool(np.any((w <= p.w_min) | (w >= p.w_max)))
        return np.clip(w, p.w_min, p.w_max)

    def _compute(
        self, t: float, x: np.ndarray, reference: ReferenceLike
    ) -> tuple[np.ndarray, np.ndarray, TickOutcome]:
        s = self.window(reference, t)
        xr, force = self.reference_state(s, 0)
        z = self.augmented(self.deviation(x, xr, x[8]), x[8])
        w = self._finish(self._feedforward(force) - self.K @ z)
        self._integrate(x, xr)
        return w, xr[6:9], EXPLICIT
