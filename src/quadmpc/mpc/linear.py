"""Generic linear MPC on the condensed QP of thesis Section 3.2 (eqs 3.1–3.16).

Problem solved at every tick, for the model x+ = A x + B u + d, y = C x (3.1, 3.25, 4.38):

.. math::

    J = \\sum_{k=1}^{N-1} \\|y_k - r_k\\|_Q^2 + \\ell_N
        + \\sum_{k=0}^{N-1} \\|u_k - u_{s,k}\\|_R^2
        + \\sum_{\\text{soft rows}} (w\\,s + q\\,s^2),

with ``ℓ_N = ||y_N − r_N||²_Q``, or ``||x_N − x_s||²_P`` when a terminal weight ``P`` is given
(with ``P`` the DARE solution for ``(A, B, CᵀQC, R)`` the first input is the LQR input).
The input penalty is on ``u − u_s``, the steady-state input that holds the reference under the
disturbance (docs/conventions.md erratum 7; with ``u_s = 0`` it is the thesis' (3.3)).
Constraints (3.2):
hard input bounds, hard input-rate bounds (the first step against the previously applied input),
soft (exact-penalty) or hard state and output bounds on ``x_1 … x_N``, ``y_1 … y_N``.

Substituting the prediction (3.6) gives the QP (3.8)–(3.10), (3.15)–(3.16) in the inputs
``z = [u_0 … u_{Nu-1}]``. Its Hessian, constraint matrix, every affine map from
``(x, r, d)`` to the linear term and the bounds, and the solver workspace are built once in
:class:`LinearMPC`. The affine maps are fused into one matrix per layout of ``(r, d)``, whose
first rows give every constraint row at the unconstrained optimum (3.11) and the next the
bound offsets and the linear term (3.9); a tick is one compiled call
(:mod:`quadmpc.mpc._kernel`) that applies that optimum when it is feasible and otherwise
solves the QP, calling DAQP's C API itself. :meth:`LinearMPC.step` is that call and
nothing else; :meth:`LinearMPC.solve` checks its arguments, makes the same call and adds the
predictions, the cost and the slack in an :class:`MPCSolution`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.linalg as sla

from quadmpc._validate import as_array
from quadmpc.errors import NonFiniteError, ParameterError, ShapeError
from quadmpc.mpc import _kernel
from quadmpc.mpc.backends import QPBackend, QPData, SolveStatus, make_backend
from quadmpc.mpc.condense import hold_matrix, prediction_matrices, target_map

__all__ = ["LinearMPC", "MPCSolution", "SolveStatus"]


@dataclass(frozen=True)
class MPCSolution:
    """Record of one MPC solve.

    Attributes
    ----------
    u0
        Input to apply now, ``(m,)``; always finite and within the input (and rate) bounds.
    u
        Planned input sequence ``u_0 … u_{N-1}``, ``(N, m)``.
    x_pred
        Predicted states ``x_0 … x_N``, ``(N + 1, n)``.
    y_pred
        Predicted outputs ``y_0 … y_N``, ``(N + 1, p)``.
    cost
        Value of ``J`` at the plan (NaN when a fallback was used).
    status
        Outcome of the optimisation.
    fallback
        ``None`` if the QP solution is applied, else why and which fallback was used.
    slack
        Violation of each state/output bound along the prediction, ``(N, n_bounds)``
        (columns: bounded states, then bounded outputs, in index order).
    iterations
        Solver iterations (0 when the unconstrained optimum was feasible, or on fallback).
    solve_time
        Wall time of :meth:`LinearMPC.solve`, seconds.
    """

    u0: np.ndarray
    u: np.ndarray
    x_pred: np.ndarray
    y_pred: np.ndarray
    cost: float
    status: SolveStatus
    fallback: str | None
    slack: np.ndarray
    iterations: int
    solve_time: float


def _weight(value: object, size: int, name: str, *, definite: bool) -> np.ndarray:
    """Weight matrix from a scalar, a diagonal ``(size,)`` or a full ``(size, size)`` value."""
    arr = as_array(value, name)
    if arr.ndim == 0:
        W = float(arr) * np.eye(size)
    elif arr.ndim == 1:
        W = np.diag(as_array(arr, name, (size,)))
    else:
        W = as_array(arr, name, (size, size))
    if not np.allclose(W, W.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(W).max())):
        raise ParameterError(f"{name}: must be symmetric")
    W = 0.5 * (W + W.T)
    smallest = np.linalg.eigvalsh(W).min() if size else 0.0
    scale = max(1.0, np.abs(W).max()) if size else 1.0
    if definite and smallest <= 1e-12 * scale:
        raise ParameterError(f"{name}: must be positive definite (smallest eigenvalue {smallest})")
    if not definite and smallest < -1e-12 * scale:
        raise ParameterError(
            f"{name}: must be positive semidefinite (smallest eigenvalue {smallest})"
        )
    return W


def _bounds(lower: object, upper: object, size: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Broadcast a bound pair to ``(size,)``; ``None`` means unbounded; check lower <= upper."""
    out = []
    for value, side, default in ((lower, "min", -np.inf), (upper, "max", np.inf)):
        label = f"{name}_{side}"
        if value is None:
            out.append(np.full(size, default))
            continue
        arr = as_array(value, label, finite=False)
        if np.isnan(arr).any():
            raise NonFiniteError(f"{label}: contains NaN")
        if (arr == -default).any():
            raise ParameterError(f"{label}: {-default} is not a bound")
        if arr.ndim == 0:
            arr = np.full(size, float(arr))
        out.append(as_array(arr, label, (size,), finite=False).copy())
    lo, hi = out
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise ParameterError(f"{name}_min[{i}] = {lo[i]} is above {name}_max[{i}] = {hi[i]}")
    return lo, hi


_STEP_SHAPES = (
    "step: array sizes do not match the controller; expected x (n,), r (p,) or (N, p), "
    "d None, (n,) or (N, n), u_prev (m,); solve() checks and names them"
)


def default_soft_weight(N: int, *weights: np.ndarray) -> tuple[float, float]:
    """The exact penalty ``(w, q) = (1e4·N·σ, 1e2·N·σ)`` of a soft bound row, ``σ`` the
    largest eigenvalue of the cost's weight matrices, at least 1 (large enough that the
    slack is zero whenever the hard problem is feasible)."""
    sigma = max(1.0, *(float(np.linalg.eigvalsh(W).max()) for W in weights))
    return 1e4 * N * sigma, 1e2 * N * sigma


def _stack_blocks(mat: np.ndarray, rows: int, block: int, N: int) -> np.ndarray:
    """Sum the ``N`` column blocks of width ``block``: the map of a constant sequence."""
    return mat.reshape(rows, N, block).sum(axis=1)


class _InputMap(NamedTuple):
    """The fused affine map of one layout of ``(r, d)``.

    ``Gt`` is ``Gᵀ`` for the kernel rows ``[s; o; f]`` (see :mod:`quadmpc.mpc._kernel`),
    applied to ``v = [x; vec(r); vec(d); 1]``; ``Gfc`` the rows ``[f; c_h]`` for the cost of
    an :class:`MPCSolution` (``c_h·c_h`` the constant part).
    """

    Gt: np.ndarray
    Gfc: np.ndarray


class LinearMPC:
    """Linear MPC with a condensed QP built once (thesis 3.6–3.16).

    Parameters
    ----------
    A, B, C
        Discrete model ``x+ = A x + B u + d``, ``y = C x``: ``(n, n)``, ``(n, m)``, ``(p, n)``.
    N
        Prediction horizon (steps).
    Q
        Output weight: scalar, diagonal ``(p,)`` or ``(p, p)``; positive semidefinite.
    R
        Input weight (on ``u − u_s``): scalar, ``(m,)`` or ``(m, m)``; positive definite.
    Nu
        Control horizon ``1 <= Nu <= N`` (default ``N``); inputs after it are held.
    P
        Terminal weight ``(n, n)`` on ``x_N − x_s``, replacing the output weight at step N.
    u_min, u_max, du_min, du_max
        Input bounds and input-rate bounds (scalars broadcast to ``(m,)``; ``None`` is
        unbounded). Rates must allow holding: ``du_min <= 0 <= du_max``. Always hard.
    x_min, x_max, y_min, y_max
        State bounds ``(n,)`` and output bounds ``(p,)`` on the predictions (±inf allowed).
    soft
        If true (default) state/output bounds are softened with an exact penalty: a slack
        ``s >= 0`` per bound row costs ``w s + q s²``, ``w`` large enough that the slack
        is zero whenever the hard problem is feasible.
    soft_weight
        ``(w, q)``; default ``(1e4·N·σ, 1e2·N·σ)`` with ``σ`` the largest eigenvalue of
        ``Q``, ``R`` (and ``P``), at least 1.
    u_ref
        Fixed input target ``(m,)`` instead of the steady-state input ``u_s`` (``0`` gives the
        thesis' cost (3.3) verbatim).
    solver
        ``"daqp"`` (dense active set, default) or ``"osqp"``.
    solver_options
        Keyword settings for the backend (e.g. ``{"iter_limit": 100}``; for DAQP,
        ``{"direct": False}`` calls it through ``daqp.Model`` instead of its C API).
    on_nonfinite
        ``"raise"`` (default): non-finite ``x``, ``r`` or ``d`` passed to :meth:`solve` raise
        :class:`~quadmpc.errors.NonFiniteError`; ``"fallback"``: use the fallback input.
        :meth:`step` always falls back.

    Attributes
    ----------
    plan : numpy.ndarray or None
        The applied plan ``u_0 … u_{N-1}``, ``(N, m)``, of the latest :meth:`step` or
        :meth:`solve`; a read-only view of an internal buffer, valid until the next call.
    status : SolveStatus or None
        Outcome of the latest call.
    fallback : str or None
        ``None`` if the latest plan is the QP optimum, else why and which fallback was used.
    iterations : int
        Solver iterations of the latest call (0 when the unconstrained optimum was feasible,
        or on fallback).
    slack_max : float
        Largest violation of a state/output bound along the latest plan's prediction (0 on the
        unconstrained path, NaN on fallback).
    fallback_count : int
        Fallbacks since construction or :meth:`reset`.
    """

    def __init__(
        self,
        A: object,
        B: object,
        C: object,
        N: int,
        Q: object,
        R: object,
        *,
        Nu: int | None = None,
        P: object | None = None,
        u_min: object | None = None,
        u_max: object | None = None,
        du_min: object | None = None,
        du_max: object | None = None,
        x_min: object | None = None,
        x_max: object | None = None,
        y_min: object | None = None,
        y_max: object | None = None,
        soft: bool = True,
        soft_weight: tuple[float, float] | None = None,
        u_ref: object | None = None,
        solver: str = "daqp",
        solver_options: dict[str, float] | None = None,
        on_nonfinite: str = "raise",
    ) -> None:
        A = as_array(A, "A", (None, None))
        n = A.shape[0]
        A = as_array(A, "A", (n, n))
        B = as_array(B, "B", (n, None))
        m = B.shape[1]
        C = as_array(C, "C", (None, n))
        p = C.shape[0]
        if m == 0 or n == 0 or p == 0:
            raise ShapeError(f"model: need n, m, p >= 1, got n={n}, m={m}, p={p}")
        N = self._horizon(N, "N", 1, None)
        Nu = N if Nu is None else self._horizon(Nu, "Nu", 1, N)
        if on_nonfinite not in ("raise", "fallback"):
            raise ParameterError(
                f"on_nonfinite: expected 'raise' or 'fallback', got {on_nonfinite!r}"
            )
        Qw = _weight(Q, p, "Q", definite=False)
        Rw = _weight(R, m, "R", definite=True)
        Pw = None if P is None else _weight(P, n, "P", definite=False)
        self.A, self.B, self.C = A.copy(), B.copy(), C.copy()
        self.n, self.m, self.p, self.N, self.Nu = n, m, p, N, Nu
        self.Q, self.R, self.P = Qw, Rw, Pw
        self.on_nonfinite = on_nonfinite
        self.soft = bool(soft)

        self.u_min, self.u_max = _bounds(u_min, u_max, m, "u")
        self.du_min, self.du_max = _bounds(du_min, du_max, m, "du")
        if (self.du_min > 0).any() or (self.du_max < 0).any():
            raise ParameterError("du_min/du_max: must satisfy du_min <= 0 <= du_max")
        self.x_min, self.x_max = _bounds(x_min, x_max, n, "x")
        self.y_min, self.y_max = _bounds(y_min, y_max, p, "y")
        self.u_ref = None
        if u_ref is not None:
            u_ref = as_array(u_ref, "u_ref")
            self.u_ref = as_array(
                np.broadcast_to(u_ref, (m,)) if u_ref.ndim == 0 else u_ref, "u_ref", (m,)
            )

        T_r, T_d = target_map(A, B, C, Qw)
        self._T_r, self._T_d = T_r, T_d

        Phi, Gamma, Psi = prediction_matrices(A, B, N)
        S = hold_matrix(N, Nu, m)
        GS = Gamma @ S
        Cbar = np.kron(np.eye(N), C)
        self._hold = np.minimum(np.arange(N), Nu - 1).astype(np.int64)
        # predictions x_0 … x_N of a plan (for MPCSolution): [x; X] = P_x x + P_z z + P_d d
        self._P_x = np.vstack([np.eye(n), Phi])
        self._P_z = np.vstack([np.zeros((n, Nu * m)), GS])
        P_d = np.vstack([np.zeros((n, N * n)), Psi])
        self._P_d = {1: _stack_blocks(P_d, P_d.shape[0], n, N), 2: P_d}

        cost_maps = self._build_cost(Phi, GS, Psi, Cbar, S)
        O_x, O_d = self._build_constraints(Phi, GS, Psi, Cbar, soft, soft_weight)
        self._build_kernel_maps(cost_maps, O_x, O_d)
        self._solver_name = solver
        self._solver_options = solver_options
        self.reset()

    # ------------------------------------------------------------------ construction
    @staticmethod
    def _horizon(value: object, name: str, low: int, high: int | None) -> int:
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise ParameterError(f"{name}: expected an integer, got {value!r}")
        if value < low or (high is not None and value > high):
            rng = f"{low} <= {name}" + ("" if high is None else f" <= {high}")
            raise ParameterError(f"{name}: expected {rng}, got {value}")
        return int(value)

    def _build_cost(
        self, Phi: np.ndarray, GS: np.ndarray, Psi: np.ndarray, Cbar: np.ndarray, S: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        """Residual ``e = M z − h`` of the cost, ``h = H_x x + H_r r + H_d d + h_0`` (3.8–3.10).

        Sets the Hessian ``H`` and ``K = −H⁻¹`` (3.11); returns the affine maps of
        ``(x, r, d, 1)`` onto ``[f; W^{1/2} h]``: the linear term (3.9) and the square root of
        the constant part of the cost.
        """
        n, m, p, N = self.n, self.m, self.p, self.N
        ny = N if self.P is None else N - 1  # output stages with weight Q
        T_xr, T_ur = self._T_r[:n], self._T_r[n:]
        T_xd, T_ud = self._T_d[:n], self._T_d[n:]
        eye_N = np.eye(N)
        # output stages: e = C x_k − r_k
        Mo = (Cbar @ GS)[: ny * p]
        hx = [-(Cbar @ Phi)[: ny * p]]
        hr = [np.eye(N * p)[: ny * p]]
        hd = [-(Cbar @ Psi)[: ny * p]]
        blocks = [np.kron(np.eye(ny), self.Q)]
        if self.P is not None:  # terminal: e = x_N − x_s(r_{N-1}, d_{N-1})
            last = slice((N - 1) * n, N * n)
            Mo = np.vstack([Mo, GS[last]])
            hx.append(-Phi[last])
            sel_r = np.zeros((p, N * p))
            sel_r[:, (N - 1) * p :] = np.eye(p)
            sel_d = np.zeros((n, N * n))
            sel_d[:, (N - 1) * n :] = np.eye(n)
            hr.append(T_xr @ sel_r)
            hd.append(T_xd @ sel_d - Psi[last])
            blocks.append(self.P)
        # input stages: e = u_k − u_s,k with u_s,k = T_u (r_k, d_k), or u_ref
        M = np.vstack([Mo, S])
        if self.u_ref is None:
            hr.append(np.kron(eye_N, T_ur))
            hd.append(np.kron(eye_N, T_ud))
            h0 = np.zeros(M.shape[0])
        else:
            hr.append(np.zeros((N * m, N * p)))
            hd.append(np.zeros((N * m, N * n)))
            h0 = np.concatenate([np.zeros(Mo.shape[0]), np.tile(self.u_ref, N)])
        hx.append(np.zeros((N * m, n)))
        blocks.append(np.kron(eye_N, self.R))
        W = sla.block_diag(*blocks)
        H_x, H_r, H_d = np.vstack(hx), np.vstack(hr), np.vstack(hd)
        H = 2.0 * M.T @ W @ M
        H = 0.5 * (H + H.T)
        try:
            chol = sla.cho_factor(H)
        except np.linalg.LinAlgError:
            raise ParameterError("condensed Hessian (3.10) is not positive definite") from None
        evals, evecs = np.linalg.eigh(W)
        Wh = np.sqrt(np.clip(evals, 0.0, None))[:, None] * evecs.T  # W = Whᵀ Wh
        self._H = H
        self._K = -sla.cho_solve(chol, np.eye(H.shape[0]))  # z_unc = K f  (3.11)
        G = -2.0 * M.T @ W  # f = G h  (3.9)
        return tuple(np.vstack([G @ Hm, Wh @ Hm]) for Hm in (H_x, H_r, H_d, h0[:, None]))

    def _build_constraints(
        self,
        Phi: np.ndarray,
        GS: np.ndarray,
        Psi: np.ndarray,
        Cbar: np.ndarray,
        soft: bool,
        soft_weight: tuple[float, float] | None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Constraint matrix (3.13)–(3.15): simple input bounds, rate rows, bound rows.

        Returns the offsets ``O_x``, ``O_d`` of every row in ``x`` and ``d`` (zero on the input
        and rate rows): row ``i`` reads ``lower_i − o_i <= (A z)_i <= upper_i − o_i``.
        """
        n, m, p, N, Nu = self.n, self.m, self.p, self.N, self.Nu
        nz = Nu * m
        # input-rate rows u_k − u_{k−1}, k = 1 … Nu−1, for components with a finite rate bound
        rate_comp = np.flatnonzero(np.isfinite(self.du_min) | np.isfinite(self.du_max))
        rate_rows, rate_lo, rate_hi = [], [], []
        for k in range(1, Nu):
            for j in rate_comp:
                row = np.zeros(nz)
                row[k * m + j], row[(k - 1) * m + j] = 1.0, -1.0
                rate_rows.append(row)
                rate_lo.append(self.du_min[j])
                rate_hi.append(self.du_max[j])
        # state then output bounds on steps 1 … N, step-major
        x_comp = np.flatnonzero(np.isfinite(self.x_min) | np.isfinite(self.x_max))
        y_comp = np.flatnonzero(np.isfinite(self.y_min) | np.isfinite(self.y_max))
        self._n_bounds = x_comp.size + y_comp.size
        sel = np.concatenate(
            [np.concatenate([k * n + x_comp, N * n + k * p + y_comp]).astype(int) for k in range(N)]
        )
        big_z = np.vstack([GS, Cbar @ GS])[sel]
        big_x = np.vstack([Phi, Cbar @ Phi])[sel]
        big_d = np.vstack([Psi, Cbar @ Psi])[sel]
        b_lo = np.tile(np.concatenate([self.x_min[x_comp], self.y_min[y_comp]]), N)
        b_hi = np.tile(np.concatenate([self.x_max[x_comp], self.y_max[y_comp]]), N)

        n_rate = len(rate_rows)
        rows = np.vstack([np.array(rate_rows).reshape(n_rate, nz), big_z])
        nr = rows.shape[0]
        soft_mask = np.zeros(nr, dtype=bool)
        soft_mask[n_rate:] = soft
        if soft_weight is None:
            weights = (self.Q, self.R) if self.P is None else (self.Q, self.R, self.P)
            soft_weight = default_soft_weight(N, *weights)
        w_lin, w_quad = (float(v) for v in soft_weight)
        if not (np.isfinite(w_lin) and np.isfinite(w_quad) and w_lin >= 0 and w_quad > 0):
            raise ParameterError(
                f"soft_weight: expected (linear >= 0, quadratic > 0), got {soft_weight!r}"
            )
        self.soft_weight = (w_lin, w_quad)
        self._soft = bool(soft_mask.any())
        self._qp = QPData(self._H, rows, soft_mask, w_lin, w_quad)
        self._rows_all = np.vstack([np.eye(nz), rows])
        self._A_bt = np.ascontiguousarray(self._rows_all[nz + n_rate :].T)  # bound rows, ᵀ
        self._no_slack = np.zeros((N, self._n_bounds))
        self._no_slack.flags.writeable = False
        # bounds of every row without the state-dependent offsets (3.15)
        lower0 = np.concatenate([np.tile(self.u_min, Nu), rate_lo, b_lo])
        upper0 = np.concatenate([np.tile(self.u_max, Nu), rate_hi, b_hi])
        self._lohi0 = np.vstack([lower0, upper0])
        pad = np.zeros((nz + n_rate, n))
        O_x = np.vstack([pad, big_x])
        O_d = np.vstack([np.zeros((nz + n_rate, N * n)), big_d])
        return O_x, O_d

    def _build_kernel_maps(
        self, cost_maps: tuple[np.ndarray, ...], O_x: np.ndarray, O_d: np.ndarray
    ) -> None:
        """Fuse every per-solve affine map of ``(x, r, d, 1)`` into one matrix (3.9, 3.11, 3.15).

        Rows ``[s; o; f]`` (see :mod:`quadmpc.mpc._kernel`): ``s = R K f + o`` every
        constraint row at the unconstrained optimum ``z = K f`` (3.11) plus its offset, so the
        optimum is feasible iff ``lower0 <= s <= upper0``; ``o`` the offsets of the
        state/output bound rows; ``f`` the linear term (3.9). Columns: ``x``, the reference
        sequence ``r_1 … r_N``, the disturbance sequence ``d_0 … d_{N-1}``, the constant.
        Also the rows ``c_h`` (``c_h·c_h`` the cost constant) for :class:`MPCSolution`.
        The matrix of each layout of ``(r, d)`` is derived from these on first use.
        """
        n, p, N = self.n, self.p, self.N
        nz = self._H.shape[0]
        nb = self._A_bt.shape[1]
        RK = self._rows_all @ self._K
        offsets = (O_x, np.zeros((O_x.shape[0], N * p)), O_d, np.zeros((O_x.shape[0], 1)))
        self._kernel_rows = np.hstack(
            [
                np.vstack([RK @ F[:nz] + O, O[O.shape[0] - nb :], F[:nz]])
                for F, O in zip(cost_maps, offsets, strict=True)
            ]
        )
        self._cost_rows = np.hstack([F[nz:] for F in cost_maps])
        self._col_splits = np.cumsum([n, N * p, N * n])
        # maps by [r.ndim][d.ndim, 0 for None]; built on first use
        self._maps: list[list[_InputMap | None]] = [[None] * 3 for _ in range(3)]
        ws = _kernel.Workspace(
            m=self.m,
            N=N,
            nz=nz,
            nc=self._lohi0.shape[1],
            nb=nb,
            rows=self._kernel_rows.shape[0],
            nv=n + N * p + N * n + 1,
        )
        ws.lohi[:], ws.rate[:] = self._lohi0, np.vstack([self.du_min, self.du_max])
        ws.abt[:], ws.hold[:] = self._A_bt, self._hold
        self._ws = ws
        self._first, self._slack_rows = ws.first, ws.slack
        self._no_prev = np.zeros(self.m)  # stands for an absent u_prev (not read)
        # read-only views handed out (plan, u0); the kernel and the fallback write ws.plans
        self._plan_views = tuple(ws.plans[k].view() for k in (0, 1))
        self._u0_views = tuple(plan[0] for plan in self._plan_views)
        for view in self._plan_views + self._u0_views:
            view.flags.writeable = False

    def _input_map(self, r_ndim: int, d_ndim: int) -> _InputMap:
        """The fused map for ``r`` constant (ndim 1) or a sequence (2), ``d`` absent (0),
        constant (1) or a sequence (2): sequence columns summed for a constant, dropped for
        an absent ``d``."""
        if r_ndim not in (1, 2) or d_ndim not in (0, 1, 2):
            raise ShapeError(_STEP_SHAPES)
        n, p, N = self.n, self.p, self.N
        G = np.vstack([self._kernel_rows, self._cost_rows])
        rows = G.shape[0]
        cx, cr, cd, c1 = np.split(G, self._col_splits, axis=1)
        parts = [cx, cr if r_ndim == 2 else _stack_blocks(cr, rows, p, N)]
        if d_ndim:
            parts.append(cd if d_ndim == 2 else _stack_blocks(cd, rows, n, N))
        G = np.hstack([*parts, c1])
        nk = self._kernel_rows.shape[0]
        nz = self._H.shape[0]
        imap = _InputMap(np.ascontiguousarray(G[:nk].T), G[nk - nz :])
        self._maps[r_ndim][d_ndim] = imap
        return imap

    def _map_of(self, r: np.ndarray, d: np.ndarray | None) -> _InputMap:
        """The fused map for the layout of ``(r, d)``."""
        d_ndim = 0 if d is None else d.ndim
        try:
            imap = self._maps[r.ndim][d_ndim]
        except IndexError:
            imap = None
        return imap if imap is not None else self._input_map(r.ndim, d_ndim)

    # ------------------------------------------------------------------ public API
    def reset(self) -> None:
        """Forget the previous input, plan, warm start and fallback count."""
        if getattr(self, "_backend_used", True):  # a backend that never solved is as new
            self._backend: QPBackend = make_backend(
                self._solver_name, self._qp, self._solver_options
            )
            direct = self._backend.direct
            if direct is None:  # the kernel prepares the QP; the backend's solve() solves it
                nz, nc = self._H.shape[0], self._lohi0.shape[1]
                self._qpvec = np.zeros(2 * nz + 2 * nc)
                handles = np.zeros(1, dtype=np.int64)
            else:
                self._qpvec, handles = direct.vectors, direct.handles
                self._flag_status = direct.status
            # the kernel's arguments after G and the plan buffer
            self._buffers = (self._ws.floats, self._ws.ints, self._qpvec, handles)
        self._backend_used = False
        self.fallback_count = 0
        self.plan: np.ndarray | None = None
        self.status: SolveStatus | None = None
        self.fallback: str | None = None
        self.iterations = 0
        self.slack_max = float("nan")
        self._u_last: np.ndarray | None = None
        self._cur = 1  # buffer of the applied plan; the next plan is written to the other
        self._plan_age = 0
        self._unconstrained = False

    def set_input_bounds(self, u_min: np.ndarray, u_max: np.ndarray) -> None:
        """Replace the input bounds (3.2) of every step of the following solves.

        For bounds that change from tick to tick (the rotor-feasible bounds of
        :mod:`quadmpc.control.allocation`) without rebuilding the controller: the QP's
        Hessian and rows do not depend on the simple input bounds, so only the bound vectors
        the kernel reads change — the first-step bounds (intersected with the rate bounds
        about ``u_prev``), the bounds of ``u_1 … u_{Nu-1}``, the clipping of the plan and the
        fallback's clipping. They hold until the next call (:meth:`reset` keeps them).

        Parameters
        ----------
        u_min, u_max : numpy.ndarray, shape (m,)
            New bounds, ``u_min <= u_max``, no NaN (±inf: unbounded on that side).
        """
        self.set_input_bounds_unchecked(*_bounds(u_min, u_max, self.m, "u"))

    def set_input_bounds_unchecked(self, u_min: np.ndarray, u_max: np.ndarray) -> None:
        """:meth:`set_input_bounds` without its checks, for the closed loop (issue 12: no
        per-call validation inside the loop): the caller passes float arrays of shape
        ``(m,)`` with ``u_min <= u_max`` and no NaN, which the MPC keeps (not copied)."""
        self.u_min, self.u_max = u_min, u_max
        nz = self.Nu * self.m
        lohi = self._ws.lohi
        lohi[0, :nz].reshape(self.Nu, self.m)[:] = u_min
        lohi[1, :nz].reshape(self.Nu, self.m)[:] = u_max

    def steady_state(self, r: object, d: object | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Steady-state target ``(x_s, u_s)`` holding the reference ``r`` under ``d``.

        Solves ``x_s = A x_s + B u_s + d`` with ``C x_s = r`` (least squares in ``Q`` when not
        exactly reachable, minimum norm when not unique); docs/conventions.md erratum 7.

        Parameters
        ----------
        r
            Constant reference ``(p,)``.
        d
            Constant additive disturbance ``(n,)``; default zero.
        """
        r = self._vector(r, "r", (self.p,))
        if d is not None:
            d = self._vector(d, "d", (self.n,))
        for name, value in (("r", r), ("d", d)):
            if value is not None and not np.isfinite(value).all():
                raise NonFiniteError(f"{name}: contains NaN or infinity")
        z = self._target(r, d)
        return z[: self.n], z[self.n :]

    def step(
        self,
        x: np.ndarray,
        r: np.ndarray,
        d: np.ndarray | None = None,
        u_prev: np.ndarray | None = None,
    ) -> np.ndarray:
        """Closed-loop fast path: solve the MPC problem (3.16) and return the input ``u_0``.

        The same computation as :meth:`solve` (same plan, status, fallback chain, rate-bound
        handling and warm start), without argument checks, predictions, cost or record: one
        compiled call (:mod:`quadmpc.mpc._kernel`) that applies the unconstrained optimum
        (3.11) when it is feasible and otherwise solves the QP.

        The caller guarantees the shapes: ``x`` ``(n,)``, ``r`` ``(p,)`` (held over the
        horizon) or ``(N, p)`` (preview of ``y_1 … y_N``), ``d`` ``None``, ``(n,)`` or
        ``(N, n)``, ``u_prev`` ``None`` or ``(m,)``, all numpy float64 arrays (other dtypes
        work but compile a kernel of their own). Arrays whose sizes do not match raise
        :class:`~quadmpc.errors.ShapeError` before anything is written. Non-finite data
        never raise: they give the fallback input (as with ``on_nonfinite="fallback"``),
        and a non-finite ``u_prev`` is treated the same way, ignoring it for the rate bounds.

        Parameters
        ----------
        x, r, d, u_prev
            As in :meth:`solve`.

        Returns
        -------
        numpy.ndarray
            ``u_0`` ``(m,)``, within the input and first-step rate bounds: a read-only view
            of :attr:`plan`, valid until the next call. The outcome is in :attr:`plan`,
            :attr:`status`, :attr:`fallback`, :attr:`iterations` and :attr:`slack_max`.
        """
        used = self._backend_used
        self._backend_used = True  # its warm start may change from here on
        if u_prev is None:
            u_prev = self._u_last
        k = 1 - self._cur
        prev = self._no_prev if u_prev is None else u_prev
        code, count, slack_max = _kernel.solve(
            x, r, d, prev, u_prev is not None, self._map_of(r, d).Gt, k,
            *self._buffers, False,
        )  # fmt: skip
        if code == _kernel.FAST:  # the solver was not called: a reset need not rebuild it
            self._backend_used = used
            return self._accept(k, SolveStatus.OPTIMAL, None, count, slack_max, code)
        return self._outcome(code, count, slack_max, k, x, r, d, u_prev)

    def step_gathered(
        self,
        x: np.ndarray,
        index: np.ndarray,
        extra: np.ndarray,
        extra_index: np.ndarray,
        d: np.ndarray,
        r: np.ndarray,
        start: np.ndarray,
        d_full: np.ndarray,
    ) -> np.ndarray:
        """:meth:`step` at the state ``[x[index]; extra[extra_index]]`` with the disturbance
        ``[d; 0]`` (both written into the caller's ``start`` and ``d_full`` first), and the
        default ``u_prev``, in one compiled call: a model whose last states are inputs, such
        as a loop carrying the rotor lag (:class:`~quadmpc.control.loops.MPCLoop`) started
        from the plant state and what the rotors deliver.

        The caller guarantees what :meth:`step` asks, with ``index`` and ``extra_index``
        int arrays within ``x`` and ``extra``, ``d`` ``(len(index),)`` and ``start``,
        ``d_full`` ``(n,)``.
        """
        used = self._backend_used
        self._backend_used = True  # its warm start may change from here on
        u_prev = self._u_last
        k = 1 - self._cur
        code, count, slack_max = _kernel.solve_gathered(
            x, index, extra, extra_index, d, start, d_full, r,
            self._no_prev if u_prev is None else u_prev, u_prev is not None,
            self._map_of(r, d_full).Gt, k, *self._buffers,
        )  # fmt: skip
        if code == _kernel.FAST:  # as in step
            self._backend_used = used
            return self._accept(k, SolveStatus.OPTIMAL, None, count, slack_max, code)
        return self._outcome(code, count, slack_max, k, start, r, d_full, u_prev)

    def _outcome(
        self,
        code: int,
        count: int,
        slack_max: float,
        k: int,
        x: np.ndarray,
        r: np.ndarray,
        d: np.ndarray | None,
        u_prev: np.ndarray | None,
    ) -> np.ndarray:
        """What :meth:`step` makes of the kernel's ``(code, count, slack_max)`` for plan
        buffer ``k`` when the unconstrained optimum was not feasible: the QP's plan
        accepted, the fallback chain, or the shape error."""
        if code == _kernel.QP_OPTIMAL:
            return self._accept(k, SolveStatus.OPTIMAL, None, count, slack_max, code)
        if code == _kernel.PREPARED:
            return self._solve_prepared(k, r, d)
        if code == _kernel.QP_FAILED:
            status = self._flag_status(count)
            if status is SolveStatus.OPTIMAL:  # an optimal exit flag with a non-finite solution
                status = SolveStatus.SOLVER_ERROR
            return self._fallback(k, status, f"QP {status.value}", r, d)
        if code == _kernel.NON_FINITE:
            reason = self._nonfinite_reason(x, r, d, u_prev)
            return self._fallback(k, SolveStatus.NON_FINITE, reason, r, d)
        raise ShapeError(_STEP_SHAPES)

    def solve(
        self,
        x: object,
        r: object,
        d: object | None = None,
        u_prev: object | None = None,
    ) -> MPCSolution:
        """Solve the MPC problem at state ``x`` and return the plan (thesis 3.16).

        Checks and converts the arguments, then makes the call :meth:`step` makes and
        records its outcome with the predictions, the cost and the slack.

        Parameters
        ----------
        x
            Current state ``(n,)``.
        r
            Reference: constant ``(p,)`` or a preview ``(N, p)`` for ``y_1 … y_N``.
        d
            Known additive disturbance of ``x+ = A x + B u + d``: ``(n,)`` or ``(N, n)``.
        u_prev
            Previously applied input ``(m,)`` for the rate bounds; default the first input of
            the previous solve, or none (no rate bound on the first step) on the first call.

        Returns
        -------
        MPCSolution
        """
        t0 = time.perf_counter()
        x = self._vector(x, "x", (self.n,))
        r = self._vector(r, "r", (self.p,), (self.N, self.p))
        if d is not None:
            d = self._vector(d, "d", (self.n,), (self.N, self.n))
        if u_prev is not None:
            u_prev = self._vector(u_prev, "u_prev", (self.m,))
            if not np.isfinite(u_prev).all():
                raise NonFiniteError("u_prev: contains NaN or infinity")
        if self.on_nonfinite == "raise":
            reason = self._nonfinite_reason(x, r, d, None)
            if reason:
                raise NonFiniteError(f"{reason} (pass on_nonfinite='fallback' to get a safe input)")
        self.step(x, r, d, u_prev)
        return self._record(x, r, d, t0)

    # ------------------------------------------------------------------ internals
    def _vector(
        self,
        value: object,
        name: str,
        shape: tuple[int, ...],
        seq_shape: tuple[int, ...] | None = None,
    ) -> np.ndarray:
        """Float array of ``shape`` (or ``seq_shape``); a scalar is accepted for size 1.

        Finiteness is checked by the caller (it decides between raising and falling back).
        """
        arr = as_array(value, name, finite=False)
        if arr.shape != shape and arr.shape != seq_shape:
            if arr.ndim == 0 and shape == (1,):
                return arr.reshape(1)
            want = " or ".join(
                "(" + ", ".join(map(str, sh)) + ")" for sh in (shape, seq_shape) if sh is not None
            )
            raise ShapeError(f"{name}: expected shape {want}, got {arr.shape}")
        return arr

    @staticmethod
    def _nonfinite_reason(
        x: np.ndarray, r: np.ndarray, d: np.ndarray | None, u_prev: np.ndarray | None
    ) -> str:
        """``"non-finite x, r, …"`` naming the non-finite arguments, or ``""``."""
        bad = [
            name
            for name, value in (("x", x), ("r", r), ("d", d), ("u_prev", u_prev))
            if value is not None and not np.isfinite(value).all()
        ]
        return f"non-finite {', '.join(bad)}" if bad else ""

    def _solve_prepared(self, k: int, r: np.ndarray, d: np.ndarray | None) -> np.ndarray:
        """Solve the QP the kernel prepared with the backend's :meth:`solve`, then finish."""
        nz, nc = self._H.shape[0], self._lohi0.shape[1]
        vectors = self._qpvec
        res = self._backend.solve(
            vectors[:nz], vectors[nz + nc : nz + 2 * nc], vectors[nz : nz + nc]
        )
        status = res.status
        if status is SolveStatus.OPTIMAL and not np.isfinite(res.z).all():
            status = SolveStatus.SOLVER_ERROR
        if status is not SolveStatus.OPTIMAL:
            return self._fallback(k, status, f"QP {status.value}", r, d)
        vectors[nz + 2 * nc :] = res.z
        slack_max = _kernel.finish(self._ws.floats, self._ws.ints, k, vectors)
        return self._accept(k, SolveStatus.OPTIMAL, None, res.iterations, slack_max, 1)

    def _qp_vectors(
        self,
        x: np.ndarray,
        r: np.ndarray,
        d: np.ndarray | None = None,
        u_prev: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(f, lower, upper)`` of the QP :meth:`step` would solve now (3.9, 3.15).

        The same kernel call without its solve (and whether or not the unconstrained optimum
        is feasible), for handing the same QP to another solver; absent bounds are ±1e30.
        Leaves the controller's state unchanged.
        """
        u_prev = self._u_last if u_prev is None else u_prev
        k = 1 - self._cur
        prev = self._no_prev if u_prev is None else u_prev
        code, _, _ = _kernel.solve(
            x, r, d, prev, u_prev is not None, self._map_of(r, d).Gt, k,
            *self._buffers, True,
        )  # fmt: skip
        if code == _kernel.BAD_SHAPE:
            raise ShapeError(_STEP_SHAPES)
        if code == _kernel.NON_FINITE:
            raise NonFiniteError(self._nonfinite_reason(x, r, d, u_prev))
        nz, nc = self._H.shape[0], self._lohi0.shape[1]
        vectors = self._qpvec
        return (
            vectors[:nz].copy(),
            vectors[nz + nc : nz + 2 * nc].copy(),
            vectors[nz : nz + nc].copy(),
        )

    def _accept(
        self,
        k: int,
        status: SolveStatus,
        fallback: str | None,
        iterations: int,
        slack_max: float,
        code: int,
    ) -> np.ndarray:
        """Make plan buffer ``k`` the applied plan; it gives the next call's default ``u_prev``
        and, shifted, its first fallback."""
        self._cur = k
        self.plan = self._plan_views[k]
        self._u_last = self._u0_views[k]
        self._plan_age = self._plan_age + 1 if fallback is not None else 0
        self._unconstrained = code == _kernel.FAST
        self.status, self.fallback = status, fallback
        self.iterations, self.slack_max = iterations, slack_max
        return self._u_last

    def _fallback(
        self,
        k: int,
        status: SolveStatus,
        reason: str,
        r: np.ndarray,
        d: np.ndarray | None,
    ) -> np.ndarray:
        """Previous plan shifted one step if still admissible, else a saturated safe input.

        Written to plan buffer ``k``. The first input must lie within the first-step bounds
        the kernel computed (input and rate bounds about ``u_prev``; ``u_0`` pinned to the
        input bound nearest ``u_prev`` where they do not intersect).
        """
        self.fallback_count += 1
        lo0, up0 = self._first
        plan = self._ws.plans[k]
        shifted = False
        if self.plan is not None and self._plan_age < self.N - 1:
            plan[:-1], plan[-1] = self.plan[1:], self.plan[-1]
            shifted = bool((plan[0] >= lo0).all() and (plan[0] <= up0).all())
        if shifted:
            reason += "; applied the previous plan shifted one step"
        else:
            u0 = np.clip(self._safe_target(r, d), lo0, up0)
            plan[:] = np.clip(u0, self.u_min, self.u_max)
            reason += "; applied the saturated steady-state input"
        np.clip(plan, self.u_min, self.u_max, out=plan)  # never an input beyond its bounds
        return self._accept(k, status, reason, 0, float("nan"), -1)

    def _target(self, r: np.ndarray, d: np.ndarray | None) -> np.ndarray:
        """``[x_s; u_s]`` for a constant ``r`` ``(p,)`` and ``d`` ``(n,)`` or ``None``."""
        z = self._T_r @ r
        return z if d is None else z + self._T_d @ d

    def _safe_target(self, r: np.ndarray, d: np.ndarray | None) -> np.ndarray:
        """Steady-state input for the first preview step, or a finite substitute."""
        if self.u_ref is not None:
            return self.u_ref
        u_s = self._target(
            r if r.ndim == 1 else r[0], None if d is None else d.reshape(-1, self.n)[0]
        )[self.n :]
        if np.isfinite(u_s).all():
            return u_s
        if self._u_last is not None:
            return self._u_last
        mid = np.where(
            np.isfinite(self.u_min) & np.isfinite(self.u_max), 0.5 * (self.u_min + self.u_max), 0.0
        )
        return np.clip(mid, self.u_min, self.u_max)

    def _record(self, x: np.ndarray, r: np.ndarray, d: np.ndarray | None, t0: float) -> MPCSolution:
        """The latest call's outcome with its predictions, cost (3.8) and slack."""
        n, N, nz = self.n, self.N, self._H.shape[0]
        assert self.plan is not None and self.status is not None  # step() set the outcome
        plan = self.plan.copy()
        z = plan[: self.Nu].ravel()
        X = self._P_x @ x + self._P_z @ z
        if d is not None:
            X += self._P_d[d.ndim] @ d.ravel()
        x_pred = X.reshape(N + 1, n)
        if self.fallback is not None:
            cost = float("nan")
            slack = np.full((N, self._n_bounds), np.nan)
        else:
            imap = self._map_of(r, d)
            fc = imap.Gfc @ self._ws.v[: imap.Gt.shape[0]]
            f, c_h = fc[:nz], fc[nz:]
            if self._unconstrained:
                cost = float(c_h @ c_h + 0.5 * (f @ z))
                slack = self._no_slack
            else:
                rows = self._slack_rows
                w_lin, w_quad = self.soft_weight
                cost = float(
                    z @ (0.5 * (self._H @ z) + f)
                    + c_h @ c_h
                    + (w_lin * rows.sum() + w_quad * rows @ rows if self._soft else 0.0)
                )
                slack = rows.reshape(N, self._n_bounds).copy()
        return MPCSolution(
            u0=plan[0],
            u=plan,
            x_pred=x_pred,
            y_pred=x_pred @ self.C.T,
            cost=cost,
            status=self.status,
            fallback=self.fallback,
            slack=slack,
            iterations=self.iterations,
            solve_time=time.perf_counter() - t0,
        )
