"""Linear models: Jacobians at a trim point, ZOH discretization, decoupled subsystems.

Everything here is derived from the one nonlinear model of :mod:`quadmpc.model.dynamics`; no
matrix entry is typed in. The subsystems are the thesis' decoupled models:

* scheme 1 (cascade, 3.3.1): ``"scheme1-outer"`` (3.17) with states ``[x, ẋ, y, ẏ, z]``
  and inputs ``[θ, φ, ż]``; ``"scheme1-inner"`` (3.18) with states
  ``[ż, φ, θ, ψ, φ̇, θ̇, ψ̇]`` and the rotor commands ``w1..w4``;
* scheme 2 (SISO, 3.3.2): ``"x"`` (3.19, input θ), ``"y"`` (3.20, input φ), ``"theta"``
  (3.21, τy), ``"phi"`` (3.22, τx), ``"psi"`` (3.23, τz), ``"z"`` (3.24, total thrust F).

A subsystem is the linearization restricted to its states, every other state frozen at
its trim value; an "input" may be a rotor command, a body input (F, τ) or another state
(the virtual inputs θ, φ, ż of the outer loops). Because inputs are absolute (not
deviations), each subsystem carries the affine term of the linearization — for the
altitude loops this is gravity. With the frame of docs/conventions.md the signs are ẍ = +gθ and
ÿ = −gφ (the thesis' 3.19–3.20 carry NED signs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from quadmpc._validate import as_array, positive
from quadmpc.errors import ParameterError, ShapeError
from quadmpc.model.names import INPUT_NAMES, ND, NU, NX, ROTOR_NAMES, STATE_NAMES
from quadmpc.model.params import QuadParams

if TYPE_CHECKING:
    from quadmpc.model.dynamics import Quadrotor


def jacobians(params: QuadParams, x: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Analytic Jacobians of the plant derivative w.r.t. the state and ``U = [F, τx, τy, τz]``.

    Differentiates (2.7)–(2.9) (corrected ZYX rotation), the Euler-rate kinematics (2.28)
    and the rigid-body rotation with gyroscopic coupling (2.14) at any point, not only at
    an equilibrium; at several points at once when ``x`` and ``U`` have leading dimensions
    (e.g. the nodes of a prediction horizon, ``(N, 12)`` and ``(N, 4)``).

    Returns
    -------
    A : numpy.ndarray, shape (..., 12, 12)
    B_U : numpy.ndarray, shape (..., 12, 4)
    """
    m = params.mass
    Ix, Iy, Iz = params.inertia
    x, U = np.asarray(x, dtype=float), np.asarray(U, dtype=float)
    lead = np.broadcast_shapes(x.shape[:-1], U.shape[:-1])
    phi, theta, psi = x[..., 6], x[..., 7], x[..., 8]
    p, q, r = x[..., 9], x[..., 10], x[..., 11]
    sf, cf = np.sin(phi), np.cos(phi)
    st, ct = np.sin(theta), np.cos(theta)
    sp, cp = np.sin(psi), np.cos(psi)
    s = U[..., 0] / m
    A = np.zeros((*lead, 12, 12))
    B = np.zeros((*lead, 12, 4))
    A[..., 0, 3] = A[..., 1, 4] = A[..., 2, 5] = 1.0
    for i, c in enumerate(params.drag):
        A[..., 3 + i, 3 + i] = -c / m
    # Translational accelerations (F/m)·R·e3.
    A[..., 3, 6] = s * (-sf * st * cp + cf * sp)
    A[..., 3, 7] = s * (cf * ct * cp)
    A[..., 3, 8] = s * (-cf * st * sp + sf * cp)
    A[..., 4, 6] = s * (-sf * st * sp - cf * cp)
    A[..., 4, 7] = s * (cf * ct * sp)
    A[..., 4, 8] = s * (cf * st * cp + sf * sp)
    A[..., 5, 6] = s * (-sf * ct)
    A[..., 5, 7] = s * (-cf * st)
    B[..., 3, 0] = (cf * st * cp + sf * sp) / m
    B[..., 4, 0] = (cf * st * sp - sf * cp) / m
    B[..., 5, 0] = (cf * ct) / m
    # Euler-rate kinematics η̇ = W(φ, θ)·ω (2.28).
    u = sf * q + cf * r
    v = cf * q - sf * r
    A[..., 6, 6], A[..., 6, 7] = v * st / ct, u / ct**2
    A[..., 6, 9], A[..., 6, 10], A[..., 6, 11] = 1.0, sf * st / ct, cf * st / ct
    A[..., 7, 6] = -u
    A[..., 7, 10], A[..., 7, 11] = cf, -sf
    A[..., 8, 6], A[..., 8, 7] = v / ct, u * st / ct**2
    A[..., 8, 10], A[..., 8, 11] = sf / ct, cf / ct
    # Body rates ω̇ = I⁻¹(τ − ω × Iω) (2.14).
    A[..., 9, 10], A[..., 9, 11] = (Iy - Iz) * r / Ix, (Iy - Iz) * q / Ix
    A[..., 10, 9], A[..., 10, 11] = (Iz - Ix) * r / Iy, (Iz - Ix) * p / Iy
    A[..., 11, 9], A[..., 11, 10] = (Ix - Iy) * q / Iz, (Ix - Iy) * p / Iz
    B[..., 9, 1], B[..., 10, 2], B[..., 11, 3] = 1.0 / Ix, 1.0 / Iy, 1.0 / Iz
    return A, B


def zoh(A: object, B: object, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization (thesis 4.31) via the matrix exponential.

    ``expm([[A, B], [0, 0]]·Ts) = [[Ad, Bd], [0, I]]``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Ts : float
        Sample time (s), positive.
    """
    A = as_array(A, "A")
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ShapeError(f"A: expected a square matrix (n, n), got {A.shape}")
    n = A.shape[0]
    B = as_array(B, "B")
    if B.ndim == 1:
        B = B.reshape(n, 1) if B.shape[0] == n else B
    if B.ndim != 2 or B.shape[0] != n:
        raise ShapeError(f"B: expected shape ({n}, m), got {B.shape}")
    Ts = positive(Ts, "Ts")
    m = B.shape[1]
    blk = np.zeros((n + m, n + m))
    blk[:n, :n] = A
    blk[:n, n:] = B
    E = scipy.linalg.expm(blk * Ts)
    return E[:n, :n], E[:n, n:]


def zoh_stack(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`zoh` of each model of a stack, ``A`` ``(..., n, n)`` and ``B`` ``(..., n, m)``
    (e.g. the nodes of a prediction horizon), in a few batched products.

    ``[Ad, Bd]`` are the top rows of ``expm(X)``, ``X = [[A, B], [0, 0]]·Ts``, here its
    degree-12 Taylor polynomial evaluated by Paterson–Stockmeyer in ``X, X², X³, X⁴`` (five
    products) on ``X/2^s``, then squared ``s`` times. The scaling follows Al-Mohy & Higham
    (2009, Thm 4.2): every term ``X^k`` of the remainder (``k >= 13 >= 6``) has
    ``‖X^k‖^(1/k) <= α = max(‖X³‖^(1/3), ‖X⁴‖^(1/4))``, and ``s`` is the smallest with
    ``α/2^s <= ½`` (truncation below 4e-14 relative). ``α`` is much smaller than ``‖X‖``
    for the chained (nearly nilpotent) quadrotor models, whose rotor columns are large, so
    few or no squarings are needed. Where ``scipy.linalg.expm`` of a stack costs one
    Python-level call per matrix.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = A.shape[-1], B.shape[-1]
    X = np.zeros((*A.shape[:-2], n + m, n + m))
    X[..., :n, :n] = A * Ts
    X[..., :n, n:] = B * Ts
    X2 = X @ X
    X3 = X2 @ X
    X4 = X2 @ X2
    alpha = max(
        float(np.abs(X3).sum(axis=-2).max(initial=0.0)) ** (1 / 3),
        float(np.abs(X4).sum(axis=-2).max(initial=0.0)) ** (1 / 4),
    )
    squarings = max(0, math.ceil(math.log2(alpha / 0.5))) if alpha > 0.5 else 0
    h = 0.5**squarings
    powers = (np.eye(n + m), X * h, X2 * h**2, X3 * h**3)
    c = [1.0 / math.factorial(k) for k in range(13)]

    def block(j: int) -> np.ndarray:  # Σ_{i<4} c_{4j+i} X^i
        return sum((c[4 * j + i] * P for i, P in enumerate(powers)), np.zeros_like(X))

    X4 = X4 * h**4
    E = block(1) + X4 @ (block(2) + c[12] * X4)
    E = block(0) + X4 @ E
    for _ in range(squarings):
        E = E @ E
    return E[..., :n, :n], E[..., :n, n:]


# name → (states, inputs) of the thesis' decoupled subsystems.
SUBSYSTEMS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "scheme1-outer": (("x", "vx", "y", "vy", "z"), ("theta", "phi", "vz")),
    "scheme1-inner": (("vz", "phi", "theta", "psi", "p", "q", "r"), ("w1", "w2", "w3", "w4")),
    "x": (("x", "vx"), ("theta",)),
    "y": (("y", "vy"), ("phi",)),
    "z": (("z", "vz"), ("F",)),
    "phi": (("phi", "p"), ("tau_x",)),
    "theta": (("theta", "q"), ("tau_y",)),
    "psi": (("psi", "r"), ("tau_z",)),
}


@dataclass(frozen=True, eq=False)
class Subsystem:
    """A decoupled linear model ``ẋ = A x + B u + c + E a`` and its ZOH discretization.

    Attributes
    ----------
    name : str
    states, inputs : tuple of str
        Names from :data:`quadmpc.model.names.STATE_NAMES`, ``ROTOR_NAMES`` or
        ``INPUT_NAMES``.
    A, B : numpy.ndarray
        Continuous matrices.
    c : numpy.ndarray
        Affine term (absolute inputs): ``f(x0, u0) − A x0 − B u0`` restricted; gravity for
        the altitude loops.
    E : numpy.ndarray, shape (n, 6)
        How the plant's six disturbance accelerations enter.
    x_trim, u_trim : numpy.ndarray
        Trim values of the states and inputs.
    Ts : float
        Sample time of the discretization.
    Ad, Bd, cd, Ed : numpy.ndarray
        ZOH versions: ``x⁺ = Ad x + Bd u + cd + Ed a`` for inputs and accelerations held
        over a sample (3.1, 3.25).
    """

    name: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    c: np.ndarray
    E: np.ndarray
    x_trim: np.ndarray
    u_trim: np.ndarray
    Ts: float
    Ad: np.ndarray
    Bd: np.ndarray
    cd: np.ndarray
    Ed: np.ndarray

    def state_index(self, full_names: tuple[str, ...]) -> list[int]:
        """Indices of this subsystem's states in a list of full-state names."""
        return [full_names.index(s) for s in self.states]


def subsystem(
    quad: Quadrotor,
    name: str,
    Ts: float,
    x0: object | None = None,
    w0: object | None = None,
) -> Subsystem:
    """Build a decoupled subsystem from the linearization of ``quad`` at a trim point.

    Parameters
    ----------
    quad : Quadrotor
    name : str
        One of :data:`SUBSYSTEMS`.
    Ts : float
        Discretization sample time (s).
    x0, w0 : array_like, optional
        Trim point; hover (:meth:`Quadrotor.hover`) by default.
    """
    if name not in SUBSYSTEMS:
        raise ParameterError(f"unknown subsystem {name!r}; known: {', '.join(SUBSYSTEMS)}")
    if (x0 is None) != (w0 is None):
        raise ParameterError("subsystem: give both x0 and w0, or neither (hover)")
    if x0 is None:
        x0, w0 = quad.hover()
    x0 = as_array(x0, "x0", (NX,))
    w0 = as_array(w0, "w0", (NU,))
    U0 = quad.unmix(w0)
    A, B_U = jacobians(quad.params, x0, U0)
    f0 = quad.derivative(x0, w0)
    # Every signal that can act as an input: states (virtual inputs), rotors, body inputs.
    sources = np.hstack([A, B_U @ quad.M, B_U])
    source_names = STATE_NAMES + ROTOR_NAMES + INPUT_NAMES
    source_trim = np.concatenate([x0, w0, U0])
    states, inputs = SUBSYSTEMS[name]
    si = [STATE_NAMES.index(s) for s in states]
    ii = [source_names.index(u) for u in inputs]
    A_s = A[np.ix_(si, si)]
    B_s = sources[np.ix_(si, ii)]
    c_s = f0[si] - A_s @ x0[si] - B_s @ source_trim[ii]
    E_full = np.zeros((NX, ND))
    E_full[3:6, 0:3] = np.eye(3)
    E_full[9:12, 3:6] = np.eye(3)
    E_s = E_full[si]
    n, m = len(si), len(ii)
    Ad, Bd_all = zoh(A_s, np.hstack([B_s, c_s[:, None], E_s]), Ts)
    return Subsystem(
        name=name,
        states=states,
        inputs=inputs,
        A=A_s,
        B=B_s,
        c=c_s,
        E=E_s,
        x_trim=x0[si],
        u_trim=source_trim[ii],
        Ts=float(Ts),
        Ad=Ad,
        Bd=Bd_all[:, :m],
        cd=Bd_all[:, m],
        Ed=Bd_all[:, m + 1 :].reshape(n, ND),
    )
