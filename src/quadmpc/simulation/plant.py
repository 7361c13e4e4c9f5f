"""The simulated vehicle: the nonlinear model of :mod:`quadmpc.model` plus its faults.

The plant is what the simulator integrates; controllers never see it. It may differ from
the vehicle the controllers were designed for (model mismatch: build the plant from other
parameters) and its rotors may fail (:class:`~quadmpc.model.MotorFault`, re-exported
here).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from quadmpc.errors import ParameterError
from quadmpc.model import CommandDelay, MotorFault, QuadParams, Quadrotor, rotor_efficiency


class Plant:
    """The simulated quadrotor: its parameters, its model, its motors and their faults.

    The rotors follow their commands with the vehicle's first-order lag
    (``QuadParams.motor_time_constant``, instantaneous when 0) after its command delay
    (``QuadParams.motor_delay``), clipped to the rotor limits; a faulty rotor delivers its
    ``efficiency`` of thrust and torque (:meth:`quadmpc.model.Quadrotor.advance_motors`).

    Parameters
    ----------
    vehicle : QuadParams or Quadrotor
        The simulated vehicle's parameters.
    faults : sequence of MotorFault
        Rotor faults over time (a controller is told only if its settings say so:
        :class:`~quadmpc.control.settings.FaultSettings`).
    """

    def __init__(self, vehicle: QuadParams | Quadrotor, faults: Sequence[MotorFault] = ()) -> None:
        self.quad = vehicle if isinstance(vehicle, Quadrotor) else Quadrotor(vehicle)
        self.params = self.quad.params
        self.faults = tuple(faults)
        for i, f in enumerate(self.faults):
            if not isinstance(f, MotorFault):
                raise ParameterError(f"faults[{i}]: expected MotorFault, got {type(f).__name__}")
        self._delay: CommandDelay | None = None

    def __repr__(self) -> str:
        return f"Plant({self.params.name!r}, faults={len(self.faults)})"

    def rotor_efficiency(self, t: float) -> np.ndarray:
        """Fraction of its command each rotor delivers at time ``t``, shape (4,)."""
        return rotor_efficiency(self.faults, t)

    def initial_rotors(self) -> np.ndarray:
        """The rotor state at the start: the vehicle's hover command, clipped to the limits
        (a vehicle that cannot hover starts at full command)."""
        p = self.params
        w0 = self.quad.M_inv @ np.array([p.mass * p.g, 0.0, 0.0, 0.0])
        return np.clip(w0, p.w_min, p.w_max)

    def start(self, dt: float) -> np.ndarray:
        """Prepare a run at plant step ``dt``; return the initial rotor state."""
        w0 = self.initial_rotors()
        self._delay = None if self.params.motor_delay == 0 else self.quad.command_delay(dt, w0)
        return w0

    @property
    def merges_steps(self) -> bool:
        """Whether one :meth:`advance` over ``n + m`` steps with a held command is bit for
        bit an advance over ``n`` then one over ``m``: rotors without lag (a lagged rotor
        carries its speed between steps of one call, not between calls), no command delay,
        no faults (their efficiency is read at a call's start)."""
        p = self.params
        return not self.faults and p.motor_time_constant == 0 and p.motor_delay == 0

    def advance(
        self,
        t: float,
        x: np.ndarray,
        w: np.ndarray,
        w_cmd: np.ndarray,
        d_steps: np.ndarray,
        dt: float,
        x_out: np.ndarray,
        w_out: np.ndarray,
        U_out: np.ndarray,
    ) -> int:
        """Advance ``len(d_steps)`` plant steps from ``(x, w)`` with the command ``w_cmd``
        issued at time ``t`` (compiled).

        Writes the rigid-body and rotor states after step k into ``x_out[k]``, ``w_out[k]``
        and the body inputs the rotors delivered during step k into ``U_out[k]``; returns
        the number of finite steps made.
        """
        eff = self.rotor_efficiency(t) if self.faults else _HEALTHY
        if self._delay is None:
            return self.quad.advance_motors(x, w, w_cmd, eff, d_steps, dt, x_out, w_out, U_out)
        k, x0, w0 = 0, x, w
        for w_seg, count in self._delay.schedule(w_cmd, d_steps.shape[0]):
            part = slice(k, k + count)
            done = self.quad.advance_motors(
                x0, w0, w_seg, eff, d_steps[part], dt, x_out[part], w_out[part], U_out[part]
            )
            if done < count:
                return k + done
            k += count
            x0, w0 = x_out[k - 1], w_out[k - 1]
        return k


_HEALTHY = np.ones(4)
