"""Nonlinear quadrotor model, motor mixing, motor dynamics and hover trim (thesis Chapter 2).

Frame and sign conventions are those of docs/conventions.md: world z up, body FLU, ZYX Euler angles
with ``R = Rz(ψ)·Ry(θ)·Rx(φ)`` (body → world), state
``[x, y, z, vx, vy, vz, φ, θ, ψ, p, q, r]`` with world position/velocity and **body**
rates. The plant keeps the full Euler-rate kinematics (2.28) and the gyroscopic coupling
``ω × Iω`` (2.10–2.14).

Thesis errata implemented here (docs/conventions.md): (2.5)/(2.8)/(2.9) use the standard ZYX
rotation (ÿ term ``cφ·sθ·sψ − sφ·cψ``); (2.37) mixing signs follow (2.20)–(2.21)/(3.18),
derived from rotor positions and spin directions.

Motor dynamics (beyond the thesis, which takes the rotors as instantaneous): each rotor's
speed follows its command through a first-order lag of time constant τ
(``QuadParams.motor_time_constant``), ``ω̇_i = (ω_cmd,i − ω_i)/τ``. The lag acts on the rotor
*speed*, the quantity the identifications measure (e.g. Eschmann et al. 2024 for the
Crazyflie) and the one simulators filter (RotorPy, Gazebo's motor model); the thesis' input
``w_i = ω_i²`` (normalized: ``ω_i/ω_max = √w_i``) then responds to a step from rest as
``w(t) = w_cmd·(1 − e^(−t/τ))²``. The public rotor state is ``w`` (what the thrust and
torque see, thesis 2.16–2.17); the kernels carry ``√w`` internally. τ = 0 is the thesis'
instantaneous rotor. See :meth:`Quadrotor.advance_motors` for the integration scheme.

The numerical kernels are compiled with numba so that the simulator can advance all
plant steps between two control ticks in one call (README.md, "Performance").
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba.extending import register_jitable

from quadmpc._validate import as_array, positive
from quadmpc.errors import NonFiniteError, ParameterError
from quadmpc.model.actuators import CommandDelay, delay_steps
from quadmpc.model.frames import euler_rates_kernel
from quadmpc.model.integrate import rk4_step
from quadmpc.model.linearize import jacobians
from quadmpc.model.names import (
    DISTURBANCE_NAMES,
    INPUT_NAMES,
    ND,
    NU,
    NX,
    ROTOR_NAMES,
    STATE_NAMES,
)
from quadmpc.model.params import QuadParams

# Yaw reaction-torque sign of each rotor: +1 for a rotor that spins clockwise seen from
# above (its reaction torque on the body points along +z): τz = km(w1−w2+w3−w4),
# docs/conventions.md.
_YAW_SIGN = np.array([1.0, -1.0, 1.0, -1.0])
_NO_INPUTS = np.empty((0, 4))  # advance_motors without U_out: no body inputs written


def rotor_positions(layout: str, arm_length: float) -> np.ndarray:
    """Rotor positions in the body frame, shape (4, 2) as (x, y) in metres.

    ``"+"``: rotor 1 on +x, 2 on +y, 3 on −x, 4 on −y (thesis, docs/conventions.md).
    ``"x"``: rotor 1 front-right, 2 rear-right, 3 rear-left, 4 front-left (Crazyflie).
    """
    if layout == "+":
        angles = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    elif layout == "x":
        angles = np.deg2rad([-45.0, -135.0, 135.0, 45.0])
    else:
        raise ParameterError(f"layout: must be '+' or 'x', got {layout!r}")
    return arm_length * np.column_stack([np.cos(angles), np.sin(angles)])


def mixing_matrix(params: QuadParams) -> np.ndarray:
    """Matrix M with ``[F, τx, τy, τz] = M · w`` (thesis 2.19–2.22; 2.37 is M⁻¹).

    Derived from the rotor positions ``(x_i, y_i)`` and spin directions: a thrust
    ``kf·w_i`` along body +z at ``(x_i, y_i, 0)`` gives the torque ``(y_i, −x_i, 0)·kf·w_i``,
    and each rotor adds a reaction torque ``±km·w_i`` about z.
    """
    pos = rotor_positions(params.layout, params.arm_length)
    M = np.vstack(
        [
            np.full(4, params.kf),
            params.kf * pos[:, 1],
            -params.kf * pos[:, 0],
            params.km * _YAW_SIGN,
        ]
    )
    M[np.abs(M) < 1e-15 * max(params.kf, params.km)] = 0.0
    return M


def param_vector(params: QuadParams) -> np.ndarray:
    """Pack the parameters the compiled kernels need: [m, g, Ix, Iy, Iz, cx, cy, cz]."""
    return np.array(
        [params.mass, params.g, params.Ix, params.Iy, params.Iz, *params.drag], dtype=float
    )


# Inlined at numba level into the RK4 steps: keeps the batch kernel as fast as it was with
# a dedicated held-input RK4 (LLVM alone does not inline it into the four-stage step).
@register_jitable(inline="always")
def _derivative(x, U, d, pv, out):  # pragma: no cover - compiled
    """State derivative of the rigid body for body inputs U = [F, τx, τy, τz].

    Translational: v̇ = (F/m)·R·e3 − g·e3 − (c/m)·v + d[0:3]       (2.7–2.9, corrected)
    Kinematics:    η̇ = W(φ, θ)·ω                                   (2.28)
    Rotational:    ω̇ = I⁻¹(τ − ω × Iω) + d[3:6]                   (2.10–2.14)
    """
    m, g, Ix, Iy, Iz = pv[0], pv[1], pv[2], pv[3], pv[4]
    phi, theta, psi = x[6], x[7], x[8]
    p, q, r = x[9], x[10], x[11]
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    spsi, cpsi = math.sin(psi), math.cos(psi)
    s = U[0] / m
    out[0] = x[3]
    out[1] = x[4]
    out[2] = x[5]
    out[3] = s * (cphi * sth * cpsi + sphi * spsi) - pv[5] / m * x[3] + d[0]
    out[4] = s * (cphi * sth * spsi - sphi * cpsi) - pv[6] / m * x[4] + d[1]
    out[5] = s * (cphi * cth) - g - pv[7] / m * x[5] + d[2]
    out[6], out[7], out[8] = euler_rates_kernel(sphi, cphi, sth, cth, p, q, r)
    out[9] = (U[1] + (Iy - Iz) * q * r) / Ix + d[3]
    out[10] = (U[2] + (Iz - Ix) * r * p) / Iy + d[4]
    out[11] = (U[3] + (Ix - Iy) * p * q) / Iz + d[5]


_derivative_into = numba.njit(cache=True)(_derivative)
"""The rigid-body derivative compiled on its own, for Python callers."""


@numba.njit(cache=True)
def _rk4_into(x, U, d, pv, dt, out):  # pragma: no cover - compiled
    """One RK4 step of the rigid body (:func:`~quadmpc.model.integrate.rk4_step`) with U
    and d held over the step."""
    rk4_step(_derivative, x, U, U, U, d, pv, dt, out, np.empty((5, 12)))


@numba.njit(cache=True)
def _step_nodes(X, U0, Uh, U1, pv, dt, out):  # pragma: no cover - compiled
    """One RK4 step of each state ``X[k]`` with the body inputs ``U0[k]``, ``Uh[k]``,
    ``U1[k]`` at the start, middle and end of its step, no disturbance, into ``out[k]``."""
    d = np.zeros(6)
    stages = np.empty((5, 12))
    for k in range(X.shape[0]):
        rk4_step(_derivative, X[k], U0[k], Uh[k], U1[k], d, pv, dt, out[k], stages)


@numba.njit(cache=True)
def _accept(nxt, x, states_out, k):  # pragma: no cover - compiled
    """Copy the new state ``nxt`` into ``x`` and ``states_out[k]`` if it is finite.

    Returns False, copying nothing, at a non-finite entry.
    """
    for i in range(12):
        if not math.isfinite(nxt[i]):
            return False
    for i in range(12):
        x[i] = nxt[i]
        states_out[k, i] = nxt[i]
    return True


@numba.njit(cache=True)
def _advance(x0, U, d_steps, pv, dt, states_out):  # pragma: no cover - compiled
    """Advance len(d_steps) RK4 steps with U held; state after step k in states_out[k].

    Returns the number of steps completed: it stops early at the first non-finite state.
    """
    x = x0.copy()
    nxt = np.empty(12)
    stages = np.empty((5, 12))
    for k in range(d_steps.shape[0]):
        rk4_step(_derivative, x, U, U, U, d_steps[k], pv, dt, nxt, stages)
        if not _accept(nxt, x, states_out, k):
            return k
    return d_steps.shape[0]


@numba.njit(cache=True)
def _body_input_into(M, eff, w, out):  # pragma: no cover - compiled
    """``U = M·(eff ⊙ w)``: body inputs of the delivered rotor ``w`` (2.19–2.22, faults)."""
    for i in range(4):
        acc = 0.0
        for j in range(4):
            acc += M[i, j] * (eff[j] * w[j])
        out[i] = acc


@numba.njit(cache=True)
def _advance_motors(
    x0, w0, w_cmd, eff, d_steps, pv, M, mv, dt, states_out, rotors_out, inputs_out
):  # pragma: no cover - compiled
    """Advance len(d_steps) steps of the rigid body and the four motors, command held.

    ``mv = [τ, w_min, w_max]``. The command is clipped to ``[w_min, w_max]``; with τ = 0 the
    rotors deliver it at once (the RK4 step of :func:`_advance`), otherwise each rotor's
    normalized speed ``s = √w`` follows its exact solution
    ``s(t) = s_c + (s₀ − s_c)·e^(−t/τ)`` and the RK4 stages of the rigid body see the body
    input of that trajectory at their times (start, middle, end of the step). State after
    step k in ``states_out[k]``, delivered ``w = s²`` in ``rotors_out[k]`` (exactly the
    clipped command once ``s`` has reached it), and, if ``inputs_out`` has rows, the body
    input delivered at the start of step k (``M·(eff ⊙ w)``) in ``inputs_out[k]``. Returns
    the number of steps completed: it stops early at the first non-finite state.
    """
    tau, lo, hi = mv[0], mv[1], mv[2]
    log_inputs = inputs_out.shape[0] > 0
    wc = np.empty(4)
    for i in range(4):
        wc[i] = min(max(w_cmd[i], lo), hi)
    U0 = np.empty(4)
    if tau == 0.0:
        _body_input_into(M, eff, wc, U0)
        done = _advance(x0, U0, d_steps, pv, dt, states_out)
        for k in range(done):
            for i in range(4):
                rotors_out[k, i] = wc[i]
                if log_inputs:
                    inputs_out[k, i] = U0[i]
        return done
    x = x0.copy()
    nxt = np.empty(12)
    stages = np.empty((5, 12))
    a_half = math.exp(-0.5 * dt / tau)
    a_full = math.exp(-dt / tau)
    sc = np.empty(4)  # commanded normalized speed √w_cmd
    s = np.empty(4)  # current normalized speed √w
    wh = np.empty(4)  # delivered w at mid-step and at the end of the step
    w1 = np.empty(4)
    for i in range(4):
        sc[i] = math.sqrt(wc[i])
        s[i] = math.sqrt(w0[i])
    Uh = np.empty(4)
    U1 = np.empty(4)
    _body_input_into(M, eff, w0, U0)
    for k in range(d_steps.shape[0]):
        for i in range(4):
            sh = sc[i] + (s[i] - sc[i]) * a_half
            s[i] = sc[i] + (s[i] - sc[i]) * a_full
            # A rotor that has reached its command delivers exactly the command.
            wh[i] = wc[i] if sh == sc[i] else sh * sh
            w1[i] = wc[i] if s[i] == sc[i] else s[i] * s[i]
        _body_input_into(M, eff, wh, Uh)
        _body_input_into(M, eff, w1, U1)
        rk4_step(_derivative, x, U0, Uh, U1, d_steps[k], pv, dt, nxt, stages)
        for i in range(4):
            if not math.isfinite(w1[i]):
                return k
        if not _accept(nxt, x, states_out, k):
            return k
        for i in range(4):
            rotors_out[k, i] = w1[i]
            if log_inputs:
                inputs_out[k, i] = U0[i]
            U0[i] = U1[i]
    return d_steps.shape[0]


def _largest_fraction(base: np.ndarray, part: np.ndarray, lo: float, hi: float) -> float | None:
    """Largest ``s ∈ [0, 1]`` with ``lo <= base + s·part <= hi``; None if not even s = 0."""
    if np.any(base < lo) or np.any(base > hi):
        return None
    s = 1.0
    for b, p in zip(base, part, strict=True):
        if p > 0 and b + p > hi:
            s = min(s, (hi - b) / p)
        elif p < 0 and b + p < lo:
            s = min(s, (lo - b) / p)
    return max(0.0, s)


def prioritized_mix(M_inv: np.ndarray, U: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Rotor commands in ``[lo, hi]`` for body inputs ``U`` giving up yaw, then roll/pitch.

    ``M_inv`` maps ``U`` to rotor commands (the inverse of the mixing, possibly of a
    vehicle with faulty rotors: :mod:`quadmpc.control.allocation`). The rule is that of
    :meth:`Quadrotor.mix_prioritized`.
    """
    exact = M_inv @ U
    if np.all(exact >= lo) and np.all(exact <= hi):
        return exact
    yaw = M_inv[:, 3] * U[3]
    base = exact - yaw
    alpha = _largest_fraction(base, yaw, lo, hi)
    if alpha is None:
        tilt = M_inv[:, 1:3] @ U[1:3]
        beta = _largest_fraction(base - tilt, tilt, lo, hi)
        w = base - tilt + (0.0 if beta is None else beta) * tilt
    else:
        w = base + alpha * yaw
    return np.clip(w, lo, hi)


class Quadrotor:
    """The nonlinear quadrotor plant for a given :class:`~quadmpc.params.QuadParams`.

    Parameters
    ----------
    params : QuadParams
        Vehicle parameters (see :meth:`QuadParams.preset`).

    Attributes
    ----------
    params : QuadParams
    M : numpy.ndarray
        Mixing matrix (4, 4): ``[F, τx, τy, τz] = M · w``.
    M_inv : numpy.ndarray
        Its inverse, the thesis' (2.37) with the signs of docs/conventions.md.
    """

    def __init__(self, params: QuadParams) -> None:
        if not isinstance(params, QuadParams):
            raise ParameterError(f"params: expected QuadParams, got {type(params).__name__}")
        self.params = params
        self.M = mixing_matrix(params)
        self.M_inv = np.linalg.inv(self.M)
        self._pv = param_vector(params)
        self._mv = np.array([params.motor_time_constant, params.w_min, params.w_max])
        self._zero_d = np.zeros(ND)
        self._full_efficiency = np.ones(NU)

    def __repr__(self) -> str:
        return f"Quadrotor({self.params.name!r}, layout={self.params.layout!r})"

    # -- mixing ---------------------------------------------------------------------------
    def unmix(self, w: object) -> np.ndarray:
        """Body inputs ``U = [F, τx, τy, τz]`` produced by rotor commands ``w`` (2.19–2.22)."""
        return self.M @ as_array(w, "w", (NU,))

    def mix(self, U: object) -> np.ndarray:
        """Rotor commands ``w`` that produce body inputs ``U`` (2.37), without saturation."""
        return self.M_inv @ as_array(U, "U", (NU,))

    def saturate(self, w: object) -> tuple[np.ndarray, np.ndarray]:
        """Clip rotor commands to ``[w_min, w_max]``.

        Returns
        -------
        w_sat : numpy.ndarray
            The clipped commands.
        saturated : numpy.ndarray of bool
            Which rotors were clipped.
        """
        w = as_array(w, "w", (NU,))
        w_sat = np.clip(w, self.params.w_min, self.params.w_max)
        return w_sat, w_sat != w

    def mix_saturated(self, U: object) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`mix` followed by :meth:`saturate`."""
        return self.saturate(self.mix(U))

    def mix_prioritized(self, U: object) -> tuple[np.ndarray, np.ndarray]:
        """Rotor commands for ``U`` that give up yaw first, then roll/pitch, when saturating.

        If ``M⁻¹U`` is within the rotor limits it is returned unchanged. Otherwise the yaw
        torque is scaled by the largest ``α ∈ [0, 1]`` that fits; if even ``α = 0`` does not
        fit, the roll and pitch torques are scaled together by the largest ``β ∈ [0, 1]``;
        what still does not fit (thrust beyond the rotors' range) is clipped. Thrust and
        attitude control, which hold the vehicle up and level, thus keep priority over
        heading; the commands are always within ``[w_min, w_max]``.

        Returns
        -------
        w : numpy.ndarray, shape (4,)
        saturated : numpy.ndarray of bool, shape (4,)
            Rotors whose command differs from the exact ``M⁻¹U``.
        """
        U = as_array(U, "U", (NU,))
        lo, hi = self.params.w_min, self.params.w_max
        w_sat = prioritized_mix(self.M_inv, U, lo, hi)
        return w_sat, np.abs(w_sat - self.M_inv @ U) > 1e-12 * max(1.0, hi)

    # -- model ----------------------------------------------------------------------------
    def _d(self, d: object | None) -> np.ndarray:
        return self._zero_d if d is None else as_array(d, "d", (ND,))

    def derivative_u(self, x: object, U: object, d: object | None = None) -> np.ndarray:
        """State derivative for body inputs ``U = [F, τx, τy, τz]``.

        Parameters
        ----------
        x : array_like, shape (12,)
            State ``[x, y, z, vx, vy, vz, φ, θ, ψ, p, q, r]``.
        U : array_like, shape (4,)
            Total thrust (N) and body torques (N·m).
        d : array_like, shape (6,), optional
            Additive disturbance: world linear accelerations (m/s²) and body angular
            accelerations (rad/s²).
        """
        out = np.empty(NX)
        _derivative_into(
            as_array(x, "x", (NX,)), as_array(U, "U", (NU,)), self._d(d), self._pv, out
        )
        return out

    def derivative(self, x: object, w: object, d: object | None = None) -> np.ndarray:
        """State derivative for rotor commands ``w = ω²`` (shape (4,)); see :meth:`derivative_u`."""
        return self.derivative_u(x, self.unmix(w), d)

    def step(self, x: object, w: object, dt: float, d: object | None = None) -> np.ndarray:
        """One fixed-step RK4 step of the rigid body with the rotors delivering ``w``.

        ``w`` (shape (4,)) is what the rotors deliver over the step, used as given (no
        limits, no motor lag): the thesis' instantaneous rotors, whatever the vehicle's
        ``motor_time_constant``. For the motor lag, rotor limits and motor faults use
        :meth:`step_motors`, which carries the rotor state.
        """
        out = np.empty(NX)
        _rk4_into(
            as_array(x, "x", (NX,)),
            self.unmix(w),
            self._d(d),
            self._pv,
            positive(dt, "dt"),
            out,
        )
        return out

    def advance(
        self, x: np.ndarray, U: np.ndarray, d_steps: np.ndarray, dt: float, out: np.ndarray
    ) -> int:
        """Advance ``len(d_steps)`` RK4 steps with body input ``U`` held (simulator hot path).

        No validation: the simulator passes float64 arrays of the right shapes. The state
        after step k is written to ``out[k]``; returns the number of finite steps made.
        """
        return _advance(x, U, d_steps, self._pv, dt, out)

    def step_nodes(
        self, X: np.ndarray, U0: np.ndarray, Uh: np.ndarray, U1: np.ndarray, dt: float
    ) -> np.ndarray:
        """One RK4 step of each of the states ``X`` (``(N, 12)``, e.g. the nodes of a
        prediction horizon) with body inputs varying over the step: ``U0``, ``Uh``, ``U1``
        (``(N, 4)`` each) at its start, middle and end; no disturbance, no validation."""
        out = np.empty_like(X)
        _step_nodes(X, U0, Uh, U1, self._pv, dt, out)
        return out

    # -- plant with motor dynamics --------------------------------------------------------
    def _rotor_state(self, w: object) -> np.ndarray:
        w = as_array(w, "w", (NU,))
        lo, hi = self.params.w_min, self.params.w_max
        if np.any(w < lo) or np.any(w > hi):
            raise ParameterError(f"w: rotor state must lie in [{lo}, {hi}], got {w}")
        return w

    def _efficiency(self, efficiency: object | None) -> np.ndarray:
        if efficiency is None:
            return self._full_efficiency
        eff = as_array(efficiency, "efficiency", (NU,))
        if np.any(eff < 0) or np.any(eff > 1):
            raise ParameterError(f"efficiency: each rotor's must lie in [0, 1], got {eff}")
        return eff

    def step_motors(
        self,
        x: object,
        w: object,
        w_cmd: object,
        dt: float,
        d: object | None = None,
        efficiency: object | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One plant step with motor dynamics: rigid body and rotor state together.

        The validated one-step form of :meth:`advance_motors` (same scheme, same numbers).

        Parameters
        ----------
        x : array_like, shape (12,)
            Rigid-body state.
        w : array_like, shape (4,)
            Rotor state: what each rotor delivers now, ``w_i = ω_i²`` normalized, in
            ``[w_min, w_max]``.
        w_cmd : array_like, shape (4,)
            Rotor command held over the step; clipped to ``[w_min, w_max]``.
        dt : float
            Step (s), positive.
        d : array_like, shape (6,), optional
            Disturbance accelerations, as in :meth:`derivative_u`.
        efficiency : array_like, shape (4,), optional
            Fraction of its thrust and torque each rotor delivers, in ``[0, 1]`` (motor
            faults); all ones by default.

        Returns
        -------
        x_next : numpy.ndarray, shape (12,)
        w_next : numpy.ndarray, shape (4,)

        Raises
        ------
        NonFiniteError
            If the step produces a non-finite state.
        """
        x_out = np.empty((1, NX))
        w_out = np.empty((1, NU))
        done = self.advance_motors(
            as_array(x, "x", (NX,)),
            self._rotor_state(w),
            as_array(w_cmd, "w_cmd", (NU,)),
            self._efficiency(efficiency),
            self._d(d)[None, :],
            positive(dt, "dt"),
            x_out,
            w_out,
        )
        if done == 0:
            raise NonFiniteError("step_motors: the step produced a non-finite state")
        return x_out[0], w_out[0]

    def advance_motors(
        self,
        x: np.ndarray,
        w: np.ndarray,
        w_cmd: np.ndarray,
        efficiency: np.ndarray,
        d_steps: np.ndarray,
        dt: float,
        x_out: np.ndarray,
        w_out: np.ndarray,
        U_out: np.ndarray | None = None,
    ) -> int:
        """Advance ``len(d_steps)`` plant steps with motor dynamics, command held (hot path).

        The plant state is the rigid body ``x`` and the rotor state ``w`` (what each rotor
        delivers, ``w_i = ω_i²`` normalized). Each rotor's speed lags its command:
        ``ω̇_i = (ω_cmd,i − ω_i)/τ`` with ``τ = params.motor_time_constant``, the command
        clipped to ``[w_min, w_max]`` (so the rotor state stays there), and the rotor
        delivers ``efficiency_i·kf·w_i`` of thrust and ``efficiency_i·km·w_i`` of torque into
        the mixing (2.19–2.22). Over one step of ``dt`` the rotor speeds have the exact
        solution ``√w(t) = √w_c + (√w₀ − √w_c)·e^(−t/τ)`` (the command is held, so the lag
        is a linear ODE decoupled from the body); the rigid body takes the classical RK4
        step with its stages fed the body input of that trajectory at the stage times. This
        is RK4 on the 16-state system with the rotor components replaced by their exact
        values: fourth order for the body, exact for the rotors, and stable for any
        ``τ/dt`` (explicit RK4 on the rotor states would need ``dt < 2.8·τ``). When τ is
        below ``dt`` the body sees a rotor transient that ends inside one step only at the
        stage times: a first-order error of that one step, which does not grow — keep
        ``dt ≤ τ`` for accuracy (the presets' τ are 12.5–72 ms). With τ = 0 the rotors
        deliver the clipped command at once (the rotor state ``w`` is not used) and the
        step is that of :meth:`advance` with ``U = M·(efficiency ⊙ clip(w_cmd))``, bit for
        bit.

        No validation: float64 arrays of the right shapes, ``w`` within the limits,
        ``efficiency`` in [0, 1] (see :meth:`step_motors` for the checked form).

        Parameters
        ----------
        x : numpy.ndarray, shape (12,)
            Rigid-body state at the start.
        w : numpy.ndarray, shape (4,)
            Rotor state at the start.
        w_cmd : numpy.ndarray, shape (4,)
            Rotor command held over the ``n`` steps (after any :class:`CommandDelay`).
        efficiency : numpy.ndarray, shape (4,)
            Fraction of thrust and torque each rotor delivers (1: healthy).
        d_steps : numpy.ndarray, shape (n, 6)
            Disturbance accelerations of each step.
        dt : float
            Plant step (s).
        x_out : numpy.ndarray, shape (≥ n, 12)
        w_out : numpy.ndarray, shape (≥ n, 4)
            Written with the state and the rotor state after step k in row k.
        U_out : numpy.ndarray, shape (≥ n, 4), optional
            Written with the body input the rotors delivered during step k (from their
            state at its start, ``M·(efficiency ⊙ w)``) in row k.

        Returns
        -------
        int
            Steps completed; fewer than ``n`` if a state became non-finite (rows from
            there on are not written).
        """
        return _advance_motors(
            x, w, w_cmd, efficiency, d_steps, self._pv, self.M, self._mv, dt, x_out, w_out,
            _NO_INPUTS if U_out is None else U_out,
        )  # fmt: skip

    def command_delay(self, dt: float, initial: object) -> CommandDelay:
        """The FIFO of this vehicle's ``motor_delay`` at plant step ``dt`` (s).

        ``initial`` (shape (4,)) is what the motors receive before the first command has
        come through. Raises if the delay is not a whole number of plant steps.
        """
        return CommandDelay(
            delay_steps(self.params.motor_delay, dt, "QuadParams.motor_delay"), initial
        )

    # -- trim and linearization -----------------------------------------------------------
    def hover(
        self, position: object = (0.0, 0.0, 0.0), yaw: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Hover trim: rest at ``position`` with heading ``yaw``, and its rotor commands.

        Returns
        -------
        x0 : numpy.ndarray, shape (12,)
        w0 : numpy.ndarray, shape (4,)
            ``M⁻¹ [m·g, 0, 0, 0]`` — ``m·g/(4·kf)`` on every rotor for symmetric layouts.
        """
        x0 = np.zeros(NX)
        x0[0:3] = as_array(position, "position", (3,))
        x0[8] = float(yaw)
        w0 = self.mix([self.params.mass * self.params.g, 0.0, 0.0, 0.0])
        if np.any(w0 < self.params.w_min) or np.any(w0 > self.params.w_max):
            raise ParameterError(
                f"{self.params.name}: hover needs rotor commands {w0}, outside "
                f"[{self.params.w_min}, {self.params.w_max}] (vehicle cannot hover)"
            )
        return x0, w0

    def linearize(self, x0: object, w0: object) -> tuple[np.ndarray, np.ndarray]:
        """Continuous Jacobians ``(A, B) = (∂f/∂x, ∂f/∂w)`` at ``(x0, w0)`` (analytic).

        Of the rigid body (2.34–2.35, at any point), with ``w`` what the rotors deliver: the
        motor lag, when there is one, is not part of this 12-state linearization.
        """
        A, B_U = jacobians(self.params, as_array(x0, "x0", (NX,)), self.unmix(w0))
        return A, B_U @ self.M


__all__ = [
    "DISTURBANCE_NAMES",
    "INPUT_NAMES",
    "ND",
    "NU",
    "NX",
    "ROTOR_NAMES",
    "STATE_NAMES",
    "Quadrotor",
    "mixing_matrix",
    "param_vector",
    "prioritized_mix",
    "rotor_positions",
]
