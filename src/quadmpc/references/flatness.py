"""The vehicle's state on a reference, by differential flatness.

A quadrotor is differentially flat in its position and yaw (Mellinger & Kumar 2011): the
position, its first three derivatives and the yaw with its rate determine the whole
12-state and the collective thrust. :func:`state_on_reference` builds that state, so a
run (or another simulator embedding a quadmpc controller) can start *on* a trajectory at
speed — consistent with the reference in position, velocity, attitude and body rates —
instead of at rest at its start point.

With the plant's translational dynamics (thesis 2.7–2.9, docs/conventions.md)
``v̇ = (F/m)·R·e3 − g·e3 − (c/m)·v``:

* thrust direction and size: ``t = a + g·e3 + (c/m)·v``, ``z_b = t/‖t‖``, ``F = m·‖t‖``;
* attitude: the ZYX rotation with yaw ψ and third column ``z_b``. Its body x axis lies in
  the vertical plane of the heading, so it is orthogonal to ``y_c = (−sin ψ, cos ψ, 0)``:
  ``x_b = y_c × z_b / ‖y_c × z_b‖``, ``y_b = z_b × x_b``, ``R = [x_b y_b z_b]``, and the
  Euler angles are those of R (:func:`quadmpc.model.frames.matrix_to_euler`, 2.4);
* body rates: ``ż_b = R·(ω × e3) = q·x_b − p·y_b`` and ``ż_b = (ṫ − (z_b·ṫ)·z_b)/‖t‖``
  with ``ṫ = j + (c/m)·a`` give ``p = −h·y_b``, ``q = h·x_b`` for
  ``h = (ṫ − (z_b·ṫ)·z_b)/‖t‖``; r follows from the yaw rate through the last row of
  (2.28), ``ψ̇ = (sin φ·q + cos φ·r)/cos θ``.

The reference protocol carries position, velocity, acceleration and yaw
(:class:`~quadmpc.references.ReferenceSample`), not the jerk ``j``: it is taken here as the
one-sided (forward) second-order difference of the acceleration, so the state at a
reference's start uses no sample before it.
"""

from __future__ import annotations

import numpy as np

from quadmpc._validate import positive
from quadmpc.errors import ParameterError
from quadmpc.model.frames import matrix_to_euler
from quadmpc.model.names import NX
from quadmpc.model.params import QuadParams
from quadmpc.references.base import ReferenceLike, sample_times

_MIN_THRUST = 1e-6  # m/s²: below this specific thrust the attitude is not determined


def state_on_reference(
    reference: ReferenceLike, t: float | np.ndarray, vehicle: QuadParams, *, step: float = 1e-3
) -> np.ndarray:
    """The 12-state that flies ``reference`` exactly at time(s) ``t`` (differential flatness).

    Position and velocity are the reference's; the attitude is the one whose thrust gives
    the reference's acceleration (with the vehicle's gravity and drag) at the reference's
    yaw; the body rates are those that turn the thrust as the jerk asks and the heading at
    the reference's yaw rate (module docstring; thesis 2.4, 2.7–2.9, 2.28).

    Parameters
    ----------
    reference : ReferenceLike
        Any reference (its ``sample`` is called at ``t``, ``t + step`` and ``t + 2·step``).
    t : float or array_like, shape (n,)
        Time(s) (s).
    vehicle : QuadParams
        Mass, gravity and drag of the vehicle.
    step : float, default 1e-3
        Time step (s) of the forward difference that gives the jerk.

    Returns
    -------
    numpy.ndarray, shape (12,) for a scalar ``t``, else (n, 12)
        ``[x, y, z, vx, vy, vz, φ, θ, ψ, p, q, r]`` with ψ the reference's (unwrapped) yaw.

    Raises
    ------
    ParameterError
        Where the reference asks for free fall (no thrust direction) or a roll of ±90°
        (the thrust along ``y_c``, where the ZYX angles cannot hold the heading).
    """
    if not isinstance(vehicle, QuadParams):
        raise ParameterError(f"vehicle: expected QuadParams, got {type(vehicle).__name__}")
    h = positive(step, "step")
    tt = sample_times(t)
    s = reference.sample(tt)
    a1 = reference.sample(tt + h).acc
    a2 = reference.sample(tt + 2 * h).acc
    jerk = (-3.0 * s.acc + 4.0 * a1 - a2) / (2.0 * h)
    c = np.asarray(vehicle.drag) / vehicle.mass
    thrust = s.acc + c * s.vel
    thrust[:, 2] += vehicle.g
    norm = np.linalg.norm(thrust, axis=1)
    if np.any(norm < _MIN_THRUST):
        bad = float(tt[np.argmax(norm < _MIN_THRUST)])
        raise ParameterError(f"reference: asks for free fall at t = {bad:g} s (no attitude)")
    z_b = thrust / norm[:, None]
    y_c = np.column_stack([-np.sin(s.yaw), np.cos(s.yaw), np.zeros(tt.size)])
    x_b = np.cross(y_c, z_b)
    x_norm = np.linalg.norm(x_b, axis=1)
    if np.any(x_norm < _MIN_THRUST):
        bad = float(tt[np.argmax(x_norm < _MIN_THRUST)])
        raise ParameterError(f"reference: asks for a roll of ±90° at t = {bad:g} s")
    x_b /= x_norm[:, None]
    y_b = np.cross(z_b, x_b)
    euler = matrix_to_euler(np.stack([x_b, y_b, z_b], axis=-1))
    euler[:, 2] = s.yaw  # the same heading, unwrapped as the reference gives it
    thrust_rate = jerk + c * s.acc
    along = np.sum(z_b * thrust_rate, axis=1)
    turn = (thrust_rate - along[:, None] * z_b) / norm[:, None]
    p = -np.sum(turn * y_b, axis=1)
    q = np.sum(turn * x_b, axis=1)
    phi, theta = euler[:, 0], euler[:, 1]
    r = (s.yaw_rate * np.cos(theta) - np.sin(phi) * q) / np.cos(phi)
    x = np.empty((tt.size, NX))
    x[:, 0:3] = s.pos
    x[:, 3:6] = s.vel
    x[:, 6:9] = euler
    x[:, 9:12] = np.column_stack([p, q, r])
    return x[0] if np.ndim(t) == 0 else x


__all__ = ["state_on_reference"]
