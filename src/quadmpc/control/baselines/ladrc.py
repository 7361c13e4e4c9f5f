"""Linear ADRC on every channel, without MPC: the thesis' Chapter 4 applied to the quadrotor.

Each channel is the thesis' plant ``ÿ = b·u + f`` (4.1) with its total disturbance ``f``
estimated by an extended state observer: the per-channel ESOs or Kalman filters of the MPC
architectures (:class:`~quadmpc.control.estimators.ChannelEstimator`, the thesis' discrete
ESO 4.35–4.37 for ``kind: eso``), whose filtered states and disturbance accelerations
``â`` the law reads. The control law is the thesis' (4.20–4.22): a PD on the estimated state
placing both closed-loop poles at ``s_CL = −ω`` (``k_p = ω²``, ``k_d = 2ω``), the reference's
acceleration as feedforward, and the disturbance estimate cancelled:

* translation (x, y, z): ``a = k_p ⊙ (p_ref − p) + k_d ⊙ (v_ref − v) + a_ref − â_xyz``, turned
  into a collective thrust and an attitude setpoint as the cascaded PID does
  (:meth:`~quadmpc.control.baselines.base.BaselineController.thrust_vector`);
* rotation (φ, θ, ψ): ``α = −k_p ⊙ e_R + k_d ⊙ (Ω_d − Ω) − â_αβγ`` with the SO(3) attitude
  error and ``Ω_d`` the reference's yaw rate, the torque ``τ = J α`` (``b = 1/J``, 4.1).

ω per channel is the design bandwidth of
:func:`~quadmpc.control.baselines.gains.baseline_design`; the observers' bandwidth is the
estimator's (the design rules put it ``observer_ratio`` times higher, thesis 4.23).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from quadmpc.control.baselines.base import (
    EXPLICIT,
    BaselineController,
    TickOutcome,
    attitude_error,
    euler,
    rotation,
)
from quadmpc.control.baselines.gains import BaselineDesign
from quadmpc.control.baselines.settings import BaselineSettings
from quadmpc.model import Quadrotor
from quadmpc.references import ReferenceLike, ReferenceSample


def pd_gains(omega: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(k_p, k_d) = (ω², 2ω)``: both poles of ``s² + k_d s + k_p`` at ``−ω`` (4.22)."""
    omega = np.asarray(omega, dtype=float)
    return omega**2, 2.0 * omega


class QuadLADRC(BaselineController):
    """LADRC on x, y, z, φ, θ, ψ (module docstring)."""

    name = "ladrc"

    def __init__(self, quad: Quadrotor, design: BaselineDesign, settings: BaselineSettings) -> None:
        super().__init__(quad, design, settings)
        bw = design.bandwidth
        self.kp_pos, self.kd_pos = pd_gains([bw["x"], bw["y"], bw["z"]])
        self.kp_att, self.kd_att = pd_gains([bw["phi"], bw["theta"], bw["psi"]])
        self.inertia = np.array(quad.params.inertia)

    def _reset(self, x0: np.ndarray, t0: float) -> None:
        """Nothing of its own: the observers are the estimator's."""

    def translation(
        self, r: ReferenceSample, x: np.ndarray, f: np.ndarray, R: np.ndarray
    ) -> tuple[float, np.ndarray]:
        """The x, y, z law (module docstring): the collective thrust and the attitude
        setpoint for the reference window ``r``, the state ``x``, the disturbance estimates
        ``f`` and the attitude ``R``."""
        a = (
            self.kp_pos * (r.pos[0] - x[0:3])
            + self.kd_pos * (r.vel[0] - x[3:6])
            + r.acc[0]
            - f[0:3]
        )
        thrust, Rd, _, _ = self.thrust_vector(a, R, float(r.yaw[0]))
        return thrust, Rd

    def _compute(
        self, t: float, x: np.ndarray, reference: ReferenceLike
    ) -> tuple[np.ndarray, np.ndarray, TickOutcome]:
        r = self.window(reference, t)
        f = np.nan_to_num(self.estimator.accel)
        R = rotation(x[6], x[7], x[8])
        thrust, Rd = self.translation(r, x, f, R)
        alpha, angles = self.rotation_law(r, x, f, R, Rd)
        U = np.concatenate([[thrust], self.inertia * alpha])
        return self.mix(U), angles, EXPLICIT

    def rotation_law(
        self, r: ReferenceSample, x: np.ndarray, f: np.ndarray, R: np.ndarray, Rd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The φ, θ, ψ law (module docstring): the angular acceleration for the attitude
        setpoint ``Rd``, and the setpoint's angles (logged)."""
        rate_d = np.array([0.0, 0.0, float(r.yaw_rate[0])])
        alpha = -self.kp_att * attitude_error(R, Rd) + self.kd_att * (rate_d - x[9:12]) - f[3:6]
        return alpha, euler(Rd)
