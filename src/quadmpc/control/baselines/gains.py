"""Default gains of the baselines, derived from the vehicle by the project's design rules.

Nothing here is typed in per vehicle. :func:`baseline_design` takes the vehicle's hover
authority (:func:`~quadmpc.control.design.hover_authority`: tilt, vertical and angular
acceleration the rotors can still give) and the loop bandwidths the MPC design derives from
it (:func:`~quadmpc.control.design.loop_bandwidths`: attitude bandwidth from the
authority and the motor lag, yaw and altitude from their authority, position a
time-scale separation below attitude, all capped by the sample rate). Each baseline turns
those into its own gains:

* cascaded PID: :func:`cascade_gains`, the P → PI cascade on a double integrator whose
  closed loop has the poles ``{−ω, −ω, −ε·ω}``;
* SE(3): ``k_x = m·ω_xy²``, ``k_v = 2·m·ω_xy`` (and per axis ``k_R = J·ω_att²``,
  ``k_Ω = 2·J·ω_att``): a critically damped error dynamics at the design bandwidths;
* LQR and the centralized MPCs: Bryson's rule (:func:`bryson_weights`), each state weighted
  by the inverse square of the excursion the design rules size the loops for;
* ADRC: ``s_CL = −ω`` per channel and the observer ``observer_ratio`` times faster (thesis
  4.22–4.23).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadmpc.control.design import DesignRules, SensorNoise, loop_bandwidths
from quadmpc.errors import ParameterError
from quadmpc.model import STATE_NAMES, QuadParams, Quadrotor

INTEGRAL_RATIO = 0.1
"""ε: the integrator's pole at ``ε·ω`` (at most 1/4 for real cascade gains)."""


@dataclass(frozen=True)
class BaselineDesign:
    """What every baseline's default gains come from (see the module docstring).

    Attributes
    ----------
    vehicle : QuadParams
    rules : DesignRules
    bandwidth : dict of str to float
        Closed-loop bandwidth of each channel ``x, y, z, phi, theta, psi`` (rad/s).
    authority : dict of str to float
        :func:`~quadmpc.control.design.hover_authority` of the vehicle.
    max_tilt : float
        The largest tilt the rules allow the vehicle (rad).
    """

    vehicle: QuadParams
    rules: DesignRules
    bandwidth: dict[str, float]
    authority: dict[str, float]
    max_tilt: float

    @property
    def rate_bounds(self) -> dict[str, float]:
        """Largest roll/pitch and yaw rates the loops are sized for (rad/s), as the MPC
        design bounds them: ``2·ω·step``, at least 30 °/s."""
        floor = math.radians(30.0)
        return {
            "tilt": max(2.0 * self.bandwidth["theta"] * self.max_tilt, floor),
            "yaw": max(2.0 * self.bandwidth["psi"] * self.rules.yaw_step, floor),
        }


def baseline_design(
    vehicle: QuadParams,
    Ts: float,
    rules: DesignRules | None = None,
    noise: SensorNoise | None = None,
) -> BaselineDesign:
    """The bandwidths and limits of ``vehicle`` for laws sampled every ``Ts`` seconds.

    The bandwidths are those the MPC design gives the SISO loops with every loop at ``Ts``
    (:func:`~quadmpc.control.design.loop_bandwidths`), capped by the sensors' latency when
    ``noise`` is given.
    """
    rules = rules or DesignRules()
    bandwidth, authority, _ = loop_bandwidths(
        vehicle, noise=noise, Ts_outer=Ts, Ts_inner=Ts, rules=rules
    )
    bandwidth = {name: float(value) for name, value in bandwidth.items()}
    return BaselineDesign(vehicle, rules, bandwidth, authority, authority["max_tilt"])


def cascade_gains(omega: float, ratio: float = INTEGRAL_RATIO) -> tuple[float, float, float]:
    """Gains ``(k_outer, k_inner, ki_inner)`` of a P outer loop around a PI inner loop on a
    double integrator ``ÿ = u`` whose closed loop has the poles ``{−ω, −ω, −ε·ω}``.

    With ``v_sp = k_o·(r − y)`` and ``u = k_i·(v_sp − ẏ) + ki·∫(v_sp − ẏ)`` the
    characteristic polynomial is ``s³ + k_i s² + (k_i k_o + ki) s + ki k_o``; matching
    ``(s + ω)²(s + εω)`` gives ``k_i = (2 + ε)ω``, ``k_o`` the larger root of
    ``k_i k_o² − (1 + 2ε)ω² k_o + εω³ = 0`` (real for ε ≤ 1/4) and ``ki = εω³/k_o``.
    """
    if not (math.isfinite(omega) and omega > 0):
        raise ParameterError(f"omega: expected a bandwidth > 0 rad/s, got {omega!r}")
    if not 0 < ratio <= 0.25:
        raise ParameterError(f"ratio: expected 0 < ε <= 1/4 (real gains), got {ratio!r}")
    k_inner = (2.0 + ratio) * omega
    b = (1.0 + 2.0 * ratio) * omega**2
    k_outer = (b + math.sqrt(b * b - 4.0 * k_inner * ratio * omega**3)) / (2.0 * k_inner)
    return k_outer, k_inner, ratio * omega**3 / k_outer


def state_scales(design: BaselineDesign) -> np.ndarray:
    """The excursion of each of the 12 states the loops are sized for (SI units): the
    position and altitude steps, the speed and climb bounds, the largest tilt, the yaw step,
    and the rate bounds of :attr:`BaselineDesign.rate_bounds`."""
    r = design.rules
    rates = design.rate_bounds
    scale = {
        "x": r.position_step, "y": r.position_step, "z": r.altitude_step,
        "vx": r.max_speed, "vy": r.max_speed, "vz": r.max_climb,
        "phi": design.max_tilt, "theta": design.max_tilt, "psi": r.yaw_step,
        "p": rates["tilt"], "q": rates["tilt"], "r": rates["yaw"],
    }  # fmt: skip
    return np.array([scale[name] for name in STATE_NAMES])


def bryson_weights(design: BaselineDesign) -> tuple[np.ndarray, np.ndarray]:
    """Bryson's rule on the 12-state hover model with rotor-command inputs:
    ``Q = diag(1/s_i²)`` over :func:`state_scales`, ``R = diag(1/Δw²)`` with ``Δw`` the
    smaller room of a rotor's command from its hover value to either limit.

    Returns
    -------
    Q : numpy.ndarray, shape (12,)
    R : numpy.ndarray, shape (4,)
    """
    p = design.vehicle
    w0 = Quadrotor(p).hover()[1]
    room = np.minimum(w0 - p.w_min, p.w_max - w0)
    return 1.0 / state_scales(design) ** 2, 1.0 / room**2
