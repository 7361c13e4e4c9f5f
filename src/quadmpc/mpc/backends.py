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
  ``w_soft * s + s**2 / (2 * rho_soft)``. Its problem vectors live in one buffer
  (:attr:`DaqpBackend.direct`) that the compiled MPC kernel fills before calling DAQP's C
  API itself (see :class:`DirectDaqp`), with no Python between the kernel and the solver.
* :class:`OsqpBackend` — OSQP (ADMM, sparse); for larger, sparse problems. The slacks are
  explicit variables.
"""

from __future__ import annotations

import ctypes
import functools
import importlib.metadata
import sys
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from types import ModuleType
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
    """Interface every backend implements: set up once in ``__init__``, then ``solve``.

    ``direct`` is the handle through which the compiled MPC kernel calls the solver itself, or
    ``None`` (the kernel prepares the vectors and :meth:`solve` is called).
    """

    direct: DirectDaqp | None

    def solve(self, f: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> QPResult:
        """Solve with new linear term and bounds (simple bounds first, then rows)."""
        ...


class _DAQPProblem(ctypes.Structure):
    """``DAQPProblem`` of DAQP's ``types.h``."""

    _fields_: ClassVar = [
        ("n", ctypes.c_int),
        ("m", ctypes.c_int),
        ("ms", ctypes.c_int),
        ("H", ctypes.c_void_p),
        ("f", ctypes.c_void_p),
        ("A", ctypes.c_void_p),
        ("bupper", ctypes.c_void_p),
        ("blower", ctypes.c_void_p),
        ("sense", ctypes.c_void_p),
        ("break_points", ctypes.c_void_p),
        ("nh", ctypes.c_int),
        ("problem_type", ctypes.c_int),
    ]


_DAQP_UPDATE_V_D = 4 | 8  # DAQP_UPDATE_v | DAQP_UPDATE_d, as Model.update(f=, bupper=, blower=)
_DAQP_DIRECT_VERSIONS = ("0.11.",)  # DAQPResult layout checked against these versions' api.h

RESULT = 8
"""Index in :attr:`DirectDaqp.handles` of the ``DAQPResult`` struct (8 int64 words: ``x``,
``lam``, ``fval``, ``soft_slack``, then ``exitflag`` and ``iter`` as the low and high int32
of word 4, ``nodes``, ``solve_time`` in word 6, ``setup_time``)."""


@dataclass(frozen=True)
class DirectDaqp:
    """What the compiled MPC kernel needs to call DAQP's C API on a set-up workspace.

    Attributes
    ----------
    vectors
        ``[f; bupper; blower; x]``, ``(2 nz + 2 (nz + nr),)``: the memory DAQP's problem
        points to (the kernel writes ``f`` and the bounds) and its solution is copied to.
    handles
        int64: ``[daqp_update_ldp, daqp_solve, workspace, problem, result, update mask,
        k, 0]``, the ``DAQPResult`` struct at :data:`RESULT` (its ``x`` pointing into
        ``vectors``, no duals), then the ``k`` exit flags that mean optimal.
    status
        The :class:`SolveStatus` of an exit flag.
    """

    vectors: np.ndarray
    handles: np.ndarray
    status: Callable[[int], SolveStatus]


@functools.cache
def _direct_supported() -> bool:
    """Whether the installed DAQP's layout is one the direct calls were checked against
    (looked up once per process: reading the package metadata takes about 1 ms)."""
    try:
        version = importlib.metadata.version("daqp")
    except importlib.metadata.PackageNotFoundError:
        return False
    return (
        version.startswith(_DAQP_DIRECT_VERSIONS)
        and ctypes.sizeof(ctypes.c_void_p) == 8
        and sys.byteorder == "little"
    )


@functools.cache
def _library(path: str) -> ctypes.CDLL:
    """The shared library at ``path``, loaded once per process."""
    return ctypes.CDLL(path)


class DaqpBackend:
    """DAQP workspace (``daqp.Model``) set up once; each solve updates ``f`` and the bounds.

    DAQP keeps its working set between solves, which warm-starts the next one.

    With ``direct=True`` (default) and a daqp release whose structures were checked (0.11),
    :attr:`direct` exposes the set-up workspace to the compiled MPC kernel, which then calls
    ``daqp_update_ldp`` and ``daqp_solve`` itself; that is the same sequence of C calls
    ``Model.update(f=, bupper=, blower=)`` and ``Model.solve()`` make, without their argument
    conversion, result dictionary and copies. The workspace address is read from the
    ``daqp.Model`` object and used only after its problem struct was found at the expected
    place, pointing to this backend's own arrays (eight exact matches); otherwise, or with
    ``direct=False``, :attr:`direct` is ``None`` and :meth:`solve` goes through ``daqp.Model``.
    """

    _STATUS: ClassVar[dict[int, SolveStatus]] = {
        1: SolveStatus.OPTIMAL,
        2: SolveStatus.OPTIMAL,  # optimal with active soft constraints
        -1: SolveStatus.INFEASIBLE,
        -4: SolveStatus.ITERATION_LIMIT,
    }

    def __init__(
        self,
        qp: QPData,
        *,
        iter_limit: int = 1000,
        primal_tol: float = 1e-9,
        direct: bool = True,
    ) -> None:
        import daqp

        nz = qp.H.shape[0]
        nr = qp.A.shape[0]
        nc = nz + nr
        self._H = np.ascontiguousarray(qp.H, dtype=float)
        self._A = np.ascontiguousarray(qp.A, dtype=float).reshape(nr, nz)
        self._sense = np.zeros(nc, dtype=np.intc)
        self._sense[nz:][qp.soft] = 8
        self._vectors = np.zeros(2 * nz + 2 * nc)
        f, bupper, blower, _ = self._split(self._vectors, nz, nc)
        bupper[:], blower[:] = _BIG, -_BIG
        self._model = daqp.Model()
        self._model.settings = {"iter_limit": int(iter_limit), "primal_tol": float(primal_tol)}
        flag, _ = self._model.setup(self._H, f, self._A, bupper, blower, self._sense)
        if flag < 0:
            raise ParameterError(f"DAQP setup failed (exit flag {flag}); is H positive definite?")
        if qp.soft.any():
            rho = np.full(nc, 1.0 / (2.0 * qp.soft_quadratic))
            w = np.full(nc, qp.soft_linear)
            self._model.soft_weights(rho_l=rho, rho_u=rho, w_l=w, w_u=w)
        self.direct = self._direct_handles(daqp, nz, nc) if direct else None

    @staticmethod
    def _split(vectors: np.ndarray, nz: int, nc: int) -> tuple[np.ndarray, ...]:
        """Views ``f``, ``bupper``, ``blower``, ``x`` of the problem buffer."""
        return (
            vectors[:nz],
            vectors[nz : nz + nc],
            vectors[nz + nc : nz + 2 * nc],
            vectors[nz + 2 * nc :],
        )

    def _direct_handles(self, daqp: ModuleType, nz: int, nc: int) -> DirectDaqp | None:
        """The workspace and C entry points of this model, or ``None`` if not verifiable."""
        if not _direct_supported():
            return None
        # daqp.Model (Cython): PyObject_HEAD, DAQPWorkspace* _work, DAQPProblem _qp, ...
        base = id(self._model)
        head = ctypes.sizeof(ctypes.c_ssize_t) + ctypes.sizeof(ctypes.c_void_p)
        address = base + head + ctypes.sizeof(ctypes.c_void_p)
        problem = _DAQPProblem.from_address(address)
        f, bupper, blower, x = self._split(self._vectors, nz, nc)
        expected: tuple[int | np.ndarray, ...] = (nz, nc, nz, self._H, f, self._A, bupper, blower)
        found = (
            problem.n, problem.m, problem.ms, problem.H, problem.f, problem.A, problem.bupper,
            problem.blower,
        )  # fmt: skip
        if any(
            got != (want if isinstance(want, int) else want.ctypes.data)
            for got, want in zip(found, expected, strict=True)
        ):
            return None
        work = ctypes.c_void_p.from_address(base + head).value
        # DAQPWorkspace begins with DAQPProblem* qp; int n, m, ms
        if not work or ctypes.c_void_p.from_address(work).value != address:
            return None
        dims = (ctypes.c_int * 3).from_address(work + ctypes.sizeof(ctypes.c_void_p))
        if tuple(dims) != (nz, nc, nz):
            return None
        lib = _library(daqp.__file__)  # the extension module exports DAQP's C API
        optimal = [k for k, v in self._STATUS.items() if v is SolveStatus.OPTIMAL]
        update_ldp = ctypes.cast(lib.daqp_update_ldp, ctypes.c_void_p).value
        solve = ctypes.cast(lib.daqp_solve, ctypes.c_void_p).value
        if not update_ldp or not solve:
            return None
        handles = np.zeros(RESULT + 8 + len(optimal), dtype=np.int64)
        handles[:RESULT] = (
            update_ldp,
            solve,
            work,
            address,
            handles.ctypes.data + RESULT * handles.itemsize,
            _DAQP_UPDATE_V_D,
            len(optimal),
            0,
        )
        handles[RESULT] = x.ctypes.data
        handles[RESULT + 8 :] = optimal
        return DirectDaqp(self._vectors, handles, self.status)

    def status(self, flag: int) -> SolveStatus:
        """The :class:`SolveStatus` of a DAQP exit flag."""
        return self._STATUS.get(flag, SolveStatus.SOLVER_ERROR)

    def solve(self, f: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> QPResult:
        """Update ``f`` and the bounds in the workspace and solve (through ``daqp.Model``).

        The vectors are copied into the problem buffer, so the problem keeps pointing to it.
        """
        self._model.update(**self._load(f, lower, upper))
        return self._solve()

    def solve_varying(
        self, H: np.ndarray, A: np.ndarray, f: np.ndarray, lower: np.ndarray, upper: np.ndarray
    ) -> QPResult:
        """Solve with a new Hessian and new rows too (same shapes and soft rows), for a QP
        that changes every tick (the nonlinear MPC's real-time iteration).

        ``H`` and ``A`` are copied into the arrays the problem points to; DAQP refactors
        them and keeps its working set from the previous solve (the warm start).
        """
        self._H[:] = H
        self._A[:] = A
        self._model.update(H=self._H, A=self._A, **self._load(f, lower, upper))
        return self._solve()

    def _load(self, f: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> dict[str, np.ndarray]:
        """Copy ``f`` and the bounds into the problem buffer; its views, for ``update``."""
        nz = f.shape[0]
        f_buf, bupper, blower, _ = self._split(self._vectors, nz, lower.shape[0])
        f_buf[:] = f
        np.minimum(upper, _BIG, out=bupper)
        np.maximum(lower, -_BIG, out=blower)
        return {"f": f_buf, "bupper": bupper, "blower": blower}

    def _solve(self) -> QPResult:
        z, _, flag, info = self._model.solve()
        return QPResult(np.asarray(z), self.status(flag), int(info["iterations"]))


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

    direct: DirectDaqp | None = None

    _STATUS: ClassVar[dict[str, SolveStatus]] = {
        "solved": SolveStatus.OPTIMAL,
        "primal infeasible": SolveStatus.INFEASIBLE,
        "primal infeasible inaccurate": SolveStatus.INFEASIBLE,
        "maximum iterations reached": SolveStatus.ITERATION_LIMIT,
        # stopped at its iteration limit within the relaxed tolerances only (OSQP's docs)
        "solved inaccurate": SolveStatus.ITERATION_LIMIT,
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


BACKENDS: dict[str, Callable[..., QPBackend]] = {"daqp": DaqpBackend, "osqp": OsqpBackend}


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
