"""The second-order test process of thesis Section 4.3.1 (4.12–4.13).

:class:`SecondOrderProcess` is the process the thesis' (and Herbst 2013's) LADRC examples
control: ``P(s) = K/(T²s² + 2DTs + 1)`` with an input disturbance.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from quadmpc._validate import positive
from quadmpc.errors import ParameterError
from quadmpc.model import zoh
from quadmpc.model.integrate import rk4_step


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
            out = np.empty(2)
            rk4_step(
                self._derivative_into,
                np.asarray(x, dtype=float),
                u,
                u,
                u,
                d,
                None,
                positive(dt, "dt"),
                out,
                np.empty((5, 2)),
            )
            return out
        raise ParameterError(f"method: expected 'exact' or 'rk4', got {method!r}")

    def _derivative_into(self, x: np.ndarray, u: float, d: float, _: None, out: np.ndarray) -> None:
        """:meth:`derivative` in the form of :func:`~quadmpc.model.integrate.rk4_step`."""
        out[:] = self.derivative(x, u, d)

    def total_disturbance(self, x: np.ndarray, u: float, d: float, b0: float) -> float:
        """The generalized disturbance ``f = ÿ − b0·u`` that an ESO with gain b0 sees (4.13)."""
        return float(self.derivative(x, u, d)[1] - b0 * u)
