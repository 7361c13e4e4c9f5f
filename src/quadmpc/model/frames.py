"""Attitude conversions and the 12-state ↔ rigid-body-state bridge (thesis Section 2.3).

The project's convention (docs/conventions.md): world frame z up, body frame
FLU, ZYX Euler angles ``η = (φ, θ, ψ)`` with the body → world rotation

    R = Rz(ψ)·Ry(θ)·Rx(φ)                                    (thesis 2.4, 2.5 corrected)

i.e. scipy's *intrinsic* ``"ZYX"`` sequence with the angles in the order ``(ψ, θ, φ)``.
Body rates ``ω = (p, q, r)`` and Euler rates are related by ``η̇ = W(φ, θ)·ω`` (2.28).

Every function is vectorised over leading dimensions: an Euler array has shape ``(..., 3)``,
a quaternion ``(..., 4)``, a rotation matrix ``(..., 3, 3)``. Arguments are validated
(float, finite, trailing shape) and errors name the argument.

Decisions documented here and tested:

* **Quaternion order** is explicit: ``scalar_first=True`` means ``[w, x, y, z]`` (e.g.
  MuJoCo), ``scalar_first=False`` means ``[x, y, z, w]`` (e.g. scipy, ROS messages,
  RotorPy). Returned quaternions are canonical (``w ≥ 0``).
* **Non-unit quaternions are refused** (:class:`~quadmpc.errors.ParameterError`) unless
  their norm is within :data:`QUAT_NORM_TOL` of 1 (then renormalised): a quaternion far
  from unit length is a bug upstream (wrong field, unnormalised integration). Pass
  ``normalize=True`` to accept any non-zero norm; a zero quaternion is always refused.
* **Rotation matrices** must be orthonormal with determinant +1 to within
  :data:`MATRIX_ORTHO_TOL`; they are never silently re-orthonormalised.
* **Gimbal lock** (θ = ±π/2): the rotation still converts exactly, but only ``ψ − φ``
  (θ = +π/2) or ``ψ + φ`` (θ = −π/2) is determined; the returned angles put φ = 0 and
  the whole rotation about z in ψ (no warning is emitted). The Euler-rate map ``W`` is
  singular there: :func:`euler_rates` and :func:`body_rates` refuse attitudes with
  ``|cos θ| <`` :data:`GIMBAL_TOL`.
* Returned angles are ``φ, ψ ∈ [−π, π]``, ``θ ∈ [−π/2, π/2]``: a plant state whose ψ has
  wound past ±π comes back wrapped.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Literal, NamedTuple

import numba
import numpy as np

from quadmpc._validate import as_array
from quadmpc.errors import ParameterError, ShapeError
from quadmpc.model.names import NX

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

QUAT_NORM_TOL = 1e-6
"""Largest ``|‖q‖ − 1|`` accepted (and renormalised) without ``normalize=True``."""
MATRIX_ORTHO_TOL = 1e-9
"""Largest entry of ``|RᵀR − I|`` accepted for a rotation matrix."""
GIMBAL_TOL = 1e-9
"""Smallest ``|cos θ|`` for which the Euler-rate map W(φ, θ) is evaluated."""

VelocityFrame = Literal["world", "body"]
FloatOrArray = float | np.ndarray


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped to ``[−π, π)``: a heading difference the short way round."""
    return np.remainder(angle + np.pi, 2 * np.pi) - np.pi


def _trailing(value: object, name: str, *trailing: int) -> np.ndarray:
    """``value`` as a finite float64 array whose last dimensions are ``trailing``."""
    arr = as_array(value, name)
    k = len(trailing)
    if arr.ndim < k or arr.shape[arr.ndim - k :] != trailing:
        want = "(..., " + ", ".join(str(t) for t in trailing) + ")"
        raise ShapeError(f"{name}: expected shape {want}, got {arr.shape}")
    return arr


def _matrix(rot: Rotation, lead: tuple[int, ...]) -> np.ndarray:
    return rot.as_matrix().reshape(*lead, 3, 3)


def _quat(rot: Rotation, lead: tuple[int, ...], scalar_first: bool) -> np.ndarray:
    xyzw = rot.as_quat(canonical=True).reshape(*lead, 4)
    return np.roll(xyzw, 1, axis=-1) if scalar_first else xyzw


def _euler(rot: Rotation, lead: tuple[int, ...]) -> np.ndarray:
    with warnings.catch_warnings():
        # Gimbal lock: scipy sets the third angle (φ) to zero and warns; documented above.
        warnings.filterwarnings("ignore", "Gimbal lock detected", UserWarning)
        psi_theta_phi = rot.as_euler("ZYX")
    return psi_theta_phi[:, ::-1].reshape(*lead, 3).copy()


def _from_euler(euler: object, name: str = "euler") -> tuple[Rotation, tuple[int, ...]]:
    eta = _trailing(euler, name, 3)
    from scipy.spatial.transform import Rotation  # imported when used: 0.3 s

    return Rotation.from_euler("ZYX", eta.reshape(-1, 3)[:, ::-1]), eta.shape[:-1]


def _from_matrix(R: object, name: str = "R") -> tuple[Rotation, tuple[int, ...]]:
    m = _trailing(R, name, 3, 3)
    flat = m.reshape(-1, 3, 3)
    gram = np.einsum("nji,njk->nik", flat, flat) - np.eye(3)
    if np.abs(gram).max(initial=0.0) > MATRIX_ORTHO_TOL:
        raise ParameterError(
            f"{name}: not orthonormal (max |RᵀR − I| = {np.abs(gram).max():.3g} > "
            f"{MATRIX_ORTHO_TOL:g})"
        )
    if np.any(np.linalg.det(flat) < 0):
        raise ParameterError(f"{name}: determinant −1 (a reflection, not a rotation)")
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(flat), m.shape[:-2]


def _from_quat(
    q: object, scalar_first: bool, normalize: bool, name: str = "quaternion"
) -> tuple[Rotation, tuple[int, ...]]:
    arr = _trailing(q, name, 4)
    flat = arr.reshape(-1, 4)
    norm = np.linalg.norm(flat, axis=1)
    if np.any(norm == 0.0):
        raise ParameterError(f"{name}: zero quaternion (no rotation is defined)")
    off = np.abs(norm - 1.0).max(initial=0.0)
    if not normalize and off > QUAT_NORM_TOL:
        raise ParameterError(
            f"{name}: not a unit quaternion (|‖q‖ − 1| up to {off:.3g} > {QUAT_NORM_TOL:g}); "
            "pass normalize=True to accept it normalised"
        )
    xyzw = np.roll(flat, -1, axis=1) if scalar_first else flat
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(xyzw), arr.shape[:-1]


# -- Euler angles, rotation matrices, quaternions -------------------------------------------
def euler_to_matrix(euler: object) -> np.ndarray:
    """Body → world rotation ``R = Rz(ψ)·Ry(θ)·Rx(φ)`` (thesis 2.4–2.5, corrected ZYX).

    Parameters
    ----------
    euler : array_like, shape (..., 3)
        ``(φ, θ, ψ)`` in radians.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        ``R @ v_body = v_world``; its last column is the thrust direction in the world.
    """
    rot, lead = _from_euler(euler)
    return _matrix(rot, lead)


def matrix_to_euler(R: object) -> np.ndarray:
    """ZYX Euler angles ``(φ, θ, ψ)`` of a body → world rotation matrix (inverse of 2.4).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Orthonormal with determinant +1 (to :data:`MATRIX_ORTHO_TOL`).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``φ, ψ ∈ [−π, π]``, ``θ ∈ [−π/2, π/2]``; at gimbal lock φ = 0 (module notes).
    """
    rot, lead = _from_matrix(R)
    return _euler(rot, lead)


def euler_to_quaternion(euler: object, *, scalar_first: bool = True) -> np.ndarray:
    """Unit quaternion (canonical, ``w ≥ 0``) of the ZYX Euler angles ``(φ, θ, ψ)``.

    Parameters
    ----------
    euler : array_like, shape (..., 3)
    scalar_first : bool, default True
        ``[w, x, y, z]`` if true, ``[x, y, z, w]`` if false.
    """
    rot, lead = _from_euler(euler)
    return _quat(rot, lead, scalar_first)


def quaternion_to_euler(
    quaternion: object, *, scalar_first: bool = True, normalize: bool = False
) -> np.ndarray:
    """ZYX Euler angles ``(φ, θ, ψ)`` of a body → world unit quaternion.

    Parameters
    ----------
    quaternion : array_like, shape (..., 4)
        In the order given by ``scalar_first``; unit norm unless ``normalize``.
    scalar_first : bool, default True
    normalize : bool, default False
        Accept (and normalise) any non-zero norm instead of refusing non-unit ones.
    """
    rot, lead = _from_quat(quaternion, scalar_first, normalize)
    return _euler(rot, lead)


def quaternion_to_matrix(
    quaternion: object, *, scalar_first: bool = True, normalize: bool = False
) -> np.ndarray:
    """Body → world rotation matrix of a unit quaternion, shape ``(..., 3, 3)``."""
    rot, lead = _from_quat(quaternion, scalar_first, normalize)
    return _matrix(rot, lead)


def matrix_to_quaternion(R: object, *, scalar_first: bool = True) -> np.ndarray:
    """Canonical unit quaternion (``w ≥ 0``) of a rotation matrix, shape ``(..., 4)``."""
    rot, lead = _from_matrix(R)
    return _quat(rot, lead, scalar_first)


# -- body rates and Euler rates (2.28) ------------------------------------------------------
def euler_rates_from_trig(
    sphi: FloatOrArray,
    cphi: FloatOrArray,
    sth: FloatOrArray,
    cth: FloatOrArray,
    p: FloatOrArray,
    q: FloatOrArray,
    r: FloatOrArray,
) -> tuple[FloatOrArray, FloatOrArray, FloatOrArray]:
    """``η̇ = W(φ, θ)·ω`` from the sines/cosines of φ, θ and the body rates (thesis 2.28).

    ``φ̇ = p + (sφ·q + cφ·r)·tθ``, ``θ̇ = cφ·q − sφ·r``, ``ψ̇ = (sφ·q + cφ·r)/cθ``.
    The one implementation of W: used on numpy arrays by :func:`euler_rates` and, compiled
    (:data:`euler_rates_kernel`), inside the plant derivative.
    """
    u = sphi * q + cphi * r
    return p + u * sth / cth, cphi * q - sphi * r, u / cth


euler_rates_kernel = numba.njit(cache=True)(euler_rates_from_trig)
"""Compiled :func:`euler_rates_from_trig` for the numba kernels."""


def _attitude_and_rates(euler: object, rates: object, rates_name: str) -> tuple[np.ndarray, ...]:
    eta = _trailing(euler, "euler", 3)
    w = _trailing(rates, rates_name, 3)
    if eta.shape != w.shape:
        raise ShapeError(f"euler, {rates_name}: shapes differ, {eta.shape} and {w.shape}")
    cth = np.cos(eta[..., 1])
    if np.any(np.abs(cth) < GIMBAL_TOL):
        raise ParameterError("euler: θ at ±π/2 (gimbal lock), where W(φ, θ) of (2.28) is singular")
    return np.sin(eta[..., 0]), np.cos(eta[..., 0]), np.sin(eta[..., 1]), cth, w


def euler_rates(euler: object, body_rates: object) -> np.ndarray:
    """Euler-angle rates ``(φ̇, θ̇, ψ̇) = W(φ, θ)·(p, q, r)`` (thesis 2.28).

    Parameters
    ----------
    euler : array_like, shape (..., 3)
        ``(φ, θ, ψ)`` (rad); refused at gimbal lock (``|cos θ| <`` :data:`GIMBAL_TOL`).
    body_rates : array_like, shape (..., 3)
        Body angular velocity ``(p, q, r)`` (rad/s), FLU axes.
    """
    sphi, cphi, sth, cth, w = _attitude_and_rates(euler, body_rates, "body_rates")
    return np.stack(euler_rates_from_trig(sphi, cphi, sth, cth, *np.moveaxis(w, -1, 0)), -1)


def body_rates(euler: object, euler_rates: object) -> np.ndarray:
    """Body rates ``(p, q, r) = W(φ, θ)⁻¹·(φ̇, θ̇, ψ̇)``, the inverse of (2.28).

    ``p = φ̇ − sθ·ψ̇``, ``q = cφ·θ̇ + sφ·cθ·ψ̇``, ``r = −sφ·θ̇ + cφ·cθ·ψ̇``.

    Parameters
    ----------
    euler : array_like, shape (..., 3)
        Refused at gimbal lock, like :func:`euler_rates`.
    euler_rates : array_like, shape (..., 3)
        ``(φ̇, θ̇, ψ̇)`` (rad/s).
    """
    sphi, cphi, sth, cth, rates = _attitude_and_rates(euler, euler_rates, "euler_rates")
    dphi, dth, dpsi = np.moveaxis(rates, -1, 0)
    return np.stack(
        [dphi - sth * dpsi, cphi * dth + sphi * cth * dpsi, -sphi * dth + cphi * cth * dpsi], -1
    )


# -- the 12-state and another simulator's rigid-body state ----------------------------------
class RigidBodyState(NamedTuple):
    """A rigid-body state as other simulators hold it (project frames: world z up, FLU).

    Attributes
    ----------
    position : numpy.ndarray, shape (..., 3)
        World position (m).
    velocity : numpy.ndarray, shape (..., 3)
        Linear velocity (m/s), in the world or the body frame (as requested).
    quaternion : numpy.ndarray, shape (..., 4)
        Body → world attitude, canonical (``w ≥ 0``), in the requested order.
    body_rates : numpy.ndarray, shape (..., 3)
        Body angular velocity ``(p, q, r)`` (rad/s).
    """

    position: np.ndarray
    velocity: np.ndarray
    quaternion: np.ndarray
    body_rates: np.ndarray


def _check_velocity_frame(velocity_frame: object) -> None:
    if velocity_frame not in ("world", "body"):
        raise ParameterError(f"velocity_frame: must be 'world' or 'body', got {velocity_frame!r}")


def state_from_rigid_body(
    position: object,
    velocity: object,
    quaternion: object,
    body_rates: object,
    *,
    scalar_first: bool = True,
    velocity_frame: VelocityFrame = "world",
    normalize: bool = False,
) -> np.ndarray:
    """The project's 12-state ``[x, y, z, vx, vy, vz, φ, θ, ψ, p, q, r]`` of a rigid body.

    The inputs must already be in the project's frames (world z up, body FLU); a NED/FRD
    simulator's state needs its axes flipped first.

    Parameters
    ----------
    position : array_like, shape (..., 3)
        World position (m).
    velocity : array_like, shape (..., 3)
        Linear velocity (m/s): world frame, or body frame with ``velocity_frame="body"``
        (rotated to the world frame with ``v_world = R·v_body``).
    quaternion : array_like, shape (..., 4)
        Body → world attitude, order per ``scalar_first``, unit unless ``normalize``.
    body_rates : array_like, shape (..., 3)
        ``(p, q, r)`` (rad/s) — the plant state holds body rates, so they pass unchanged.
    scalar_first, normalize : bool
        See :func:`quaternion_to_euler`.
    velocity_frame : {"world", "body"}, default "world"

    Returns
    -------
    numpy.ndarray, shape (..., 12)
    """
    _check_velocity_frame(velocity_frame)
    pos = _trailing(position, "position", 3)
    vel = _trailing(velocity, "velocity", 3)
    rates = _trailing(body_rates, "body_rates", 3)
    rot, lead = _from_quat(quaternion, scalar_first, normalize)
    for name, arr in (("position", pos), ("velocity", vel), ("body_rates", rates)):
        if arr.shape[:-1] != lead:
            raise ShapeError(
                f"{name}: leading shape {arr.shape[:-1]} differs from the quaternion's {lead}"
            )
    if velocity_frame == "body":
        vel = rot.apply(vel.reshape(-1, 3)).reshape(vel.shape)
    out = np.empty((*lead, NX))
    out[..., 0:3] = pos
    out[..., 3:6] = vel
    out[..., 6:9] = _euler(rot, lead)
    out[..., 9:12] = rates
    return out


def state_to_rigid_body(
    x: object, *, scalar_first: bool = True, velocity_frame: VelocityFrame = "world"
) -> RigidBodyState:
    """Split a 12-state (shape ``(..., 12)``) into position, velocity, quaternion, rates.

    The inverse of :func:`state_from_rigid_body` (angles come back wrapped, see the module
    notes). ``velocity_frame="body"`` returns ``v_body = Rᵀ·v_world``.
    """
    _check_velocity_frame(velocity_frame)
    state = _trailing(x, "x", NX)
    rot, lead = _from_euler(state[..., 6:9], "x")
    vel = state[..., 3:6].copy()
    if velocity_frame == "body":
        vel = rot.apply(vel.reshape(-1, 3), inverse=True).reshape(vel.shape)
    return RigidBodyState(
        position=state[..., 0:3].copy(),
        velocity=vel,
        quaternion=_quat(rot, lead, scalar_first),
        body_rates=state[..., 9:12].copy(),
    )


__all__ = [
    "GIMBAL_TOL",
    "MATRIX_ORTHO_TOL",
    "QUAT_NORM_TOL",
    "RigidBodyState",
    "body_rates",
    "euler_rates",
    "euler_rates_from_trig",
    "euler_to_matrix",
    "euler_to_quaternion",
    "matrix_to_euler",
    "matrix_to_quaternion",
    "quaternion_to_euler",
    "quaternion_to_matrix",
    "state_from_rigid_body",
    "state_to_rigid_body",
    "wrap_angle",
]
