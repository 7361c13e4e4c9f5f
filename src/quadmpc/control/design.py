"""Controllers designed for the vehicle at hand, from stated rules (issue 10).

:func:`design_controller` takes a vehicle (mass, inertia, arm, thrust and torque
coefficients, motor time constant — :class:`~quadmpc.model.QuadParams`), the control rates
and the sensor noise, and returns the SISO scheme's loop weights, horizons and bounds and its
estimator's bandwidths, with the reasons (:class:`Design`). The thesis presets keep the
thesis' weights; every other vehicle should start here.

The rules, in order (each number is a :class:`DesignRules` field):

1. **Authority at hover.** From the mixing matrix and the rotor limits: the largest tilt
   that keeps ``thrust_margin`` of the hover thrust available vertically, each axis' torque
   and hence angular acceleration, the vertical acceleration up and down
   (:func:`hover_authority`).
2. **Motor bandwidth.** ``ω_m = 1/τ``. The inner loops model the lag as a state
   (:func:`~quadmpc.control.loops.with_actuator_lag`), so they may close at ``ω_m`` but not
   beyond: an actuator cannot be driven much faster than it responds.
3. **Inner loops** (θ, φ, ψ, z): the bandwidth a step of ``yaw_step``
   (``altitude_step``) can reach without exceeding the axis' acceleration authority,
   ``ω = sqrt(a_max/step)`` (the peak acceleration of a critically damped response); for
   θ and φ the step is the tilt the position loop commands for ``position_step``, which
   gives ``ω_att = (α·g·separation²/position_step)^(1/4)``. Each is capped by ``ω_m`` and
   by the sample rate (``samples_per_period`` samples per closed-loop period:
   ``ω ≤ 2π/(samples_per_period·Ts)``).
4. **Outer loops** (x, y): time-scale separation from the attitude loops they command,
   ``ω_xy ≤ ω_att/separation``, the same authority rule with the tilt-limited
   horizontal acceleration ``g·tan θ_max`` over ``position_step``, and the sensors'
   latency (delay plus half a sample period): ``ω_xy ≤ delay_phase/latency``.
5. **Weights.** ``Q = 1`` on the output; ``R`` is found by bisection so that the slowest
   closed-loop pole of the loop's LQR (its model at its sample time, lag included) sits at
   the target bandwidth. A DARE terminal weight makes the finite horizon act like that LQR;
   the horizon covers ``horizon_periods`` closed-loop time constants.
6. **Observers.** Each estimated channel's disturbance bandwidth is ``observer_ratio``
   times its loop's (ADRC's 3–10 rule, 4.23), lowered until the estimate's noise standard
   deviation is at most ``noise_fraction`` of the channel's acceleration authority (the
   steady-state noise of the observer under the sensors' noise, a discrete Lyapunov
   equation) and the phase lost to the sensors' latency stays within ``delay_phase``; a
   Kalman filter's disturbance drift σ_f or an ESO's pole is then found by bisection for
   that bandwidth. A sensor slower than the observer is taken with its std times
   ``√(reads per sample)`` (:meth:`SensorNoise.at`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import scipy.linalg

from quadmpc._threads import one_blas_thread
from quadmpc.control.loops import LOOP_OUTPUTS, LOOP_SUBSYSTEM, with_actuator_lag
from quadmpc.control.settings import (
    CHANNELS,
    ControllerSettings,
    ESOSettings,
    EstimatorSettings,
    KalmanSettings,
    LoopSettings,
)
from quadmpc.errors import ParameterError
from quadmpc.estimation import ChannelModel, DisturbanceKalmanFilter
from quadmpc.estimation.analysis import disturbance_bandwidth, estimate_noise_std
from quadmpc.model import QuadParams, Quadrotor, subsystem

_GROUPS = ("position", "velocity", "angle", "rate")
#: The sensor groups each loop's and channel's measurements come from.
_SENSED_BY = {
    **dict.fromkeys(("x", "y", "z"), ("position", "velocity")),
    **dict.fromkeys(("phi", "theta", "psi"), ("angle", "rate")),
}


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviation of one measurement sample (white), per group of the 12-state,
    and the sensors' sample rates.

    Attributes
    ----------
    position, velocity, angle, rate : float
        m, m/s, rad, rad/s; 0 for an ideal sensor.
    rates : dict of str to float
        Sample rate (Hz) of each group's sensor; a group left out is sampled at every
        observer tick.
    delays : dict of str to float
        Latency (s) of each group's sensor; 0 if left out.
    """

    position: float = 0.0
    velocity: float = 0.0
    angle: float = 0.0
    rate: float = 0.0
    rates: dict[str, float] = field(default_factory=dict)
    delays: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in _GROUPS:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ParameterError(f"noise.{name}: expected a std >= 0, got {v!r}")
        for name, hz in self.rates.items():
            if name not in _GROUPS or not (math.isfinite(hz) and hz > 0):
                raise ParameterError(f"noise.rates.{name}: expected a rate > 0 Hz of a group")
        for name, delay in self.delays.items():
            if name not in _GROUPS or not (math.isfinite(delay) and delay >= 0):
                raise ParameterError(f"noise.delays.{name}: expected a delay >= 0 s of a group")

    def latency(self, *groups: str) -> float:
        """The worst effective latency of some groups (s): the delay plus half a sample
        period (the average age of a held sample)."""
        return max(
            self.delays.get(g, 0.0) + (0.5 / self.rates[g] if g in self.rates else 0.0)
            for g in groups
        )

    def at(self, Ts: float) -> dict[str, float]:
        """Each group's noise as an observer ticking every ``Ts`` should assume it: a sensor
        slower than the observer is read ``n = 1/(rate·Ts)`` times per sample, which the
        observer must not take for ``n`` independent samples, so its std is taken
        ``√n`` times larger."""
        out = {}
        for name in _GROUPS:
            reads = max(1.0, 1.0 / (self.rates.get(name, 1.0 / Ts) * Ts))
            out[name] = getattr(self, name) * math.sqrt(reads)
        return out


@dataclass(frozen=True)
class DesignRules:
    """The constants of the design rules (see the module docstring).

    Attributes
    ----------
    thrust_margin : float
        Hover thrust fraction kept vertical at the largest tilt (> 1): ``cos θ_max ≥
        thrust_margin·m·g/F_max``.
    max_tilt : float
        Upper limit of the tilt bound (rad), whatever the thrust allows.
    yaw_step : float
        Heading step the yaw loop is sized for (rad).
    position_step, altitude_step : float
        Position and altitude steps the loops are sized for (m); the attitude loops are
        sized for the tilt the position loop commands for its step.
    separation : float
        Attitude-to-position bandwidth ratio.
    samples_per_period : float
        Samples per closed-loop period at the least.
    horizon_periods : float
        Prediction horizon in closed-loop time constants ``1/ω``.
    observer_ratio : float
        Disturbance-estimation bandwidth over the loop bandwidth.
    noise_fraction : float
        Largest disturbance-estimate noise, as a fraction of the channel's authority.
    delay_phase : float
        Phase (rad) a loop or observer may lose to its sensors' latency at its bandwidth:
        ``ω ≤ delay_phase/latency``.
    max_speed, max_climb : float
        Velocity bounds (m/s) of the horizontal and vertical loops.
    """

    thrust_margin: float = 1.3
    max_tilt: float = math.radians(25.0)
    yaw_step: float = math.radians(30.0)
    position_step: float = 0.5
    altitude_step: float = 0.3
    separation: float = 4.0
    samples_per_period: float = 20.0
    horizon_periods: float = 6.0
    observer_ratio: float = 3.0
    noise_fraction: float = 0.02
    delay_phase: float = 0.3
    max_speed: float = 2.0
    max_climb: float = 1.0


@dataclass(frozen=True)
class Design:
    """A designed controller and why it is what it is.

    Attributes
    ----------
    settings : ControllerSettings
        Build it with :func:`~quadmpc.control.build_controller`.
    bandwidth : dict of str to float
        Target closed-loop bandwidth of each loop (rad/s).
    observer_bandwidth : dict of str to float
        Disturbance-estimation bandwidth of each estimated channel (rad/s).
    authority : dict of str to float
        :func:`hover_authority` of the vehicle.
    notes : list of str
        Which rule set each number.
    """

    settings: ControllerSettings
    bandwidth: dict[str, float]
    observer_bandwidth: dict[str, float]
    authority: dict[str, float]
    notes: list[str] = field(default_factory=list)


def hover_authority(params: QuadParams, margin: float = 1.3, tilt_cap: float = math.pi / 2):
    """What the rotors can still do at hover, from the mixing matrix and the rotor limits.

    Returns
    -------
    dict
        ``max_tilt`` (rad, keeping ``margin`` of the hover thrust vertical, at most
        ``tilt_cap``); ``accel_up``, ``accel_down`` (m/s² around hover); ``alpha_x``,
        ``alpha_y``, ``alpha_z`` (rad/s²: the largest single-axis torque at hover thrust
        over the inertia); ``tilt_accel`` (m/s², ``g·tan max_tilt``).
    """
    quad = Quadrotor(params)
    p = params
    w0 = quad.M_inv @ np.array([p.mass * p.g, 0.0, 0.0, 0.0])
    if np.any(w0 < p.w_min) or np.any(w0 > p.w_max):
        raise ParameterError(f"{p.name}: cannot hover within the rotor limits (w = {w0})")
    f_max = 4 * p.kf * p.w_max
    ratio = margin * p.mass * p.g / f_max
    max_tilt = min(tilt_cap, math.acos(min(ratio, 1.0)))
    out = {
        "max_tilt": max_tilt,
        "accel_up": f_max / p.mass - p.g,
        "accel_down": p.g - 4 * p.kf * p.w_min / p.mass,
        "tilt_accel": p.g * math.tan(max_tilt),
    }
    axes = zip(("alpha_x", "alpha_y", "alpha_z"), p.inertia, strict=True)
    for j, (name, inertia) in enumerate(axes):
        direction = quad.M_inv[:, j + 1]
        room = [
            (p.w_max - w) / d if d > 0 else (p.w_min - w) / d
            for w, d in zip(w0, direction, strict=True)
            if abs(d) > 1e-15
        ]
        out[name] = min(room) / inertia
    return out


def _lqr_bandwidth(Ad: np.ndarray, Bd: np.ndarray, C: np.ndarray, r: float, Ts: float) -> float:
    """The slowest closed-loop pole magnitude |s| (rad/s) of the LQR with Q = CᵀC, R = r.

    The gain depends on the ratio of Q and R only: the larger of the two is scaled to 1, so
    that the Riccati equation stays well conditioned over the twelve decades of ``r`` that
    :func:`_loop_weight` searches (with Q = CᵀC itself, scipy's QZ reordering fails at
    r ≈ 1e8 on an AMD EPYC's LAPACK).
    """
    scale = max(r, 1.0)
    Q = C.T @ C / scale
    R = np.array([[r / scale]])
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    z = np.linalg.eigvals(Ad - Bd @ K)
    return float(np.min(np.abs(np.log(z.astype(complex))) / Ts))


def _bisect(f: Callable[[float], float], target: float, lo: float, hi: float) -> float:
    """``x`` in ``[lo, hi]`` (log scale) with ``f(x) = target``, ``f`` decreasing."""
    a, b = math.log(lo), math.log(hi)
    for _ in range(60):  # 2⁻⁶⁰ of the log range: far below any rule's precision
        mid = 0.5 * (a + b)
        if f(math.exp(mid)) > target:
            a = mid
        else:
            b = mid
    return math.exp(0.5 * (a + b))


def _loop_weight(quad: Quadrotor, loop: str, Ts: float, omega: float, lag: float) -> float:
    """The input weight ``R`` (with ``Q = 1``) that puts the loop's LQR at ``omega``."""
    bandwidth, lo, hi = _weight_search(quad, loop, Ts, omega, lag)
    return _bisect(bandwidth, omega, lo, hi)


def _weight_search(
    quad: Quadrotor, loop: str, Ts: float, omega: float, lag: float
) -> tuple[Callable[[float], float], float, float]:
    """The loop's LQR bandwidth as a function of its input weight ``r``, and the range of
    ``r`` searched for ``omega``."""
    model = subsystem(quad, LOOP_SUBSYSTEM[loop], Ts)
    Ad, Bd = model.Ad, model.Bd
    C = np.zeros((1, len(model.states)))
    C[0, model.states.index(LOOP_OUTPUTS[loop][0])] = 1.0
    if lag > 0:
        Ad, Bd, lagged = with_actuator_lag(model, lag)
        C = np.hstack([C, np.zeros((1, len(lagged)))])
    # The double integrator's LQR with Q = 1, R = r has ω = (b²/r)^(1/4): search around it.
    r0 = float(np.max(np.abs(model.B))) ** 2 / omega**4
    return (lambda r: _lqr_bandwidth(Ad, Bd, C, r, Ts)), 1e-6 * r0, 1e6 * r0


@functools.lru_cache(maxsize=256)  # x/y and φ/θ share their channel model
def _observer_bandwidth(
    kind: str,
    b: float,
    drag: float,
    Ts: float,
    stds: tuple[float, float],
    target: float,
    budget: float,
) -> tuple[float, float]:
    """``(parameter, bandwidth)``: the Kalman σ_f or the velocity ESO's ω_o giving the
    disturbance bandwidth ``target``, lowered until the estimate noise fits ``budget``."""

    def build(value: float):
        if kind == "kalman":
            return DisturbanceKalmanFilter.for_channel(
                Ts, b, drag=drag, position_std=stds[0], velocity_std=stds[1],
                disturbance_rate_std=value,
            )  # fmt: skip
        return ChannelModel(b, value, drag, "velocity").observer(Ts)

    def bandwidth(value: float) -> float:
        try:
            return disturbance_bandwidth(build(value), Ts)
        except ParameterError:  # no −3 dB crossing below Nyquist: faster than that
            return math.pi / Ts

    bounds = (1e-6, 1e6) if kind == "kalman" else (1e-2, 0.5 / Ts)
    value = _bisect(lambda v: -bandwidth(v), -target, *bounds)
    noise = estimate_noise_std(build(value), list(stds) if kind == "kalman" else [stds[1]])[-1]
    if noise > budget:  # the noise-limited value: the estimate's noise grows with the value
        value = _bisect(
            lambda v: (
                -estimate_noise_std(build(v), list(stds) if kind == "kalman" else [stds[1]])[-1]
            ),
            -budget,
            bounds[0],
            value,
        )
    return value, bandwidth(value)


def loop_bandwidths(
    vehicle: QuadParams,
    *,
    noise: SensorNoise | None = None,
    Ts_outer: float = 0.05,
    Ts_inner: float = 0.01,
    rules: DesignRules | None = None,
) -> tuple[dict[str, float], dict[str, float], list[str]]:
    """Rules 1–4 of the module docstring: the closed-loop bandwidth of each loop.

    Returns
    -------
    bandwidth : dict of str to float
        Target bandwidth (rad/s) of the loops ``x, y, theta, phi, psi, z``.
    authority : dict of str to float
        :func:`hover_authority` of the vehicle.
    notes : list of str
        Which rule set each number.
    """
    rules = rules or DesignRules()
    noise = noise or SensorNoise()
    auth = hover_authority(vehicle, rules.thrust_margin, rules.max_tilt)
    tau = vehicle.motor_time_constant
    notes: list[str] = []
    motor = math.inf if tau == 0 else 1.0 / tau

    def sampled(omega: float, Ts: float, what: str) -> float:
        cap = 2 * math.pi / (rules.samples_per_period * Ts)
        if omega > cap:
            notes.append(f"{what}: {omega:.3g} rad/s capped at {cap:.3g} by Ts = {Ts:g} s")
        return min(omega, cap)

    tilt = auth["max_tilt"]
    # The attitude loop is sized for the tilt the position loop commands: a position step
    # s at the position bandwidth ω_att/k needs a peak acceleration (ω_att/k)²·s, i.e. a
    # tilt (ω_att/k)²·s/g, which the attitude loop reaches at ω_att with a peak angular
    # acceleration ω_att²·tilt ≤ α: ω_att ≤ (α·g·k²/s)^(1/4).
    alpha = min(auth["alpha_x"], auth["alpha_y"])
    w_att = (alpha * vehicle.g * rules.separation**2 / rules.position_step) ** 0.25
    w_att = sampled(min(w_att, motor), Ts_inner, "attitude")
    w_yaw = sampled(min(math.sqrt(auth["alpha_z"] / rules.yaw_step), motor), Ts_inner, "yaw")
    a_z = min(auth["accel_up"], auth["accel_down"])
    w_z = sampled(min(math.sqrt(a_z / rules.altitude_step), motor), Ts_inner, "altitude")
    w_xy = min(w_att / rules.separation, math.sqrt(auth["tilt_accel"] / rules.position_step))
    w_xy = sampled(w_xy, Ts_outer, "position")
    bandwidth = {"x": w_xy, "y": w_xy, "theta": w_att, "phi": w_att, "psi": w_yaw, "z": w_z}
    for name, omega in bandwidth.items():
        latency = noise.latency(*_SENSED_BY[name])
        if latency > 0 and omega > rules.delay_phase / latency:
            bandwidth[name] = rules.delay_phase / latency
            notes.append(
                f"{name}: {omega:.3g} rad/s capped at {bandwidth[name]:.3g} by the sensors' "
                f"{latency * 1e3:.3g} ms latency"
            )
    w_xy, w_att, w_yaw, w_z = (bandwidth[n] for n in ("x", "theta", "psi", "z"))
    notes.append(
        f"motor {motor:.3g} rad/s; attitude {w_att:.3g}, yaw {w_yaw:.3g}, altitude "
        f"{w_z:.3g}, position {w_xy:.3g} rad/s; max tilt {math.degrees(tilt):.3g}°"
    )
    return bandwidth, auth, notes


def design_controller(
    vehicle: QuadParams,
    *,
    noise: SensorNoise | None = None,
    Ts_outer: float = 0.05,
    Ts_inner: float = 0.01,
    Ts_observer: float | None = None,
    estimator: Literal["kalman", "eso", "none"] = "kalman",
    rules: DesignRules | None = None,
) -> Design:
    """Design the SISO scheme (thesis 3.3.2) for ``vehicle`` by the module's rules.

    Parameters
    ----------
    vehicle
        The vehicle, its motor time constant included.
    noise
        The sensors' noise per sample (at the observer's rate); ``None`` for ideal sensors
        (the observers then use a nominal millimetre-level noise for their gains).
    Ts_outer, Ts_inner
        Sample times of the x, y loops and of the θ, φ, ψ, z loops (s).
    Ts_observer
        Sample time of the estimator (s); default ``Ts_inner``.
    estimator
        ``kalman`` (position and velocity fused), ``eso`` (velocity-fed ESOs) or ``none``.
    rules
        The design constants.

    Returns
    -------
    Design
    """
    with one_blas_thread():  # small matrices only: a second BLAS thread would only spin
        return _design(vehicle, noise, Ts_outer, Ts_inner, Ts_observer, estimator, rules)


def _design(
    vehicle: QuadParams,
    noise: SensorNoise | None,
    Ts_outer: float,
    Ts_inner: float,
    Ts_observer: float | None,
    estimator: str,
    rules: DesignRules | None,
) -> Design:
    rules = rules or DesignRules()
    noise = noise or SensorNoise()
    quad = Quadrotor(vehicle)
    bandwidth, auth, notes = loop_bandwidths(
        vehicle, noise=noise, Ts_outer=Ts_outer, Ts_inner=Ts_inner, rules=rules
    )
    tau = vehicle.motor_time_constant
    tilt = auth["max_tilt"]
    a_z = min(auth["accel_up"], auth["accel_down"])
    w_att, w_yaw = bandwidth["theta"], bandwidth["psi"]
    rate_bound = max(2.0 * w_att * tilt, math.radians(30.0))
    yaw_rate = max(2.0 * w_yaw * rules.yaw_step, math.radians(30.0))
    bounds = {
        "x": {"vx": (-rules.max_speed, rules.max_speed), "theta": (-tilt, tilt)},
        "y": {"vy": (-rules.max_speed, rules.max_speed), "phi": (-tilt, tilt)},
        "theta": {"theta": (-tilt, tilt), "q": (-rate_bound, rate_bound)},
        "phi": {"phi": (-tilt, tilt), "p": (-rate_bound, rate_bound)},
        "psi": {"r": (-yaw_rate, yaw_rate)},
        "z": {"vz": (-rules.max_climb, rules.max_climb)},
    }
    loops = {}
    for name, omega in bandwidth.items():
        Ts = Ts_outer if name in ("x", "y") else Ts_inner
        lag = tau if name not in ("x", "y") else 0.0
        R = _loop_weight(quad, name, Ts, omega, lag)
        N = int(min(50, max(10, math.ceil(rules.horizon_periods / (omega * Ts)))))
        loops[name] = LoopSettings(Ts=Ts, N=N, Q=1.0, R=R, bounds=bounds[name], terminal="dare")
    observer_bw: dict[str, float] = {}
    est = EstimatorSettings()
    if estimator != "none":
        Ts_obs = Ts_observer or Ts_inner
        seen = noise.at(Ts_obs)
        stds = {
            "x": (seen["position"], seen["velocity"]),
            "z": (seen["position"], seen["velocity"]),
            "phi": (seen["angle"], seen["rate"]),
        }
        nominal = {"x": (1e-3, 1e-2), "z": (1e-3, 1e-2), "phi": (math.radians(0.05),) * 2}
        authority = {
            "x": auth["tilt_accel"],
            "y": auth["tilt_accel"],
            "z": a_z,
            "phi": auth["alpha_x"],
            "theta": auth["alpha_y"],
            "psi": auth["alpha_z"],
        }
        values: dict[str, float] = {}
        for c in CHANNELS:
            group = {"y": "x", "theta": "phi", "psi": "phi"}.get(c, c)
            std = tuple(s if s > 0 else n for s, n in zip(stds[group], nominal[group], strict=True))
            model = subsystem(quad, c, Ts_obs)
            b, drag = model.B[1, 0], -model.A[1, 1]
            # At most a quarter of the Nyquist frequency: the observer must see it sampled.
            target = min(rules.observer_ratio * bandwidth[c], 0.25 * math.pi / Ts_obs)
            if noise.latency(*_SENSED_BY[c]) > 0:
                target = min(target, rules.delay_phase / noise.latency(*_SENSED_BY[c]))
            values[c], observer_bw[c] = _observer_bandwidth(
                estimator, b, drag, Ts_obs, std, target, rules.noise_fraction * authority[c]
            )
            if observer_bw[c] < 0.99 * target:
                notes.append(
                    f"{c}: disturbance bandwidth {observer_bw[c]:.3g} rad/s, noise-limited "
                    f"below {target:.3g}"
                )
        if estimator == "kalman":
            kalman = KalmanSettings(
                Ts=Ts_obs,
                position_std=seen["position"] or nominal["x"][0],
                velocity_std=seen["velocity"] or nominal["x"][1],
                angle_std=seen["angle"] or nominal["phi"][0],
                rate_std=seen["rate"] or nominal["phi"][1],
                disturbance_rate=values,
            )
            est = EstimatorSettings(kind="kalman", channels=CHANNELS, kalman=kalman, use_state=True)
        else:
            eso = ESOSettings(Ts=Ts_obs, measure="velocity", bandwidth=values)
            est = EstimatorSettings(kind="eso", channels=CHANNELS, eso=eso, use_state=True)
    settings = ControllerSettings(architecture="siso", loops=loops, estimator=est)
    return Design(settings, bandwidth, observer_bw, auth, notes)
