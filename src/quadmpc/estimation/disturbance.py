"""Luenberger observer of a constant disturbance (thesis Section 3.5, 3.25–3.30)."""

from __future__ import annotations

import numpy as np

from quadmpc._validate import positive
from quadmpc.errors import ObservabilityError, ParameterError
from quadmpc.estimation._observer import (
    AugmentedObserver,
    Form,
    augmented_model,
    check_form,
    numerical_rank,
    place_observer,
    pole_array,
)


class DisturbanceObserver(AugmentedObserver):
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
        form = check_form(form)
        A_a, B_a, C_a, n = augmented_model(A, B, C, E)
        na = A_a.shape[0]
        if form == "current" and numerical_rank(A_a) < na:
            raise ObservabilityError(
                "form='current' needs an invertible A: its error matrix A_a − L·C_a·A_a "
                "cannot move the eigenvalue 0 of A; use form='prediction'"
            )
        z = self._poles(na, poles, bandwidth, Ts)
        L = place_observer(A_a, C_a @ A_a if form == "current" else C_a, z)
        super().__init__(A_a, B_a, C_a, L, form, x0, n)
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
