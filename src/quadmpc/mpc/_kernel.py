"""Compiled per-solve kernel of :class:`~quadmpc.mpc.LinearMPC` (thesis 3.11, 3.15, 3.16).

One call does everything a tick needs between the caller's arrays and the applied plan:

1. the first-step bounds: input bounds intersected with the rate bounds about ``u_prev``
   (3.2), or, where the two do not intersect, ``u_0`` pinned to the input bound nearest
   ``u_prev``;
2. ``v = [x; vec(r); vec(d); 1]`` and its finiteness;
3. the rows ``s = G_s v`` of every constraint at the unconstrained optimum (3.11), whose first
   ``Nu·m`` entries are that optimum; if ``lower <= s <= upper`` it is the QP optimum and
   the plan is read from it;
4. otherwise the offsets ``o`` of the state-bound rows and the linear term ``f`` (3.9), the
   QP bounds ``lower − o``, ``upper − o`` (3.15) written where the solver reads them, and,
   when the backend allows it, DAQP's C API called directly (``daqp_update_ldp``, then
   ``daqp_solve``) with no Python in between; then the solution clipped to its box, the plan
   (inputs after ``Nu`` held) and the slack of every state/output bound row.

The matrix ``G`` (transposed, ``(len(v), rows)``) is built once by ``LinearMPC``; its rows are
``[s (nc); o (nb); f (nz)]``. ``v`` has one more entry than the data: the constant 1.

Everything else the kernel reads or writes lives in a :class:`Workspace` (one float64 and one
int64 buffer with a header of offsets) and in the solver's two buffers (problem vectors, DAQP
handles), so that a call passes the caller's arrays, ``G`` and four buffers: numba unboxes
every array argument on each call, ~0.1–0.2 µs apiece.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from quadmpc.mpc.backends import RESULT

BIG = 1e30
"""Magnitude standing for an absent bound in the solver's vectors (DAQP's convention)."""

# Return codes of :func:`solve`.
FAST = 0
"""The unconstrained optimum is feasible; the plan is written."""
QP_OPTIMAL = 1
"""The QP was solved (directly through DAQP's C API) and the plan is written."""
NON_FINITE = 2
"""``x``, ``r``, ``d`` or ``u_prev`` is not finite; nothing but the first bounds is written."""
PREPARED = 3
"""The QP vectors are written; the caller solves it and calls :func:`finish`."""
QP_FAILED = 4
"""DAQP returned a non-optimal exit flag (second value) or a non-finite solution."""
BAD_SHAPE = 5
"""The arrays do not have the sizes the controller was built for; nothing is written."""


@intrinsic
def _call_int(typingctx, fn, a, b, c):
    """``int fn(int a, void* b, void* c)`` called through the address ``fn``."""
    sig = types.int64(types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        fn_addr, a_val, b_addr, c_addr = args
        i32, ptr = ir.IntType(32), ir.IntType(8).as_pointer()
        fn_ptr = builder.inttoptr(fn_addr, ir.FunctionType(i32, [i32, ptr, ptr]).as_pointer())
        call_args = [builder.trunc(a_val, i32), builder.inttoptr(b_addr, ptr)]
        out = builder.call(fn_ptr, [*call_args, builder.inttoptr(c_addr, ptr)])
        return builder.sext(out, ir.IntType(64))

    return sig, codegen


@intrinsic
def _call_void(typingctx, fn, a, b):
    """``void fn(void* a, void* b)`` called through the address ``fn``."""
    sig = types.none(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        fn_addr, a_addr, b_addr = args
        ptr = ir.IntType(8).as_pointer()
        fn_ptr = builder.inttoptr(fn_addr, ir.FunctionType(ir.VoidType(), [ptr, ptr]).as_pointer())
        builder.call(fn_ptr, [builder.inttoptr(a_addr, ptr), builder.inttoptr(b_addr, ptr)])
        return context.get_dummy_value()

    return sig, codegen


class Workspace:
    """The kernel's memory: every float array in ``floats``, every integer in ``ints``.

    ``ints`` begins with a header: the start of each float segment, the start of each int
    segment, then the sizes ``m, N, nz, nc, nb``. The attributes are views (numpy, shared
    with the kernel) named as the segments:

    ``out`` the kernel rows ``(rows,)``; ``v`` the input vector ``(nv,)``, of which a map of
    ``k`` columns uses the first ``k``; ``first`` the first-step bounds ``(2, m)``;
    ``slack`` the slack of each bound row ``(nb,)``; ``lohi`` the row bounds without
    offsets ``(2, nc)``; ``rate`` ``[du_min; du_max]`` ``(2, m)``; ``plans`` two plan
    buffers ``(2, N, m)``; ``abt`` the bound rows in ``z``, transposed, ``(nz, nb)``;
    ``hold`` the block of ``z`` applied at each step ``(N,)``.
    """

    out: np.ndarray
    v: np.ndarray
    first: np.ndarray
    slack: np.ndarray
    lohi: np.ndarray
    rate: np.ndarray
    plans: np.ndarray
    abt: np.ndarray
    hold: np.ndarray

    FLOATS = ("out", "v", "first", "slack", "lohi", "rate", "plans", "abt")
    INTS = ("hold",)

    def __init__(self, *, m: int, N: int, nz: int, nc: int, nb: int, rows: int, nv: int) -> None:
        sizes_f = (rows, nv, 2 * m, nb, 2 * nc, 2 * m, 2 * N * m, nz * nb)
        header = len(self.FLOATS) + len(self.INTS) + 5
        self.floats = np.zeros(sum(sizes_f))
        self.ints = np.zeros(header + N, dtype=np.int64)
        starts_f = np.concatenate([[0], np.cumsum(sizes_f)[:-1]])
        self.ints[:header] = (*starts_f, header, m, N, nz, nc, nb)
        for name, view in zip(self.FLOATS + self.INTS, _views(self.floats, self.ints), strict=True):
            setattr(self, name, view)


_NF = len(Workspace.FLOATS)


@numba.njit(cache=True)
def _views(floats: np.ndarray, ints: np.ndarray) -> tuple[np.ndarray, ...]:
    """The segments of a :class:`Workspace`, in the order of its ``FLOATS`` and ``INTS``."""
    m, N, nz, nc, nb = ints[_NF + 1], ints[_NF + 2], ints[_NF + 3], ints[_NF + 4], ints[_NF + 5]
    f = ints[:_NF]
    return (
        floats[f[0] : f[1]],
        floats[f[1] : f[2]],
        floats[f[2] : f[3]].reshape((2, m)),
        floats[f[3] : f[4]],
        floats[f[4] : f[5]].reshape((2, nc)),
        floats[f[5] : f[6]].reshape((2, m)),
        floats[f[6] : f[7]].reshape((2, N, m)),
        floats[f[7] :].reshape((nz, nb)),
        ints[ints[_NF] :],
    )


@numba.njit(cache=True)
def _gather(v: np.ndarray, x: np.ndarray, r: np.ndarray, d: np.ndarray | None) -> bool:
    """``v = [x; vec(r); vec(d); 1]``; ``False`` if an entry is not finite."""
    k = 0
    finite = True
    for val in x.flat:
        v[k] = val
        finite &= np.isfinite(val)
        k += 1
    for val in r.flat:
        v[k] = val
        finite &= np.isfinite(val)
        k += 1
    if d is not None:
        for val in d.flat:
            v[k] = val
            finite &= np.isfinite(val)
            k += 1
    v[k] = 1.0
    return finite


@numba.njit(cache=True)
def _rows(Gt: np.ndarray, v: np.ndarray, out: np.ndarray, start: int, stop: int) -> None:
    """``out[start:stop] = G[start:stop] @ v[:len(Gt)]`` with ``Gt = Gᵀ``.

    Column sweeps over contiguous views with zero-based indices, which LLVM vectorises (an
    index that may be negative would be wrapped, and that blocks it). Each entry is summed
    in the order of ``v`` with a multiply and an add (no fused multiply-add).
    """
    o = out[start:stop]
    n = o.shape[0]
    for i in range(n):
        o[i] = 0.0
    for j in range(Gt.shape[0]):
        vj = v[j]
        g = Gt[j, start:stop]
        for i in range(n):
            o[i] += g[i] * vj


@numba.njit(cache=True)
def _bounds_of_row(
    i: int, m: int, nfree: int, first: np.ndarray, lohi: np.ndarray, out: np.ndarray, nc: int
) -> tuple[float, float]:
    """Bounds of constraint row ``i`` of the QP (3.15): first bounds, fixed, or minus offset."""
    if i < m:
        return first[0, i], first[1, i]
    lo, hi = lohi[0, i], lohi[1, i]
    if i >= nfree:
        o = out[nc + i - nfree]
        return lo - o, hi - o
    return lo, hi


@numba.njit(cache=True)
def _write_plan(z: np.ndarray, plan: np.ndarray, hold: np.ndarray, lohi: np.ndarray) -> None:
    """``plan[k] = z[hold[k]]`` clipped to the input bounds (never an input beyond them)."""
    N, m = plan.shape
    for k in range(N):
        base = hold[k] * m
        for j in range(m):
            plan[k, j] = min(max(z[base + j], lohi[0, j]), lohi[1, j])


@numba.njit(cache=True)
def _finish(floats: np.ndarray, ints: np.ndarray, k: int, qp: np.ndarray) -> float:
    """Clip the QP solution (in ``qp``) to its box, write plan ``k``, return the largest
    slack of a state/output bound row (each row's slack is written too)."""
    out, _, first, slack, lohi, _, plans, abt, hold = _views(floats, ints)
    nz, nb = abt.shape
    nc = lohi.shape[1]
    m = first.shape[1]
    nfree = nc - nb
    z = qp[nz + 2 * nc : 2 * nz + 2 * nc]
    for i in range(nz):
        lo, hi = _bounds_of_row(i, m, nfree, first, lohi, out, nc)
        z[i] = min(max(z[i], lo), hi)
    _write_plan(z, plans[k], hold, lohi)
    _rows(abt, z, slack, 0, nb)  # the bound rows at z
    largest = 0.0
    for b in range(nb):
        lo, hi = _bounds_of_row(nfree + b, m, nfree, first, lohi, out, nc)
        row = slack[b]
        s = max(max(row - hi, lo - row), 0.0)
        slack[b] = s
        largest = max(largest, s)
    return largest


@numba.njit(cache=True)
def solve(
    x: np.ndarray,
    r: np.ndarray,
    d: np.ndarray | None,
    u_prev: np.ndarray,
    has_prev: bool,
    Gt: np.ndarray,
    k: int,
    floats: np.ndarray,
    ints: np.ndarray,
    qp: np.ndarray,
    daqp: np.ndarray,
    force_qp: bool,
) -> tuple[int, int, float]:
    """Advance one tick; see the module docstring. Returns ``(code, count, slack_max)``.

    Parameters
    ----------
    x, r, d, u_prev
        State, reference (constant or preview), disturbance (``None``, constant or sequence)
        and previous input (read only if ``has_prev``).
    Gt
        ``Gᵀ`` for this ``(r, d)`` layout, ``(len(v), rows)``.
    k
        The plan buffer to write.
    floats, ints
        The :class:`Workspace`.
    qp
        Written: ``[f; upper; lower; z]``, the memory the QP solver reads and writes.
    daqp
        :attr:`~quadmpc.mpc.backends.DirectDaqp.handles` (all zero: no direct call).
    force_qp
        Prepare the QP vectors even when the unconstrained optimum is feasible (no solve).

    Returns
    -------
    code, count, slack_max
        ``count`` is the iteration count, or DAQP's exit flag for ``QP_FAILED``.
    """
    out, v, first, _, lohi, rate, plans, abt, hold = _views(floats, ints)
    m = first.shape[1]
    nz, nb = abt.shape
    nc = lohi.shape[1]
    size = x.size + r.size + (0 if d is None else d.size)
    rows = nc + nb + nz
    bad = size + 1 != Gt.shape[0] or Gt.shape[0] > v.shape[0] or Gt.shape[1] != rows
    if bad or (has_prev and u_prev.shape[0] != m) or not 0 <= k <= 1:
        return BAD_SHAPE, 0, 0.0
    prev_ok = has_prev
    if has_prev:
        for j in range(m):
            prev_ok &= np.isfinite(u_prev[j])
    for j in range(m):
        lo, hi = lohi[0, j], lohi[1, j]
        if prev_ok:
            a = max(lo, u_prev[j] + rate[0, j])
            b = min(hi, u_prev[j] + rate[1, j])
            if a > b:  # u_prev beyond the input bounds by more than a rate step
                a = b = min(max(u_prev[j], lo), hi)
            lo, hi = a, b
        first[0, j], first[1, j] = lo, hi
    if not _gather(v, x, r, d) or has_prev != prev_ok:
        return NON_FINITE, 0, 0.0
    _rows(Gt, v, out, 0, nc)
    nfree = nc - nb
    if not force_qp:
        feasible = True
        for i in range(nc):
            lo, hi = (first[0, i], first[1, i]) if i < m else (lohi[0, i], lohi[1, i])
            if not (out[i] >= lo and out[i] <= hi):
                feasible = False
                break
        if feasible:
            _write_plan(out, plans[k], hold, lohi)
            return FAST, 0, 0.0
    _rows(Gt, v, out, nc, rows)
    for i in range(nz):
        qp[i] = out[nc + nb + i]
    for i in range(nc):
        lo, hi = _bounds_of_row(i, m, nfree, first, lohi, out, nc)
        qp[nz + i] = min(hi, BIG)
        qp[nz + nc + i] = max(lo, -BIG)
    if force_qp or daqp[0] == 0:
        return PREPARED, 0, 0.0
    # numba's @intrinsic passes the typing context itself; its stubs count it as an argument
    _call_int(daqp[0], daqp[5], daqp[2], daqp[3])  # type: ignore[call-arg]  # daqp_update_ldp(mask, work, problem)
    _call_void(daqp[1], daqp[4], daqp[2])  # daqp_solve(result, work)
    word = daqp[RESULT + 4]  # exitflag, iter: the low and high int32 (little-endian)
    flag = (word & 0xFFFFFFFF) - ((word & 0x80000000) << 1)
    iterations = word >> 32
    ok = False
    for e in daqp[RESULT + 8 : RESULT + 8 + daqp[6]]:
        ok |= flag == e
    if ok:
        for i in range(nz):
            ok &= np.isfinite(qp[nz + 2 * nc + i])
    if not ok:
        return QP_FAILED, flag, 0.0
    return QP_OPTIMAL, iterations, _finish(floats, ints, k, qp)


@numba.njit(cache=True)
def solve_gathered(
    x: np.ndarray,
    index: np.ndarray,
    extra: np.ndarray,
    extra_index: np.ndarray,
    d: np.ndarray,
    start: np.ndarray,
    d_full: np.ndarray,
    r: np.ndarray,
    u_prev: np.ndarray,
    has_prev: bool,
    Gt: np.ndarray,
    k: int,
    floats: np.ndarray,
    ints: np.ndarray,
    qp: np.ndarray,
    daqp: np.ndarray,
) -> tuple[int, int, float]:
    """:func:`solve` (no forced QP) from the state ``[x[index]; extra[extra_index]]`` and
    the disturbance ``[d; 0]``, first written into ``start`` and ``d_full``: a model whose
    last states are inputs (a loop with the rotor lag as states) started from the plant
    state and the inputs the rotors deliver, in one call. The indices are the caller's,
    within ``x`` and ``extra``; mismatched sizes give ``BAD_SHAPE`` before anything is
    written."""
    n = index.shape[0]
    size = n + extra_index.shape[0]
    if d.shape[0] != n or start.shape[0] != size or d_full.shape[0] != size:
        return BAD_SHAPE, 0, 0.0
    for i in range(n):
        start[i] = x[index[i]]
        d_full[i] = d[i]
    for i in range(extra_index.shape[0]):
        start[n + i] = extra[extra_index[i]]
        d_full[n + i] = 0.0
    return solve(start, r, d_full, u_prev, has_prev, Gt, k, floats, ints, qp, daqp, False)


@numba.njit(cache=True)
def finish(floats: np.ndarray, ints: np.ndarray, k: int, qp: np.ndarray) -> float:
    """After ``PREPARED`` and a solve by the backend (solution in ``qp``): see :func:`_finish`."""
    return _finish(floats, ints, k, qp)
