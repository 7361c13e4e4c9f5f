"""Steady-state Kalman filter of a disturbance-augmented linear model.

The thesis' Luenberger observer (Section 3.5) augments the prediction model with a constant
disturbance, ``d(k+1) = d(k)`` (3.26–3.27), and places the error poles by hand (3.30). Here
the disturbance is a random walk and the gain is the minimum-variance one::

    x(k+1) = A·x(k) + B·u(k) + E·d(k) + w_x(k)
    d(k+1) = d(k) + w_d(k)                          w = [w_x; w_d] ~ N(0, W)
    y(k)   = C·x(k) + v(k)                          v ~ N(0, R)

with w, v white and mutually independent. The steady-state prior covariance P solves the
filter algebraic Riccati equation ``P = A_a·P·A_aᵀ − A_a·P·C_aᵀ·(C_a·P·C_aᵀ + R)⁻¹·C_a·P·A_aᵀ
+ W`` and ``K = P·C_aᵀ·(C_a·P·C_aᵀ + R)⁻¹`` is the filter gain (Simon 2006, *Optimal State
Estimation*, Sec. 7.3; Anderson & Moore 1979, *Optimal Filtering*, Ch. 4). The update
equations are those of :class:`~quadmpc.estimation.DiscreteLuenberger`: the current form
with ``L = K`` is the textbook measurement update after the time update, the prediction
form with ``L = A_a·K`` the one-step predictor.

Noise that does not depend on the sample period
-----------------------------------------------
``W`` and ``R`` of the constructor are per sample. The constructors
:meth:`~DisturbanceKalmanFilter.from_continuous` and
:meth:`~DisturbanceKalmanFilter.for_channel` instead take the process noise as continuous
white-noise intensities — a disturbance drifting like a Wiener process with
``std(d(t) − d(0)) = σ·√t`` has intensity σ², σ in units of d per √s — and discretize them
exactly with Van Loan's method for the sample time at hand (Van Loan 1978,
"Computing integrals involving the matrix exponential", IEEE TAC 23(3)), so the filter
models the same physical drift at any Ts. Measurement noise is the standard deviation of
one sample of the sensor, read at the filter's rate.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from quadmpc._validate import as_array, positive
from quadmpc.errors import ParameterError
from quadmpc.estimation._observer import (
    AugmentedObserver,
    Form,
    augmented_model,
    check_form,
    covariance_matrix,
    input_gain,
    square_matrix,
)
from quadmpc.model.linearize import zoh

# A steady-state filter whose error spectral radius is closer to 1 is treated as unstable.
_STABLE_MARGIN = 1e-9


def van_loan(F: object, Q_c: object, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretization of ``ẋ = F·x + w``, ``E[w(t)·w(τ)ᵀ] = Q_c·δ(t − τ)`` (Van Loan 1978).

    ``expm([[−F, Q_c], [0, Fᵀ]]·Ts) = [[·, Φ⁻¹·Q_d], [0, Φᵀ]]`` gives the transition matrix
    ``Φ = e^(F·Ts)`` and the covariance ``Q_d = ∫₀^Ts e^(F·τ)·Q_c·e^(Fᵀ·τ) dτ`` of the noise
    accumulated over one sample period.

    Parameters
    ----------
    F : array_like, shape (n, n)
        Continuous state matrix.
    Q_c : array_like, shape (n, n)
        Intensity (power spectral density) of the white noise w, symmetric positive
        semi-definite, in (state units)²/s.
    Ts : float
        Sample time (s), positive.

    Returns
    -------
    Phi, Q_d : numpy.ndarray, shape (n, n)
    """
    F = square_matrix(F, "F")
    n = F.shape[0]
    Q_c = covariance_matrix(Q_c, "Q_c", n, definite=False)
    Ts = positive(Ts, "Ts")
    M = np.block([[-F, Q_c], [np.zeros((n, n)), F.T]]) * Ts
    expM = scipy.linalg.expm(M)
    Phi = expM[n:, n:].T
    Q_d = Phi @ expM[:n, n:]
    return Phi, 0.5 * (Q_d + Q_d.T)


class DisturbanceKalmanFilter(AugmentedObserver):
    """Steady-state Kalman filter of the state and a random-walk disturbance.

    The model of the module docstring, augmented as in (3.27):
    ``x_a = [x; d]``, ``A_a = [[A, E], [0, I]]``, ``B_a = [B; 0]``, ``C_a = [C, 0]``. The
    gain is computed once, from :func:`scipy.linalg.solve_discrete_are`; each update is
    that of :class:`~quadmpc.estimation.DiscreteLuenberger` (``update(y(k), u(k−1))``).

    Parameters
    ----------
    A : array_like, shape (n, n)
        Discrete state matrix.
    B : array_like, shape (n, m)
        Discrete input matrix.
    C : array_like, shape (p, n)
        Output matrix: any subset (or combination) of the states that is measured.
    E : array_like, shape (n, nd), optional
        Direction in which d enters the state equation; the identity (3.27) by default.
    W : array_like, shape (n + nd, n + nd)
        Covariance of the process noise ``[w_x; w_d]`` per sample, symmetric positive
        semi-definite. Every disturbance needs a non-zero random-walk variance (else its
        estimate would stop listening to the measurements, and no stabilizing steady-state
        gain exists). Use :meth:`from_continuous` to give it as continuous intensities.
    R : array_like, shape (p, p)
        Covariance of the measurement noise of one sample, symmetric positive definite.
    form : {"current", "prediction"}
        ``"current"`` (default): the filtered estimate x̂(k|k), error matrix
        ``A_a − K·C_a·A_a`` and gain ``L = K``; ``"prediction"``: the predicted estimate
        x̂(k|k−1), error matrix ``A_a − L·C_a`` with ``L = A_a·K``.
    x0 : array_like, shape (n + nd,), optional
        Initial estimate ``[x̂; d̂]`` (zeros by default).

    Raises
    ------
    ObservabilityError
        If the augmented pair is unobservable (the message names the disturbance direction
        that cannot be seen).
    ParameterError, ShapeError, NonFiniteError
        For invalid covariances, inconsistent shapes, or a noise model without a
        stabilizing steady-state solution (the message names ``W``).
    """

    def __init__(
        self,
        A: object,
        B: object,
        C: object,
        E: object | None = None,
        *,
        W: object,
        R: object,
        form: Form = "current",
        x0: object | None = None,
    ) -> None:
        form = check_form(form)
        A_a, B_a, C_a, n = augmented_model(A, B, C, E)
        na, p = A_a.shape[0], C_a.shape[0]
        W = covariance_matrix(W, "W", na, definite=False)
        R = covariance_matrix(R, "R", p, definite=True)
        unstable = (
            "W: the Riccati equation has no stabilizing solution{}; every disturbance and "
            "every undamped state mode must be driven by process noise"
        )
        try:
            P = scipy.linalg.solve_discrete_are(A_a.T, C_a.T, W, R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ParameterError(unstable.format(f" ({exc})")) from None
        S = C_a @ P @ C_a.T + R
        K = np.linalg.solve(S, C_a @ P).T  # P·C_aᵀ·S⁻¹ (S and P symmetric)
        I_KC = np.eye(na) - K @ C_a
        # Without noise on a unit-circle mode the solver may return a non-stabilizing P.
        rho = float(np.max(np.abs(np.linalg.eigvals(I_KC @ A_a))))
        if not rho < 1.0 - _STABLE_MARGIN:
            raise ParameterError(unstable.format(f" (error spectral radius {rho:.12g})"))
        # Joseph form: symmetric and positive semi-definite by construction.
        self._P_prior = 0.5 * (P + P.T)
        self._P_post = I_KC @ self._P_prior @ I_KC.T + K @ R @ K.T
        self._K = K
        self._W, self._R = W, R
        L = K if form == "current" else A_a @ K
        super().__init__(A_a, B_a, C_a, L, form, x0, n)

    @classmethod
    def from_continuous(
        cls,
        A: object,
        B: object,
        C: object,
        E: object | None,
        Ts: float,
        *,
        disturbance_psd: object,
        R: object,
        state_psd: object | None = None,
        form: Form = "current",
        x0: object | None = None,
    ) -> DisturbanceKalmanFilter:
        """Filter of a continuous model, discretized exactly for the sample time ``Ts``.

        ``ẋ = A·x + B·u + E·d + w_x``, ``ḋ = w_d`` with white ``w_x``, ``w_d`` of intensities
        ``state_psd`` and ``disturbance_psd``; u and d are held over a sample (ZOH, 4.31),
        and the process noise is discretized with :func:`van_loan`, so W follows Ts.

        Parameters
        ----------
        A, B, C, E : array_like
            Continuous model, shapes (n, n), (n, m), (p, n), (n, nd); ``E=None`` is the
            identity.
        Ts : float
            Sample time (s).
        disturbance_psd : array_like, shape (nd, nd), or float if nd = 1
            Intensity of ḋ, (units of d)²/s: σ² for a disturbance drifting like
            ``std(d(t) − d(0)) = σ·√t``.
        R : array_like, shape (p, p), or float if p = 1
            Measurement noise covariance of one sample.
        state_psd : array_like, shape (n, n), optional
            Intensity of the white process noise on ẋ (zero by default).
        form, x0
            As for the constructor.
        """
        A = square_matrix(A, "A")
        n = A.shape[0]
        B = as_array(B, "B", (n, None))
        E = np.eye(n) if E is None else as_array(E, "E", (n, None))
        nd = E.shape[1]
        Q_x = covariance_matrix(
            np.zeros((n, n)) if state_psd is None else state_psd, "state_psd", n, definite=False
        )
        Q_d = covariance_matrix(disturbance_psd, "disturbance_psd", nd, definite=False)
        F = np.block([[A, E], [np.zeros((nd, n + nd))]])
        Phi, W = van_loan(F, scipy.linalg.block_diag(Q_x, Q_d), Ts)
        _, B_a = zoh(F, np.vstack([B, np.zeros((nd, B.shape[1]))]), Ts)
        return cls(Phi[:n, :n], B_a[:n], C, Phi[:n, n:], W=W, R=R, form=form, x0=x0)

    @classmethod
    def for_channel(
        cls,
        Ts: float,
        b: float,
        *,
        drag: float = 0.0,
        position_std: float | None = None,
        velocity_std: float | None = None,
        disturbance_rate_std: float,
        velocity_rate_std: float = 0.0,
        form: Form = "current",
        x0: object | None = None,
    ) -> DisturbanceKalmanFilter:
        """Filter of one second-order channel ``ÿ = −drag·ẏ + b·u + f`` (f a random walk).

        The channel is the thesis' double integrator (3.19–3.24, 4.32) with the linear
        drag the MPC models carry (``A[1, 1] = −c/m``), so f̂ does not count the drag
        again. With a position measurement the state is ``[y, ẏ]``; with the velocity
        alone it is ``[ẏ]`` (position is unobservable from velocity and irrelevant to f).
        For an attitude channel read angle for position and rate for velocity.

        Parameters
        ----------
        Ts : float
            Sample time (s).
        b : float
            Input gain (units of ÿ per unit of u): g for x with input θ, 1/m for z with F,
            1/I for the angle channels with their torque.
        drag : float
            Known linear damping c/m (1/s), zero by default (the thesis' model).
        position_std : float, optional
            Std of one position (angle) sample (m or rad); None if not measured.
        velocity_std : float, optional
            Std of one velocity (rate) sample (m/s or rad/s); None if not measured. At
            least one of the two is required.
        disturbance_rate_std : float
            Drift of the disturbance, σ_f in units of f per √s (m/s²/√s):
            ``std(f(t) − f(0)) = σ_f·√t``. The tuning knob: larger tracks faster, and
            passes more noise.
        velocity_rate_std : float
            Intensity of white acceleration noise on ẏ beyond f, in m/s per √s (zero by
            default: all unknown acceleration is f).
        form, x0
            As for the constructor (x0 of length 3, or 2 without a position measurement).

        Returns
        -------
        DisturbanceKalmanFilter
            Its :attr:`disturbance` is ``[f̂]`` (units of ÿ).
        """
        b = input_gain(b, "b")
        drag = positive(drag, "drag", allow_zero=True)
        if position_std is None and velocity_std is None:
            raise ParameterError("position_std, velocity_std: give at least one measurement")
        sigma_f = positive(disturbance_rate_std, "disturbance_rate_std")
        sigma_v = positive(velocity_rate_std, "velocity_rate_std", allow_zero=True)
        if position_std is None:
            assert velocity_std is not None  # checked above
            A, B, E, C = [[-drag]], [[b]], [[1.0]], np.eye(1)
            R = np.array([[positive(velocity_std, "velocity_std") ** 2]])
            Q_x = np.array([[sigma_v**2]])
        else:
            A = [[0.0, 1.0], [0.0, -drag]]
            B, E = [[0.0], [b]], [[0.0], [1.0]]
            rows, stds = [0], [positive(position_std, "position_std")]
            if velocity_std is not None:
                rows.append(1)
                stds.append(positive(velocity_std, "velocity_std"))
            C, R, Q_x = np.eye(2)[rows], np.diag(np.square(stds)), np.diag([0.0, sigma_v**2])
        return cls.from_continuous(
            A, B, C, E, Ts, disturbance_psd=sigma_f**2, R=R, state_psd=Q_x, form=form, x0=x0
        )

    @property
    def kalman_gain(self) -> np.ndarray:
        """Filter gain ``K = P·C_aᵀ·(C_a·P·C_aᵀ + R)⁻¹``, shape (n + nd, p), in either form."""
        return self._K.copy()

    @property
    def prior_covariance(self) -> np.ndarray:
        """Steady-state P(k|k−1), the Riccati solution: error covariance of the prediction."""
        return self._P_prior.copy()

    @property
    def posterior_covariance(self) -> np.ndarray:
        """Steady-state P(k|k) = (I − K·C_a)·P(k|k−1): error covariance of the filtered estimate."""
        return self._P_post.copy()

    @property
    def noise(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the per-sample covariances ``(W, R)`` the gain was designed for."""
        return self._W.copy(), self._R.copy()
