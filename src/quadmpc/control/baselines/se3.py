"""The geometric tracking controller on SE(3) of T. Lee, M. Leok and N. H. McClamroch,
"Geometric tracking control of a quadrotor UAV on SE(3)", IEEE CDC 2010.

With the tracking errors ``e_x = p − p_d``, ``e_v = v − v_d`` (world), written for this
project's z-up frame (the paper's z axis points down, so its ``−m g e₃`` is ``+m g e₃``
here), the law of the paper's eqs. (11)–(12) is::

    F_d = −k_x e_x − k_v e_v + m g e₃ + m a_d           (world force wanted)
    f   = F_d · R e₃                                    (collective thrust)
    R_d = [b₂ × b₃, b₂, b₃], b₃ = F_d/‖F_d‖, b₂ = b₃ × b₁c/‖b₃ × b₁c‖, b₁c = (cos ψ_d, sin ψ_d, 0)
    e_R = ½ vee(R_dᵀ R − Rᵀ R_d),   e_Ω = Ω − Rᵀ R_d Ω_d
    M   = −k_R e_R − k_Ω e_Ω + Ω × JΩ − J (Ω̂ Rᵀ R_d Ω_d − Rᵀ R_d Ω̇_d)

The desired angular velocity ``Ω_d`` and acceleration ``Ω̇_d`` come from the reference's
own attitude (``R_d`` of its acceleration and heading without feedback) by central
differences over one sample, so they are smooth and exactly zero in hover; the paper
differentiates the full ``R_d`` analytically, which needs the reference's jerk and snap
and the feedback's derivatives, which a :class:`~quadmpc.references.ReferenceLike` does
not give. Given ``max_tilt``, ``F_d`` is tilt-limited before ``b₃`` is taken from it (an
addition to the paper's law, which has no bound).

Default gains: ``k_x = m ω_xy²``, ``k_v = 2 m ω_xy`` per axis (``ω_z`` vertically),
``k_R = J ω_att²`` and ``k_Ω = 2 J ω_att`` per axis (``ω_ψ`` about z): near hover the error
dynamics ``m ë_x = −k_x e_x − k_v ė_x`` and ``J ë_R ≈ −k_R e_R − k_Ω ė_R`` are critically
damped at the design bandwidths.
"""

from __future__ import annotations

import numpy as np

from quadmpc.control.baselines.base import (
    EXPLICIT,
    BaselineController,
    TickOutcome,
    attitude_error,
    cross,
    desired_attitude,
    euler,
    limit_tilt,
    rotation,
    vee,
)
from quadmpc.control.baselines.gains import BaselineDesign
from quadmpc.control.baselines.settings import BaselineSettings
from quadmpc.model import Quadrotor
from quadmpc.references import ReferenceLike


class GeometricSE3(BaselineController):
    """Lee, Leok & McClamroch's tracking controller on SE(3) (module docstring); the
    wanted force is tilt-limited to the settings' bound (an addition to the paper)."""

    name = "se3"
    preview_first = -1
    preview_length = 3  # t − Ts, t, t + Ts: the reference attitude's central differences

    def __init__(self, quad: Quadrotor, design: BaselineDesign, settings: BaselineSettings) -> None:
        super().__init__(quad, design, settings)
        p = quad.params
        bw = design.bandwidth
        w_pos = np.array([bw["x"], bw["y"], bw["z"]])
        w_att = np.array([bw["phi"], bw["theta"], bw["psi"]])
        self.J = np.diag(p.inertia)
        self.k_x = p.mass * w_pos**2
        self.k_v = 2.0 * p.mass * w_pos
        self.k_R = np.array(p.inertia) * w_att**2
        self.k_W = 2.0 * np.array(p.inertia) * w_att
        self._gravity = np.array([0.0, 0.0, p.mass * p.g])

    def _reset(self, x0: np.ndarray, t0: float) -> None:
        """Nothing to reset: the law is static."""

    def wanted_force(self, x: np.ndarray, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray):
        """``F_d`` of eq. (11) and its tilt-limited version."""
        m = self.quad.params.mass
        force = -self.k_x * (x[0:3] - pos) - self.k_v * (x[3:6] - vel) + self._gravity + m * acc
        return force, limit_tilt(force, self.max_tilt)[0]

    def moment(
        self, R: np.ndarray, omega: np.ndarray, Rd: np.ndarray, Wd: np.ndarray, dWd: np.ndarray
    ) -> np.ndarray:
        """``M`` of eq. (12) for the attitude ``R``, body rates ``omega`` and the desired
        attitude, angular velocity and acceleration."""
        RtRd = R.T @ Rd
        e_W = omega - RtRd @ Wd
        J = self.J
        return (
            -self.k_R * attitude_error(R, Rd)
            - self.k_W * e_W
            + cross(omega, J @ omega)
            - J @ (cross(omega, RtRd @ Wd) - RtRd @ dWd)
        )

    def _compute(
        self, t: float, x: np.ndarray, reference: ReferenceLike
    ) -> tuple[np.ndarray, np.ndarray, TickOutcome]:
        s = self.window(reference, t)
        m = self.quad.params.mass
        # the reference's own attitude at t − Ts, t, t + Ts and its angular velocities
        Rr = [desired_attitude(self._gravity + m * s.acc[j], float(s.yaw[j])) for j in range(3)]
        h = self.Ts
        W_prev = vee(Rr[1].T @ (Rr[1] - Rr[0])) / h
        W_next = vee(Rr[1].T @ (Rr[2] - Rr[1])) / h
        Wd, dWd = 0.5 * (W_prev + W_next), (W_next - W_prev) / h
        _, force = self.wanted_force(x, s.pos[1], s.vel[1], s.acc[1])
        R = rotation(x[6], x[7], x[8])
        thrust = min(max(float(force @ R[:, 2]), self.thrust_range[0]), self.thrust_range[1])
        Rd = desired_attitude(force, float(s.yaw[1]))
        U = np.concatenate([[thrust], self.moment(R, x[9:12], Rd, Wd, dWd)])
        return self.mix(U), euler(Rd), EXPLICIT
