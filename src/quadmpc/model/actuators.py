"""Rotor command transport delay (a FIFO the plant-stepping code holds) and rotor faults.

The thesis' rotors act on their command at once. A real vehicle's command reaches the
motors late (bus, ESC update, PWM period); :class:`CommandDelay` models this as a pure
delay of a whole number of plant steps. It sits between the controller and the plant's
motor kernel (:meth:`quadmpc.model.dynamics.Quadrotor.advance_motors`): the controller's
command goes in at one plant step, and comes out ``steps`` plant steps later as the command
of the motors' first-order lag. It holds commands only; the vehicle's physics stays in the
kernel.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from quadmpc._validate import as_array, positive
from quadmpc.errors import ParameterError
from quadmpc.model.names import NU


def delay_steps(delay: float, dt: float, name: str = "motor_delay") -> int:
    """The delay ``delay`` (s, ≥ 0) as a whole number of plant steps of ``dt`` (s).

    Raises :class:`~quadmpc.errors.ParameterError` naming ``name`` if ``delay`` is not an
    integer multiple of ``dt`` (to 1e-9 relative): a delay that the plant grid cannot
    represent is refused rather than rounded.
    """
    delay = positive(delay, name, allow_zero=True)
    dt = positive(dt, "dt")
    ratio = delay / dt
    k = round(ratio)
    if abs(ratio - k) > 1e-9 * max(1.0, ratio):
        raise ParameterError(
            f"{name}: {delay!r} s is not an integer multiple of the plant step {dt!r} s"
        )
    return k


class CommandDelay:
    """Delay rotor commands by ``steps`` plant steps (FIFO).

    Parameters
    ----------
    steps : int
        Delay in plant steps, ≥ 0 (0: a command acts from the step it is issued).
    initial : array_like, shape (4,)
        What the motors receive before the first command has come through (e.g. the
        hover command, or zeros on the ground).

    Notes
    -----
    A simulator that calls its controller every ``n`` plant steps uses it as::

        delay = quad.command_delay(dt, initial=w_hover)
        for each controller call at plant step k:
            w_cmd = controller(...)
            for w_seg, count in delay.schedule(w_cmd, n):      # counts sum to n
                done = quad.advance_motors(x, w, w_seg, efficiency, d[k : k + count], dt,
                                           x_out[k : k + count], w_out[k : k + count])
                x, w, k = x_out[k + count - 1], w_out[k + count - 1], k + count

    With ``steps = 0`` :meth:`schedule` returns the one segment ``(w_cmd, n)``.
    """

    def __init__(self, steps: int, initial: object) -> None:
        if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 0:
            raise ParameterError(f"steps: expected an integer >= 0, got {steps!r}")
        self.steps = int(steps)
        self._current = as_array(initial, "initial", (NU,)).copy()
        self._queue: deque[tuple[int, np.ndarray]] = deque()  # (first step it acts, command)
        self._k = 0  # plant steps scheduled so far

    @classmethod
    def from_time(cls, delay: float, dt: float, initial: object) -> CommandDelay:
        """A delay of ``delay`` seconds at plant step ``dt`` (see :func:`delay_steps`)."""
        return cls(delay_steps(delay, dt, "delay"), initial)

    def schedule(self, w_cmd: object, n: int) -> list[tuple[np.ndarray, int]]:
        """Issue ``w_cmd`` now; return the motors' commands over the next ``n`` plant steps.

        Parameters
        ----------
        w_cmd : array_like, shape (4,)
            The command issued at the current plant step.
        n : int
            Plant steps until the next call, ≥ 1.

        Returns
        -------
        list of (numpy.ndarray (4,), int)
            Consecutive segments ``(command, number of steps)``, in time order, whose
            counts sum to ``n``; the arrays are the FIFO's own copies (do not modify).
        """
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ParameterError(f"n: expected an integer >= 1, got {n!r}")
        self._queue.append((self._k + self.steps, as_array(w_cmd, "w_cmd", (NU,)).copy()))
        end = self._k + int(n)
        t = self._k
        segments: list[tuple[np.ndarray, int]] = []
        while self._queue and self._queue[0][0] < end:
            start, w = self._queue.popleft()
            if start > t:
                segments.append((self._current, start - t))
                t = start
            self._current = w
        segments.append((self._current, end - t))
        self._k = end
        return segments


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
        When the fault starts (s); on the plant it acts from the first controller call at or
        after t0.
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


def rotor_efficiency(faults: Sequence[MotorFault], t: float) -> np.ndarray:
    """Fraction of its command each rotor delivers at time ``t`` under ``faults``, (4,)
    (the product of the active faults' efficiencies of each rotor)."""
    eff = np.ones(NU)
    for f in faults:
        if f.active(t):
            eff[f.rotor - 1] *= f.efficiency
    return eff


__all__ = ["CommandDelay", "MotorFault", "delay_steps", "rotor_efficiency"]
