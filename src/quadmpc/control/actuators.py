"""The controller's own model of the rotors: what they deliver, given what it commanded.

Rotors do not follow their commands at once: their speed lags with the vehicle's motor time
constant τ (``QuadParams.motor_time_constant``; ``ω̇ = (ω_cmd − ω)/τ``, the plant's law in
:meth:`quadmpc.model.Quadrotor.advance_motors`). A controller that knows τ runs this model
on its own commands so that its estimators are fed the input the rotors really delivered
(an ESO fed the command would read the lag as a disturbance) and its MPC loops start their
prediction from the rotors' current output (:class:`~quadmpc.control.loops.MPCLoop` with the
lag as a state). With τ = 0 the delivered input is the command.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from quadmpc.model import Quadrotor


class RotorModel:
    """The delivered rotor commands ``w`` (and body inputs ``U = M·w``) over time.

    Parameters
    ----------
    quad : Quadrotor
        The controller's model of the vehicle (its τ, limits and mixing; the mixing
        changes with :meth:`set_mixing`).

    Attributes
    ----------
    w, U : numpy.ndarray, shape (4,)
        What the rotors deliver now (normalized ``ω²``) and the body inputs it makes, read
        only (replaced, never changed in place, as the model ages).
    """

    def __init__(self, quad: Quadrotor) -> None:
        self._M = quad.M
        self.tau = quad.params.motor_time_constant
        self._lo, self._hi = quad.params.w_min, quad.params.w_max
        self.reset(np.zeros(4), 0.0)

    def reset(self, w: np.ndarray, t: float) -> None:
        """The rotors deliver ``w`` at time ``t`` and are commanded to keep it."""
        self.w = np.clip(np.asarray(w, dtype=float), self._lo, self._hi)
        self._root = self._root_cmd = np.sqrt(self.w)  # normalized speeds √w, √w_cmd
        self._t = t
        self.U = self._M @ self.w

    def set_mixing(self, M: np.ndarray) -> None:
        """Deliver through the mixing ``M`` from now on (a known or detected rotor fault:
        the effective mixing of :class:`~quadmpc.control.allocation.RotorAllocation`)."""
        self._M = M
        self.U = M @ self.w

    def advance(self, t: float) -> None:
        """Age the model to time ``t`` under the command held since the last one."""
        dt = t - self._t
        if dt <= 0:
            return
        self._t = t
        if self.tau == 0:
            return
        self._root, self.w, self.U = _aged(self._root, self._root_cmd, dt / self.tau, self._M)

    def command(self, w: np.ndarray, t: float) -> None:
        """A new command at time ``t`` (already within the limits)."""
        self.advance(t)
        if self.tau == 0:
            self.w = w
            self.U = self._M @ w
        else:
            self._root_cmd = np.sqrt(w)


@numba.njit(cache=True)
def _aged(
    root: np.ndarray, root_cmd: np.ndarray, elapsed: float, M: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalized speeds ``√w`` after ``elapsed`` time constants under the command
    ``root_cmd`` (the exact solution of the first-order lag), ``w`` and ``U = M·w``, new
    arrays (compiled: at every controller tick)."""
    r = root_cmd + (root - root_cmd) * math.exp(-elapsed)
    w = r * r
    return r, w, M @ w
