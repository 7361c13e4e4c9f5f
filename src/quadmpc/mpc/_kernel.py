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
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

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
        call_args = [a_val, b_addr, c_addr]
        call_args = [builder.trunc(a_val, i32)] + [builder.inttoptr(v, ptr) for v in call_args[1:]]
        out = builder.call(fn_ptr, call_args)
        return builder.sext(out, ir.IntType(64))

    return sig, codegen


@intrinsic
def _call_void(typingctx, fn, a, b):
    """``void fn(void* a, void* b)`` called through the address ``fn``."""
    sig = types.none(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        fn_addr, a_addr, b_addr = args
        ptr = ir.IntType(8).as_pointer()
        fn_ptr = builder.inttoptr(
            fn_addr, ir.FunctionType(ir.VoidType(), [ptr, ptr]).as_pointer()
        )
        builder.call(fn_ptr, [builder.inttoptr(a_addr, ptr), builder.inttoptr(b_addr, ptr)])
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True)
def _gather(v, x, r, d):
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
def _rows(Gt, v, out, start, stop):
    """``out[start:stop] = G[start:stop] @ v`` with ``Gt = Gᵀ`` (column sweeps, vectorised)."""
    for i in range(start, stop):
        out[i] = 0.0
    for j in range(v.shape[0]):
        vj = v[j]
        for i in range(start, stop):
            out[i] += Gt[j, i] * vj


@numba.njit(cache=True)
def _bounds_of_row(i, m, nfree, first, lohi, out, nc):
    """Bounds of constraint row ``i`` of the QP (3.15): first bounds, fixed, or minus offset."""
    if i < m:
        return first[0, i], first[1, i]
    lo, hi = lohi[0, i], lohi[1, i]
    if i >= nfree:
        o = out[nc + i - nfree]
        return lo - o, hi - o
    return lo, hi


@numba.njit(cache=True)
def _write_plan(z, plan, hold, lohi):
    """``plan[k] = z[hold[k]]`` clipped to the input bounds (never an input beyond them)."""
    N, m = plan.shape
    for k in range(N):
        base = hold[k] * m
        for j in range(m):
            plan[k, j] = min(max(z[base + j], lohi[0, j]), lohi[1, j])


@numba.njit(cache=True)
def _finish(qp, first, lohi, out, hold, plan, A_b, slack):
    """Clip the QP solution to its box, write the plan, return the largest bound slack."""
    nb, nz = A_b.shape
    nc = lohi.shape[1]
    m = first.shape[1]
    nfree = nc - nb
    z = qp[nz + 2 * nc : 2 * nz + 2 * nc]
    for i in range(nz):
        lo, hi = _bounds_of_row(i, m, nfree, first, lohi, out, nc)
        z[i] = min(max(z[i], lo), hi)
    _write_plan(z, plan, hold, lohi)
    largest = 0.0
    for b in range(nb):
        row = 0.0
        for j in range(nz):
            row += A_b[b, j] * z[j]
        lo, hi = _bounds_of_row(nfree + b, m, nfree, first, lohi, out, nc)
        s = max(max(row - hi, lo - row), 0.0)
        slack[b] = s
        largest = max(largest, s)
    return largest


@numba.njit(cache=True)
def solve(
    x, r, d, u_prev, has_prev, Gt, v, out, lohi, rate, first, hold, plan, A_b, slack, qp, daqp,
    result, optimal, force_qp,
):  # fmt: skip
    """Advance one tick; see the module docstring. Returns ``(code, count, slack_max)``.

    Parameters
    ----------
    x, r, d, u_prev
        State, reference (constant or preview), disturbance (``None``, constant or sequence)
        and previous input (read only if ``has_prev``).
    Gt, v, out
        ``Gᵀ`` for this ``(r, d)`` layout, its input vector and the row buffer.
    lohi, rate
        ``[lower; upper]`` of the constraint rows without offsets, ``(2, nc)`` (the first
        ``Nu·m`` are the input bounds); ``[du_min; du_max]``, ``(2, m)``.
    first
        Written: bounds of ``u_0``, ``(2, m)``.
    hold, plan
        Block of ``z`` applied at each step ``(N,)``; written: the plan ``(N, m)``.
    A_b, slack
        Rows of the state/output bounds in ``z``, ``(nb, nz)``; written: their slack.
    qp
        Written: ``[f; upper; lower; z]``, the memory the QP solver reads and writes.
    daqp, result, optimal
        DAQP's ``[update_ldp, solve, workspace, problem, result, mask]`` addresses (all zero
        for no direct call), the ``DAQPResult`` as int32 (exit flag at 8, iterations at 9),
        and the exit flags that mean optimal.
    force_qp
        Prepare the QP vectors even when the unconstrained optimum is feasible (no solve).

    Returns
    -------
    code, count, slack_max
        ``count`` is the iteration count, or DAQP's exit flag for ``QP_FAILED``.
    """
    m = first.shape[1]
    nb, nz = A_b.shape
    nc = lohi.shape[1]
    size = x.size + r.size + (0 if d is None else d.size)
    if size + 1 != v.shape[0] or (has_prev and u_prev.shape[0] != m):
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
            _write_plan(out, plan, hold, lohi)
            return FAST, 0, 0.0
    _rows(Gt, v, out, nc, nc + nb + nz)
    for i in range(nz):
        qp[i] = out[nc + nb + i]
    for i in range(nc):
        lo, hi = _bounds_of_row(i, m, nfree, first, lohi, out, nc)
        qp[nz + i] = min(hi, BIG)
        qp[nz + nc + i] = max(lo, -BIG)
    if force_qp or daqp[0] == 0:
        return PREPARED, 0, 0.0
    _call_int(daqp[0], daqp[5], daqp[2], daqp[3])  # daqp_update_ldp(mask, work, problem)
    _call_void(daqp[1], daqp[4], daqp[2])  # daqp_solve(result, work)
    flag, iterations = np.int64(result[8]), np.int64(result[9])
    ok = False
    for e in optimal:
        ok |= flag == e
    if ok:
        for i in range(nz):
            ok &= np.isfinite(qp[nz + 2 * nc + i])
    if not ok:
        return QP_FAILED, flag, 0.0
    return QP_OPTIMAL, iterations, _finish(qp, first, lohi, out, hold, plan, A_b, slack)


@numba.njit(cache=True)
def finish(qp, first, lohi, out, hold, plan, A_b, slack):
    """After ``PREPARED`` and a solve by the backend (solution in ``qp``): see :func:`_finish`."""
    return _finish(qp, first, lohi, out, hold, plan, A_b, slack)
