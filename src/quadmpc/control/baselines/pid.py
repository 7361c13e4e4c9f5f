"""Cascaded PID in the style of open flight stacks (PX4's multicopter position and attitude
controllers).

Four loops, outer to inner, every ``Ts``:

1. **position P**: ``v_sp = K_p ⊙ (p_ref − p) + v_ref``, limited to the speed and climb
   bounds;
2. **velocity PID**: ``a_sp = PID_v(v_sp − v) + a_ref``; the thrust vector
   ``F = m·(a_sp + g·e₃)`` is tilt-limited (PX4's ``limitTilt``: its horizontal part scaled
   so that it leans at most ``max_tilt``) and the collective thrust is its projection on the
   body z axis, clipped to the rotors' range;
3. **attitude P**: the attitude setpoint has its z axis along ``F`` and the reference's
   heading; the rate setpoint is ``ω_sp = −K_a ⊙ e_R`` with the SO(3) attitude error
   ``e_R`` (:func:`~quadmpc.control.baselines.base.attitude_error`), plus the reference's
   yaw rate, limited to the rate bounds;
4. **rate PID**: ``τ = J·PID_ω(ω_sp − ω)`` (derivative on the measured rate), mixed into
   rotor commands.

Anti-windup is saturation-aware, per axis: an integrator does not integrate in the
direction in which its loop's output was limited at the previous tick (the velocity
integrators by the tilt limit and the thrust range, the rate integrators by the mixer's
clipping), and it is clamped to its channel's acceleration authority.

Default gains (:func:`pid_gains`): each position/velocity and attitude/rate pair is the
P → PI cascade of :func:`~quadmpc.control.baselines.gains.cascade_gains` at the channel's
design bandwidth (closed-loop poles ``{−ω, −ω, −εω}`` on the ideal double integrator); the
rate loop's derivative gain ``K_d = K_p·τ_m`` puts its zero on the motor pole ``−1/τ_m``,
so the rate loop behaves as without the motor lag (no derivative for instantaneous
rotors); the velocity loop has no derivative (its inner loop, the attitude, is taken as
ideal at the time-scale separation of the design rules).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadmpc.control.baselines.base import (
    EXPLICIT,
    BaselineController,
    TickOutcome,
    attitude_error,
    euler,
    rotation,
)
from quadmpc.control.baselines.gains import BaselineDesign, cascade_gains
from quadmpc.control.baselines.settings import BaselineSettings
from quadmpc.model import Quadrotor
from quadmpc.references import ReferenceLike


def _cut(wanted: np.ndarray, got: np.ndarray) -> np.ndarray:
    """Per entry, the direction (−1, 0, +1) in which ``got`` falls short of ``wanted``."""
    diff = wanted - got
    return np.where(np.abs(diff) > 1e-9 * (np.abs(wanted) + 1e-12), np.sign(diff), 0.0)


class PID:
    """A discrete PID per axis with saturation-aware anti-windup (PX4's ``PID`` style).

    ``u = K_p·e + I + K_d·(−ẏ)``: the derivative acts on the measurement (no kick on a
    setpoint step), by backward difference. After the output the integrator adds
    ``K_i·e·Ts`` on each axis unless the axis' output was limited at the previous tick in
    the direction of that increment, and is clamped to ``±i_limit``.

    Parameters
    ----------
    kp, ki, kd, i_limit : array_like, shape (n,)
    Ts : float
    """

    def __init__(self, kp: object, ki: object, kd: object, i_limit: object, Ts: float) -> None:
        self.kp, self.ki, self.kd, self.i_limit = (
            np.asarray(v, dtype=float) for v in (kp, ki, kd, i_limit)
        )
        self.Ts = Ts
        self.reset(np.zeros(self.kp.shape))

    def reset(self, measured: np.ndarray) -> None:
        """Zero the integrators; the derivative starts from ``measured``."""
        self.integral = np.zeros(self.kp.shape)
        self._last = np.array(measured, dtype=float)

    def update(self, error: np.ndarray, measured: np.ndarray, limited: np.ndarray) -> np.ndarray:
        """The output for ``error`` and the measured signal; ``limited`` (−1, 0, +1 per
        axis) says in which direction the previous output was cut."""
        rate = (measured - self._last) / self.Ts
        self._last = measured.copy()
        out = self.kp * error + self.integral - self.kd * rate
        step = self.ki * error * self.Ts
        winding = np.sign(step) * limited > 0
        self.integral = np.clip(
            self.integral + np.where(winding, 0.0, step), -self.i_limit, self.i_limit
        )
        return out


@dataclass(frozen=True)
class PIDGains:
    """Gains of the cascade, per axis ``(x, y, z)`` for position/velocity and
    ``(roll, pitch, yaw)`` for attitude/rate; the rate gains are angular accelerations
    per rad/s (the torque is ``J`` times the PID's output)."""

    position: np.ndarray
    velocity: tuple[np.ndarray, np.ndarray, np.ndarray]
    attitude: np.ndarray
    rate: tuple[np.ndarray, np.ndarray, np.ndarray]


def pid_gains(design: BaselineDesign, ratio: float) -> PIDGains:
    """The default gains for a vehicle (module docstring)."""
    bw = design.bandwidth
    pos = [cascade_gains(bw[c], ratio) for c in ("x", "y", "z")]
    att = [cascade_gains(bw[c], ratio) for c in ("phi", "theta", "psi")]
    tau = design.vehicle.motor_time_constant
    rate_p = np.array([g[1] for g in att])
    return PIDGains(
        position=np.array([g[0] for g in pos]),
        velocity=(np.array([g[1] for g in pos]), np.array([g[2] for g in pos]), np.zeros(3)),
        attitude=np.array([g[0] for g in att]),
        rate=(rate_p, np.array([g[2] for g in att]), rate_p * tau),
    )


class CascadedPID(BaselineController):
    """Position P → velocity PID → attitude P → rate PID (module docstring), with the
    gains of :func:`pid_gains` for the settings' ``integral_ratio``; the tilt bound limits
    the thrust vector (PX4's ``limitTilt``)."""

    name = "pid"

    def __init__(self, quad: Quadrotor, design: BaselineDesign, settings: BaselineSettings) -> None:
        super().__init__(quad, design, settings)
        self.gains = pid_gains(design, settings.integral_ratio)
        rules, auth = design.rules, design.authority
        self.speed = np.array([rules.max_speed, rules.max_speed, rules.max_climb])
        rates = design.rate_bounds
        self.rate_limit = np.array([rates["tilt"], rates["tilt"], rates["yaw"]])
        lin = self.gains.velocity
        a_lim = [auth["tilt_accel"], auth["tilt_accel"], min(auth["accel_up"], auth["accel_down"])]
        self.velocity_pid = PID(lin[0], lin[1], lin[2], a_lim, self.Ts)
        rate = self.gains.rate
        alpha = [auth["alpha_x"], auth["alpha_y"], auth["alpha_z"]]
        self.rate_pid = PID(rate[0], rate[1], rate[2], alpha, self.Ts)
        self.inertia = np.array(quad.params.inertia)
        self._v_limited = np.zeros(3)
        self._w_limited = np.zeros(3)

    def _reset(self, x0: np.ndarray, t0: float) -> None:
        self.velocity_pid.reset(x0[3:6])
        self.rate_pid.reset(x0[9:12])
        self._v_limited = np.zeros(3)
        self._w_limited = np.zeros(3)

    def _compute(
        self, t: float, x: np.ndarray, reference: ReferenceLike
    ) -> tuple[np.ndarray, np.ndarray, TickOutcome]:
        p = self.quad.params
        r = self.window(reference, t)
        v_sp = self.gains.position * (r.pos[0] - x[0:3]) + r.vel[0]
        horizontal = math.hypot(v_sp[0], v_sp[1])
        if horizontal > self.speed[0]:
            v_sp[:2] *= self.speed[0] / horizontal
        v_sp[2] = min(max(v_sp[2], -self.speed[2]), self.speed[2])
        a_sp = self.velocity_pid.update(v_sp - x[3:6], x[3:6], self._v_limited) + r.acc[0]
        R = rotation(x[6], x[7], x[8])
        thrust, Rd, force, achieved = self.thrust_vector(a_sp, R, float(r.yaw[0]))
        self._v_limited = _cut(force, achieved)
        rate_sp = -self.gains.attitude * attitude_error(R, Rd)
        rate_sp[2] += float(r.yaw_rate[0])
        rate_sp = np.clip(rate_sp, -self.rate_limit, self.rate_limit)
        omega = x[9:12]
        alpha = self.rate_pid.update(rate_sp - omega, omega, self._w_limited)
        U = np.concatenate([[thrust], self.inertia * alpha])
        w = np.clip(self.mix(U), p.w_min, p.w_max)
        self._w_limited = _cut(U, self.quad.M @ w)[1:]
        return w, euler(Rd), EXPLICIT
