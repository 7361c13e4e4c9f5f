"""Nonlinear 12-state quadrotor model, motor mixing and hover trim (thesis Chapter 2).

Frame and sign conventions are those of docs/conventions.md: world z up, body FLU, ZYX Euler angles
with ``R = Rz(ψ)·Ry(θ)·Rx(φ)`` (body → world), state
``[x, y, z, vx, vy, vz, φ, θ, ψ, p, q, r]`` with world position/velocity and **body**
rates. The plant keeps the full Euler-rate kinematics (2.28) and the gyroscopic coupling
``ω × Iω`` (2.10–2.14).

Thesis errata implemented here (docs/conventions.md): (2.5)/(2.8)/(2.9) use the standard ZYX
rotation (ÿ term ``cφ·sθ·sψ − sφ·cψ``); (2.37) mixing signs follow (2.20)–(2.21)/(3.18),
derived from rotor positions and spin directions.

The numerical kernels are compiled with numba so that the simulator can advance all
plant steps between two control ticks in one call (README.md, "Performance").
"""

from __future__ import annotations

import math

import numba
import numpy as np

from quadmpc._validate import as_array, positive
from quadmpc.errors import ParameterError
from quadmpc.model.params import QuadParams

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")
ROTOR_NAMES = ("w1", "w2", "w3", "w4")
INPUT_NAMES = ("F", "tau_x", "tau_y", "tau_z")
DISTURBANCE_NAMES = ("ax", "ay", "az", "alpha_x", "alpha_y", "alpha_z")
NX, NU, ND = 12, 4, 6

# Yaw reaction-torque sign of each rotor: +1 for a rotor that spins clockwise seen from
# above (its reaction torque on the body points along +z): τz = km(w1−w2+w3−w4),
# docs/conventions.md.
_YAW_SIGN = np.array([1.0, -1.0, 1.0, -1.0])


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


@numba.njit(cache=True, fastmath=False)
def _derivative_into(x, U, d, pv, out):  # pragma: no cover - compiled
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
    u = sphi * q + cphi * r
    out[6] = p + u * sth / cth
    out[7] = cphi * q - sphi * r
    out[8] = u / cth
    out[9] = (U[1] + (Iy - Iz) * q * r) / Ix + d[3]
    out[10] = (U[2] + (Iz - Ix) * r * p) / Iy + d[4]
    out[11] = (U[3] + (Ix - Iy) * p * q) / Iz + d[5]


@numba.njit(cache=True)
def _rk4_into(x, U, d, pv, dt, out):  # pragma: no cover - compiled
    """One classical Runge-Kutta step with U and d held over the step."""
    k1 = np.empty(12)
    k2 = np.empty(12)
    k3 = np.empty(12)
    k4 = np.empty(12)
    tmp = np.empty(12)
    _derivative_into(x, U, d, pv, k1)
    for i in range(12):
        tmp[i] = x[i] + 0.5 * dt * k1[i]
    _derivative_into(tmp, U, d, pv, k2)
    for i in range(12):
        tmp[i] = x[i] + 0.5 * dt * k2[i]
    _derivative_into(tmp, U, d, pv, k3)
    for i in range(12):
        tmp[i] = x[i] + dt * k3[i]
    _derivative_into(tmp, U, d, pv, k4)
    for i in range(12):
        out[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@numba.njit(cache=True)
def _advance(x0, U, d_steps, pv, dt, states_out):  # pragma: no cover - compiled
    """Advance len(d_steps) RK4 steps with U held; state after step k in states_out[k].

    Returns the number of steps completed: it stops early at the first non-finite state.
    """
    x = x0.copy()
    nxt = np.empty(12)
    for k in range(d_steps.shape[0]):
        _rk4_into(x, U, d_steps[k], pv, dt, nxt)
        for i in range(12):
            if not math.isfinite(nxt[i]):
                return k
        for i in range(12):
            x[i] = nxt[i]
            states_out[k, i] = nxt[i]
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
        self._zero_d = np.zeros(ND)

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
        exact = self.M_inv @ U
        lo, hi = self.params.w_min, self.params.w_max
        if np.all(exact >= lo) and np.all(exact <= hi):
            return exact, np.zeros(NU, dtype=bool)
        yaw = self.M_inv[:, 3] * U[3]
        base = exact - yaw
        alpha = _largest_fraction(base, yaw, lo, hi)
        if alpha is None:
            tilt = self.M_inv[:, 1:3] @ U[1:3]
            beta = _largest_fraction(base - tilt, tilt, lo, hi)
            w = base - tilt + (0.0 if beta is None else beta) * tilt
        else:
            w = base + alpha * yaw
        w_sat = np.clip(w, lo, hi)
        return w_sat, np.abs(w_sat - exact) > 1e-12 * max(1.0, hi)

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
        """One fixed-step RK4 step of length ``dt`` with ``w`` and ``d`` held."""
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
        """Continuous Jacobians ``(A, B) = (∂f/∂x, ∂f/∂w)`` at ``(x0, w0)`` (analytic)."""
        from quadmpc.model.linearize import jacobians

        A, B_U = jacobians(self.params, as_array(x0, "x0", (NX,)), self.unmix(w0))
        return A, B_U @ self.M
