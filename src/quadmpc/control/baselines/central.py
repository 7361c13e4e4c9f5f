"""Centralized linear MPC on the 12-state hover model, with the project's engine
(:class:`~quadmpc.mpc.LinearMPC`).

One MPC on the augmented model of :mod:`quadmpc.control.baselines.lqr` (12 states, the
delivered rotor commands when the motors lag, four error integrators) in its error
state ``ξ = [x̃, δw, e_I]``, ``x̃`` the 12-state with positions relative to the reference's
current one and x/y quantities in the heading frame, tracking the reference's states
``x̃_ref,k`` over the horizon with the input ``u = w − w₀`` (constant bounds: the rotors'
range; its target ``u_ref = 0``, hover). The integrators integrate the error, so their rows
carry the known term ``d_k = −A_I x̃_ref,k``::

    ξ_{k+1} = A ξ_k + B u_k + d_k
Weights and the terminal cost are the LQR's (Bryson's rule, DARE): without active
constraints, on a hover reference, the first input equals the LQR's ``−K ξ``. The tilt
bound is a soft bound on ``φ`` and ``θ`` of the predictions. Horizon: ``horizon_periods``
attitude time constants, 10 to 20 steps.
"""

from __future__ import annotations

import math

import numpy as np

from quadmpc.control.baselines.base import TickOutcome
from quadmpc.control.baselines.gains import BaselineDesign
from quadmpc.control.baselines.lqr import IntegralLQR
from quadmpc.control.baselines.settings import BaselineSettings
from quadmpc.model import Quadrotor, wrap_angle
from quadmpc.mpc import LinearMPC
from quadmpc.references import ReferenceLike


def central_horizon(design: BaselineDesign, Ts: float) -> int:
    """``horizon_periods`` time constants of the attitude loop, 10 to 20 steps."""
    steps = math.ceil(design.rules.horizon_periods / (design.bandwidth["theta"] * Ts))
    return int(min(20, max(10, steps)))


class CentralMPC(IntegralLQR):
    """The centralized linear MPC of the module docstring."""

    name = "mpc-central"
    preview_first = 0

    def __init__(self, quad: Quadrotor, design: BaselineDesign, settings: BaselineSettings) -> None:
        N = settings.horizon or central_horizon(design, settings.Ts)
        self.preview_length = N + 1  # x_ref at t … t + N·Ts
        super().__init__(quad, design, settings)
        p = quad.params
        n = self.Ad.shape[0]
        tilt = np.full(n, np.inf)
        tilt[6:8] = self.max_tilt
        self._tilt = tilt
        self.mpc = LinearMPC(
            self.Ad, self.Bd, np.eye(n), N, self.Q, self.R,
            P=self.P,
            u_min=p.w_min - self._w0, u_max=p.w_max - self._w0,
            x_min=-tilt, x_max=tilt,
            u_ref=np.zeros(4),
        )  # fmt: skip
        self._I = slice(n - 4, n)  # the integrators' rows
        self._r = np.zeros((N, n))
        self._d = np.zeros((N, n))

    def _reset(self, x0: np.ndarray, t0: float) -> None:
        super()._reset(x0, t0)
        self.mpc.reset()

    def _compute(
        self, t: float, x: np.ndarray, reference: ReferenceLike
    ) -> tuple[np.ndarray, np.ndarray, TickOutcome]:
        s = self.window(reference, t)
        N = self.mpc.N
        psi = x[8]
        ref = [self.reference_state(s, j)[0] for j in range(N + 1)]
        origin = np.zeros(12)
        origin[0:3] = ref[0][0:3]
        # x̃: positions relative to the reference's current one, in the heading frame
        xr = np.array([self.deviation(r, origin, psi) for r in ref])
        x_tilde = self.deviation(x, origin, psi)
        xr[:, 8] = x_tilde[8] + np.unwrap(wrap_angle(xr[:, 8] - x_tilde[8]))
        xi = self.augmented(x_tilde, psi)
        n12 = slice(0, 12)
        self._r[:, n12] = xr[1:]
        self._d[:, self._I] = -xr[:-1] @ self.Ad[self._I, n12].T
        u = self.mpc.step(xi, self._r, self._d)
        w = self._finish(self._w0 + u)
        self._integrate(x, ref[0])
        mpc = self.mpc
        assert mpc.status is not None  # set by step()
        return w, ref[0][6:9], TickOutcome(mpc.status, mpc.fallback, mpc.iterations, mpc.slack_max)
