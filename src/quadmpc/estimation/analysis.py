"""Noise and bandwidth of the discrete observers, and a bandwidth rule against sensor noise.

Every observer of this package is a :class:`~quadmpc.estimation.DiscreteLuenberger` with
model ``(A, B, C)``, gain L and error matrix F (``A − L·C·A`` in current form, ``A − L·C``
in prediction form). With white measurement noise ``v ~ N(0, R)`` on ``y = C·x + v`` the
estimation error obeys, in both forms (the prediction form one sample later)::

    e(k) = F·e(k−1) − L·v(k)

so its steady-state covariance solves the discrete Lyapunov equation ``Σ = F·Σ·Fᵀ + L·R·Lᵀ``
(covariance propagation: Simon 2006, *Optimal State Estimation*, Ch. 4; Anderson & Moore
1979, Ch. 4): :func:`estimate_noise_covariance`. The same recursion driven by the
disturbance increments ``Δd(k) = d(k) − d(k−1)`` instead of v gives how the disturbance
estimate follows the true disturbance: :func:`disturbance_bandwidth`.

Bandwidth rule
--------------
A faster observer tracks the disturbance better and passes more sensor noise — the thesis'
position ESO with noise std ∝ ω^2.5, the velocity ESO ∝ ω^1.5.
:func:`noise_limited_bandwidth` returns the largest bandwidth whose disturbance-estimate
noise (1σ, from the Lyapunov solution) is ``fraction`` of the disturbance the loop has to
reject; with the default 0.1 the MPC sees the disturbance to within 10 % noise. Above that
bandwidth the estimate's noise, fed into the prediction model at every sample, costs more
than the faster tracking gains.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import scipy.linalg

from quadmpc._validate import as_array, positive
from quadmpc.errors import ParameterError
from quadmpc.estimation._observer import DiscreteLuenberger, covariance_matrix, vector

# Log-spaced frequencies per decade scanned for the first −3 dB crossing.
_SCAN_PER_DECADE = 200


def _brentq(f: Callable[[float], float], a: float, b: float, **tolerances: float) -> float:
    """:func:`scipy.optimize.brentq`, imported when used (0.3 s, with scipy.spatial)."""
    from scipy.optimize import brentq

    return float(brentq(f, a, b, **tolerances))


def _stable_error_matrix(observer: DiscreteLuenberger) -> np.ndarray:
    F = observer.error_matrix
    rho = float(np.max(np.abs(np.linalg.eigvals(F))))
    if not rho < 1.0:
        raise ParameterError(f"observer: error matrix not stable (spectral radius {rho:.6g})")
    return F


def _component(index: int, size: int) -> int:
    if isinstance(index, bool) or not isinstance(index, int | np.integer):
        raise ParameterError(f"index: expected an integer, got {index!r}")
    if not -size <= index < size:
        raise ParameterError(f"index: {index} is out of range for an estimate of size {size}")
    return int(index) % size


def estimate_noise_covariance(observer: DiscreteLuenberger, R: object) -> np.ndarray:
    """Steady-state covariance of the estimate error caused by white measurement noise.

    Solves ``Σ = F·Σ·Fᵀ + L·R·Lᵀ`` (module docstring) with
    :func:`scipy.linalg.solve_discrete_lyapunov`, after diagonal balancing of F. Σ is the
    covariance of x̂ about its noise-free value: the disturbance itself and any process
    noise add nothing to it.

    Parameters
    ----------
    observer : DiscreteLuenberger
        Any observer of this package (ESO, Luenberger, Kalman filter, bank).
    R : array_like, shape (p, p), or float if p = 1
        Covariance of one sample of the measurement noise.

    Returns
    -------
    numpy.ndarray, shape (n, n)

    Raises
    ------
    ParameterError
        If the error matrix is not stable (no steady state) or R is not a covariance
        (symmetric positive semi-definite).
    """
    F = _stable_error_matrix(observer)
    L = observer.gain
    p = L.shape[1]
    R = covariance_matrix(R, "R", p, definite=False)
    Q = L @ R @ L.T
    # Solve in a diagonally balanced basis F_b = T⁻¹·F·T: the states of an ESO differ in
    # scale by up to 1/Ts², which makes the Kronecker system of the direct solver
    # needlessly ill-conditioned.
    F_b, (scale, _) = scipy.linalg.matrix_balance(F, permute=False, separate=True)
    outer = np.outer(scale, scale)
    Sigma = scipy.linalg.solve_discrete_lyapunov(F_b, 0.5 * (Q + Q.T) / outer) * outer
    return 0.5 * (Sigma + Sigma.T)


def estimate_noise_std(observer: DiscreteLuenberger, measurement_std: object) -> np.ndarray:
    """Standard deviation of every estimate component under white measurement noise.

    ``sqrt(diag(Σ))`` of :func:`estimate_noise_covariance` for independent noise on the
    outputs, ``R = diag(measurement_std²)``.

    Parameters
    ----------
    observer : DiscreteLuenberger
    measurement_std : array_like, shape (p,), or float if p = 1
        Std of one sample of each output's noise, in the outputs' units (m, m/s, rad, …).

    Returns
    -------
    numpy.ndarray, shape (n,)
        In the units of the estimate's components (for f̂: m/s² or rad/s²).
    """
    p = observer.gain.shape[1]
    std = vector(measurement_std, "measurement_std", p)
    if np.any(std < 0.0):
        raise ParameterError(f"measurement_std: must be non-negative, got {std}")
    return np.sqrt(np.diag(estimate_noise_covariance(observer, np.diag(std**2))))


def disturbance_response(
    observer: DiscreteLuenberger, Ts: float, omega: object, index: int = -1
) -> np.ndarray:
    """Frequency response from a disturbance to its estimate, ``d̂_i/d_i`` at ``e^(jωTs)``.

    A disturbance d_i that varies with increments ``Δd_i(k)`` moves the augmented state by
    ``Δd_i·e_i``; the error then follows ``e(k) = F·e(k−1) + M·e_i·Δd_i(k)`` with
    ``M = I − L·C`` in current form and ``M = I`` in prediction form, so
    ``d̂_i/d_i = 1 − (1 − z⁻¹)·[(I − z⁻¹·F)⁻¹·M·e_i]_i``. It is 1 at ω = 0: a constant
    disturbance is estimated without bias.

    Parameters
    ----------
    observer : DiscreteLuenberger
    Ts : float
        The observer's sample time (s).
    omega : array_like
        Frequencies (rad/s).
    index : int
        Component of the estimate that is the disturbance (default: the last, f̂ of an ESO
        or of :meth:`~quadmpc.estimation.DisturbanceKalmanFilter.for_channel`).

    Returns
    -------
    numpy.ndarray of complex, the shape of ``omega``
    """
    F = _stable_error_matrix(observer)
    n = F.shape[0]
    i = _component(index, n)
    Ts = positive(Ts, "Ts")
    omega = as_array(omega, "omega")
    C = observer.matrices[2]
    M = np.eye(n) - observer.gain @ C if observer.form == "current" else np.eye(n)
    g = M[:, i]
    zinv = np.exp(-1j * omega.ravel() * Ts)[:, None, None]
    # One batched solve over the frequencies: (I − z⁻¹F)·v = g at each z.
    v = np.linalg.solve(np.eye(n) - zinv * F, np.broadcast_to(g[:, None], (zinv.size, n, 1)))
    out = 1.0 - (1.0 - zinv[:, 0, 0]) * v[:, i, 0]
    return out.reshape(omega.shape)


def disturbance_bandwidth(observer: DiscreteLuenberger, Ts: float, index: int = -1) -> float:
    """Disturbance-tracking bandwidth: the lowest ω with ``|d̂_i/d_i| = 1/√2`` (−3 dB), rad/s.

    From :func:`disturbance_response`. For the continuous second-order ESO with a triple
    pole at −ω_o, ``d̂/d = ω_o³/(s + ω_o)³`` and the bandwidth is ``ω_o·√(2^(1/3) − 1)``;
    for the first-order (velocity) ESO with a double pole, ``ω_o·√(√2 − 1)``.

    Raises
    ------
    ParameterError
        If the response does not fall below −3 dB between ``1e-4/Ts`` and the Nyquist
        frequency ``π/Ts``.
    """
    Ts = positive(Ts, "Ts")
    lo, hi = 1e-4 / Ts, math.pi / Ts
    grid = np.geomspace(lo, hi, int(_SCAN_PER_DECADE * math.log10(hi / lo)) + 1)
    level = 1.0 / math.sqrt(2.0)
    gap = np.abs(disturbance_response(observer, Ts, grid, index)) - level
    below = np.flatnonzero(gap < 0.0)
    if below.size == 0 or below[0] == 0:
        raise ParameterError(
            f"observer: |d̂/d| does not cross −3 dB between {lo:.3g} and {hi:.3g} rad/s"
        )
    k = below[0]

    def gap_at(w: float) -> float:
        return float(abs(disturbance_response(observer, Ts, np.array([w]), index)[0]) - level)

    return float(_brentq(gap_at, grid[k - 1], grid[k], xtol=1e-12, rtol=1e-12))


def noise_limited_bandwidth(
    build: Callable[[float], DiscreteLuenberger],
    measurement_std: object,
    *,
    disturbance: float,
    fraction: float = 0.1,
    bounds: tuple[float, float],
    index: int = -1,
) -> float:
    """The bandwidth at which the disturbance estimate's noise is ``fraction·disturbance``.

    The rule of the module docstring: the largest tuning value ω in ``bounds`` with
    ``std(d̂_i) ≤ fraction·disturbance`` under the given sensor noise
    (:func:`estimate_noise_std`), found by root finding on log ω; the noise grows
    monotonically with the bandwidth for the ESOs and the Kalman filter's drift intensity.

    Parameters
    ----------
    build : callable
        ``build(ω)`` returns the observer tuned to ω, e.g.
        ``lambda w: DiscreteESO(1, b, Ts, s_eso=-w, drag=c/m)`` (ω the ESO bandwidth in
        rad/s) or ``lambda q: DisturbanceKalmanFilter.for_channel(…,
        disturbance_rate_std=q)``.
    measurement_std : array_like, shape (p,), or float
        Std of one sample of each output's noise.
    disturbance : float
        Magnitude of the disturbance the loop must reject, in the units of d̂_i (m/s²).
    fraction : float
        Admissible estimate-noise std as a fraction of ``disturbance`` (default 0.1).
    bounds : (float, float)
        Search interval of ω, ``0 < low < high``.
    index : int
        Component of the estimate that is the disturbance (default: the last).

    Returns
    -------
    float
        ω in ``bounds``; ``high`` if even ``build(high)`` meets the target.

    Raises
    ------
    ParameterError
        If even ``build(low)`` passes more noise than the target, or for invalid arguments.
    """
    target = positive(fraction, "fraction") * positive(disturbance, "disturbance")
    low, high = (positive(b, "bounds") for b in bounds)
    if not low < high:
        raise ParameterError(f"bounds: expected low < high, got {bounds!r}")

    def excess(log_w: float) -> float:
        std = estimate_noise_std(build(math.exp(log_w)), measurement_std)
        return math.log(std[_component(index, std.size)] / target)

    at_low, at_high = excess(math.log(low)), excess(math.log(high))
    if at_low > 0.0:
        raise ParameterError(
            f"disturbance: even ω = {low:.4g} passes more estimate noise than "
            f"{fraction:g}·{disturbance:g} = {target:.4g}; lower bounds[0] or the sensor noise"
        )
    if at_high <= 0.0:
        return high
    return math.exp(_brentq(excess, math.log(low), math.log(high), xtol=1e-10))
