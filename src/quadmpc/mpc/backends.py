"""QP solver backends behind one small interface.

The MPC engine (:mod:`quadmpc.mpc.linear`) states its condensed QP (thesis 3.16) once, as

.. math::

    \\min_z \\; \\tfrac12 z^T H z + f^T z
    + \\sum_{i \\in \\text{soft}} \\bigl(w\\, s_i + q\\, s_i^2\\bigr)
    \\quad\\text{s.t.}\\quad
    l_b \\le z \\le u_b,\\qquad l_A - s \\le A z \\le u_A + s,\\; s \\ge 0,

where the slacks ``s`` exist only on the rows flagged soft (``s = 0`` on hard rows). ``H`` and
``A`` are fixed; each solve passes only the vectors ``f``, ``lower`` and ``upper`` (simple
bounds first, then the rows). A backend sets its workspace up once at construction and
warm-starts from its previous solution.

Two backends exist:

* :class:`DaqpBackend` — DAQP, a dense dual active-set method; exact (to round-off) on the
  small dense QPs of the thesis loops and the fastest measured (see ``benchmarks/``).
  Soft rows use DAQP's native soft constraints, whose penalty per row is
  ``w_soft * s + s**2 / (2 * rho_soft)``.
* :class:`OsqpBackend` — OSQP (ADMM, sparse); for larger, sparse problems. The slacks are
  explicit variables.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import ClassVar, Protocol

import numpy as np
import scipy.sparse as sp

from quadmpc.errors import ParameterError

_BIG = 1e30  # DAQP's representation of an absent bound


class SolveStatus(StrEnum):
    """Outcome of one MPC solve, compared by name (never by a solver's integer code)."""

    OPTIMAL = "optimal"
    """The QP optimum was found (possibly with nonzero soft-constraint slack)."""
    INFEASIBLE = "infeasible"
    """The hard constraints cannot all hold."""
    ITERATION_LIMIT = "iteration_limit"
    """The solver stopped at its iteration limit."""
    SOLVER_ERROR = "solver_error"
    """Any other solver failure (cycling, numerical trouble, non-finite solution)."""
    NON_FINITE = "non_finite"
    """The problem data (state, reference or disturbance) were not finite."""


@dataclass(frozen=True)
class QPData:
    """The fixed part of the condensed QP, handed to a backend once.

    Attributes
    ----------
    H
        Hessian, ``(nz, nz)``, symmetric positive definite (thesis 3.10).
    A
        General constraint rows, ``(nr, nz)`` (the ``Gγ`` block of thesis 3.15 and the
        input-rate rows); may have zero rows.
    soft
        Boolean mask ``(nr,)``: rows whose violation is allowed at a price.
    soft_linear, soft_quadratic
        Penalty ``soft_linear * s + soft_quadratic * s**2`` per soft row.
    """

    H: np.ndarray
    A: np.ndarray
    soft: np.ndarray
    soft_linear: float
    soft_quadratic: float


@dataclass(frozen=True)
class QPResult:
    """What a backend returns: primal solution, status, iteration count."""

    z: np.ndarray
    status: SolveStatus
    iterations: int


class QPBackend(Protocol):
    """Interface every backend implements: set up once in ``__init__``, then ``solve``."""

    def solve(self, f: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> QPResult:
        """Solve with new linear term and bounds (simple bounds first, then rows)."""
        ...


class DaqpBackend:
    """DAQP workspace (``daqp.Model``) set up once; each solve updates ``f`` and the bounds.

    DAQP keeps its working set between solves, which warm-starts the next one.
    """

    _STATUS: ClassVar[dict[int, SolveStatus]] = {
        1: SolveStatus.OPTIMAL,
        2: SolveStatus.OPTIMAL,  # optimal with active soft constraints
        -1: SolveStatus.INFEASIBLE,
        -4: SolveStatus.ITERATION_LIMIT,
    }

    def __init__(self, qp: QPData, *, iter_limit: int = 1000, primal_tol: float = 1e-9) -> None:
        import daqp

        nz = qp.H.shape[0]
        nr = qp.A.shape[0]
        sense = np.zeros(nz + nr, dtype=np.int32)
        sense[nz:][qp.soft] = 8
        self._model = daqp.Model()
        self._model.settings = {"iter_limit": int(iter_limit), "primal_tol": float(primal_tol)}
        flag, _ = self._model.setup(
            np.ascontiguousarray(qp.H),
            np.zeros(nz),
            np.ascontiguousarray(qp.A),
            np.full(nz + nr, _BIG),
            np.full(nz + nr, -_BIG),
            sense,
        )
        if flag < 0:
            raise ParameterError(f"DAQP setup failed (exit flag {flag}); is H positive definite?")
        if qp.soft.any():
            n_all = nz + nr
            rho = np.full(n_all, 1.0 / (2.0 * qp.soft_quadratic))
            w = np.full(n_all, qp.soft_linear)
            self._model.soft_weights(rho_l=rho, rho_u=rho, w_l=w, w_u=w)

    def solve(self, f: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> QPResult:
        """Update ``f`` and the bounds in the workspace and solve."""
        self._model.update(f=f, bupper=np.minimum(upper, _BIG), blower=np.maximum(lower, -_BIG))
        z, _, flag, info = self._model.solve()
        status = self._STATUS.get(flag, SolveStatus.SOLVER_ERROR)
        return QPResult(np.asarray(z), status, int(info["iterations"]))


class OsqpBackend:
    """OSQP workspace set up once; each solve calls ``update(q=, l=, u=)`` (warm-started).

    Soft rows get explicit slack variables ``s >= 0``: ``A z - s <= u_A`` and
    ``A z + s >= l_A``. Tolerances default to tight values; OSQP remains a first-order method
    and is only as exact as they are.

    Experimental: on these small condensed QPs with active soft constraints (large penalty
    weights) it can hit its iteration limit where DAQP solves in microseconds, and its
    "solved" plans can differ from the exact optimum by ~1e-4 of the input range. DAQP is
    the default; this backend is for large sparse problems and cross-checks.
    """

    _STATUS: ClassVar[dict[str, SolveStatus]] = {
        "solved": SolveStatus.OPTIMAL,
        "primal infeasible": SolveStatus.INFEASIBLE,
        "primal infeasible inaccurate": SolveStatus.INFEASIBLE,
        "maximum iterations reached": SolveStatus.ITERATION_LIMIT,
    }

    def __init__(
        self,
        qp: QPData,
        *,
        iter_limit: int = 100000,
        eps_abs: float = 1e-8,
        eps_rel: float = 1e-8,
    ) -> None:
        import osqp

        nz = qp.H.shape[0]
        soft_rows = np.flatnonzero(qp.soft)
        hard_rows = np.flatnonzero(~qp.soft)
        ns = soft_rows.size
        self._nz, self._ns = nz, ns
        self._soft_rows, self._hard_rows = soft_rows, hard_rows
        P = sp.block_diag([sp.csc_matrix(qp.H), 2.0 * qp.soft_quadratic * sp.eye(ns)])
        A_soft = sp.csc_matrix(qp.A[soft_rows])
        eye_s = sp.eye(ns)
        A = sp.vstack(
            [
                sp.hstack([sp.eye(nz), sp.csc_matrix((nz, ns))]),
                sp.hstack([sp.csc_matrix(qp.A[hard_rows]), sp.csc_matrix((hard_rows.size, ns))]),
                sp.hstack([A_soft, -eye_s]),
                sp.hstack([A_soft, eye_s]),
                sp.hstack([sp.csc_matrix((ns, nz)), eye_s]),
            ],
            format="csc",
        )
        self._q_slack = np.full(ns, qp.soft_linear)
        self._slack_lower = np.zeros(ns)
        n_con = A.shape[0]
        self._solver = osqp.OSQP()
        self._solver.setup(
            sp.triu(P, format="csc"),
            np.zeros(nz + ns),
            A,
            np.full(n_con, -np.inf),
            np.full(n_con, np.inf),
            verbose=False,
            eps_abs=eps_abs,
            eps_rel=eps_rel,
            max_iter=int(iter_limit),
            polishing=True,
            warm_starting=True,
        )

    def solve(self, f: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> QPResult:
        """Update the linear term and bounds, then solve."""
        nz = self._nz
        low_r, up_r = lower[nz:], upper[nz:]
        inf_s = np.full(self._ns, np.inf)
        lo = np.concatenate(
            [
                lower[:nz],
                low_r[self._hard_rows],
                -inf_s,
                low_r[self._soft_rows],
                self._slack_lower,
            ]
        )
        up = np.concatenate(
            [upper[:nz], up_r[self._hard_rows], up_r[self._soft_rows], inf_s, inf_s]
        )
        self._solver.update(q=np.concatenate([f, self._q_slack]), l=lo, u=up)
        res = self._solver.solve(raise_error=False)
        z = np.asarray(res.x[:nz], dtype=float)
        status = self._STATUS.get(res.info.status, SolveStatus.SOLVER_ERROR)
        return QPResult(z, status, int(res.info.iter))


BACKENDS = {"daqp": DaqpBackend, "osqp": OsqpBackend}


def make_backend(name: str, qp: QPData, options: dict[str, float] | None = None) -> QPBackend:
    """Build the backend called ``name`` (``"daqp"`` or ``"osqp"``) for ``qp``.

    Parameters
    ----------
    name
        Backend name.
    qp
        Fixed QP data.
    options
        Keyword settings passed to the backend constructor; unknown names raise.
    """
    try:
        cls = BACKENDS[name]
    except KeyError:
        raise ParameterError(f"solver: expected one of {sorted(BACKENDS)}, got {name!r}") from None
    opts = dict(options or {})
    try:
        return cls(qp, **opts)
    except TypeError as exc:
        raise ParameterError(f"solver_options for {name!r}: {exc}") from None
