"""Linear active disturbance rejection control (thesis 4.5–4.23) and its test process (4.12).

:class:`LADRC` is the controller of (4.10)/(4.20): an extended state observer estimates the
output, its derivatives and the total disturbance f, and the control law cancels f̂ and
closes a state feedback on the remaining chain of integrators. :class:`SecondOrderProcess`
is the process of Section 4.3.1 used in the thesis' (and Herbst 2013's) examples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from quadmpc._validate import as_array, positive
from quadmpc.errors import NonFiniteError, ParameterError
from quadmpc.estimation._observer import Form
from quadmpc.estimation.eso import ESO, DiscreteESO, settling_time_pole
from quadmpc.model.linearize import zoh


def _process_matrices(K: float, D: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    A = np.array([[0.0, 1.0], [-1.0 / T**2, -2.0 * D / T]])
    B = np.array([[0.0, 0.0], [K / T**2, 1.0 / T**2]])
    return A, B


@lru_cache(maxsize=64)
def _process_zoh(K: float, D: float, T: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    return zoh(*_process_matrices(K, D, T), dt)


@dataclass(frozen=True)
class SecondOrderProcess:
    """The process ``P(s) = K/(T²s² + 2DTs + 1)`` with an input disturbance (4.12–4.13).

    ``T²·ÿ + 2DT·ẏ + y = K·u + d``, i.e. ``ÿ = −(2D/T)·ẏ − y/T² + d/T² + b·u`` with
    ``b = K/T²``: the disturbance d enters as in (4.13) — added to K·u, in output units;
    its acceleration is d/T². The state is ``x = [y, ẏ]``.

    Attributes
    ----------
    K : float
        DC gain, positive.
    D : float
        Damping ratio, non-negative.
    T : float
        Time constant (s), positive.
    """

    K: float = 1.0
    D: float = 1.0
    T: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", positive(self.K, "K"))
        object.__setattr__(self, "D", positive(self.D, "D", allow_zero=True))
        object.__setattr__(self, "T", positive(self.T, "T"))

    @property
    def b(self) -> float:
        """High-frequency gain ``b = K/T²`` (4.13)."""
        return self.K / self.T**2

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """State-space ``(A, B)`` with inputs ``[u, d]``."""
        return _process_matrices(self.K, self.D, self.T)

    def discretize(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Zero-order-hold ``(A_d, B_d)`` for inputs ``[u, d]`` (4.31)."""
        Ad, Bd = _process_zoh(self.K, self.D, self.T, positive(dt, "dt"))
        return Ad.copy(), Bd.copy()

    def derivative(self, x: np.ndarray, u: float, d: float = 0.0) -> np.ndarray:
        """``ẋ = [ẏ, ÿ]`` of (4.13) at state ``x = [y, ẏ]``, input u and disturbance d."""
        T = self.T
        return np.array([x[1], (-2.0 * self.D * T * x[1] - x[0] + self.K * u + d) / T**2])

    def step(
        self, x: np.ndarray, u: float, dt: float, d: float = 0.0, *, method: str = "exact"
    ) -> np.ndarray:
        """Advance ``x`` by ``dt`` with u and d held constant.

        Parameters
        ----------
        method : {"exact", "rk4"}
            ``"exact"``: zero-order-hold transition (matrix exponential, 4.31);
            ``"rk4"``: one classical Runge–Kutta step of :meth:`derivative`.
        """
        if method == "exact":
            Ad, Bd = _process_zoh(self.K, self.D, self.T, positive(dt, "dt"))
            return Ad @ np.asarray(x, dtype=float) + Bd @ np.array([u, d], dtype=float)
        if method == "rk4":
            dt = positive(dt, "dt")
            k1 = self.derivative(x, u, d)
            k2 = self.derivative(x + 0.5 * dt * k1, u, d)
            k3 = self.derivative(x + 0.5 * dt * k2, u, d)
            k4 = self.derivative(x + dt * k3, u, d)
            return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        raise ParameterError(f"method: expected 'exact' or 'rk4', got {method!r}")

    def total_disturbance(self, x: np.ndarray, u: float, d: float, b0: float) -> float:
        """The generalized disturbance ``f = ÿ − b0·u`` that an ESO with gain b0 sees (4.13)."""
        return float(self.derivative(x, u, d)[1] - b0 * u)


class LADRC:
    """Linear ADRC of order n, continuous or discrete (4.5–4.11, 4.19–4.23).

    Control law (4.10)::

        u = (Σ_i k_i·(r⁽ⁱ⁻¹⁾ − x̂_i) − x̂_(n+1)) / b0

    — for n = 2 and a constant reference ``u = (K_P·(r − x̂_1) − K_D·x̂_2 − x̂_3)/b0`` (4.20).
    The gains make the ideal loop ``y⁽ⁿ⁾ = u_0`` critically damped with all poles at
    ``s_CL = −6/T_r`` (``K_P = s_CL²``, ``K_D = −2·s_CL`` for n = 2, 4.22); the observer
    poles are ``s_ESO = k_ESO·s_CL`` (4.23). The 2 %-settling rule −6/T_r is calibrated for
    n = 2.

    Parameters
    ----------
    b0 : float
        Known input gain, non-zero.
    T_r : float
        Desired 2 % settling time (s), positive.
    k_eso : float
        Observer-to-controller pole ratio, positive (the thesis uses 3 … 10).
    order : int
        Plant order n.
    Ts : float, optional
        Sample time (s); ``None`` (default) gives the continuous controller, else the
        observer is a :class:`~quadmpc.estimation.DiscreteESO`.
    form : {"current", "prediction"}
        Discrete observer form.
    u_min, u_max : float
        Actuator limits; the law's output is clipped to them and the observer is fed the
        clipped input, so the estimate stays consistent with the plant (no windup).
    """

    def __init__(
        self,
        b0: float,
        T_r: float,
        k_eso: float,
        *,
        order: int = 2,
        Ts: float | None = None,
        form: Form = "current",
        u_min: float = -math.inf,
        u_max: float = math.inf,
    ) -> None:
        s_cl = settling_time_pole(T_r)
        s_eso = positive(k_eso, "k_eso") * s_cl
        if Ts is None:
            self.observer: ESO | DiscreteESO = ESO(order, b0, s_eso)
        else:
            self.observer = DiscreteESO(order, b0, Ts, s_eso=s_eso, form=form)
        n = self.observer.order
        # s^n + k_n s^(n−1) + … + k_1 = (s − s_CL)^n.
        self._k = np.poly(np.full(n, s_cl))[1:][::-1].copy()
        lo, hi = float(u_min), float(u_max)
        if math.isnan(lo) or math.isnan(hi) or not lo < hi:
            raise ParameterError(f"u_min, u_max: need u_min < u_max, got {u_min!r}, {u_max!r}")
        self._u_min, self._u_max = lo, hi
        self._T_r, self._s_cl, self._s_eso = float(T_r), s_cl, s_eso
        self._u_applied = 0.0

    @property
    def controller_gains(self) -> np.ndarray:
        """``[k_1, …, k_n]`` of (4.9); ``[K_P, K_D]`` for n = 2."""
        return self._k.copy()

    @property
    def settling_time(self) -> float:
        """Design 2 % settling time T_r (s)."""
        return self._T_r

    @property
    def closed_loop_pole(self) -> float:
        """``s_CL = −6/T_r`` (4.22)."""
        return self._s_cl

    @property
    def observer_pole(self) -> float:
        """``s_ESO = k_ESO·s_CL`` (4.23), continuous (the discrete observer's z-plane pole
        ``exp(s_ESO·Ts)`` is ``observer.z_poles``)."""
        return self._s_eso

    @property
    def limits(self) -> tuple[float, float]:
        """Actuator limits ``(u_min, u_max)``."""
        return self._u_min, self._u_max

    @property
    def discrete(self) -> bool:
        """Whether the observer is discrete."""
        return isinstance(self.observer, DiscreteESO)

    def control(self, r: float | Sequence[float], xhat: np.ndarray) -> float:
        """The saturated control law (4.10) for a reference and an observer estimate.

        Parameters
        ----------
        r : float or sequence of up to n floats
            Reference, optionally with its derivatives ``[r, ṙ, …]`` (missing ones are 0).
        xhat : numpy.ndarray, shape (n + 1,)
            Observer estimate ``[ŷ, …, ŷ⁽ⁿ⁻¹⁾, f̂]``.
        """
        n = self._k.size
        ref = np.zeros(n)
        r_arr = np.atleast_1d(as_array(r, "r"))
        if r_arr.ndim != 1 or r_arr.size > n:
            raise ParameterError(f"r: expected a number or up to {n} derivatives, got {r!r}")
        ref[: r_arr.size] = r_arr
        u = (self._k @ (ref - xhat[:n]) - xhat[n]) / self.observer.b0
        if not math.isfinite(u):
            raise NonFiniteError(f"control: non-finite input from r = {r!r}, xhat = {xhat!r}")
        return min(max(float(u), self._u_min), self._u_max)

    def update(self, y: float, r: float | Sequence[float], u_applied: float | None = None) -> float:
        """One discrete control tick: observe ``y(k)``, return the input ``u(k)``.

        Parameters
        ----------
        y : float
            Measured output at this sample.
        r : float or sequence
            Reference (see :meth:`control`).
        u_applied : float, optional
            The input the plant really received during the previous period, if it differs
            from this controller's last (clipped) output — e.g. a downstream actuator
            limit. By default the controller's own last output is used.

        Raises
        ------
        ParameterError
            If the controller is continuous.
        NonFiniteError
            If y (or u_applied) is NaN or infinite.
        """
        if not isinstance(self.observer, DiscreteESO):
            raise ParameterError(
                "update() needs a discrete LADRC (give Ts); integrate a continuous one with "
                "observer.derivative() and control()"
            )
        u_prev = self._u_applied if u_applied is None else u_applied
        xhat = self.observer.update(y, u_prev)
        self._u_applied = self.control(r, xhat)
        return self._u_applied

    def reset(self) -> None:
        """Forget the observer estimate and the last input (discrete controller)."""
        if isinstance(self.observer, DiscreteESO):
            self.observer.reset()
        self._u_applied = 0.0
