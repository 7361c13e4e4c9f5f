"""Statistics helpers of the estimation tests (not a test module)."""

from __future__ import annotations

import numpy as np


def variance_tolerance(
    F: np.ndarray, Sigma: np.ndarray, steps: int, sigmas: float = 5.0
) -> np.ndarray:
    """``sigmas`` standard deviations of the sample variances of a stationary AR(1) vector.

    For ``e(k) = F·e(k−1) + noise`` with stationary covariance Σ, the autocovariance is
    ``Γ(k) = F^k·Σ``, and the sample variance of component i over N samples of a Gaussian
    process has standard deviation ``Σ_ii·sqrt(2/N·Σ_k ρ_i(k)²)`` (sum over all lags), with
    ``ρ_i(k) = Γ_ii(k)/Σ_ii``. The lag sum stops when ``‖F^k‖`` is below 1e-12.
    """
    diag = np.diag(Sigma)
    lag_sum = np.ones_like(diag)
    G_k = Sigma.copy()
    F_k = np.eye(F.shape[0])
    while np.linalg.norm(F_k) > 1e-12:
        G_k = F @ G_k
        F_k = F @ F_k
        lag_sum += 2.0 * (np.diag(G_k) / diag) ** 2
    return sigmas * diag * np.sqrt(2.0 * lag_sum / steps)
