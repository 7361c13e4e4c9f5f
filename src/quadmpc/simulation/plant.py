"""The simulated vehicle: the nonlinear model of :mod:`quadmpc.model` plus its faults.

The plant is what the simulator integrates; controllers never see it. It may differ from
the vehicle the controllers were designed for (model mismatch: build the plant from other
parameters) and its rotors may fail (:class:`MotorFault`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from quadmpc.errors import ParameterError
from quadmpc.model import QuadParams, Quadrotor


@dataclass(frozen=True)
class MotorFault:
    """A rotor that delivers only a fraction of its commanded thrust and torque.

    Attributes
    ----------
    rotor : int
        Rotor number, 1–4 (the layout's numbering, docs/conventions.md).
    efficiency : float
        Fraction of the commanded ``w`` the rotor delivers, in [0, 1] (0: the rotor is lost).
    t0 : float
        When the fault starts (s); it acts from the first controller call at or after t0.
    t1 : float or None
        When it ends (s); never if None.
    """

    rotor: int
    efficiency: float
    t0: float = 0.0
    t1: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.rotor, bool) or self.rotor not in (1, 2, 3, 4):
            raise ParameterError(f"rotor: expected 1, 2, 3 or 4, got {self.rotor!r}")
        if not 0.0 <= float(self.efficiency) <= 1.0:
            raise ParameterError(f"efficiency: expected a value in [0, 1], got {self.efficiency!r}")
        if not np.isfinite(self.t0) or self.t0 < 0:
            raise ParameterError(f"t0: expected a finite time >= 0, got {self.t0!r}")
        if self.t1 is not None and not self.t1 > self.t0:
            raise ParameterError(f"t1: must be after t0 = {self.t0}, got {self.t1!r}")

    def active(self, t: float) -> bool:
        """Whether the fault acts at time ``t``."""
        return t >= self.t0 and (self.t1 is None or t < self.t1)


class Plant:
    """The simulated quadrotor: its parameters, its model and its motor faults.

    Parameters
    ----------
    vehicle : QuadParams or Quadrotor
        The simulated vehicle's parameters.
    faults : sequence of MotorFault
        Rotor faults over time (the controllers are not told).
    """

    def __init__(self, vehicle: QuadParams | Quadrotor, faults: Sequence[MotorFault] = ()) -> None:
        self.quad = vehicle if isinstance(vehicle, Quadrotor) else Quadrotor(vehicle)
        self.params = self.quad.params
        self.faults = tuple(faults)
        for i, f in enumerate(self.faults):
            if not isinstance(f, MotorFault):
                raise ParameterError(f"faults[{i}]: expected MotorFault, got {type(f).__name__}")

    def __repr__(self) -> str:
        return f"Plant({self.params.name!r}, faults={len(self.faults)})"

    def rotor_efficiency(self, t: float) -> np.ndarray:
        """Fraction of its command each rotor delivers at time ``t``, shape (4,)."""
        eff = np.ones(4)
        for f in self.faults:
            if f.active(t):
                eff[f.rotor - 1] *= f.efficiency
        return eff

    def body_inputs(self, t: float, w: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Body inputs the rotors deliver at ``t`` for commands ``w`` (``U = M·w`` if healthy)."""
        if not self.faults:
            return U
        return self.quad.M @ (w * self.rotor_efficiency(t))

    def advance(
        self, x: np.ndarray, U: np.ndarray, d_steps: np.ndarray, dt: float, out: np.ndarray
    ) -> int:
        """Advance ``len(d_steps)`` RK4 steps with body inputs ``U`` held (compiled).

        The state after step k is written to ``out[k]``; returns the number of finite steps.
        """
        return self.quad.advance(x, U, d_steps, dt, out)
