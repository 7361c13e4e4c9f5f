"""Luenberger observer of a constant disturbance (thesis Section 3.5, 3.25–3.30)."""

from __future__ import annotations

import numpy as np

from quadmpc._validate import as_array, positive
from quadmpc.errors import ObservabilityError, ParameterError, ShapeError
from quadmpc.estimation._observer import (
    DiscreteLuenberger,
    Form,
    check_form,
    numerical_rank,
    observability_matrix,
    place_observer,
    pole_array,
)


def _fmt(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{c:.3g}" for c in v) + "]"


def _check_augmented_observable(A: np.ndarray, E: np.ndarray, C: np.ndarray) -> None:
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


class DisturbanceObserver(DiscreteLuenberger):
    """Luenberger observer of the state and a constant disturbance (3.25–3.30).

    The discrete model ``x(k+1) = A·x(k) + B·u(k) + E·d``, ``y = C·x`` (3.25 with the
    zero-mean part dropped) is augmented with ``d(k+1) = d(k)`` (3.26)::

        x_a = [x; d],  A_a = [[A, E], [0, I]],  B_a = [B; 0],  C_a = [C, 0]     (3.27)

    and observed by ``x̂_a(k+1) = A_a·x̂_a(k) + B_a·u(k) + L·(y(k) − C_a·x̂_a(k))`` (3.28),
    whose error obeys ``x̃_a(k+1) = (A_a − L·C_a)·x̃_a(k)`` (3.30). ``E = I`` is the thesis'
    choice (3.27, one disturbance per state); ``E = B`` models input disturbances. The
    gain L places the eigenvalues of the error matrix. With ``form="current"`` the filtered
    variant of (4.26–4.27) is used instead (error matrix ``A_a − L·C_a·A_a``).

    Parameters
    ----------
    A : array_like, shape (n, n)
        Discrete state matrix.
    B : array_like, shape (n, m)
        Discrete input matrix.
    C : array_like, shape (p, n)
        Output matrix.
    E : array_like, shape (n, nd), optional
        Direction in which d enters the state equation; the identity (3.27) by default.
    poles : array_like, shape (n + nd,), or float, optional
        Desired discrete eigenvalues of the error matrix (inside the unit circle); one
        number is a common pole. A pole may repeat any number of times if C has rank one
        (Ackermann's formula), at most rank(C) times otherwise (``place_poles``).
    bandwidth : float, optional
        Alternative to ``poles``: an observer bandwidth ω (rad/s), which needs ``Ts``. The
        poles are ``exp(−ω·(1 + i/(n + nd))·Ts)``, i = 0 … n + nd − 1: distinct, so that
        :func:`scipy.signal.place_poles` can place them with any number of outputs.
    Ts : float, optional
        Sample time (s) for ``bandwidth``.
    form : {"prediction", "current"}
        Observer form; the thesis' (3.28) is the prediction form (default).
    x0 : array_like, shape (n + nd,), optional
        Initial estimate ``[x̂; d̂]`` (zeros by default).

    Raises
    ------
    ObservabilityError
        If the augmented pair is unobservable; the message names the disturbance direction
        that cannot be seen.
    ParameterError, ShapeError
        For inconsistent shapes, poles outside the unit circle, or a missing/double gain
        specification.
    """

    def __init__(
        self,
        A: object,
        B: object,
        C: object,
        E: object | None = None,
        *,
        poles: object | None = None,
        bandwidth: float | None = None,
        Ts: float | None = None,
        form: Form = "prediction",
        x0: object | None = None,
    ) -> None:
        A = as_array(A, "A", (None, None))
        n = A.shape[0]
        if A.shape != (n, n):
            raise ShapeError(f"A: expected a square matrix, got {A.shape}")
        B = as_array(B, "B", (n, None))
        C = as_array(C, "C", (None, n))
        E = np.eye(n) if E is None else as_array(E, "E", (n, None))
        nd = E.shape[1]
        form = check_form(form)
        _check_augmented_observable(A, E, C)
        na = n + nd
        A_a = np.block([[A, E], [np.zeros((nd, n)), np.eye(nd)]])
        B_a = np.vstack([B, np.zeros((nd, B.shape[1]))])
        C_a = np.hstack([C, np.zeros((C.shape[0], nd))])
        if form == "current" and numerical_rank(A_a) < na:
            raise ObservabilityError(
                "form='current' needs an invertible A: its error matrix A_a − L·C_a·A_a "
                "cannot move the eigenvalue 0 of A; use form='prediction'"
            )
        z = self._poles(na, poles, bandwidth, Ts)
        L = place_observer(A_a, C_a @ A_a if form == "current" else C_a, z)
        super().__init__(A_a, B_a, C_a, L, form, x0)
        self._n = n
        self._poles_z = z

    @staticmethod
    def _poles(
        na: int, poles: object | None, bandwidth: float | None, Ts: float | None
    ) -> np.ndarray:
        if (poles is None) == (bandwidth is None):
            raise ParameterError("give exactly one of poles or bandwidth")
        if bandwidth is not None:
            if Ts is None:
                raise ParameterError("bandwidth: needs the sample time Ts")
            omega = positive(bandwidth, "bandwidth")
            return np.exp(-omega * (1.0 + np.arange(na) / na) * positive(Ts, "Ts"))
        return pole_array(poles, "poles", na, discrete=True)

    @property
    def poles(self) -> np.ndarray:
        """Desired eigenvalues of the error matrix."""
        return self._poles_z.copy()

    @property
    def gain(self) -> np.ndarray:
        """Observer gain L, shape (n + nd, p)."""
        return self._L.copy()

    @property
    def state(self) -> np.ndarray:
        """Latest state estimate x̂, shape (n,)."""
        return self._x[: self._n].copy()

    @property
    def disturbance(self) -> np.ndarray:
        """Latest disturbance estimate d̂, shape (nd,)."""
        return self._x[self._n :].copy()
