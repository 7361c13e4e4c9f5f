"""Disturbance accelerations on the plant: the thesis' random wind, constant, step, gust,
Dryden turbulence, sums.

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

The ``dryden`` kind (:class:`Dryden`) is the physical alternative the thesis' conclusion asks
for: a mean wind plus MIL-F-8785C Dryden turbulence, turned into accelerations by linear drag.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import Any, ClassVar

import numba
import numpy as np
from scipy.linalg import block_diag, expm, solve_continuous_lyapunov

from quadmpc._validate import as_array, build_kind, positive
from quadmpc.errors import ParameterError, ShapeError
from quadmpc.model.dynamics import DISTURBANCE_NAMES, ND

DISTURBANCE_CHANNELS: tuple[str, ...] = DISTURBANCE_NAMES
"""Channel names: ``("ax", "ay", "az", "alpha_x", "alpha_y", "alpha_z")``."""

THESIS_WIND_MEAN = (0.15, 0.10, -0.20, 0.03, 0.03, 0.08)
"""Default mean of the random wind per channel (m/s², rad/s²); see the module docstring."""

THESIS_WIND_STD = (0.10, 0.10, 0.20, 0.02, 0.02, 0.05)
"""Default standard deviation of the random wind per channel (m/s², rad/s²)."""


def _channels(
    value: object, name: str, labels: tuple[str, ...] = DISTURBANCE_CHANNELS
) -> np.ndarray:
    """A finite vector with one value per label (default: the six channels), from a scalar
    (broadcast) or one value per label."""
    arr = as_array(value, name)
    size = len(labels)
    if arr.ndim == 0:
        return np.full(size, float(arr))
    if arr.shape != (size,):
        raise ShapeError(
            f"{name}: expected a scalar or one value per channel {labels} "
            f"(shape ({size},)), got shape {arr.shape}"
        )
    return arr


def _signed(arr: np.ndarray, name: str, *, strict: bool) -> np.ndarray:
    """``arr`` if every entry is positive (``strict``) or non-negative, else ParameterError."""
    if np.any(arr <= 0) if strict else np.any(arr < 0):
        need = "positive" if strict else "non-negative"
        raise ParameterError(f"{name}: every entry must be {need}, got {_fmt(arr)}")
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

    #: Whether :meth:`_evaluate` is a function of each time alone (draws nothing).
    _elementwise: ClassVar[bool] = False

    def chunks(self, rng: np.random.Generator) -> Callable[[np.ndarray], np.ndarray] | None:
        """A function that samples consecutive stretches of a time grid, in order, giving
        what :meth:`sample` gives on the whole grid; ``None`` if this kind cannot (the
        simulator then samples the whole grid at once)."""
        return (lambda t: self._evaluate(t, rng)) if self._elementwise else None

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
        factor = _signed(_channels(scale, "scale"), "scale", strict=False)
        std_arr = _signed(_channels(std, "std"), "std", strict=False)
        tau = _signed(
            _channels(correlation_time, "correlation_time"), "correlation_time", strict=True
        )
        self.mean = factor * _channels(mean, "mean")
        self.std = factor * std_arr
        self.correlation_time = tau

    def _evaluate(self, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self.chunks(rng)(t)

    def chunks(self, rng: np.random.Generator) -> Callable[[np.ndarray], np.ndarray]:
        last: tuple[float, np.ndarray] | None = None  # the last time and process value

        def sample(t: np.ndarray) -> np.ndarray:
            nonlocal last
            if t.size == 0:
                return np.empty((0, ND))
            xi = rng.standard_normal((t.size, ND)) * self.std
            if last is not None:  # continue from the last value: one step more, dropped
                t, xi = np.concatenate([[last[0]], t]), np.vstack([last[1], xi])
            ratio = np.diff(t)[:, None] / self.correlation_time
            out = np.empty((t.size, ND))
            _gauss_markov(np.exp(-ratio), np.sqrt(-np.expm1(-2.0 * ratio)), xi, out)
            if last is not None:
                out = out[1:]
            last = (float(t[-1]), out[-1].copy())
            return out + self.mean

        return sample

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
    _elementwise = True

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
    _elementwise = True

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
    _elementwise = True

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


FOOT = 0.3048
"""One international foot (m); the MIL specification states its altitude formulas in feet."""

LOW_ALTITUDE_CEILING = 1000 * FOOT
"""Upper altitude (m) of the low-altitude Dryden model, 1000 ft (MIL-F-8785C)."""

_AXES = ("x", "y", "z")


@numba.njit(cache=True)
def _state_space(
    phi: np.ndarray,
    noise: np.ndarray,
    index: np.ndarray,
    x0: np.ndarray,
    xi: np.ndarray,
    c: np.ndarray,
    offset: np.ndarray,
    out: np.ndarray,
) -> np.ndarray:
    """``out[k] = c·x[k] + offset``, ``x[k+1] = phi[j]·x[k] + noise[j]·xi[k]`` (``j = index[k]``);
    returns the last state ``x[len(out) − 1]``.

    The matrix form of :func:`_gauss_markov` (one transition and noise factor per distinct
    step, ``x[0] = x0``), with the output map applied in the same pass.
    """
    x = x0.copy()
    nxt = np.empty_like(x)
    for k in range(out.shape[0]):
        for r in range(c.shape[0]):
            acc = offset[r]
            for s in range(x.shape[0]):
                acc += c[r, s] * x[s]
            out[k, r] = acc
        if k < index.shape[0]:
            j = index[k]
            for r in range(x.shape[0]):
                acc = 0.0
                for s in range(x.shape[0]):
                    acc += phi[j, r, s] * x[s] + noise[j, r, s] * xi[k, s]
                nxt[r] = acc
            x, nxt = nxt, x
    return x


def _covariance_factor(cov: np.ndarray) -> np.ndarray:
    """``S`` with ``S·Sᵀ = cov`` for symmetric positive semi-definite matrices (or stacks).

    Eigen-decomposition rather than Cholesky: it accepts singular covariances, such as the
    zero noise of a repeated time or the nearly rank-one noise of a very short step.
    """
    w, u = np.linalg.eigh(0.5 * (cov + np.swapaxes(cov, -1, -2)))
    return u * np.sqrt(np.clip(w, 0.0, None))[..., None, :]


def _van_loan(a: np.ndarray, q: np.ndarray, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretization of ``ẋ = a·x + n``, ``E[n(t)·n(s)ᵀ] = q·δ(t − s)``, per step.

    Van Loan (1978): ``expm([[−a, q], [0, aᵀ]]·Δt) = [[·, Φ⁻¹·Q_d], [0, Φᵀ]]``. Returns the
    transitions ``Φ = exp(a·Δt)`` and the noise covariances ``Q_d = ∫₀^Δt Φ(s)·q·Φ(s)ᵀ ds``,
    each of shape ``(len(steps), ns, ns)``.
    """
    ns = a.shape[0]
    m = np.zeros((steps.size, 2 * ns, 2 * ns))
    m[:, :ns, :ns] = -a
    m[:, :ns, ns:] = q
    m[:, ns:, ns:] = a.T
    e = expm(m * steps[:, None, None])
    phi = np.swapaxes(e[:, ns:, ns:], 1, 2)
    return phi, phi @ e[:, :ns, ns:]


def _dryden_filters(
    sigma: np.ndarray, length: np.ndarray, airspeed: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State-space ``(A, B, C)`` of the shaping filters H_u, H_v, H_w (5 states, 3 inputs).

    ``H_u = √2·g_u / (1 + τ_u·s)`` (1 state) and ``H_i = g_i·(1 + √3·τ_i·s) / (1 + τ_i·s)²``
    for i = v, w (2 states each, controllable canonical form), with ``τ = L/V`` and
    ``g = σ·sqrt(L/(π·V))``.
    """
    tau = length / airspeed
    gain = sigma * np.sqrt(length / (np.pi * airspeed))
    blocks = [np.array([[-1.0 / tau[0]]])]
    b = np.zeros((5, 3))
    c = np.zeros((3, 5))
    b[0, 0] = np.sqrt(2.0) * gain[0] / tau[0]
    c[0, 0] = 1.0
    for i in (1, 2):
        blocks.append(np.array([[0.0, 1.0], [-1.0 / tau[i] ** 2, -2.0 / tau[i]]]))
        j = 2 * i - 1  # first state of this component's block
        b[j + 1, i] = gain[i] / tau[i] ** 2
        c[i, j : j + 2] = (1.0, np.sqrt(3.0) * tau[i])
    return block_diag(*blocks), b, c


class Dryden(Disturbance):
    """A mean wind plus Dryden turbulence (MIL-F-8785C, low altitude), acting through drag.

    **Turbulence.** The gust velocities ``u_g`` (along the mean wind), ``v_g`` (across it,
    to its left) and ``w_g`` (vertical, up) are independent Gaussian processes with the
    Dryden spectra of MIL-F-8785C, section 3.7: unit white noise through the shaping filters
    (as written in MIL-HDBK-1797 with its own, halved, lateral and vertical scale lengths)

        ``H_u(s) = σ_u·sqrt(2·L_u/(π·V)) / (1 + (L_u/V)·s)``,
        ``H_v(s) = σ_v·sqrt(L_v/(π·V))·(1 + (√3·L_v/V)·s) / (1 + (L_v/V)·s)²``,

    and ``H_w`` as ``H_v`` with ``L_w, σ_w``. Their spectra are the Dryden forms
    ``Φ_u(ω) = σ_u²·(2L_u/(πV)) / (1 + (L_u·ω/V)²)`` and
    ``Φ_v(ω) = σ_v²·(L_v/(πV))·(1 + 3(L_v·ω/V)²) / (1 + (L_v·ω/V)²)²``, and their
    autocorrelations ``σ_u²·exp(−V·τ/L_u)`` and ``σ_v²·exp(−V·τ/L_v)·(1 − V·τ/(2L_v))``.
    (The mixed form ``σ·sqrt(L/(πV))·(1 + 2√3(L/V)s)/(1 + 2(L/V)s)²`` — the handbook's
    filter with the specification's lengths — has variance σ²/2; it is not used.)

    **PSD convention.** ``Φ(ω)`` is one-sided in circular frequency: ``ω ≥ 0`` in rad/s and
    ``∫₀^∞ Φ(ω) dω = σ²`` (the specification's ``Φ(Ω)`` per rad/m with ``ω = Ω·V``). The
    driving "unit" white noise therefore has one-sided density 1 per rad/s, i.e.
    ``E[n(t)·n(s)] = π·δ(t − s)``, and ``Φ(ω) = |H(jω)|²``. :meth:`psd` returns the same
    spectrum per hertz, ``P(f) = 2π·Φ(2π·f)`` with ``∫₀^∞ P(f) df = σ²`` — the convention of
    ``scipy.signal.welch(..., scaling="density")``. (A sampled record's spectrum is ``P``
    folded about the Nyquist frequency.)

    **Low-altitude parameters** (MIL-F-8785C, h < 1000 ft; h converted to ft)::

        L_w = h,   L_u = L_v = h / (0.177 + 0.000823·h)^1.2
        σ_w = 0.1·W20,   σ_u = σ_v = σ_w / (0.177 + 0.000823·h)^0.4

    with W20 the wind speed at 20 ft. The field is frozen (Taylor's hypothesis) and crossed
    at the airspeed ``V = mean_wind_speed + vehicle_speed``: a hovering vehicle sees the field
    blown past it at the mean wind speed; a vehicle flying at ground speed U into the wind
    crosses it at W + U. The hypothesis needs ``σ ≪ V``, so weak mean winds are a stretch.
    ``V`` is a constant: the vehicle's own motion does not change the time scales.

    **Discretization.** Exact on the given grid, uniform or not: for each distinct step Δt the
    5-state filter is discretized with the exact noise covariance (Van Loan's method); the
    state starts from its stationary covariance (continuous Lyapunov equation), so the
    gusts are stationary from ``t[0]``. A repeated time holds the value.

    **Accelerations.** With ``χ = wind_direction`` the wind velocity in the world frame is
    ``v_wind = (W + u_g)·(cos χ, sin χ, 0) + v_g·(−sin χ, cos χ, 0) + w_g·(0, 0, 1)`` and the
    linear accelerations are ``drag_per_mass·v_wind`` (per world axis). This is the wind part
    of the linear drag ``−(c/m)·(v − v_wind)``: the plant's ``QuadParams.drag`` term ``−c·v/m``
    already supplies the rest, so for consistency set ``drag_per_mass = c/m`` (the thesis
    preset has ``c = 0``; ``0.1`` 1/s corresponds to ``c = 0.8`` N·s/m on its 8 kg vehicle).
    The angular accelerations are
    ``torque_per_gust ⊙ (−g_y, g_x, g_z)``, with ``g`` the gust part of ``v_wind``; world
    axes stand in for body axes (near hover, yaw ≈ 0): a positive gain turns the vehicle
    about ``ẑ × g`` — tilting its thrust downwind, as rotor blade flapping does — and the
    vertical gust drives yaw. Zero by default.

    The defaults (W20 = 5 m/s, a gentle breeze, a third of the specification's "light"
    15 kt; at 20 ft) give σ_u = σ_v = 0.96 m/s,
    σ_w = 0.5 m/s, L_u = L_v = 43.8 m, L_w = 6.1 m and V = 5 m/s (correlation times
    L/V of 8.8 s and 1.2 s), hence a mean ``ax`` of 0.5 m/s² (29 % of the thesis vehicle's
    1.73 m/s² tilt authority, see the module table) with 0.1 m/s² standard deviation.

    Parameters
    ----------
    wind_speed_20ft : float, default 5
        W20 (m/s), the wind speed at 20 ft that sets the intensities, ≥ 0 (MIL-F-8785C:
        15, 30, 45 kt ≈ 7.7, 15.4, 23.2 m/s for light, moderate, severe turbulence).
    mean_wind_speed : float, optional
        W (m/s), the mean horizontal wind at the vehicle, ≥ 0; default W20.
    wind_direction : float, default 0
        χ (rad), where the mean wind blows *to*, from world +x towards +y.
    altitude : float, default 6.096
        h (m) above ground, in ``(0, 304.8]`` (1000 ft); the default is 20 ft, the height of
        W20, where ``mean_wind_speed = W20`` is exact.
    vehicle_speed : float, default 0
        Ground speed (m/s) of the vehicle against the wind, ≥ 0; 0 for hover.
    drag_per_mass : float or array_like, shape (3,), default 0.1
        Linear drag per unit mass ``c/m`` (1/s) along world x, y, z, ≥ 0.
    torque_per_gust : float or array_like, shape (3,), default 0
        Body angular acceleration per gust velocity (rad/s² per m/s) for alpha_x, _y, _z.
    """

    kind = "dryden"

    def __init__(
        self,
        *,
        wind_speed_20ft: float = 5.0,
        mean_wind_speed: float | None = None,
        wind_direction: float = 0.0,
        altitude: float = 20 * FOOT,
        vehicle_speed: float = 0.0,
        drag_per_mass: object = 0.1,
        torque_per_gust: object = 0.0,
    ) -> None:
        self.wind_speed_20ft = positive(wind_speed_20ft, "wind_speed_20ft", allow_zero=True)
        self.mean_wind_speed = (
            self.wind_speed_20ft
            if mean_wind_speed is None
            else positive(mean_wind_speed, "mean_wind_speed", allow_zero=True)
        )
        self.wind_direction = float(as_array(wind_direction, "wind_direction", ()))
        self.altitude = positive(altitude, "altitude")
        if self.altitude > LOW_ALTITUDE_CEILING:
            raise ParameterError(
                f"altitude: the low-altitude Dryden model holds up to 1000 ft = "
                f"{LOW_ALTITUDE_CEILING:g} m, got {altitude!r}"
            )
        self.airspeed = self.mean_wind_speed + positive(
            vehicle_speed, "vehicle_speed", allow_zero=True
        )
        if self.airspeed == 0:
            raise ParameterError(
                "vehicle_speed: the airspeed V = mean_wind_speed + vehicle_speed must be "
                "positive (the frozen field has to move past the vehicle), got 0"
            )
        self.drag_per_mass = _signed(
            _channels(drag_per_mass, "drag_per_mass", _AXES), "drag_per_mass", strict=False
        )
        self.torque_per_gust = _channels(
            torque_per_gust, "torque_per_gust", DISTURBANCE_CHANNELS[3:]
        )
        h_ft = self.altitude / FOOT
        shape = 0.177 + 0.000823 * h_ft
        self.scale_lengths = FOOT * np.array([h_ft / shape**1.2, h_ft / shape**1.2, h_ft])
        """``(L_u, L_v, L_w)`` (m)."""
        sigma_w = 0.1 * self.wind_speed_20ft
        self.intensities = np.array([sigma_w / shape**0.4, sigma_w / shape**0.4, sigma_w])
        """``(σ_u, σ_v, σ_w)`` (m/s)."""
        a, b, c = _dryden_filters(self.intensities, self.scale_lengths, self.airspeed)
        self._a = a
        self._q = np.pi * b @ b.T  # unit one-sided white noise: intensity π per input
        self._x0_factor = _covariance_factor(solve_continuous_lyapunov(a, -self._q))
        cos, sin = np.cos(self.wind_direction), np.sin(self.wind_direction)
        gust = np.array([[cos, -sin, 0.0], [sin, cos, 0.0], [0.0, 0.0, 1.0]]) @ c  # world
        turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # (−g_y, g_x, g_z)
        self._output = np.vstack(
            [self.drag_per_mass[:, None] * gust, self.torque_per_gust[:, None] * (turn @ gust)]
        )
        self._offset = np.zeros(ND)
        self._offset[:3] = self.drag_per_mass * self.mean_wind_speed * np.array([cos, sin, 0.0])

    def _evaluate(self, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self.chunks(rng)(t)

    def chunks(self, rng: np.random.Generator) -> Callable[[np.ndarray], np.ndarray]:
        last: tuple[float, np.ndarray] | None = None  # the last time and filter state

        def sample(t: np.ndarray) -> np.ndarray:
            nonlocal last
            if t.size == 0:
                return np.empty((0, ND))
            xi = rng.standard_normal((t.size, self._a.shape[0]))
            first = last is None
            if last is None:  # the stationary start, then a step per later time
                x0, xi = self._x0_factor @ xi[0], xi[1:]
            else:  # from the last state: one output more, dropped
                x0, t = last[1], np.concatenate([[last[0]], t])
            steps, index = np.unique(np.diff(t), return_inverse=True)
            phi, cov = _van_loan(self._a, self._q, steps)
            out = np.empty((t.size, ND))
            x = _state_space(
                phi, _covariance_factor(cov), index, x0, xi, self._output, self._offset, out
            )
            last = (float(t[-1]), x)
            return out if first else out[1:]

        return sample

    def psd(self, frequency: object) -> np.ndarray:
        """One-sided Dryden spectra of ``u_g, v_g, w_g`` per hertz.

        Parameters
        ----------
        frequency : array_like, shape (n,)
            Frequencies f ≥ 0 (Hz).

        Returns
        -------
        numpy.ndarray, shape (n, 3)
            ``P(f) = 2π·Φ(2π·f)`` ((m/s)²/Hz), integrating to ``σ²`` over ``f ≥ 0`` (see the
            class docstring for the convention).
        """
        f = as_array(frequency, "frequency", (None,))
        x2 = (2.0 * np.pi * f[:, None] * self.scale_lengths / self.airspeed) ** 2
        base = self.intensities**2 * self.scale_lengths / (np.pi * self.airspeed)
        shape = np.column_stack(
            [2.0 / (1.0 + x2[:, 0]), (1.0 + 3.0 * x2[:, 1:]) / (1.0 + x2[:, 1:]) ** 2]
        )
        return 2.0 * np.pi * base * shape

    def describe(self) -> str:
        torque = (
            f", torque/gust {_fmt(self.torque_per_gust)} rad/s² per m/s"
            if np.any(self.torque_per_gust)
            else ""
        )
        return (
            f"dryden: W20 {self.wind_speed_20ft:.3g} m/s, mean wind {self.mean_wind_speed:.3g} m/s "
            f"to {np.degrees(self.wind_direction):.3g}°, h {self.altitude:.3g} m, "
            f"V {self.airspeed:.3g} m/s, σ {_fmt(self.intensities)} m/s, "
            f"L {_fmt(self.scale_lengths)} m, drag/mass {_fmt(self.drag_per_mass)} 1/s{torque}"
        )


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

    def chunks(self, rng: np.random.Generator) -> Callable[[np.ndarray], np.ndarray] | None:
        """Stretch by stretch when at most one component draws from ``rng`` (the
        components draw in order over the whole grid, so two random ones cannot)."""
        if sum(not part._elementwise for part in self.components) > 1:
            return None
        drawn = [part.chunks(rng) for part in self.components]
        parts = [p for p in drawn if p is not None]
        if len(parts) < len(drawn):
            return None

        def sample(t: np.ndarray) -> np.ndarray:
            out = np.zeros((t.size, ND))
            for part in parts:
                out += part(t)
            return out

        return sample

    def describe(self) -> str:
        return "sum: " + " + ".join(f"({p.describe()})" for p in self.components)


DISTURBANCE_KINDS: MappingProxyType[str, type[Disturbance]] = MappingProxyType(
    {cls.kind: cls for cls in (RandomWind, Constant, Step, Gust, Dryden, Sum)}
)
"""Disturbance kinds by name, as accepted by :func:`make_disturbance`."""


def make_disturbance(kind: str, **params: Any) -> Disturbance:
    """Build a disturbance of the named kind.

    Parameters
    ----------
    kind : str
        One of :data:`DISTURBANCE_KINDS`: ``random-wind``, ``constant``, ``step``,
        ``sinusoidal-gust``, ``dryden``, ``sum``.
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
