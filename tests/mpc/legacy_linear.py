"""Frozen copy of ``quadmpc.mpc.linear`` as of commit 591e3db (before the issue-12 fast path).

Test oracle only: ``tests/mpc/test_fast_path.py`` checks that today's :class:`LinearMPC`
(``solve`` and ``step``) reproduces this implementation's outputs to 1e-12. Do not edit
except to keep it importable; it is not part of the package.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from quadmpc._validate import as_array
from quadmpc.errors import NonFiniteError, ParameterError, ShapeError
from quadmpc.mpc.backends import QPData, SolveStatus, make_backend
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


def _stack_blocks(mat: np.ndarray, rows: int, block: int, N: int) -> np.ndarray:
    """Sum the ``N`` column blocks of width ``block``: the map of a constant sequence."""
    return mat.reshape(rows, N, block).sum(axis=1)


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
        Keyword settings for the backend (e.g. ``{"iter_limit": 100}``).
    on_nonfinite
        ``"raise"`` (default): non-finite ``x``, ``r`` or ``d`` raise
        :class:`~quadmpc.errors.NonFiniteError`; ``"fallback"``: use the fallback input.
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
        self._hold_index = np.minimum(np.arange(N), Nu - 1)
        self._Phi, self._GS, self._Psi = Phi, GS, Psi

        self._build_cost(Phi, GS, Psi, Cbar, S)
        self._build_constraints(Phi, GS, Psi, Cbar, soft, soft_weight)
        self._solver_name = solver
        self._solver_options = solver_options
        self._backend = make_backend(solver, self._qp, solver_options)
        self.fallback_count = 0
        self._u_last: np.ndarray | None = None
        self._plan: np.ndarray | None = None
        self._plan_age = 0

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
    ) -> None:
        """Residual ``e = M z − h`` of the cost, ``h = H_x x + H_r r + H_d d + h_0`` (3.8–3.10)."""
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
        # affine maps of (x, r, d) onto [f; Wh h]: the linear term and sqrt of the constant
        self._cost_maps = tuple(np.vstack([G @ Hm, Wh @ Hm]) for Hm in (H_x, H_r, H_d, h0[:, None]))

    def _build_constraints(
        self,
        Phi: np.ndarray,
        GS: np.ndarray,
        Psi: np.ndarray,
        Cbar: np.ndarray,
        soft: bool,
        soft_weight: tuple[float, float] | None,
    ) -> None:
        """Constraint matrix (3.13)–(3.15): simple input bounds, rate rows, bound rows."""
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
            sigma = max(1.0, np.linalg.eigvalsh(self.Q).max(), np.linalg.eigvalsh(self.R).max())
            if self.P is not None:
                sigma = max(sigma, np.linalg.eigvalsh(self.P).max())
            soft_weight = (1e4 * N * sigma, 1e2 * N * sigma)
        w_lin, w_quad = (float(v) for v in soft_weight)
        if not (np.isfinite(w_lin) and np.isfinite(w_quad) and w_lin >= 0 and w_quad > 0):
            raise ParameterError(
                f"soft_weight: expected (linear >= 0, quadratic > 0), got {soft_weight!r}"
            )
        self.soft_weight = (w_lin, w_quad)
        self._soft = bool(soft_mask.any())
        self._qp = QPData(self._H, rows, soft_mask, w_lin, w_quad)
        self._rows_all = np.vstack([np.eye(nz), rows])
        self._bound_slice = slice(nz + n_rate, nz + nr)
        self._has_rate = bool(rate_comp.size)
        self._no_slack = np.zeros((N, self._n_bounds))
        self._no_slack.flags.writeable = False
        # bounds without the state-dependent offsets
        self._lower0 = np.concatenate([np.tile(self.u_min, Nu), rate_lo, b_lo])
        self._upper0 = np.concatenate([np.tile(self.u_max, Nu), rate_hi, b_hi])
        # offset of every row: zeros on the input and rate rows
        pad = np.zeros((nz + n_rate, n))
        O_x = np.vstack([pad, big_x])
        O_d = np.vstack([np.zeros((nz + n_rate, N * n)), big_d])
        self._build_affine_maps(O_x, O_d)

    def _build_affine_maps(self, O_x: np.ndarray, O_d: np.ndarray) -> None:
        """Stack every per-solve affine map of ``(x, r, d)`` into one matrix per argument.

        ``g = G_x x + G_r r + G_d d + g_0 = [s; o; f; c_h]`` with ``o`` the offset of every
        constraint row (3.15), ``s`` the rows at the unconstrained optimum (3.11) plus ``o``
        (so the optimum is feasible iff ``lower0 <= s <= upper0``), ``f`` the linear term
        (3.9) and ``c_h`` with ``c_h·c_h`` the cost constant.
        """
        n, p, N = self.n, self.p, self.N
        F_x, F_r, F_d, F_0 = self._cost_maps
        nz = self._H.shape[0]
        RK = self._rows_all @ self._K
        ncost = F_x.shape[0]

        def stack(O: np.ndarray, F: np.ndarray) -> np.ndarray:
            return np.vstack([RK @ F[:nz] + O, O, F])

        zero_r = np.zeros((O_x.shape[0], N * p))
        G_x = stack(O_x, F_x)
        G_r = stack(zero_r, F_r)
        G_d = stack(O_d, F_d)
        self._g0 = stack(np.zeros((O_x.shape[0], 1)), F_0)[:, 0]
        rows = G_x.shape[0]
        self._G_x = G_x
        self._G_r = {1: _stack_blocks(G_r, rows, p, N), 2: G_r}
        self._G_d = {1: _stack_blocks(G_d, rows, n, N), 2: G_d}
        nc = O_x.shape[0]
        self._slices = (
            slice(0, nc),
            slice(nc, 2 * nc),
            slice(2 * nc, 2 * nc + nz),
            slice(2 * nc + nz, 2 * nc + ncost),
        )
        # predictions x_0 … x_N of a plan: [x; X] = P_x x + P_z z + P_d d
        self._P_x = np.vstack([np.eye(n), self._Phi])
        self._P_z = np.vstack([np.zeros((n, nz)), self._GS])
        P_d = np.vstack([np.zeros((n, N * n)), self._Psi])
        self._P_d = {1: _stack_blocks(P_d, P_d.shape[0], n, N), 2: P_d}

    # ------------------------------------------------------------------ public API
    def reset(self) -> None:
        """Forget the previous input, plan, warm start and fallback count."""
        self._backend = make_backend(self._solver_name, self._qp, self._solver_options)
        self.fallback_count = 0
        self._u_last = None
        self._plan = None
        self._plan_age = 0

    def steady_state(self, r: object, d: object | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Steady-state target ``(x_s, u_s)`` holding the reference ``r`` under ``d``.

        Solves ``x_s = A x_s + B u_s + d`` with ``C x_s = r`` (least squares in ``Q`` when not
        exactly reachable, minimum norm when not unique); DESIGN.md erratum 7.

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

    def solve(
        self,
        x: object,
        r: object,
        d: object | None = None,
        u_prev: object | None = None,
    ) -> MPCSolution:
        """Solve the MPC problem at state ``x`` and return the plan (thesis 3.16).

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
        if u_prev is None:
            u_prev = self._u_last
        else:
            u_prev = self._vector(u_prev, "u_prev", (self.m,))
            if not np.isfinite(u_prev).all():
                raise NonFiniteError("u_prev: contains NaN or infinity")
        lo_first, up_first = self._first_bounds(u_prev)
        if not (
            np.isfinite(x).all() and np.isfinite(r).all() and (d is None or np.isfinite(d).all())
        ):
            bad = [
                name
                for name, value in (("x", x), ("r", r), ("d", d))
                if value is not None and not np.isfinite(value).all()
            ]
            reason = f"non-finite {', '.join(bad)}"
            if self.on_nonfinite == "raise":
                raise NonFiniteError(f"{reason} (pass on_nonfinite='fallback' to get a safe input)")
            return self._fallback(SolveStatus.NON_FINITE, reason, x, r, d, lo_first, up_first, t0)

        g = self._G_x @ x + self._G_r[r.ndim] @ r.ravel() + self._g0
        if d is not None:
            g += self._G_d[d.ndim] @ d.ravel()
        sl_s, sl_o, sl_f, sl_c = self._slices
        f, c_h = g[sl_f], g[sl_c]
        nz, m = self.Nu * self.m, self.m
        lower0, upper0 = self._lower0, self._upper0
        if self._has_rate and u_prev is not None:
            lower0, upper0 = lower0.copy(), upper0.copy()
            lower0[:m], upper0[:m] = lo_first, up_first
        s_unc = g[sl_s]
        if (s_unc >= lower0).all() and (s_unc <= upper0).all():
            # the unconstrained optimum (3.11) is feasible, hence the QP optimum
            z = s_unc[:nz]
            cost = float(c_h @ c_h + 0.5 * (f @ z))
            status, iterations, slack = SolveStatus.OPTIMAL, 0, self._no_slack
        else:
            off = g[sl_o]
            lower, upper = lower0 - off, upper0 - off
            res = self._backend.solve(f, lower, upper)
            z, status, iterations = res.z, res.status, res.iterations
            if status is SolveStatus.OPTIMAL and not np.isfinite(z).all():
                status = SolveStatus.SOLVER_ERROR
            if status is not SolveStatus.OPTIMAL:
                return self._fallback(status, f"QP {status.value}", x, r, d, lo_first, up_first, t0)
            z = np.minimum(np.maximum(z, lower[:nz]), upper[:nz])
            rows = self._rows_all[self._bound_slice] @ z
            lo_b, up_b = lower[self._bound_slice], upper[self._bound_slice]
            slack = np.maximum(np.maximum(rows - up_b, lo_b - rows), 0.0)
            w_lin, w_quad = self.soft_weight
            cost = float(
                z @ (0.5 * (self._H @ z) + f)
                + c_h @ c_h
                + (w_lin * slack.sum() + w_quad * slack @ slack if self._soft else 0.0)
            )
        plan = z.reshape(self.Nu, m)[self._hold_index]
        self._accept(plan, fallback=False)
        return self._record(plan, x, d, cost, status, None, slack, iterations, t0)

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

    def _first_bounds(self, u_prev: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of ``u_0``: input bounds intersected with the rate bounds about ``u_prev``.

        Where the two do not intersect (a ``u_prev`` beyond the input bounds by more than a
        rate step) the input bounds win: ``u_0`` is pinned to the input bound nearest
        ``u_prev``, the admissible input closest to what the rate bound asks.
        """
        if u_prev is None:
            return self.u_min, self.u_max
        lo = np.maximum(self.u_min, u_prev + self.du_min)
        hi = np.minimum(self.u_max, u_prev + self.du_max)
        empty = lo > hi
        if empty.any():
            edge = np.clip(u_prev, self.u_min, self.u_max)
            lo, hi = np.where(empty, edge, lo), np.where(empty, edge, hi)
        return lo, hi

    def _accept(self, plan: np.ndarray, *, fallback: bool) -> None:
        """Remember the applied input and the plan for the next solve and the fallback."""
        np.clip(plan, self.u_min, self.u_max, out=plan)  # never an input beyond its bounds
        self._u_last = plan[0].copy()
        self._plan = plan.copy()
        self._plan_age = self._plan_age + 1 if fallback else 0

    def _fallback(
        self,
        status: SolveStatus,
        reason: str,
        x: np.ndarray,
        r: np.ndarray,
        d: np.ndarray | None,
        lo0: np.ndarray,
        up0: np.ndarray,
        t0: float,
    ) -> MPCSolution:
        """Previous plan shifted one step if still admissible, else a saturated safe input.

        ``lo0``/``up0`` bound the first input (input and rate bounds, see
        :meth:`_first_bounds`).
        """
        self.fallback_count += 1
        plan = None
        if self._plan is not None and self._plan_age < self.N - 1:
            shifted = np.vstack([self._plan[1:], self._plan[-1:]])
            if (shifted[0] >= lo0).all() and (shifted[0] <= up0).all():
                plan = shifted
                reason += "; applied the previous plan shifted one step"
        if plan is None:
            u_s = self._safe_target(r, d)
            u0 = np.clip(u_s, lo0, up0)
            plan = np.tile(np.clip(u0, self.u_min, self.u_max), (self.N, 1))
            reason += "; applied the saturated steady-state input"
        self._accept(plan, fallback=True)
        slack = np.full((self.N, self._n_bounds), np.nan)
        return self._record(plan, x, d, float("nan"), status, reason, slack, 0, t0)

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

    def _record(
        self,
        plan: np.ndarray,
        x: np.ndarray,
        d: np.ndarray | None,
        cost: float,
        status: SolveStatus,
        fallback: str | None,
        slack: np.ndarray,
        iterations: int,
        t0: float,
    ) -> MPCSolution:
        """Predicted trajectories for ``plan`` and the solution record."""
        n, N = self.n, self.N
        X = self._P_x @ x + self._P_z @ plan[: self.Nu].ravel()
        if d is not None:
            X += self._P_d[d.ndim] @ d.ravel()
        x_pred = X.reshape(N + 1, n)
        return MPCSolution(
            u0=plan[0],
            u=plan,
            x_pred=x_pred,
            y_pred=x_pred @ self.C.T,
            cost=cost,
            status=status,
            fallback=fallback,
            slack=slack.reshape(N, self._n_bounds),
            iterations=iterations,
            solve_time=time.perf_counter() - t0,
        )
