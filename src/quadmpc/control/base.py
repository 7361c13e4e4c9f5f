"""The controller contract every quadmpc controller follows, and what it returns.

A controller is simulator-independent::

    controller.reset(x0, t0)                    # full 12-state: every estimator starts from it
    cmd = controller.update(t, x, reference)    # at every multiple of controller.base_period
    cmd.U, cmd.w                                # body inputs [F, τx, τy, τz], rotor commands
    controller.health, controller.events        # optional: degraded modes, fault events

``x`` is the measured 12-state ``[x, y, z, vx, vy, vz, φ, θ, ψ, p, q, r]`` (world position and
velocity, ZYX Euler angles, body rates; docs/conventions.md); :mod:`quadmpc.model.frames`
converts from quaternion states. ``reference`` follows the
:class:`~quadmpc.references.ReferenceLike` protocol. Between ticks the controller holds its
last command.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Protocol, runtime_checkable

import numpy as np

from quadmpc.references import ReferenceLike


@dataclass(frozen=True)
class Command:
    """What a controller asks of the vehicle.

    Attributes
    ----------
    t : float
        Time of the update that produced it.
    U : numpy.ndarray, shape (4,)
        Body inputs ``[F, τx, τy, τz]`` actually produced by ``w`` (``M·w``).
    w : numpy.ndarray, shape (4,)
        Rotor commands, always within the vehicle's limits.
    saturated : numpy.ndarray of bool, shape (4,)
        Which rotors the mixer had to clip.
    demand : numpy.ndarray, shape (4,), optional
        The body inputs the control loops asked for (None: ``U``, nothing was lost).
    """

    t: float
    U: np.ndarray
    w: np.ndarray
    saturated: np.ndarray
    demand: np.ndarray | None = None


@dataclass(frozen=True)
class LoopInfo:
    """What a result needs to know about one control loop (metrics, figures, files).

    Attributes
    ----------
    name : str
    Ts : float
        Sample time (s).
    outputs : tuple of str
        State names the loop tracks: the columns of its logged reference.
    inputs : tuple of str
        Its input names: the columns of its logged input.
    bounds : mapping of name to (lower, upper)
        The loop's explicit state and input bounds (SI units, radians).
    """

    name: str
    Ts: float
    outputs: tuple[str, ...]
    inputs: tuple[str, ...]
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # a plain dict: the settings' read-only views do not pickle (figures are drawn in
        # worker processes)
        object.__setattr__(self, "bounds", dict(self.bounds))

    def to_dict(self) -> dict[str, Any]:
        """Plain data."""
        return {
            "name": self.name,
            "Ts": self.Ts,
            "outputs": list(self.outputs),
            "inputs": list(self.inputs),
            "bounds": {k: list(v) for k, v in self.bounds.items()},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LoopInfo:
        """Inverse of :meth:`to_dict`."""
        return cls(
            name=str(data["name"]),
            Ts=float(data["Ts"]),
            outputs=tuple(data["outputs"]),
            inputs=tuple(data["inputs"]),
            bounds={k: (float(v[0]), float(v[1])) for k, v in dict(data["bounds"]).items()},
        )


@dataclass(frozen=True)
class ControllerEvent:
    """Something a controller decided or learned during a run (faults, degraded modes).

    Attributes
    ----------
    t : float
        When (s).
    kind : str
        ``fault-known`` (told of a fault), ``fault-detected`` (its detector isolated one),
        ``degraded`` (full-attitude hover lost: yaw given up, position held),
        ``hover-impossible``, ``landing``, ``landed``.
    message : str
        One line.
    rotor : int or None
        The rotor concerned (1–4), for fault events.
    efficiency : float or None
        Its efficiency as the controller now models it.
    position : tuple of float or None
        The position held from then on (degraded and landing events).
    """

    t: float
    kind: str
    message: str
    rotor: int | None = None
    efficiency: float | None = None
    position: tuple[float, float, float] | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain data (for result files)."""
        data: dict[str, Any] = {"t": self.t, "kind": self.kind, "message": self.message}
        for key in ("rotor", "efficiency"):
            if getattr(self, key) is not None:
                data[key] = getattr(self, key)
        if self.position is not None:
            data["position"] = list(self.position)
        return data


@dataclass(frozen=True)
class Health:
    """A controller's mode, for the simulator and the result (optional ``health`` attribute).

    Attributes
    ----------
    mode : {"nominal", "degraded", "landing", "landed"}
        ``degraded``: full-attitude flight is lost and the controller holds a position
        instead of the reference, yaw given up; ``landing``: descending to the ground;
        ``landed``: on the ground (the run ends).
    reason : str
        Why, in one line ("" when nominal).
    target : numpy.ndarray or None
        The position (3,) the controller flies to instead of the reference, or None.
    """

    mode: str = "nominal"
    reason: str = ""
    target: np.ndarray | None = None


NOMINAL = Health()
"""The health of a controller that follows its reference."""


@runtime_checkable
class Controller(Protocol):
    """The contract of every controller (:func:`quadmpc.simulate` drives any of them).

    Attributes
    ----------
    base_period : float
        ``update`` must be called at every multiple of this period (s) from ``t0``, or of a
        divisor of it.
    disturbance_estimate : numpy.ndarray, shape (6,)
        The latest estimate of the six disturbance accelerations ``[ax, ay, az, αx, αy,
        αz]`` (NaN where not estimated).

    A controller that is also :class:`Observing` has its quiet ticks run together.
    """

    base_period: float

    @property
    def disturbance_estimate(self) -> np.ndarray: ...

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        """Restart at time ``t0`` from the full state ``x0``."""

    def update(self, t: float, x: np.ndarray, reference: ReferenceLike) -> Command:
        """Run what is due at ``t`` for the measured state ``x``; return the command."""

    def logs(self) -> dict[str, dict[str, np.ndarray]]:
        """Per-loop solve logs as arrays (``{}`` if the controller has no loops)."""

    def loop_info(self) -> dict[str, LoopInfo]:
        """Description of each loop whose log :meth:`logs` returns."""


@runtime_checkable
class Observing(Protocol):
    """A :class:`Controller` that can tell until when its updates would only advance its
    observers (the command unchanged), and run such updates at once: the simulator then
    advances the plant over those ticks in one call
    (:class:`~quadmpc.control.architectures.QuadController`)."""

    def quiet_until(self) -> float:
        """A time before which every update would leave the command as it is and only
        advance the observers (``-inf``: none)."""

    def observe(self, times: np.ndarray, states: np.ndarray, accel_out: np.ndarray) -> None:
        """The updates at ``times`` (increasing, before :meth:`quiet_until`) at the
        measured states (rows), the disturbance estimate after each in the rows of
        ``accel_out``."""


def base_period(periods: list[float]) -> float:
    """Largest period of which every given period is an integer multiple."""
    fracs = [Fraction(p).limit_denominator(10**6) for p in periods]
    num = 0
    den = 1
    for f in fracs:
        den = den * f.denominator // math.gcd(den, f.denominator)
    for f in fracs:
        num = math.gcd(num, f.numerator * (den // f.denominator))
    return num / den
