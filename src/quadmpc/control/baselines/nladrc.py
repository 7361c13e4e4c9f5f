"""Nonlinear ADRC on the attitude channels: Han's tracking differentiator and nonlinear
state-error feedback around the LADRC of :mod:`quadmpc.control.baselines.ladrc`.

Han's ADRC ("From PID to active disturbance rejection control", IEEE TIE 2009) has three
parts; the thesis (Chapter 4) linearises two of them. Here the attitude channels (φ, θ, ψ)
get Han's nonlinear forms back, the translation keeps the linear law, and the extended
state observers stay the estimator's (as in LADRC):

* **Tracking differentiator (TD).** The attitude setpoint of the position loop (ZYX angles)
  is followed per axis by ``v₁ ← v₁ + h·v₂``, ``v₂ ← v₂ + h·fhan(v₁ − r, v₂, r₀, h₀)``
  (:func:`fhan`, Han's time-optimal synthesis): for large changes ``v₁`` reaches a new
  setpoint as fast as an angular acceleration ``r₀`` allows, without overshoot; for small
  ones it is the critically damped filter ``s² + 2s/h₀ + 1/h₀²`` (Han's filter factor
  ``h₀ > h``), and ``v₂`` is the smoothed rate (the feedforward ``Ω_d``). ``r₀`` is
  ``td_fraction`` of the single-axis angular acceleration the rotors have at hover
  (:func:`~quadmpc.control.design.hover_authority`: the setpoint never asks for more than
  the rotors can give); ``1/h₀`` is ``observer_ratio`` times the axis' bandwidth (the
  design rules' separation of observers from their loop, thesis 4.23), so that the TD
  filters the setpoint the position loop computes from noisy measurements.
* **Nonlinear state-error feedback (NLSEF).** ``α = −k₁·fal(e_R, α₁, δ) + k₂·fal(e_Ω, α₂, δ_Ω)
  − â`` with :func:`fal` — linear within ``|e| ≤ δ``, ``|e|^α`` beyond: with ``α₁ < 1`` the
  angle gain falls for large errors (less saturation), with ``α₂ > 1`` the rate gain rises
  (more damping), Han's ``0 < α₁ < 1 < α₂``. ``k₁ = k_p·δ^(1−α₁)`` and
  ``k₂ = k_d·δ_Ω^(1−α₂)`` make the law equal the LADRC's PD (``k_p = ω²``, ``k_d = 2ω``,
  4.22) inside the linear zone, so the vehicle's design bandwidth ω still sets it; the
  rate zone is ``δ_Ω = ω·δ``.
"""

from __future__ import annotations

import math

import numpy as np

from quadmpc.control.baselines.base import attitude_error, euler, rotation
from quadmpc.control.baselines.gains import BaselineDesign
from quadmpc.control.baselines.ladrc import QuadLADRC
from quadmpc.control.baselines.settings import BaselineSettings
from quadmpc.model import Quadrotor
from quadmpc.references import ReferenceSample


def fal(e: np.ndarray, alpha: float, delta: np.ndarray) -> np.ndarray:
    """Han's ``fal(e, α, δ)``: ``e/δ^(1−α)`` for ``|e| ≤ δ``, ``|e|^α·sign(e)`` beyond
    (continuous at ``|e| = δ``)."""
    e = np.asarray(e, dtype=float)
    inside = np.abs(e) <= delta
    return np.where(inside, e / delta ** (1.0 - alpha), np.abs(e) ** alpha * np.sign(e))


def fhan(x1: float, x2: float, r: float, h: float) -> float:
    """Han's time-optimal synthesis function ``fhan(x₁, x₂, r, h)`` (Han 2009, eq. 15): the
    acceleration, at most ``r`` in magnitude, that brings the discrete double integrator of
    step ``h`` from ``(x₁, x₂)`` to rest at the origin in the fewest steps."""
    d = r * h
    d0 = h * d
    y = x1 + h * x2
    a0 = math.sqrt(d * d + 8.0 * r * abs(y))
    a = x2 + 0.5 * (a0 - d) * math.copysign(1.0, y) if abs(y) > d0 else x2 + y / h
    return -r * math.copysign(1.0, a) if abs(a) > d else -r * a / d


class TrackingDifferentiator:
    """Han's discrete TD on three angles (module docstring), yaw taken the short way.

    Parameters
    ----------
    r0 : numpy.ndarray, shape (3,)
        Largest setpoint acceleration per axis (rad/s²).
    h : float
        Step (s): the law's sample time.
    h0 : numpy.ndarray, shape (3,)
        Filter factor per axis (s), at least ``h``.
    """

    def __init__(self, r0: np.ndarray, h: float, h0: np.ndarray) -> None:
        self.r0, self.h = np.asarray(r0, dtype=float), h
        self.h0 = np.maximum(np.asarray(h0, dtype=float), h)
        self.v1, self.v2 = np.zeros(3), np.zeros(3)

    def reset(self, angles: np.ndarray) -> None:
        """At rest at ``angles``."""
        self.v1, self.v2 = np.array(angles, dtype=float), np.zeros(3)

    def update(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One step towards ``target``: the tracked angles and their rates."""
        h = self.h
        err = target - self.v1
        err[2] = math.remainder(err[2], 2.0 * math.pi)  # the heading the short way
        accel = np.array([fhan(-err[i], self.v2[i], self.r0[i], self.h0[i]) for i in range(3)])
        self.v1 = self.v1 + h * self.v2
        self.v1[2] = math.remainder(self.v1[2], 2.0 * math.pi)
        self.v2 = self.v2 + h * accel
        return self.v1, self.v2


class QuadNLADRC(QuadLADRC):
    """LADRC on x, y, z; Han's TD and NLSEF on φ, θ, ψ (module docstring)."""

    name = "nladrc"

    def __init__(self, quad: Quadrotor, design: BaselineDesign, settings: BaselineSettings) -> None:
        super().__init__(quad, design, settings)
        nl = settings.nonlinear
        self.alpha = nl.alpha
        bw = np.array([design.bandwidth[c] for c in ("phi", "theta", "psi")])
        self.delta = np.full(3, nl.delta)
        self.delta_rate = bw * nl.delta
        self.k1 = self.kp_att * self.delta ** (1.0 - nl.alpha[0])
        self.k2 = self.kd_att * self.delta_rate ** (1.0 - nl.alpha[1])
        auth = design.authority
        r0 = nl.td_fraction * np.array([auth["alpha_x"], auth["alpha_y"], auth["alpha_z"]])
        self.td = TrackingDifferentiator(r0, self.Ts, 1.0 / (design.rules.observer_ratio * bw))

    def _reset(self, x0: np.ndarray, t0: float) -> None:
        """The TD at rest at the initial attitude."""
        self.td.reset(np.asarray(x0, dtype=float)[6:9])

    def rotation_law(
        self, r: ReferenceSample, x: np.ndarray, f: np.ndarray, R: np.ndarray, Rd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Han's φ, θ, ψ law (module docstring): the setpoint ``Rd`` through the TD, the
        NLSEF on the errors to its output; the TD's angles are logged."""
        angles, rates = self.td.update(euler(Rd))
        e_rate = rates - x[9:12]  # Euler rates ≈ body rates near level flight
        alpha = (
            -self.k1 * fal(attitude_error(R, rotation(*angles)), self.alpha[0], self.delta)
            + self.k2 * fal(e_rate, self.alpha[1], self.delta_rate)
            - f[3:6]
        )
        return alpha, angles
