"""What the rotors can deliver: rotor-feasible body-input bounds and control allocation.

The thesis argues (§1.1) that MPC makes actuator fault tolerance easy "by modifying its
input constraints". The body inputs ``U = [F, τx, τy, τz]`` the rotors can deliver form the
*rotor polytope*

.. math::

    \\mathcal{P} = \\{\\, M_e w \\;:\\; w_{min} \\le w \\le w_{max} \\,\\},\\qquad
    M_e = M\\,\\mathrm{diag}(e),

with ``M`` the mixing matrix (2.19–2.22, docs/conventions.md) and ``e`` each rotor's
efficiency as the controller knows it (1: healthy, 0: lost; :mod:`quadmpc.control.faults`).
The thesis' SISO scheme (3.3.2) bounds each body input by its own box over the rotor box
(Table 3.3: ±kf·l, [0, 4·kf], ±2·km), which the rotors can deliver only one input at a time:
at hover (w = 0.7 on the thesis vehicle) a single-axis torque of ±3.36 N·m, not ±5.6 N·m.

:class:`RotorAllocation` gives the loops, at each tick, bounds that the rotors can deliver
*together*, split between the channels by priority levels (default: thrust, then roll and
pitch, then yaw — :data:`~quadmpc.control.settings.DEFAULT_PRIORITY`): the loops of a level
are bounded given the inputs already chosen by the higher levels, the lower levels left
free (they get what is left). A level of one channel gets the exact range of that input
over the slice of ``𝒫``; a level of several gets the largest box ``c ± s·a`` around its
centre ``c`` (the hover trim: zero torque) with the shape ``a`` of the channels' full
ranges, so that any combination the loops choose inside it is deliverable. The ranges are
small linear programs, solved exactly by enumerating the basic solutions of the rotor box
(:class:`SliceRange`: a precomputed affine map and a feasibility test per tick).

It also maps body inputs to rotor commands — the thesis' clipping, the priority mixer of
:func:`quadmpc.model.dynamics.prioritized_mix`, or a small weighted QP
(:meth:`RotorAllocation.allocate_qp`, the centralized option) — with the effective mixing.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import daqp
import numba
import numpy as np

from quadmpc.control.settings import AllocationSettings
from quadmpc.errors import ParameterError
from quadmpc.model import INPUT_NAMES, Quadrotor
from quadmpc.model.dynamics import prioritized_mix

_FEAS_TOL = 1e-9  # relative tolerance of a basic solution's box check


class SliceRange:
    """Smallest and largest ``s`` such that ``E·w = e0 + s·g`` for some ``w`` in the box.

    A linear program in ``(w, s)``; its extremes are at basic solutions, where
    ``q − 1`` rotors and ``s`` solve the ``q`` equations and every other rotor sits at
    ``w_min`` or ``w_max``. For each choice of basis and bound pattern the solution is an
    affine function of ``e0``, built once here: a call evaluates all of them (one product),
    keeps those inside the box and returns the extremes of ``s``.

    Parameters
    ----------
    E : numpy.ndarray, shape (q, n)
        The constrained rows of the effective mixing.
    g : numpy.ndarray, shape (q,)
        Direction in which ``s`` moves the right-hand side (nonzero).
    lo, hi : float
        Rotor command limits.

    Notes
    -----
    When the rows of ``[E, −g]`` are dependent (two lost rotors), no basis exists and the
    range is computed by :func:`scipy.optimize.linprog` instead (slower, and only then).
    """

    def __init__(self, E: np.ndarray, g: np.ndarray, lo: float, hi: float) -> None:
        q, n = E.shape
        self._E, self._g, self._lo, self._hi = E, g, lo, hi
        K_full = np.hstack([E, -g[:, None]])
        self.degenerate = np.linalg.matrix_rank(K_full) < q
        maps, offsets = [], []
        if not self.degenerate:
            for basis in itertools.combinations(range(n), q - 1):
                K = K_full[:, [*basis, n]]
                if abs(np.linalg.det(K)) < 1e-12 * max(1.0, np.abs(K).max()) ** q:
                    continue
                K_inv = np.linalg.inv(K)
                rest = [j for j in range(n) if j not in basis]
                for pattern in itertools.product((lo, hi), repeat=len(rest)):
                    maps.append(K_inv)
                    offsets.append(-K_inv @ (E[:, rest] @ np.array(pattern)))
        # y = A·e0 + b for every basic solution, stacked: (count·q, q) and (count·q,)
        self._A = np.vstack(maps) if maps else np.zeros((0, q))
        self._b = np.concatenate(offsets) if offsets else np.zeros(0)
        self._q = q
        self._tol = _FEAS_TOL * (hi - lo)

    def __call__(self, e0: np.ndarray) -> tuple[float, float] | None:
        """``(s_min, s_max)``, or None if no ``w`` in the box meets ``E·w = e0 + s·g``."""
        if self.degenerate:
            return self._linprog(e0)
        s_min, s_max = _basic_range(
            self._A, self._b, e0, self._q, self._lo - self._tol, self._hi + self._tol
        )
        return None if s_min > s_max else (s_min, s_max)

    def _linprog(self, e0: np.ndarray) -> tuple[float, float] | None:
        n = self._E.shape[1]
        A_eq = np.hstack([self._E, -self._g[:, None]])
        bounds = [(self._lo, self._hi)] * n + [(None, None)]
        out = []
        for sign in (1.0, -1.0):
            c = np.zeros(n + 1)
            c[-1] = sign
            import scipy.optimize  # imported when used: 0.3 s, with scipy.spatial

            res = scipy.optimize.linprog(c, A_eq=A_eq, b_eq=e0, bounds=bounds, method="highs")
            if res.status != 0:
                return None
            out.append(float(res.x[-1]))
        return out[0], out[1]


@numba.njit(cache=True)
def _basic_range(
    A: np.ndarray, b: np.ndarray, e0: np.ndarray, q: int, lo: float, hi: float
) -> tuple[float, float]:
    """Extremes of ``s`` over the basic solutions ``y = A·e0 + b`` (``q`` rows each: the
    rotors of the basis, then ``s``) whose rotors lie in ``[lo, hi]``; ``(inf, -inf)`` if
    none does. The per-tick kernel of :class:`SliceRange`."""
    s_min, s_max = np.inf, -np.inf
    for k in range(A.shape[0] // q):
        inside = True
        s = 0.0
        for j in range(q):
            row = k * q + j
            y = b[row]
            for i in range(A.shape[1]):
                y += A[row, i] * e0[i]
            if j < q - 1:
                if y < lo or y > hi:
                    inside = False
                    break
            else:
                s = y
        if inside:
            s_min = min(s_min, s)
            s_max = max(s_max, s)
    return s_min, s_max


@dataclass(frozen=True)
class HoverCheck:
    """Whether the vehicle can hold hover with its effective mixing.

    Attributes
    ----------
    full_attitude : bool
        Hover thrust with zero roll, pitch and yaw torque is deliverable.
    yaw_free : bool
        Hover thrust with zero roll and pitch torque is deliverable at some yaw torque.
    yaw_torque : tuple of float or None
        The yaw torques (N·m) that hover with zero roll and pitch torque allows, or None.
    reason : str
        One line saying which and why.
    """

    full_attitude: bool
    yaw_free: bool
    yaw_torque: tuple[float, float] | None
    reason: str


class RotorAllocation:
    """The controller's model of what its rotors deliver, and its mixers.

    Parameters
    ----------
    quad : Quadrotor
        The controller's vehicle model (mixing, rotor limits, hover trim).
    settings : AllocationSettings

    Attributes
    ----------
    efficiency : numpy.ndarray, shape (4,)
        Each rotor's efficiency as the controller knows it.
    M : numpy.ndarray, shape (4, 4)
        The effective mixing ``M·diag(efficiency)``.
    levels : tuple of tuple of int
        The priority levels as indices into ``[F, τx, τy, τz]``.
    """

    def __init__(self, quad: Quadrotor, settings: AllocationSettings) -> None:
        self.quad = quad
        self.settings = settings
        p = quad.params
        self.lo, self.hi = p.w_min, p.w_max
        self._tol = _FEAS_TOL * (self.hi - self.lo)  # round-off of inputs on the polytope's face
        self.levels = tuple(
            tuple(INPUT_NAMES.index(c) for c in level) for level in settings.priority
        )
        self.trim = np.array([p.mass * p.g, 0.0, 0.0, 0.0])
        self._w_pref = quad.hover()[1]
        # the full range of each input over the healthy rotor box: the box shape, QP scale
        span = (np.abs(quad.M) * (p.w_max - p.w_min)).sum(axis=1)
        self._half = 0.5 * span
        self._W = settings.channel_weights() / span**2
        self.set_efficiency(np.ones(4))

    def set_efficiency(self, efficiency: np.ndarray) -> None:
        """Reconfigure for rotor efficiencies ``efficiency`` (4,) in [0, 1]."""
        eff = np.asarray(efficiency, dtype=float)
        if eff.shape != (4,) or np.any(eff < 0) or np.any(eff > 1):
            raise ParameterError(f"efficiency: expected 4 values in [0, 1], got {efficiency!r}")
        self.efficiency = eff.copy()
        self.M = self.quad.M * eff
        cond = np.linalg.cond(self.M)
        self.M_inv = np.linalg.inv(self.M) if cond < 1e10 else None
        self._ranges: dict[tuple[tuple[int, ...], tuple[int, ...], int], SliceRange] = {}
        MtW = self.M.T * self._W
        reg = self.settings.regularization
        self._H = 2.0 * (MtW @ self.M + reg * np.eye(4))
        self._MtW2 = 2.0 * MtW
        self._f_pref = -2.0 * reg * self._w_pref

    # -- bounds -------------------------------------------------------------------------
    def _range(self, fixed: tuple[int, ...], chans: tuple[int, ...], corner: int) -> SliceRange:
        """The (cached) range query for ``chans`` moving along box corner ``corner``."""
        key = (fixed, chans, corner)
        rng = self._ranges.get(key)
        if rng is None:
            signs = np.array([1.0 if corner >> i & 1 else -1.0 for i in range(len(chans))])
            E = self.M[list(fixed) + list(chans)]
            g = np.concatenate([np.zeros(len(fixed)), signs * self._half[list(chans)]])
            rng = self._ranges[key] = SliceRange(E, g, self.lo, self.hi)
        return rng

    def channel_range(self, chan: int, fixed: Sequence[int], U: np.ndarray) -> tuple[float, float]:
        """The values of input ``chan`` the rotors can deliver with the inputs ``fixed``
        at their values in ``U``, the others free; the whole range of the input over the
        rotor box if ``U[fixed]`` itself is not deliverable."""
        fixed = tuple(fixed)
        rng = self._range(fixed, (chan,), 1)
        e0 = np.concatenate([U[list(fixed)], [0.0]])
        found = rng(e0)
        if found is None and fixed:
            return self.channel_range(chan, (), U)
        h = self._half[chan]
        return (found[0] * h, found[1] * h) if found is not None else (0.0, 0.0)

    def level_bounds(
        self, chans: Sequence[int], fixed: Sequence[int], U: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Bounds for the inputs ``chans`` of one priority level, given ``U[fixed]``.

        One input: its range (:meth:`channel_range`). Several: the largest box
        ``c ± s·a`` around the hover trim ``c`` with the inputs' half ranges ``a`` whose
        every corner is deliverable (the lower levels free) — so every combination the
        loops choose inside it is; if not even ``c`` is, each input gets its own range
        with the others free (the combination may then not fit: the mixer resolves it).
        """
        chans, fixed = tuple(chans), tuple(fixed)
        if len(chans) == 1:
            lo, hi = self.channel_range(chans[0], fixed, U)
            return np.array([lo]), np.array([hi])
        e0 = np.concatenate([U[list(fixed)], self.trim[list(chans)]])
        scale = math.inf
        for corner in range(2 ** len(chans)):
            found = self._range(fixed, chans, corner)(e0)
            if found is None or found[0] > 0.0:
                scale = -1.0
                break
            scale = min(scale, found[1])
        if scale < 0.0:
            others = [self.channel_range(c, fixed, U) for c in chans]
            return np.array([o[0] for o in others]), np.array([o[1] for o in others])
        a = self._half[list(chans)]
        c = self.trim[list(chans)]
        return c - scale * a, c + scale * a

    def hover_check(self) -> HoverCheck:
        """Whether hover is deliverable with full attitude control, with yaw given up, or
        not at all (:class:`HoverCheck`)."""
        trim = self.trim
        rng = self._range((0, 1, 2), (3,), 1)(np.concatenate([trim[:3], [0.0]]))
        if rng is None:
            return HoverCheck(
                False,
                False,
                None,
                f"hover is impossible: no rotor commands give {trim[0]:.4g} N of thrust "
                "with zero roll and pitch torque",
            )
        yaw = (rng[0] * self._half[3], rng[1] * self._half[3])
        if yaw[0] <= 1e-9 * self._half[3] and yaw[1] >= -1e-9 * self._half[3]:
            return HoverCheck(True, True, yaw, "full-attitude hover is deliverable")
        least = yaw[0] if yaw[0] > 0 else yaw[1]
        return HoverCheck(
            False,
            True,
            yaw,
            "full-attitude hover is impossible: hover with level attitude needs a yaw torque "
            f"in [{yaw[0]:.3g}, {yaw[1]:.3g}] N·m (at least {abs(least):.3g} N·m): yaw given up",
        )

    # -- mixing -------------------------------------------------------------------------
    def allocate_qp(self, U: np.ndarray) -> np.ndarray:
        """Rotor commands minimising ``Σ_c W_c (M_e w − U)_c² + ρ‖w − w_hover‖²`` over the
        rotor box: the centralized allocator (a weighted least-squares allocation with
        priorities as weights, Härkegård 2002). Solved by DAQP; 4 variables, box only."""
        f = self._f_pref - self._MtW2 @ U
        w, _, flag, _ = daqp.solve(self._H, f, _NO_ROWS, np.full(4, self.hi), np.full(4, self.lo))
        if flag < 1:  # a box-constrained strictly convex QP: cannot fail; be safe anyway
            w = np.clip(self._w_pref, self.lo, self.hi)
        return np.clip(w, self.lo, self.hi)

    def mix(self, U: np.ndarray, mixer: str) -> tuple[np.ndarray, np.ndarray]:
        """Rotor commands for the body inputs ``U`` and which rotors differ from the exact
        ``M_e⁻¹U``: ``U`` exactly when the rotors can deliver it, otherwise by ``mixer``
        (``clip``, ``priority`` or ``qp``; with a lost rotor ``M_e`` is singular and the
        QP allocator is used)."""
        if self.M_inv is None:
            w = self.allocate_qp(U)
            return w, np.abs(self.M @ w - U) > 1e-9 * self._half
        deliverable, exact = _exact_mix(self.M_inv, U, self.lo, self.hi, self._tol)
        if deliverable:
            return exact, _NONE_CLIPPED
        if mixer == "clip":
            w = np.clip(exact, self.lo, self.hi)
            return w, w != exact
        if mixer == "priority":
            w = prioritized_mix(self.M_inv, U, self.lo, self.hi)
        else:
            w = self.allocate_qp(U)
        return w, np.abs(w - exact) > 1e-12 * max(1.0, self.hi)


_NO_ROWS = np.zeros((0, 4))
_NONE_CLIPPED = np.zeros(4, dtype=bool)
_NONE_CLIPPED.flags.writeable = False  # shared by every exact mix's result


@numba.njit(cache=True)
def _exact_mix(
    M_inv: np.ndarray, U: np.ndarray, lo: float, hi: float, tol: float
) -> tuple[bool, np.ndarray]:
    """Whether the exact rotor commands ``M_e⁻¹U`` (2.37) lie in the rotor box widened by
    ``tol`` (round-off of inputs on the polytope's face; NaN: not deliverable), and
    ``M_e⁻¹U``, clipped to the box when they do (compiled: one call per mixing)."""
    exact = M_inv @ U
    for e in exact:
        if not lo - tol <= e <= hi + tol:
            return False, exact
    return True, np.minimum(np.maximum(exact, lo), hi)


__all__ = [
    "HoverCheck",
    "RotorAllocation",
    "SliceRange",
]
