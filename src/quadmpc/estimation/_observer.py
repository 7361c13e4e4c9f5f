"""Shared machinery of the discrete observers: model checks, gain placement, the update.

The Luenberger disturbance observer (thesis 3.28), the discrete extended state observer
(4.24, 4.26–4.27) and the steady-state Kalman filter are all observers of an augmented
linear model ``x(k+1) = A·x(k) + B·u(k)``, ``y(k) = C·x(k)`` with the same update
equations; they differ only in how that model is built and how the gain is chosen. This
module holds what they share.
"""

from __future__ import annotations

import math
from typing import Literal

import numba
import numpy as np

from quadmpc._validate import as_array
from quadmpc.errors import NonFiniteError, ObservabilityError, ParameterError, ShapeError

Form = Literal["current", "prediction"]
_FORMS = ("current", "prediction")

# Relative singular-value threshold below which a rank test declares a direction lost.
RANK_RTOL = 1e-9
# Relative tolerance of the symmetry and semi-definiteness checks of covariance matrices.
_COV_RTOL = 1e-10


def vector(value: object, name: str, size: int) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``size`` (a scalar if ``size == 1``)."""
    arr = as_array(value, name)
    if arr.ndim == 0 and size == 1:
        arr = arr.reshape(1)
    return as_array(arr, name, (size,))


def input_gain(value: float, name: str) -> float:
    """Return ``value`` as a float if finite and non-zero (an input gain), else raise."""
    try:
        gain = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(gain) or gain == 0.0:
        raise ParameterError(f"{name}: the input gain must be finite and non-zero, got {value!r}")
    return gain


def covariance_matrix(value: object, name: str, size: int, *, definite: bool) -> np.ndarray:
    """``value`` as a symmetric positive (semi-)definite ``size × size`` matrix, else raise."""
    M = as_array(np.atleast_2d(as_array(value, name)), name, (size, size))
    scale = max(1.0, float(np.max(np.abs(M))))
    if np.max(np.abs(M - M.T)) > _COV_RTOL * scale:
        raise ParameterError(f"{name}: a covariance must be symmetric")
    M = 0.5 * (M + M.T)
    lowest = float(np.min(np.linalg.eigvalsh(M)))
    if definite and lowest <= 0.0:
        raise ParameterError(f"{name}: must be positive definite, smallest eigenvalue {lowest:.3g}")
    if lowest < -_COV_RTOL * scale:
        raise ParameterError(
            f"{name}: must be positive semi-definite, smallest eigenvalue {lowest:.3g}"
        )
    return M


def square_matrix(value: object, name: str) -> np.ndarray:
    """Return ``value`` as a finite square float matrix, else raise ShapeError/NonFiniteError."""
    M = as_array(value, name, (None, None))
    if M.shape[0] != M.shape[1]:
        raise ShapeError(f"{name}: expected a square matrix, got {M.shape}")
    return M


def check_form(form: str) -> Form:
    """Return ``form`` if it is ``"current"`` or ``"prediction"``, else raise ParameterError."""
    if form not in _FORMS:
        raise ParameterError(f"form: expected one of {_FORMS}, got {form!r}")
    return form  # type: ignore[return-value]


def pole_array(value: object, name: str, count: int, *, discrete: bool) -> np.ndarray:
    """Return ``count`` desired poles as a complex array; a scalar is a common pole.

    Discrete poles must lie inside the unit circle, continuous ones in the open left
    half-plane (an observer whose error grows is rejected).
    """
    try:
        z = np.atleast_1d(np.asarray(value, dtype=complex))
    except (TypeError, ValueError):
        raise ShapeError(f"{name}: cannot be read as an array of poles") from None
    if z.shape == (1,):
        z = np.full(count, z[0])
    if z.shape != (count,):
        raise ShapeError(f"{name}: expected {count} poles or one common pole, got shape {z.shape}")
    if not np.all(np.isfinite(z)):
        raise NonFiniteError(f"{name}: contains NaN or infinity")
    if discrete and np.any(np.abs(z) >= 1.0):
        raise ParameterError(f"{name}: discrete poles must lie inside the unit circle, got {z}")
    if not discrete and np.any(z.real >= 0.0):
        raise ParameterError(f"{name}: continuous poles must have negative real parts, got {z}")
    return z


def observability_matrix(A: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Stack ``[C; C·A; …; C·A^(n−1)]``."""
    rows = [C]
    for _ in range(A.shape[0] - 1):
        rows.append(rows[-1] @ A)
    return np.vstack(rows)


def numerical_rank(M: np.ndarray) -> int:
    """Rank of ``M`` with singular values below ``RANK_RTOL·σ_max`` counted as zero."""
    s = np.linalg.svd(M, compute_uv=False)
    if s.size == 0 or s[0] == 0.0:
        return 0
    return int(np.sum(s > RANK_RTOL * s[0]))


def real_polynomial(poles: np.ndarray) -> np.ndarray:
    """Monic characteristic polynomial ``∏(λ − p_i)`` with real coefficients (highest first).

    Raises
    ------
    ParameterError
        If the poles are not closed under complex conjugation.
    """
    coeffs = np.poly(poles)
    scale = max(1.0, float(np.max(np.abs(coeffs))))
    if np.max(np.abs(np.imag(coeffs))) > 1e-9 * scale:
        raise ParameterError(f"poles: complex poles must come in conjugate pairs, got {poles}")
    return np.real(coeffs)


def place_observer(A: np.ndarray, C: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Observer gain ``L`` with ``eig(A − L·C) = poles`` (the design rule of 3.30 / 4.25).

    If C has rank one (a single output), Ackermann's formula ``L = φ(A)·O⁻¹·e_n`` is used,
    with φ the desired characteristic polynomial and O the observability matrix, because
    it places poles of any multiplicity (the common triple pole of 4.34);
    ``scipy.signal.place_poles`` cannot place a pole more often than rank(C). Otherwise
    ``place_poles`` is applied to the dual pair (Aᵀ, Cᵀ).

    Parameters
    ----------
    A : numpy.ndarray, shape (n, n)
    C : numpy.ndarray, shape (p, n)
    poles : numpy.ndarray, shape (n,)
        Desired eigenvalues of ``A − L·C``.

    Returns
    -------
    numpy.ndarray, shape (n, p)
    """
    n = A.shape[0]
    # Work on an orthonormal basis of C's row space, so redundant outputs do not break
    # place_poles: with C = U·Σ·Vᵀ, L_r placing (A, V_rᵀ) gives L = L_r·Σ_r⁻¹·U_rᵀ.
    U, sv, Vh = np.linalg.svd(C, full_matrices=False)
    r = numerical_rank(C)
    C_r = Vh[:r]
    to_outputs = (U[:, :r] / sv[:r]).T
    if r == 1:
        phi_A = np.zeros_like(A)
        for c in real_polynomial(poles):
            phi_A = phi_A @ A + c * np.eye(n)
        e_n = np.zeros(n)
        e_n[-1] = 1.0
        L_r = (phi_A @ np.linalg.solve(observability_matrix(A, C_r), e_n)).reshape(n, 1)
    else:
        try:
            import scipy.signal  # deferred: heavy, and needed only for multi-output placement

            result = scipy.signal.place_poles(A.T, C_r.T, poles)
        except ValueError as exc:
            raise ParameterError(f"poles: pole placement failed ({exc})") from None
        L_r = np.asarray(result.gain_matrix, dtype=float).T
    L = L_r @ to_outputs
    # A nearly unobservable pair passes the rank test but yields huge gains that miss the
    # poles: check the placed characteristic polynomial against the requested one.
    want = real_polynomial(poles)
    got = np.poly(A - L @ C).real
    err = np.max(np.abs(got - want)) / max(1.0, np.max(np.abs(want)))
    if not err <= 1e-6:
        raise ObservabilityError(
            f"poles: the pair (A, C) is too poorly observable to place {np.round(poles, 6)} "
            f"(characteristic polynomial off by {err:.2g} relative, gain norm "
            f"{np.linalg.norm(L):.3g})"
        )
    return L


class DiscreteLuenberger:
    """Discrete Luenberger observer in prediction (4.24) or current (4.26–4.27) form.

    ``update(y(k), u(k−1))`` is called once per sample with the newest measurement and
    the input applied during the previous sample period. It first forms the prior
    ``x̂(k|k−1) = A·x̂(k−1) + B·u(k−1) [+ L·(y(k−1) − C·x̂(k−1|k−2)) in prediction form]``
    and then returns

    * current form: ``x̂(k|k) = x̂(k|k−1) + L·(y(k) − C·x̂(k|k−1))`` (4.26–4.27), error
      dynamics ``A − L·C·A`` (4.28);
    * prediction form: ``x̂(k|k−1)``, which uses measurements up to ``y(k−1)`` only; y(k)
      is kept for the next call (3.28, 4.24), error dynamics ``A − L·C`` (3.30, 4.25).

    On the first call after construction or :meth:`reset` there is no previous sample:
    the prior is the initial estimate and ``u_prev`` is only validated.
    """

    def __init__(
        self,
        A: np.ndarray,
        B: np.ndarray,
        C: np.ndarray,
        L: np.ndarray,
        form: Form,
        x0: object | None,
    ) -> None:
        self._A, self._B, self._C, self._L = A, B, C, L
        self._form = form
        # One product per update: x̂⁺ = (I − L·C)·(A·x̂ + B·u) + L·y (current form) or
        # x̂⁺ = A·x̂ + B·u + L·(last innovation) (prediction form), on [x̂; u; y or innovation].
        K = np.eye(A.shape[0]) - L @ C if form == "current" else np.eye(A.shape[0])
        self._fused = np.hstack([K @ A, K @ B, L])
        self._x0 = np.zeros(A.shape[0]) if x0 is None else vector(x0, "x0", A.shape[0])
        # The estimate and the last innovation, updated in place (see :meth:`kernel_state`).
        self._x = np.empty(A.shape[0])
        self._innovation = np.zeros(C.shape[0])
        self.reset()

    @property
    def form(self) -> Form:
        """``"current"`` (4.26–4.27) or ``"prediction"`` (4.24)."""
        return self._form

    @property
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copies of the observer's model ``(A, B, C)``."""
        return self._A.copy(), self._B.copy(), self._C.copy()

    @property
    def error_matrix(self) -> np.ndarray:
        """Estimation-error transition matrix: ``A − L·C·A`` (4.28) or ``A − L·C`` (4.25)."""
        LC = self._L @ self._C
        return self._A - LC @ self._A if self._form == "current" else self._A - LC

    @property
    def gain(self) -> np.ndarray:
        """Observer gain L of the update equations, shape (n, p)."""
        return self._L.copy()

    @property
    def estimate(self) -> np.ndarray:
        """Copy of the latest full estimate x̂."""
        return self._x.copy()

    @property
    def initial_estimate(self) -> np.ndarray:
        """Copy of the estimate :meth:`reset` restarts from by default."""
        return self._x0.copy()

    def reset(self, x0: object | None = None) -> None:
        """Restart from ``x0`` (default: the initial estimate given at construction)."""
        self._x[:] = self._x0 if x0 is None else vector(x0, "x0", self._A.shape[0])
        self._primed = False  # no update since the start: no previous sample

    @property
    def primed(self) -> bool:
        """Whether an update ran since the start or the last :meth:`reset` (the next one
        then forms its prior from the previous sample)."""
        return self._primed

    def kernel_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
        """``(fused, x̂, innovation, C, current)`` for a compiled caller that runs the
        primed update itself (:func:`fused_update`): the estimate and the innovation are
        the observer's own arrays, updated in place, valid for the observer's lifetime."""
        return self._fused, self._x, self._innovation, self._C, self._form == "current"

    def update(self, y: object, u_prev: object) -> np.ndarray:
        """Process the measurement ``y(k)`` and the previous input ``u(k−1)``.

        Returns
        -------
        numpy.ndarray
            Copy of the new estimate (see the class docstring for which one each form gives).

        Raises
        ------
        NonFiniteError, ShapeError
            If ``y`` or ``u_prev`` contains NaN/inf or has the wrong length.
        """
        return self.update_unchecked(
            vector(y, "y", self._C.shape[0]), vector(u_prev, "u_prev", self._B.shape[1])
        )

    def update_unchecked(self, y: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """:meth:`update` without validation, for a hot loop that passes finite float
        arrays of the right lengths (``y`` (p,), ``u_prev`` (m,))."""
        if not self._primed:  # the first update: the prior is the estimate
            self._primed = True
            self._innovation[:] = y - self._C @ self._x
            if self._form == "current":
                self._x += self._L @ self._innovation
        else:
            fused_update(*self.kernel_state(), u_prev, y)
        return self._x.copy()


@numba.njit(cache=True)
def fused_update(
    fused: np.ndarray,
    x: np.ndarray,
    innovation: np.ndarray,
    C: np.ndarray,
    current: bool,
    u: np.ndarray,
    y: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """A primed observer update in place, one product (see :class:`DiscreteLuenberger`).

    Current form (4.26–4.27): ``x̂ ← fused·[x̂; u; y]`` with
    ``fused = [(I − LC)A, (I − LC)B, L]``. Prediction form (4.24):
    ``x̂ ← fused·[x̂; u; innovation]`` with ``fused = [A, B, L]``, then
    ``innovation ← y − C·x̂``.
    """
    n, m = x.shape[0], u.shape[0]
    last = y if current else innovation
    new = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += fused[i, j] * x[j]
        for j in range(m):
            acc += fused[i, n + j] * u[j]
        for j in range(last.shape[0]):
            acc += fused[i, n + m + j] * last[j]
        new[i] = acc
    x[:] = new
    if not current:
        for i in range(y.shape[0]):
            acc = 0.0
            for j in range(n):
                acc += C[i, j] * x[j]
            innovation[i] = y[i] - acc


def _fmt(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{c:.3g}" for c in v) + "]"


def check_augmented_observable(A: np.ndarray, E: np.ndarray, C: np.ndarray) -> None:
    """Raise ObservabilityError unless the augmented pair of (3.27) is observable.

    The augmented matrix ``[[A, E], [0, I]]`` has the eigenvalues of A plus the disturbance
    eigenvalue 1. By the PBH test the pair is observable exactly when (A, C) is observable
    and ``[[A − I, E], [C, 0]]`` has full column rank; a null vector ``(x, d)`` of that
    matrix is a constant disturbance d whose steady-state effect x is invisible in y.
    """
    n, nd = E.shape
    p = C.shape[0]
    M = np.block([[A - np.eye(n), E], [C, np.zeros((p, nd))]])
    null = np.linalg.svd(M)[2][numerical_rank(M) :]
    if null.size:
        # Report the lost direction with the largest disturbance part, if there is one.
        v = max(null, key=lambda w: float(np.linalg.norm(w[n:])))
        x_part, d_part = v[:n], v[n:]
        d_norm = float(np.linalg.norm(d_part))
        if d_norm > 1e-6:
            d_dir = d_part / d_norm
            hint = (
                f" ({nd} disturbances need at least {nd} independent outputs; C has {p} rows)"
                if nd > p
                else ""
            )
            raise ObservabilityError(
                f"the disturbance direction d ∝ {_fmt(d_dir)} (entering as E·d ∝ "
                f"{_fmt(E @ d_dir)}) cannot be seen from y = C·x: its only effect is the "
                f"steady-state offset x = {_fmt(x_part / d_norm)}, which C does not "
                f"measure{hint}; choose another E or measure more outputs"
            )
        raise ObservabilityError(
            f"the state mode x ∝ {_fmt(x_part)} at eigenvalue 1 of A is not observable from C"
        )
    rank = numerical_rank(observability_matrix(A, C))
    if rank < n:
        raise ObservabilityError(
            f"(A, C) is not observable: the observability matrix has rank {rank} < {n}"
        )


def augmented_model(
    A: object, B: object, C: object, E: object | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Validate a discrete model and augment it with a constant disturbance (3.25–3.27).

    ``x(k+1) = A·x(k) + B·u(k) + E·d(k)``, ``d(k+1) = d(k)``, ``y = C·x`` becomes::

        x_a = [x; d],  A_a = [[A, E], [0, I]],  B_a = [B; 0],  C_a = [C, 0]     (3.27)

    Parameters
    ----------
    A, B, C : array_like, shapes (n, n), (n, m), (p, n)
    E : array_like, shape (n, nd), or None
        Disturbance direction; the identity (3.27) if None.

    Returns
    -------
    A_a, B_a, C_a : numpy.ndarray
    n : int
        Number of physical states (the disturbance occupies ``x_a[n:]``).

    Raises
    ------
    ShapeError, NonFiniteError
        For inconsistent or non-finite matrices.
    ObservabilityError
        If the augmented pair is unobservable (:func:`check_augmented_observable`).
    """
    A = square_matrix(A, "A")
    n = A.shape[0]
    B = as_array(B, "B", (n, None))
    C = as_array(C, "C", (None, n))
    E = np.eye(n) if E is None else as_array(E, "E", (n, None))
    nd = E.shape[1]
    check_augmented_observable(A, E, C)
    A_a = np.block([[A, E], [np.zeros((nd, n)), np.eye(nd)]])
    B_a = np.vstack([B, np.zeros((nd, B.shape[1]))])
    C_a = np.hstack([C, np.zeros((C.shape[0], nd))])
    return A_a, B_a, C_a, n


class AugmentedObserver(DiscreteLuenberger):
    """A :class:`DiscreteLuenberger` of the augmented state ``x_a = [x; d]`` (3.27).

    Adds the views :attr:`state` (``x̂``) and :attr:`disturbance` (``d̂``) of the estimate;
    the gain design is the subclass's.
    """

    def __init__(
        self,
        A_a: np.ndarray,
        B_a: np.ndarray,
        C_a: np.ndarray,
        L: np.ndarray,
        form: Form,
        x0: object | None,
        n_states: int,
    ) -> None:
        super().__init__(A_a, B_a, C_a, L, form, x0)
        self._n = n_states

    @property
    def state(self) -> np.ndarray:
        """Latest state estimate x̂, shape (n,)."""
        return self._x[: self._n].copy()

    @property
    def disturbance(self) -> np.ndarray:
        """Latest disturbance estimate d̂, shape (nd,)."""
        return self._x[self._n :].copy()
