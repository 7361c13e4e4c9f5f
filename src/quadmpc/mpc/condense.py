"""Condensed prediction matrices (thesis 3.6–3.7) and the steady-state target map.

Erratum to (3.7): the thesis writes α = [C; CA; …; CA^{N-1}] and γ with summed blocks
``C Σ A^i B`` (the Δu-parametrised form). With the inputs ``U = [u_0 … u_{N-1}]`` themselves as
decision variables, the predictions of ``x_1 … x_N`` are

.. math::

    X = \\Phi x_0 + \\Gamma U + \\Psi D, \\quad
    \\Phi = \\begin{bmatrix} A \\\\ \\vdots \\\\ A^N \\end{bmatrix},\\quad
    \\Gamma_{kj} = A^{k-j} B,\\quad \\Psi_{kj} = A^{k-j}\\; (j \\le k),

where ``D = [d_0 … d_{N-1}]`` is the additive disturbance of x+ = A x + B u + d (3.25, 4.38).
The outputs are ``Y = (I_N ⊗ C) X`` (3.6).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla


def prediction_matrices(
    A: np.ndarray, B: np.ndarray, N: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(Φ, Γ, Ψ)`` with ``X = Φ x0 + Γ U + Ψ D`` over ``x_1 … x_N``.

    Parameters
    ----------
    A, B
        Discrete model, ``(n, n)`` and ``(n, m)`` (thesis 3.1).
    N
        Prediction horizon.

    Returns
    -------
    tuple of numpy.ndarray
        ``Φ`` ``(N n, n)``, ``Γ`` ``(N n, N m)``, ``Ψ`` ``(N n, N n)``.
    """
    n = A.shape[0]
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(A @ powers[-1])
    Phi = np.vstack(powers[1:])
    # block (k, j) is the power k − j (zero above the diagonal): index 0 is a zero block
    lag = np.subtract.outer(np.arange(N), np.arange(N))
    pick = np.where(lag >= 0, lag + 1, 0)

    def toeplitz(blocks: np.ndarray) -> np.ndarray:
        rows, cols = blocks.shape[1:]
        padded = np.concatenate([np.zeros((1, rows, cols)), blocks])
        return padded[pick].transpose(0, 2, 1, 3).reshape(N * rows, N * cols)

    P = np.array(powers[:N])
    return Phi, toeplitz(P @ B), toeplitz(P)


def hold_matrix(N: int, Nu: int, m: int) -> np.ndarray:
    """Return ``S`` ``(N m, Nu m)`` with ``U = S z``: inputs after ``Nu`` hold ``u_{Nu-1}``."""
    S = np.zeros((N * m, Nu * m))
    for k in range(N):
        j = min(k, Nu - 1)
        S[k * m : (k + 1) * m, j * m : (j + 1) * m] = np.eye(m)
    return S


def target_map(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, Q: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Linear map from ``(r, d)`` to the steady-state target ``(x_s, u_s)`` (erratum 7).

    The target satisfies the equilibrium equation ``x_s = A x_s + B u_s + d`` (in the
    least-squares sense if no exact equilibrium exists), and among those it minimises
    ``||C x_s − r||_Q``; remaining freedom is resolved by the minimum norm of ``(x_s, u_s)``.

    Parameters
    ----------
    A, B, C
        Discrete model.
    Q
        Output weight, ``(p, p)``, positive semidefinite.

    Returns
    -------
    tuple of numpy.ndarray
        ``T_r`` ``(n + m, p)`` and ``T_d`` ``(n + m, n)`` with ``[x_s; u_s] = T_r r + T_d d``.
    """
    n, m = B.shape
    p = C.shape[0]
    E = np.hstack([np.eye(n) - A, -B])
    Csel = np.hstack([C, np.zeros((p, m))])
    evals, evecs = np.linalg.eigh(Q)
    Qh = np.sqrt(np.clip(evals, 0.0, None))[:, None] * evecs.T
    E_pinv = np.linalg.pinv(E)
    null = sla.null_space(E)
    W = null @ np.linalg.pinv(Qh @ Csel @ null) @ Qh
    T_r = W
    T_d = (np.eye(n + m) - W @ Csel) @ E_pinv
    return T_r, T_d
