"""References from a user's functions or from sampled arrays (an external trajectory).

* :class:`FunctionReference` — position (and optionally velocity, acceleration, yaw, yaw
  rate) as vectorised functions of time; missing derivatives by central differences.
* :class:`SampledReference` — a trajectory given at sample times, interpolated by a cubic
  spline (a cubic Hermite spline when velocities are given), so position, velocity and
  acceleration are continuous; before the first sample and after the last it holds the end
  point at rest.

Neither adds a climb or entry phase: the vehicle starts where the trajectory starts.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from quadmpc._validate import as_array, positive
from quadmpc.errors import ParameterError, ShapeError
from quadmpc.references.base import Arrays5, Reference

TimeFunction = Callable[[np.ndarray], object]


def _call(fn: TimeFunction, t: np.ndarray, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """``fn(t)`` as a finite float array of ``shape`` (``(n, 3)`` or ``(n,)``)."""
    try:
        out = fn(t)
    except Exception as exc:  # the user's function: name it in the error
        raise ParameterError(f"{name}: raised {type(exc).__name__}: {exc}") from exc
    arr = as_array(out, name)
    if arr.shape != shape:
        if len(shape) == 1 and arr.ndim == 0:
            return np.full(shape, float(arr))
        raise ShapeError(
            f"{name}: a function of the times (n,) must return shape {shape}, got {arr.shape}"
        )
    return arr


class FunctionReference(Reference):
    """A reference given by vectorised functions of time.

    Parameters
    ----------
    position : callable
        ``position(t)`` for times ``t`` (n,) returns the world position (n, 3) in metres.
    velocity, acceleration : callable, optional
        Their derivatives (n, 3); by default central differences of ``position`` with the
        time step ``step``.
    yaw : callable, optional
        ``yaw(t)`` (n,) in rad, unwrapped; default 0.
    yaw_rate : callable, optional
        Its derivative (n,); by default a central difference of ``yaw``.
    step : float, default 1e-3
        Time step of the central differences (s).

    Examples
    --------
    >>> import numpy as np
    >>> ref = FunctionReference(lambda t: np.column_stack([np.cos(t), np.sin(t), 1 + 0 * t]))
    >>> ref.sample([0.0]).pos.tolist()
    [[1.0, 0.0, 1.0]]
    """

    kind = "function"

    def __init__(
        self,
        position: TimeFunction,
        *,
        velocity: TimeFunction | None = None,
        acceleration: TimeFunction | None = None,
        yaw: TimeFunction | None = None,
        yaw_rate: TimeFunction | None = None,
        step: float = 1e-3,
    ) -> None:
        for name, fn in (
            ("position", position),
            ("velocity", velocity),
            ("acceleration", acceleration),
            ("yaw", yaw),
            ("yaw_rate", yaw_rate),
        ):
            if fn is not None and not callable(fn):
                raise ParameterError(f"{name}: expected a function of time, got {fn!r}")
        self._pos, self._vel, self._acc = position, velocity, acceleration
        self._yaw, self._yaw_rate = yaw, yaw_rate
        self._h = positive(step, "step")

    def _position(self, t: np.ndarray) -> np.ndarray:
        return _call(self._pos, t, "position", (t.size, 3))

    def _heading(self, t: np.ndarray) -> np.ndarray:
        return np.zeros(t.size) if self._yaw is None else _call(self._yaw, t, "yaw", (t.size,))

    def evaluate(self, t: np.ndarray) -> Arrays5:
        h = self._h
        pos = self._position(t)
        if self._vel is not None:
            vel = _call(self._vel, t, "velocity", (t.size, 3))
        else:
            vel = (self._position(t + h) - self._position(t - h)) / (2 * h)
        if self._acc is not None:
            acc = _call(self._acc, t, "acceleration", (t.size, 3))
        elif self._vel is not None:
            acc = (
                _call(self._vel, t + h, "velocity", (t.size, 3))
                - _call(self._vel, t - h, "velocity", (t.size, 3))
            ) / (2 * h)
        else:
            acc = (self._position(t + h) - 2 * pos + self._position(t - h)) / h**2
        yaw = self._heading(t)
        if self._yaw_rate is not None:
            rate = _call(self._yaw_rate, t, "yaw_rate", (t.size,))
        else:
            rate = (self._heading(t + h) - self._heading(t - h)) / (2 * h)
        return pos, vel, acc, yaw, rate

    def describe(self) -> str:
        given = [n for n, f in (("velocity", self._vel), ("acceleration", self._acc)) if f]
        how = f"given {', '.join(given)}" if given else f"differences over {self._h:g} s"
        return f"function reference (derivatives: {how})"


class SampledReference(Reference):
    """A reference interpolated from samples of an external trajectory.

    Parameters
    ----------
    t : array_like, shape (n,), n ≥ 2
        Strictly increasing sample times (s).
    position : array_like, shape (n, 3)
        World positions (m).
    velocity : array_like, shape (n, 3), optional
        World velocities (m/s); when given, a cubic Hermite spline matches them at every
        sample; otherwise a cubic spline with zero end velocities ("clamped").
    yaw : array_like, shape (n,), optional
        Yaw (rad), unwrapped here; default 0.
    """

    kind = "sampled"

    def __init__(
        self,
        t: object,
        position: object,
        *,
        velocity: object | None = None,
        yaw: object | None = None,
    ) -> None:
        # imported when used: with scipy.optimize, 0.3 s
        from scipy.interpolate import CubicHermiteSpline, CubicSpline

        tt = as_array(t, "t", (None,))
        if tt.size < 2 or np.any(np.diff(tt) <= 0):
            raise ParameterError("t: need at least 2 strictly increasing sample times")
        n = tt.size
        pos = as_array(position, "position", (n, 3))
        if velocity is None:
            spline = CubicSpline(tt, pos, bc_type="clamped")
        else:
            spline = CubicHermiteSpline(tt, pos, as_array(velocity, "velocity", (n, 3)))
        yaws = np.zeros(n) if yaw is None else np.unwrap(as_array(yaw, "yaw", (n,)))
        self._t0, self._t1 = float(tt[0]), float(tt[-1])
        self._pos = spline
        self._vel = spline.derivative(1)
        self._acc = spline.derivative(2)
        self._yaw = CubicSpline(tt, yaws, bc_type="clamped")
        self._yaw_rate = self._yaw.derivative(1)

    def evaluate(self, t: np.ndarray) -> Arrays5:
        inside = (t >= self._t0) & (t <= self._t1)
        tc = np.clip(t, self._t0, self._t1)
        still = inside[:, None]
        return (
            self._pos(tc),
            np.where(still, self._vel(tc), 0.0),
            np.where(still, self._acc(tc), 0.0),
            self._yaw(tc),
            np.where(inside, self._yaw_rate(tc), 0.0),
        )

    def describe(self) -> str:
        return f"sampled reference over [{self._t0:g}, {self._t1:g}] s"
