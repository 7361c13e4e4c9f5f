"""Nonlinear MPC on the full 12-state model by the real-time iteration (Diehl et al. 2005).

The state is the augmented one of :mod:`quadmpc.control.baselines.lqr` and
:mod:`quadmpc.control.baselines.central` — the 12-state ``x`` (world position and velocity,
ZYX angles, body rates), the delivered rotor commands ``w`` when the motors lag (first
order, ``ẇ = (w_cmd − w)/τ``, as the LQR's model of them), and four integrators of the x,
y, z and ψ errors — but absolute and in the world frame, and its dynamics are the
nonlinear ones of :mod:`quadmpc.model.dynamics`. The input is the rotor command
``u = w_cmd``. The problem over ``N`` steps of ``Ts``::

    min  Σ_{k=1}^{N−1} ‖ξ_k − ξ_ref,k‖²_Q + ‖ξ_N − ξ_ref,N‖²_P + Σ_{k=0}^{N−1} ‖u_k − u_ref,k‖²_R
    s.t. ξ_{k+1} = F(ξ_k, u_k),  ξ_0 = measured,  w_min ≤ u_k ≤ w_max,  |φ_k|, |θ_k| ≤ tilt (soft)

with the central MPC's weights (Bryson's rule, the DARE terminal weight ``P`` of the hover
model rotated into the current heading), horizon and soft tilt bound; ``ξ_ref,k`` the
reference's 12-state (attitude from its acceleration and heading, as the LQR's), the
rotor commands ``u_ref,k`` of its thrust, integrators zero. ``F`` is one RK4 step of the
rigid body with the lag's exact rotor trajectory (the integrators by the trapezoidal rule).

**Real-time iteration.** One Gauss–Newton SQP step per tick: the trajectory ``(ξ̄_k, ū_k)``
is the previous tick's solution shifted by one step; at each node the continuous Jacobians
(:func:`~quadmpc.model.linearize.jacobians`) are discretized by ZOH (all nodes in one
batched matrix exponential, :func:`~quadmpc.model.linearize.zoh_stack`), giving the
time-varying affine model ``ξ_{k+1} = A_k ξ_k + B_k u_k + e_k`` with
``e_k = F(ξ̄_k, ū_k) − A_k ξ̄_k − B_k ū_k``; the measured state enters at ``ξ_0``
(initial-value embedding). Condensing it (``X = Γ U + h``, computed row block by row
block) gives a dense QP in the ``4N`` rotor commands whose Hessian and rows change every
tick, solved by DAQP (:meth:`~quadmpc.mpc.backends.DaqpBackend.solve_varying`)
warm-started from the previous working set. The Jacobians are those of the continuous
model at the node's start, so the sensitivities of ``F`` are first-order in ``Ts`` (an
inexact-Jacobian RTI); at hover they are the hover model's, and near hover the first
input is the central MPC's. When the QP gives no plan the previous plan's next command
is applied (logged as the tick's fallback).
"""

from __future__ import annotations

import math

import numpy as np

from quadmpc.control.baselines.base import TickOutcome, desired_angles
from quadmpc.control.baselines.central import central_horizon
from quadmpc.control.baselines.gains import BaselineDesign
from quadmpc.control.baselines.lqr import TRACKED_INDEX, IntegralLQR
from quadmpc.control.baselines.settings import BaselineSettings
from quadmpc.model import Quadrotor, jacobians, wrap_angle, zoh_stack
from quadmpc.mpc.backends import DaqpBackend, QPData, SolveStatus
from quadmpc.mpc.linear import default_soft_weight
from quadmpc.references import ReferenceLike

_TILT = (6, 7)
"""Indices of φ and θ: the soft tilt rows."""


class NonlinearMPC(IntegralLQR):
    """The real-time-iteration nonlinear MPC of the module docstring.

    Attributes
    ----------
    xi0 : numpy.ndarray, shape (n,)
        The latest tick's measured augmented state.
    nodes : tuple of numpy.ndarray
        Its trajectory ``(ξ̄_0 … ξ̄_{N−1}, ū_0 … ū_{N−1})``, ``(N, n)`` and ``(N, 4)``.
    A, B : numpy.ndarray, shape (N, n, n) and (N, n, 4)
        The discrete model along it.
    e : numpy.ndarray, shape (N, n)
        Its affine terms.
    xi_ref, u_ref : numpy.ndarray, shape (N + 1, n) and (N, 4)
        The latest tick's references.
    terminal : numpy.ndarray, shape (n, n)
        The latest tick's terminal weight (``P`` in the heading, :meth:`heading_weight`).
    qp : tuple of numpy.ndarray
        ``(H, f, A, lower, upper)`` of the latest QP (simple bounds first in ``lower`` and
        ``upper``, then the tilt rows ``A``).
    plan, predicted : numpy.ndarray, shape (N, 4) and (N, n)
        Its solution ``u_0 … u_{N−1}`` and the predictions ``ξ_1 … ξ_N`` of the model.
    soft_weight : tuple of float
        ``(w, q)``: a tilt row's slack ``s`` costs ``w·s + q·s²``
        (:func:`~quadmpc.mpc.linear.default_soft_weight`).
    """

    name = "nmpc"

    def __init__(self, quad: Quadrotor, design: BaselineDesign, settings: BaselineSettings) -> None:
        N = settings.horizon or central_horizon(design, settings.Ts)
        self.preview_length = N + 1  # references at t … t + N·Ts
        super().__init__(quad, design, settings)
        p = quad.params
        self.N = N
        n = self.Ad.shape[0]
        self.n = n
        self.tau = p.motor_time_constant
        self._I = slice(n - 4, n)
        # the constant part of the continuous Jacobian and of the rotor lag's ZOH
        Ac, Bc = np.zeros((n, n)), np.zeros((n, 4))
        Ac[self._I, TRACKED_INDEX] = np.eye(4)
        if self.lag:
            Ac[12:16, 12:16] = -np.eye(4) / self.tau
            Bc[12:16] = np.eye(4) / self.tau
        self._block = np.zeros((N, n, n + 4))  # [A_c, B_c] of each node
        self._block[:, :n, :n] = Ac
        self._block[:, :n, n:] = Bc
        self._decay = math.exp(-self.Ts / self.tau) if self.lag else 0.0
        self._decay_half = math.exp(-0.5 * self.Ts / self.tau) if self.lag else 0.0
        self._R = np.diag(self.R)
        self._Rbar = np.kron(np.eye(N), self._R)
        self._rows = np.array([k * n + i for k in range(N) for i in _TILT])
        nz, nr = 4 * N, len(self._rows)
        self._lo = np.concatenate([np.full(nz, p.w_min), np.full(nr, -self.max_tilt)])
        self._hi = np.concatenate([np.full(nz, p.w_max), np.full(nr, self.max_tilt)])
        w_lin, w_quad = default_soft_weight(N, np.diag(self.Q), self._R, self.P)
        self.soft_weight = (w_lin, w_quad)
        self._qp_data = QPData(np.eye(nz), np.zeros((nr, nz)), np.ones(nr, bool), w_lin, w_quad)
        self._q = np.tile(self.Q, N - 1)[:, None]  # the stage weights of ξ_1 … ξ_{N−1}

    def _reset(self, x0: np.ndarray, t0: float) -> None:
        super()._reset(x0, t0)
        self.backend = DaqpBackend(self._qp_data, direct=False)
        self._xs: np.ndarray | None = None  # the trajectory ξ̄_0 … ξ̄_{N−1}
        self._us: np.ndarray | None = None  # and ū_0 … ū_{N−1}

    # -- the model ---------------------------------------------------------------------------
    def simulate(self, xs: np.ndarray, us: np.ndarray, r_tracked: np.ndarray) -> np.ndarray:
        """``F(ξ_k, u_k)`` of each node (``(N, n)`` states, ``(N, 4)`` commands, ``(N, 4)``
        tracked reference values held over each step): RK4 of the rigid body with the rotors'
        exact first-order response, the integrators by the trapezoidal rule."""
        M = self.quad.M
        x12 = np.ascontiguousarray(xs[:, :12])
        if self.lag:
            w0 = xs[:, 12:16]
            wh = us + (w0 - us) * self._decay_half
            w1 = us + (w0 - us) * self._decay
            U0, Uh, U1 = w0 @ M.T, wh @ M.T, w1 @ M.T
        else:
            U0 = Uh = U1 = us @ M.T
        out = np.empty_like(xs)
        out[:, :12] = self.quad.step_nodes(x12, U0, Uh, U1, self.Ts)
        if self.lag:
            out[:, 12:16] = w1
        err0 = xs[:, TRACKED_INDEX] - r_tracked
        err1 = out[:, TRACKED_INDEX] - r_tracked
        out[:, self._I] = xs[:, self._I] + 0.5 * self.Ts * (err0 + err1)
        return out

    def linearize(self, xs: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """ZOH ``(A_k, B_k)`` of the continuous Jacobians at each node
        (:func:`~quadmpc.model.linearize.zoh_stack`)."""
        n, M = self.n, self.quad.M
        block = self._block
        w = xs[:, 12:16] if self.lag else us
        A12, B_U = jacobians(self.quad.params, xs[:, :12], w @ M.T)
        block[:, :12, :12] = A12
        rotors = slice(12, 16) if self.lag else slice(n, n + 4)
        block[:, :12, rotors] = B_U @ M
        return zoh_stack(block[:, :, :n], block[:, :, n:], self.Ts)

    def condense(
        self, xi0: np.ndarray, A: np.ndarray, B: np.ndarray, e: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(Γ, h)`` with ``[ξ_1 … ξ_N] = Γ U + h`` for ``ξ_{k+1} = A_k ξ_k + B_k u_k + e_k``
        from ``ξ_0 = xi0``: row block ``k + 1`` is ``A_k`` times row block ``k`` plus
        ``B_k`` in column block ``k``."""
        N, n = self.N, self.n
        Gamma = np.zeros((N, n, 4 * N))
        h = np.empty((N, n))
        Gamma[0, :, 0:4] = B[0]
        h[0] = A[0] @ xi0 + e[0]
        for k in range(1, N):
            Gamma[k, :, : 4 * k] = A[k] @ Gamma[k - 1, :, : 4 * k]
            Gamma[k, :, 4 * k : 4 * k + 4] = B[k]
            h[k] = A[k] @ h[k - 1] + e[k]
        return Gamma.reshape(N * n, 4 * N), h.reshape(N * n)

    def heading_weight(self, psi: float) -> np.ndarray:
        """``Tᵀ P T``: the terminal weight (of the model in the heading frame) in the world
        frame, ``T`` rotating the x/y position, velocity and integrators by ``Rz(ψ)ᵀ``."""
        c, s = math.cos(psi), math.sin(psi)
        T = np.eye(self.n)
        i = self._I.start
        for a in (0, 3, i):
            T[a : a + 2, a : a + 2] = [[c, s], [-s, c]]
        return T.T @ self.P @ T

    # -- the law -----------------------------------------------------------------------------
    def references(
        self, reference: ReferenceLike, t: float, psi: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``ξ_ref,0 … ξ_ref,N`` and ``u_ref,0 … u_ref,N−1``: the reference states of
        :meth:`~quadmpc.control.baselines.lqr.IntegralLQR.reference_state` at every node
        (heading unwrapped about ``psi``) and the rotor commands of their thrust."""
        s = self.window(reference, t)
        N, n = self.N, self.n
        force = self._mg + self.quad.params.mass * s.acc
        xi = np.zeros((N + 1, n))
        xi[:, 0:3], xi[:, 3:6] = s.pos, s.vel
        xi[:, 6:9] = desired_angles(force, s.yaw)
        xi[:, 11] = s.yaw_rate
        xi[:, 8] = psi + np.unwrap(wrap_angle(xi[:, 8] - psi))
        u = np.sqrt(np.einsum("ij,ij->i", force, force))[:, None] * self.quad.M_inv[:, 0]
        if self.lag:
            xi[:, 12:16] = u
        return xi, u[:N]

    def _compute(
        self, t: float, x: np.ndarray, reference: ReferenceLike
    ) -> tuple[np.ndarray, np.ndarray, TickOutcome]:
        N, n = self.N, self.n
        psi = float(x[8])
        xi_ref, u_ref = self.references(reference, t, psi)
        parts = [x, self.rotors.w] if self.lag else [x]
        xi0 = np.concatenate([*parts, self.integral])
        if not (np.isfinite(xi0).all() and np.isfinite(xi_ref).all()):
            return self._fall_back(xi_ref, SolveStatus.NON_FINITE, 0)
        if self._xs is None or self._us is None:
            self._xs, self._us = np.tile(xi0, (N, 1)), u_ref.copy()
        xs, us = self._xs, self._us
        xs[:, 8] += 2 * math.pi * round((psi - xs[0, 8]) / (2 * math.pi))
        self.xi0, self.nodes = xi0, (xs, us)
        r_tracked = xi_ref[:N, TRACKED_INDEX]
        A, B = self.linearize(xs, us)
        e = self.simulate(xs, us, r_tracked) - np.einsum("kij,kj->ki", A, xs)
        e -= np.einsum("kij,kj->ki", B, us)
        self.A, self.B, self.e, self.xi_ref, self.u_ref = A, B, e, xi_ref, u_ref
        Gamma, h = self.condense(xi0, A, B, e)
        self.terminal = self.heading_weight(psi)
        WG = np.empty_like(Gamma)
        WG[:-n] = self._q * Gamma[:-n]
        WG[-n:] = self.terminal @ Gamma[-n:]
        H = 2.0 * (Gamma.T @ WG + self._Rbar)
        f = 2.0 * (WG.T @ (h - xi_ref[1:].reshape(-1)) - self._Rbar @ u_ref.reshape(-1))
        rows = Gamma[self._rows]
        offset = np.concatenate([np.zeros(4 * N), h[self._rows]])
        lower, upper = self._lo - offset, self._hi - offset
        self.qp = (H, f, rows, lower, upper)
        result = self.backend.solve_varying(0.5 * (H + H.T), rows, f, lower, upper)
        z = result.z
        if result.status is not SolveStatus.OPTIMAL or not np.isfinite(z).all():
            status = result.status
            if status is SolveStatus.OPTIMAL:
                status = SolveStatus.SOLVER_ERROR
            return self._fall_back(xi_ref, status, result.iterations)
        plan = z.reshape(N, 4)
        pred = (Gamma @ z + h).reshape(N, n)
        self.plan, self.predicted = plan, pred
        tilt = np.abs(pred[:, 6:8]).max()
        self._xs, self._us = pred.copy(), np.vstack([plan[1:], plan[-1:]])
        w = self._finish(plan[0].copy())
        self._integrate(x, xi_ref[0])
        slack = max(0.0, tilt - self.max_tilt)
        return w, xi_ref[0, 6:9], TickOutcome(result.status, None, result.iterations, slack)

    def _fall_back(
        self, xi_ref: np.ndarray, status: SolveStatus, iterations: int
    ) -> tuple[np.ndarray, np.ndarray, TickOutcome]:
        """The previous plan's next command when the QP gives no plan (its trajectory is
        shifted once more), the hover command before the first plan."""
        if self._xs is None or self._us is None:
            w = self._finish(self._w0.copy())
        else:
            w = self._finish(self._us[0].copy())
            self._xs = np.vstack([self._xs[1:], self._xs[-1:]])
            self._us = np.vstack([self._us[1:], self._us[-1:]])
        outcome = TickOutcome(status, f"QP {status.value}: previous plan", iterations, math.nan)
        return w, xi_ref[0, 6:9], outcome
