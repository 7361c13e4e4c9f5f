"""Disturbance accelerations on the plant: the thesis' random wind, constant, step, gust, sums.

A disturbance is the additive term ``d`` of the plant model (:meth:`quadmpc.dynamics.Quadrotor.
derivative_u`): six channels :data:`DISTURBANCE_CHANNELS` — world linear accelerations
``ax, ay, az`` (m/s²) and body angular accelerations ``alpha_x, alpha_y, alpha_z`` (rad/s²).
The simulator evaluates it once over the whole plant time grid::

    wind = make_disturbance("random-wind", scale=0.5)
    d = wind.sample(t_grid, np.random.default_rng(seed))     # shape (n, 6)

``sample`` is pure given the generator: the same seed gives the same array.

Default magnitudes (thesis vehicle, Table 3.4: m = 8 kg, kf = 28 N, km = 11 N·m, Ix = Iy = 10,
Iz = 15 kg·m²). The thesis applies "random disturbances with a nonzero mean value" to ẍ, ÿ,
z̈, φ̈, θ̈, ψ̈ (Sections 3.4.3, 3.5.1) but gives no magnitudes. The defaults are set relative to
the control authority of each channel:

============  ============================================  ======  ====  ===========
channel       authority                                     mean    std   mean, 3·std
============  ============================================  ======  ====  ===========
ax            g·tan 10° = 1.73 m/s² (tilt limit, Table 3.3)  0.15    0.10  9 %, 17 %
ay            g·tan 10° = 1.73 m/s²                          0.10    0.10  6 %, 17 %
az            4·kf/m − g = 4.2 m/s² above hover              −0.20   0.20  5 %, 14 %
alpha_x, _y   kf·l/Ix = 0.56 rad/s²                          0.03    0.02  5 %, 11 %
alpha_z       2·km/Iz = 1.47 rad/s²                          0.08    0.05  5 %, 10 %
============  ============================================  ======  ====  ===========

(``az`` is negative: a downdraft or a thrust/gravity error the controller must hold against.)
The mean plus three standard deviations stays below 30 % of the authority of every channel,
so a controller without disturbance estimation keeps the vehicle within its state bounds but
shows a clear offset — the effect the thesis' estimators remove. The correlation time is 1 s:
the random part is band-limited, its spectrum rolling off above ``1/(2π·τ) ≈ 0.16 Hz``, well
below the 3.3 Hz and 10 Hz rates of the thesis' loops, so it acts as a slowly varying load.
For another vehicle, ``scale`` (scalar or per channel) multiplies mean and standard
deviation, e.g. by the ratio of its authorities to the thesis vehicle's.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any, ClassVar

import numba
import numpy as np

from quadmpc._validate import as_array, build_kind, positive
from quadmpc.dynamics import DISTURBANCE_NAMES, ND
from quadmpc.errors import ParameterError, ShapeError

DISTURBANCE_CHANNELS: tuple[str, ...] = DISTURBANCE_NAMES
"""Channel names: ``("ax", "ay", "az", "alpha_x", "alpha_y", "alpha_z")``."""

THESIS_WIND_MEAN = (0.15, 0.10, -0.20, 0.03, 0.03, 0.08)
"""Default mean of the random wind per channel (m/s², rad/s²); see the module docstring."""

THESIS_WIND_STD = (0.10, 0.10, 0.20, 0.02, 0.02, 0.05)
"""Default standard deviation of the random wind per channel (m/s², rad/s²)."""


def _channels(value: object, name: str) -> np.ndarray:
    """A finite per-channel vector, shape (6,), from a scalar (broadcast) or six values."""
    arr = as_array(value, name)
    if arr.ndim == 0:
        return np.full(ND, float(arr))
    if arr.shape != (ND,):
        raise ShapeError(
            f"{name}: expected a scalar or one value per channel {DISTURBANCE_CHANNELS} "
            f"(shape ({ND},)), got shape {arr.shape}"
        )
    return arr


def _fmt(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3g}" for v in values) + "]"


class Disturbance(ABC):
    """Base class: a disturbance evaluated over a time grid.

    Subclasses implement :meth:`_evaluate` and :meth:`describe`; :meth:`sample` validates.
    """

    kind: ClassVar[str]

    def sample(self, t: object, rng: np.random.Generator) -> np.ndarray:
        """Disturbance at the times ``t``.

        Parameters
        ----------
        t : array_like, shape (n,)
            Non-decreasing times (s), normally the plant's uniform grid.
        rng : numpy.random.Generator
            Source of randomness; the result is a pure function of ``t`` and its state.

        Returns
        -------
        numpy.ndarray, shape (n, 6)
            Accelerations in the order of :data:`DISTURBANCE_CHANNELS`.
        """
        tt = as_array(t, "t", (None,))
        if np.any(np.diff(tt) < 0):
            raise ParameterError("t: times must be non-decreasing")
        if not isinstance(rng, np.random.Generator):
            raise ParameterError(
                f"rng: expected a numpy.random.Generator, got {type(rng).__name__}"
            )
        return self._evaluate(tt, rng)

    @abstractmethod
    def _evaluate(self, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Return the (n, 6) disturbance at validated times ``t`` (n,)."""

    @abstractmethod
    def describe(self) -> str:
        """One-line human-readable summary for listings."""

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.describe()}>"


@numba.njit(cache=True)
def _gauss_markov(a: np.ndarray, b: np.ndarray, xi: np.ndarray, out: np.ndarray) -> None:
    """``out[0] = xi[0]``; ``out[k+1] = a[k]·out[k] + b[k]·xi[k+1]`` (element-wise per channel)."""
    out[0] = xi[0]
    for k in range(a.shape[0]):
        for c in range(a.shape[1]):
            out[k + 1, c] = a[k, c] * out[k, c] + b[k, c] * xi[k + 1, c]


class RandomWind(Disturbance):
    """The thesis' random wind: per channel a mean plus a Gauss–Markov (OU) process.

    Each channel is ``scale·(mean + x(t))``, where ``x`` is a zero-mean first-order
    Gauss–Markov (Ornstein–Uhlenbeck) process with standard deviation ``std`` and correlation
    time ``τ``: autocorrelation ``std²·exp(−|Δt|/τ)``, a first-order low-pass spectrum with
    corner ``1/(2π·τ)``. It is discretized exactly on the given grid, uniform or not,

        ``x[k+1] = a_k·x[k] + sqrt(1 − a_k²)·std·ξ_k``,  ``a_k = exp(−(t[k+1] − t[k])/τ)``,

    with ``ξ_k`` standard normal, and started from its stationary distribution
    (``x[0] ~ N(0, std²)``), so its statistics do not depend on where the grid starts.

    Parameters
    ----------
    mean : float or array_like, shape (6,), default :data:`THESIS_WIND_MEAN`
        Mean per channel (m/s², rad/s²).
    std : float or array_like, shape (6,), default :data:`THESIS_WIND_STD`
        Standard deviation of the random part, ≥ 0.
    correlation_time : float or array_like, shape (6,), default 1
        Correlation time ``τ`` (s), > 0.
    scale : float or array_like, shape (6,), default 1
        Multiplies mean and standard deviation (reuse the shape on another vehicle), ≥ 0.
    """

    kind = "random-wind"

    def __init__(
        self,
        *,
        mean: object = THESIS_WIND_MEAN,
        std: object = THESIS_WIND_STD,
        correlation_time: object = 1.0,
        scale: object = 1.0,
    ) -> None:
        factor = _channels(scale, "scale")
        std_arr = _channels(std, "std")
        tau = _channels(correlation_time, "correlation_time")
        for name, arr, strict in (
            ("scale", factor, False),
            ("std", std_arr, False),
            ("correlation_time", tau, True),
        ):
            if np.any(arr <= 0) if strict else np.any(arr < 0):
                need = "positive" if strict else "non-negative"
                raise ParameterError(f"{name}: every entry must be {need}, got {_fmt(arr)}")
        self.mean = factor * _channels(mean, "mean")
        self.std = factor * std_arr
        self.correlation_time = tau

    def _evaluate(self, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        xi = rng.standard_normal((t.size, ND)) * self.std
        ratio = np.diff(t)[:, None] / self.correlation_time
        a = np.exp(-ratio)
        b = np.sqrt(-np.expm1(-2.0 * ratio))
        out = np.empty((t.size, ND))
        if t.size:
            _gauss_markov(a, b, xi, out)
        return out + self.mean

    def describe(self) -> str:
        return (
            f"random-wind: mean {_fmt(self.mean)}, std {_fmt(self.std)}, "
            f"correlation time {_fmt(self.correlation_time)} s"
        )


class Constant(Disturbance):
    """A constant disturbance.

    Parameters
    ----------
    value : float or array_like, shape (6,), default :data:`THESIS_WIND_MEAN`
        Per channel (m/s², rad/s²).
    """

    kind = "constant"

    def __init__(self, *, value: object = THESIS_WIND_MEAN) -> None:
        self.value = _channels(value, "value")

    def _evaluate(self, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.tile(self.value, (t.size, 1))

    def describe(self) -> str:
        return f"constant: {_fmt(self.value)}"


class Step(Disturbance):
    """A disturbance switched on at ``t0`` and, optionally, off at ``t1`` (``t0 ≤ t < t1``).

    Parameters
    ----------
    value : float or array_like, shape (6,), default :data:`THESIS_WIND_MEAN`
        Per channel while on (m/s², rad/s²); zero otherwise.
    t0 : float, default 5
        Switch-on time (s).
    t1 : float, optional
        Switch-off time (s), > ``t0``; default never.
    """

    kind = "step"

    def __init__(
        self, *, value: object = THESIS_WIND_MEAN, t0: float = 5.0, t1: float | None = None
    ) -> None:
        self.value = _channels(value, "value")
        self.t0 = float(as_array(t0, "t0", ()))
        self.t1 = np.inf if t1 is None else float(as_array(t1, "t1", ()))
        if self.t1 <= self.t0:
            raise ParameterError(f"t1: must be after t0 = {self.t0:g} s, got {t1!r}")

    def _evaluate(self, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        on = (t >= self.t0) & (t < self.t1)
        return on[:, None] * self.value

    def describe(self) -> str:
        until = f" until {self.t1:g} s" if np.isfinite(self.t1) else ""
        return f"step: {_fmt(self.value)} from {self.t0:g} s{until}"


class Gust(Disturbance):
    """A discrete "1 − cos" gust ``value·(1 − cos(2π·(t − t0)/duration))/2`` while it lasts.

    Parameters
    ----------
    value : float or array_like, shape (6,), default (0.5, 0.3, 0, 0, 0, 0)
        Peak per channel (m/s², rad/s²); the default peak is about 30 % of the horizontal
        authority of the thesis vehicle.
    t0 : float, default 5
        Start of the gust (s).
    duration : float, default 2
        Length of the gust (s), > 0.
    """

    kind = "sinusoidal-gust"

    def __init__(
        self,
        *,
        value: object = (0.5, 0.3, 0.0, 0.0, 0.0, 0.0),
        t0: float = 5.0,
        duration: float = 2.0,
    ) -> None:
        self.value = _channels(value, "value")
        self.t0 = float(as_array(t0, "t0", ()))
        self.duration = positive(duration, "duration")

    def _evaluate(self, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        u = np.clip((t - self.t0) / self.duration, 0.0, 1.0)
        return (0.5 * (1.0 - np.cos(2.0 * np.pi * u)))[:, None] * self.value

    def describe(self) -> str:
        return f"sinusoidal-gust: peak {_fmt(self.value)} at {self.t0:g} s for {self.duration:g} s"


class Sum(Disturbance):
    """The sum of several disturbances, sampled in order from the same generator.

    Parameters
    ----------
    components : sequence of Disturbance or mapping
        At least one; a mapping is ``{"kind": ..., **params}`` for :func:`make_disturbance`.
    """

    kind = "sum"

    def __init__(self, *, components: Sequence[Disturbance | Mapping[str, Any]] = ()) -> None:
        if isinstance(components, Mapping | str) or len(components) == 0:
            raise ParameterError("components: expected a non-empty list of disturbances")
        parts: list[Disturbance] = []
        for i, item in enumerate(components):
            if isinstance(item, Disturbance):
                parts.append(item)
            elif isinstance(item, Mapping) and "kind" in item:
                params = dict(item)
                try:
                    parts.append(make_disturbance(params.pop("kind"), **params))
                except ValueError as exc:
                    raise type(exc)(f"components[{i}]: {exc}") from None
            else:
                raise ParameterError(
                    f"components[{i}]: expected a Disturbance or a mapping with 'kind', "
                    f"got {item!r}"
                )
        self.components = tuple(parts)

    def _evaluate(self, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        out = np.zeros((t.size, ND))
        for part in self.components:
            out += part._evaluate(t, rng)
        return out

    def describe(self) -> str:
        return "sum: " + " + ".join(f"({p.describe()})" for p in self.components)


DISTURBANCE_KINDS: MappingProxyType[str, type[Disturbance]] = MappingProxyType(
    {cls.kind: cls for cls in (RandomWind, Constant, Step, Gust, Sum)}
)
"""Disturbance kinds by name, as accepted by :func:`make_disturbance`."""


def make_disturbance(kind: str, **params: Any) -> Disturbance:
    """Build a disturbance of the named kind.

    Parameters
    ----------
    kind : str
        One of :data:`DISTURBANCE_KINDS`: ``random-wind``, ``constant``, ``step``,
        ``sinusoidal-gust``, ``sum``.
    **params
        Keyword parameters of that kind's class; unset ones take their defaults.

    Raises
    ------
    ParameterError
        Unknown kind or parameter name (the message lists the allowed ones), or an invalid
        value (the message names the parameter). Wrong shapes and NaN raise the
        :class:`~quadmpc.errors.ShapeError` / ``NonFiniteError`` siblings, also ValueErrors.
    """
    return build_kind(DISTURBANCE_KINDS, kind, "disturbance", params)
