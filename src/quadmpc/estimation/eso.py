"""Linear extended state observers (thesis 4.2–4.4, 4.17–4.18, 4.24–4.34, 4.35–4.39).

An n-th order plant ``y⁽ⁿ⁾ = f + b0·u`` (4.1) is written as a chain of n integrators
extended by the *total disturbance* f as an extra state (4.2–4.3)::

    x = [y, ẏ, …, y⁽ⁿ⁻¹⁾, f],  ẋ = A·x + B·u + E·ḟ,  y = C·x

with ones on the first superdiagonal of A, ``B = b0·e_n`` and ``C = e_1``. The estimate of
the last state, f̂, is in units of the n-th output derivative — an acceleration for the
thesis' second-order channels (m/s² for z, rad/s² for the angles).

Known linear damping (beyond the thesis)
----------------------------------------
The discrete ESO accepts a known damping ``drag`` on the highest derivative,
``y⁽ⁿ⁾ = −drag·y⁽ⁿ⁻¹⁾ + f + b0·u`` (``A[n−1, n−1] = −drag``): for a translational channel
with linear drag force −c·v, ``drag = c/m`` (1/s), the term the MPC models carry as
``A[1, 1] = −c/m``. Without it the ESO's f̂ contains ``−(c/m)·v``, which an MPC whose model
already has the drag subtracts a second time.

Velocity ESO
------------
For a translational channel whose velocity is measured, the ESO of order n = 1 on the
*measured velocity* — ``x̂ = [v, f]``, ``v̇ = −drag·v + b0·u + f``, ``y = v`` — estimates f
without differentiating position twice: its f̂ responds to velocity noise like a first
derivative (noise std ∝ ω^1.5) where the thesis' position ESO responds to position noise
like a second derivative (∝ ω^2.5). ``DiscreteESO(1, b0, Ts, s_eso=…, drag=c/m)`` is that
observer; a measured position adds little to it (f acts on v̇ directly), and fusing both
measurements optimally is the Kalman filter's job
(:meth:`quadmpc.estimation.DisturbanceKalmanFilter.for_channel`).

Relation to the MPC's additive disturbance (3.25, 4.38)
-------------------------------------------------------
The MPC's inner loops predict the n physical states with ``x(k+1) = A_i·x(k) + B_i·u(k) + d``
where d is a per-step *increment* of the states, not an acceleration. A total disturbance f
held constant over one sample period moves the n physical states by exactly the last
column of the ESO's own discrete matrix, ``d = A_d[:n, n]·f`` — ``[Ts²/2, Ts]·f`` for n = 2,
which is also ``B_i·f/b``. :meth:`DiscreteESO.state_disturbance` returns that d. Two
caveats for the user wiring both together: the ESO must be fed the same input variable
the MPC model uses (thrust deviation or total thrust), and any acceleration the MPC model
already contains (for example the gravity term of an altitude model in absolute thrust)
must be subtracted from f̂ before the conversion, or it is counted twice.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from quadmpc._validate import as_array, positive
from quadmpc.errors import ParameterError
from quadmpc.estimation._observer import (
    DiscreteLuenberger,
    Form,
    check_form,
    input_gain,
    place_observer,
    pole_array,
    real_polynomial,
)
from quadmpc.model.linearize import zoh
from quadmpc.model.params import QuadParams

# Thesis 4.22: a critically damped double pole at −6/T_r settles to 2 % in about T_r.
_SETTLING_FACTOR = 6.0


def settling_time_pole(T_r: float) -> float:
    """Closed-loop pole ``s_CL = −6/T_r`` for a 2 % settling time ``T_r`` (4.22, 4.23).

    Raises
    ------
    ParameterError
        If ``T_r`` is not finite and positive.
    """
    return -_SETTLING_FACTOR / positive(T_r, "T_r")


def _order(order: int) -> int:
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 1:
        raise ParameterError(f"order: expected an integer ≥ 1, got {order!r}")
    return int(order)


def eso_model(
    order: int, b0: float, drag: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous ESO model ``(A, B, C)`` of order n, dimension n + 1 (4.2–4.3, 4.15–4.16).

    Parameters
    ----------
    order : int
        Plant order n ≥ 1.
    b0 : float
        Known (estimated) input gain, non-zero.
    drag : float
        Known damping of the highest derivative (1/s), ``A[n−1, n−1] = −drag``; zero in
        the thesis (see the module docstring).
    """
    n = _order(order)
    A = np.eye(n + 1, k=1)
    A[n - 1, n - 1] = -positive(drag, "drag", allow_zero=True)
    B = np.zeros((n + 1, 1))
    B[n - 1, 0] = input_gain(b0, "b0")
    C = np.zeros((1, n + 1))
    C[0, 0] = 1.0
    return A, B, C


def eso_gains(order: int, poles: float | Sequence[float] | np.ndarray) -> np.ndarray:
    """Continuous ESO gains β placing the eigenvalues of ``A − β·C`` (4.4, 4.18).

    For the chain of integrators ``det(sI − (A − β·C)) = s^(n+1) + β_1·s^n + … + β_(n+1)``,
    so β are the coefficients of ``∏(s − s_i)``; a common pole s gives
    ``β_i = binom(n+1, i)·(−s)^i`` — ``[−3s, 3s², −s³]`` for n = 2 (Section 4.3.5).

    Parameters
    ----------
    order : int
        Plant order n.
    poles : float or sequence of n + 1 floats
        Common pole s_ESO or all n + 1 poles (open left half-plane).

    Returns
    -------
    numpy.ndarray, shape (n + 1,)
    """
    n = _order(order)
    return real_polynomial(pole_array(poles, "poles", n + 1, discrete=False))[1:]


def discrete_eso_model(
    order: int, b0: float, Ts: float, drag: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ZOH-discretized ESO model ``(A_d, B_d, C_d)`` (4.31–4.32).

    For n = 2 without drag: ``A_d = [[1, Ts, Ts²/2], [0, 1, Ts], [0, 0, 1]]``,
    ``B_d = [b0·Ts²/2, b0·Ts, 0]ᵀ``, ``C_d = C`` and ``D_d = 0``. ``drag`` as in
    :func:`eso_model`.
    """
    A, B, C = eso_model(order, b0, drag)
    Ad, Bd = zoh(A, B, positive(Ts, "Ts"))
    return Ad, Bd, C


def discrete_eso_gains_closed_form(z_eso: float, Ts: float) -> np.ndarray:
    """Closed-form current-form gains for n = 2 and a common z-pole (4.34).

    ``β_1 = 1 − z³``, ``β_2 = 3/(2·Ts)·(1 − z)²·(1 + z)``, ``β_3 = (1 − z)³/Ts²`` make
    ``det(zI − (A_d − β·C_d·A_d)) = (z − z_ESO)³`` (4.33).

    Parameters
    ----------
    z_eso : float
        Common discrete pole, ``exp(s_ESO·Ts)``, real in (−1, 1).
    Ts : float
        Sample time (s), positive.
    """
    z = float(np.real(pole_array(z_eso, "z_eso", 1, discrete=True)[0]))
    Ts = positive(Ts, "Ts")
    return np.array([1.0 - z**3, 1.5 / Ts * (1.0 - z) ** 2 * (1.0 + z), (1.0 - z) ** 3 / Ts**2])


def discrete_eso_gains(
    order: int,
    Ts: float,
    z_poles: float | Sequence[complex] | np.ndarray,
    form: Form = "current",
    drag: float = 0.0,
) -> np.ndarray:
    """Discrete ESO gains by numeric placement, any order (4.25, 4.28).

    The gain places the eigenvalues of ``A_d − β·C_d·A_d`` (current form) or
    ``A_d − β·C_d`` (prediction form) at ``z_poles``; the current form is a prediction
    observer of the pair ``(A_d, C_d·A_d)``. Ackermann's formula is used, so a common pole
    of multiplicity n + 1 is placed exactly (:func:`scipy.signal.place_poles` cannot place a
    pole more often than the number of outputs). The gains do not depend on b0; they do
    depend on ``drag`` (as in :func:`eso_model`).

    Returns
    -------
    numpy.ndarray, shape (n + 1,)
    """
    n = _order(order)
    Ad, _, Cd = discrete_eso_model(n, 1.0, Ts, drag)
    z = pole_array(z_poles, "z_poles", n + 1, discrete=True)
    C_eff = Cd @ Ad if check_form(form) == "current" else Cd
    return place_observer(Ad, C_eff, z)[:, 0]


class ESO:
    """Continuous linear extended state observer (4.4, 4.17–4.18).

    ``dx̂/dt = A·x̂ + B·u + β·(y − C·x̂)``; the error obeys ``ė = (A − β·C)·e`` when f is
    constant. The object holds no state: :meth:`derivative` is meant for the integrator of
    a simulation that carries x̂ alongside the plant state.

    Parameters
    ----------
    order : int
        Plant order n (the observer has n + 1 states).
    b0 : float
        Known input gain, non-zero.
    poles : float or sequence of n + 1 floats
        Common observer pole s_ESO (4.23) or all n + 1 poles, negative real parts.
    """

    def __init__(self, order: int, b0: float, poles: float | Sequence[float]) -> None:
        self._A, self._B, self._C = eso_model(order, b0)
        self._n = _order(order)
        self._b0 = input_gain(b0, "b0")
        self._poles = pole_array(poles, "poles", self._n + 1, discrete=False)
        self._beta = eso_gains(self._n, self._poles)

    @property
    def order(self) -> int:
        """Plant order n."""
        return self._n

    @property
    def b0(self) -> float:
        """Known input gain."""
        return self._b0

    @property
    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A − β·C``."""
        return self._poles.copy()

    @property
    def gains(self) -> np.ndarray:
        """Observer gains β, shape (n + 1,)."""
        return self._beta.copy()

    @property
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copies of ``(A, B, C)`` of (4.3)."""
        return self._A.copy(), self._B.copy(), self._C.copy()

    @property
    def error_matrix(self) -> np.ndarray:
        """``A − β·C`` (4.18)."""
        return self._A - np.outer(self._beta, self._C[0])

    def derivative(self, xhat: np.ndarray, y: float, u: float) -> np.ndarray:
        """Right-hand side of (4.17): ``A·x̂ + B·u + β·(y − x̂_1)``.

        Parameters
        ----------
        xhat : numpy.ndarray, shape (n + 1,)
            Current estimate ``[ŷ, …, ŷ⁽ⁿ⁻¹⁾, f̂]``.
        y : float
            Measured output.
        u : float
            Input applied to the plant (the saturated one, if the actuator saturates).
        """
        dx = np.empty(self._n + 1)
        dx[:-1] = xhat[1:]
        dx[-1] = 0.0
        dx[self._n - 1] += self._b0 * u
        return dx + self._beta * (y - xhat[0])


class DiscreteESO(DiscreteLuenberger):
    """Discrete linear ESO on the ZOH model (4.24–4.34).

    ``order=2`` fed the measured position (angle) is the thesis' observer; ``order=1`` fed
    the measured velocity (rate) is the velocity ESO of the module docstring.

    Parameters
    ----------
    order : int
        Plant order n (the observer has n + 1 states).
    b0 : float
        Known input gain, non-zero.
    Ts : float
        Sample time (s), positive.
    s_eso : float or sequence of n + 1 floats, optional
        Desired continuous poles, mapped to ``z = exp(s·Ts)`` (Section 4.5.3).
    z_poles : float or sequence of n + 1 values, optional
        Alternatively, the desired discrete poles directly.
    form : {"current", "prediction"}
        Current/correction form (4.26–4.27, default, as used in 4.35) or prediction form
        (4.24). See :class:`~quadmpc.estimation._observer.DiscreteLuenberger` for the exact
        meaning of :meth:`update` in each form.
    x0 : array_like, shape (n + 1,), optional
        Initial estimate (zeros by default).
    drag : float
        Known damping of y⁽ⁿ⁻¹⁾ (1/s), e.g. c/m of a translational channel (module
        docstring); zero in the thesis.

    Notes
    -----
    The gains come from the closed form (4.34) for n = 2, the current form, a common pole
    and no drag, and from numeric placement (:func:`discrete_eso_gains`) otherwise; the two
    agree where both apply.
    """

    def __init__(
        self,
        order: int,
        b0: float,
        Ts: float,
        *,
        s_eso: float | Sequence[float] | None = None,
        z_poles: float | Sequence[complex] | None = None,
        form: Form = "current",
        x0: object | None = None,
        drag: float = 0.0,
    ) -> None:
        n = _order(order)
        drag = positive(drag, "drag", allow_zero=True)
        Ts = positive(Ts, "Ts")
        form = check_form(form)
        if (s_eso is None) == (z_poles is None):
            raise ParameterError("give exactly one of s_eso or z_poles")
        if s_eso is None:
            z = pole_array(z_poles, "z_poles", n + 1, discrete=True)
        else:
            s = pole_array(s_eso, "s_eso", n + 1, discrete=False)
            z = pole_array(np.exp(s * Ts), "z_poles", n + 1, discrete=True)
        closed_form = n == 2 and form == "current" and drag == 0.0
        if closed_form and np.all(z == z[0]) and z[0].imag == 0.0:
            beta = discrete_eso_gains_closed_form(z[0].real, Ts)
        else:
            beta = discrete_eso_gains(n, Ts, z, form, drag)
        Ad, Bd, Cd = discrete_eso_model(n, b0, Ts, drag)
        super().__init__(Ad, Bd, Cd, beta.reshape(-1, 1), form, x0)
        self._n, self._b0, self._Ts, self._z, self._drag = n, input_gain(b0, "b0"), Ts, z, drag

    @property
    def order(self) -> int:
        """Plant order n."""
        return self._n

    @property
    def b0(self) -> float:
        """Known input gain."""
        return self._b0

    @property
    def Ts(self) -> float:
        """Sample time (s)."""
        return self._Ts

    @property
    def drag(self) -> float:
        """Known damping of y⁽ⁿ⁻¹⁾ in the observer's model (1/s)."""
        return self._drag

    @property
    def z_poles(self) -> np.ndarray:
        """Desired eigenvalues of the error matrix."""
        return self._z.copy()

    @property
    def gains(self) -> np.ndarray:
        """Observer gains β_c or β_p, shape (n + 1,)."""
        return self._L[:, 0].copy()

    @property
    def state(self) -> np.ndarray:
        """Latest estimate of ``[y, ẏ, …, y⁽ⁿ⁻¹⁾]``."""
        return self._x[: self._n].copy()

    @property
    def disturbance(self) -> float:
        """Latest total-disturbance estimate f̂ (units of y⁽ⁿ⁾, e.g. m/s² or rad/s²)."""
        return float(self._x[self._n])

    def update(self, y: object, u_prev: object) -> np.ndarray:
        """Process ``y(k)`` and the input applied during the previous period, ``u(k−1)``.

        With saturating actuators pass the *applied* (saturated) input, so the observer's
        model stays consistent with the plant (no observer windup).

        Returns
        -------
        numpy.ndarray, shape (n + 1,)
            The estimate ``[ŷ, …, ŷ⁽ⁿ⁻¹⁾, f̂]``.
        """
        return super().update(y, u_prev)

    def state_disturbance(self, known_acceleration: float = 0.0) -> np.ndarray:
        """The MPC's per-step additive disturbance d of (3.25)/(4.38) for the n states.

        ``d = A_d[:n, n]·(f̂ − known_acceleration)`` — ``[Ts²/2, Ts]·f̂`` for n = 2 without
        drag — the increment a total disturbance held over one sample period adds to the
        physical states (see the module docstring).

        Parameters
        ----------
        known_acceleration : float
            Part of f̂ that the MPC's model already contains (e.g. its affine gravity term,
            in units of y⁽ⁿ⁾), removed before the conversion.
        """
        known = float(as_array(known_acceleration, "known_acceleration", ()))
        return self._A[: self._n, self._n] * (self.disturbance - known)


_THESIS_CHANNELS = ("z", "phi", "theta", "psi")


def thesis_quadrotor_esos(
    params: QuadParams,
    Ts: float = 0.01,
    T_r: float = 2.0,
    k_eso: float = 5.0,
    form: Form = "current",
) -> dict[str, DiscreteESO]:
    """The four second-order discrete ESOs of the thesis' MPC + ESO design (4.35–4.39).

    One observer per channel z, φ, θ, ψ with ``b = 1/m, 1/Ix, 1/Iy, 1/Iz`` (the channel's
    input is the thrust F in N or the torque τ in N·m), common pole
    ``s_ESO = k_ESO·s_CL``, ``s_CL = −6/T_r`` (4.22–4.23), ``z_ESO = exp(s_ESO·Ts)`` and the
    gains (4.34). The thesis values are Ts = 0.01 s, T_r = 2 s, k_ESO = 5.

    Returns
    -------
    dict of str to DiscreteESO
        Keyed ``"z"``, ``"phi"``, ``"theta"``, ``"psi"``.
    """
    k_eso = positive(k_eso, "k_eso")
    s_eso = k_eso * settling_time_pole(T_r)
    b = (1.0 / params.mass, 1.0 / params.Ix, 1.0 / params.Iy, 1.0 / params.Iz)
    return {
        name: DiscreteESO(2, b_i, Ts, s_eso=s_eso, form=form)
        for name, b_i in zip(_THESIS_CHANNELS, b, strict=True)
    }
