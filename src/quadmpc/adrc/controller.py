"""Linear active disturbance rejection control (thesis 4.5–4.23).

:class:`LADRC` is the controller of (4.10)/(4.20): an extended state observer estimates the
output, its derivatives and the total disturbance f, and the control law cancels f̂ and
closes a state feedback on the remaining chain of integrators.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from quadmpc._validate import as_array, positive
from quadmpc.errors import NonFiniteError, ParameterError
from quadmpc.estimation._observer import Form
from quadmpc.estimation.eso import ESO, DiscreteESO, settling_time_pole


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
