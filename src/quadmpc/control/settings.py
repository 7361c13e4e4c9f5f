"""Typed controller settings and the thesis' defaults (Sections 3.3.1, 3.3.2, 4.7).

A controller is built from a vehicle (:class:`~quadmpc.model.QuadParams`) and a
:class:`ControllerSettings`; nothing here knows about files. The thesis' values live in
:func:`thesis_loops` and :meth:`ControllerSettings.thesis` — the weights, horizons, sample
times and Tables 3.1–3.3 bounds, with angles in radians (the thesis writes degrees). The
scenario schema (:mod:`quadmpc.io.scenario`) merges a file's settings over these defaults
and converts them to these classes.

Every class is frozen and validated on construction; an invalid value raises
:class:`~quadmpc.errors.ParameterError` naming the field (``loops.x.Nu``, ``estimator.eso.Ts``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import partial
from types import MappingProxyType
from typing import Any, Literal, TypeGuard

import numpy as np

from quadmpc.errors import ParameterError
from quadmpc.model import INPUT_NAMES, MotorFault

Architecture = Literal["siso", "cascade"]
EstimatorKind = Literal["none", "luenberger", "eso", "kalman"]
Channel = Literal["x", "y", "z", "phi", "theta", "psi"]
CHANNELS: tuple[Channel, ...] = ("x", "y", "z", "phi", "theta", "psi")
THESIS_CHANNELS: tuple[Channel, ...] = ("z", "phi", "theta", "psi")
"""The channels the thesis estimates (Sections 3.5, 4.6)."""

Bounds = Mapping[str, tuple[float, float]]

_DEG = math.pi / 180.0
_TILT = (-10 * _DEG, 10 * _DEG)  # Tables 3.1–3.3
_TILT_RATE = (-15 * _DEG, 15 * _DEG)  # Table 3.3 (erratum 4 of docs/conventions.md)
_YAW_RATE = (-60 * _DEG, 60 * _DEG)
_FREE = (-math.inf, math.inf)  # an explicitly unbounded virtual input


def _number(value: object, name: str, *, low: float = 0.0, strict: bool = True) -> float:
    """``value`` as a finite float above ``low`` (or at least ``low`` if not ``strict``)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{name}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < low or (strict and v == low):
        need = f"> {low:g}" if strict else f">= {low:g}"
        raise ParameterError(f"{name}: must be finite and {need}, got {value!r}")
    return v


def _channel_map(value: object, name: str) -> Mapping[str, float]:
    """A mapping of channel name to a positive number."""
    if not isinstance(value, Mapping):
        raise ParameterError(f"{name}: expected a mapping of channel to a number")
    unknown = [k for k in value if k not in CHANNELS]
    if unknown:
        raise ParameterError(
            f"{name}: unknown channel(s) {unknown}; allowed: {', '.join(CHANNELS)}"
        )
    return MappingProxyType({str(k): _number(v, f"{name}.{k}") for k, v in value.items()})


def _weights(value: object, name: str, *, positive: bool) -> float | tuple[float, ...]:
    if isinstance(value, list | tuple):
        if not value:
            raise ParameterError(f"{name}: expected a number or a non-empty list")
        return tuple(_number(v, f"{name}[{i}]", strict=positive) for i, v in enumerate(value))
    return _number(value, name, strict=True)


def _bound_map(value: object, name: str, *, rate: bool) -> Mapping[str, tuple[float, float]]:
    if not isinstance(value, Mapping):
        raise ParameterError(f"{name}: expected a mapping of name to (lower, upper)")
    out: dict[str, tuple[float, float]] = {}
    for key, pair in value.items():
        where = f"{name}.{key}"
        if not isinstance(pair, list | tuple) or len(pair) != 2:
            raise ParameterError(f"{where}: expected (lower, upper), got {pair!r}")
        lo, hi = (
            float(v) if isinstance(v, int | float) and not isinstance(v, bool) else v for v in pair
        )
        if not all(isinstance(v, float) and not math.isnan(v) for v in (lo, hi)):
            raise ParameterError(f"{where}: expected two numbers, got {pair!r}")
        if lo > hi:
            raise ParameterError(f"{where}: lower {lo} > upper {hi}")
        if lo == math.inf or hi == -math.inf:
            raise ParameterError(f"{where}: only -inf below and +inf above mean no bound")
        if rate and (lo > 0 or hi < 0):
            raise ParameterError(
                f"{where}: need lower <= 0 <= upper (holding the input must be allowed), "
                f"got [{lo:g}, {hi:g}]"
            )
        out[str(key)] = (lo, hi)
    return MappingProxyType(out)


@dataclass(frozen=True)
class LoopSettings:
    """One MPC loop: sample time, horizons, weights and constraints (thesis 3.2–3.16).

    Attributes
    ----------
    Ts : float
        Sample time (s).
    N : int
        Prediction horizon (steps), 1 … 500.
    Q, R : float or tuple of float
        Output and input weights: one number for every output / input, or one per output
        (``Q >= 0``) / input (``R > 0``).
    Nu : int, optional
        Control horizon (default ``N``); inputs after it are held.
    bounds : mapping of name to (lower, upper)
        Bounds by state or input name of the loop's model (rad for angles). Inputs left out
        get the vehicle's physical limits; virtual inputs (a state commanded to an inner
        loop, e.g. θ of the x loop) have none and must be given a bound explicitly —
        ``(-inf, inf)`` leaves one free, as Table 3.1 leaves the cascade's ż command.
    rate_bounds : mapping of input name to (lower, upper)
        Bounds on the input change per sample (3.2); must contain 0.
    soft : bool
        State bounds soft (exact-penalty slack, default) or hard.
    terminal : {"none", "dare"}
        Terminal weight: none (the thesis' cost) or the DARE cost-to-go of the loop's weights.
    law : {"mpc", "lqr"}
        ``mpc``, or the baseline ``lqr``: the infinite-horizon LQR of the same model and
        weights, saturated to the input bounds (no state bounds, no preview).
    """

    Ts: float
    N: int
    Q: float | tuple[float, ...]
    R: float | tuple[float, ...]
    Nu: int | None = None
    bounds: Bounds = field(default_factory=dict)
    rate_bounds: Bounds = field(default_factory=dict)
    soft: bool = True
    terminal: Literal["none", "dare"] = "none"
    law: Literal["mpc", "lqr"] = "mpc"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "Ts", _number(self.Ts, "Ts"))
        for name, high in (("N", 500), ("Nu", self.N)):
            value = getattr(self, name)
            if name == "Nu" and value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
                raise ParameterError(f"{name}: expected an integer in [1, {high}], got {value!r}")
        set_(self, "Q", _weights(self.Q, "Q", positive=False))
        set_(self, "R", _weights(self.R, "R", positive=True))
        set_(self, "bounds", _bound_map(self.bounds, "bounds", rate=False))
        set_(self, "rate_bounds", _bound_map(self.rate_bounds, "rate_bounds", rate=True))
        if self.terminal not in ("none", "dare"):
            raise ParameterError(f"terminal: expected 'none' or 'dare', got {self.terminal!r}")
        if self.law not in ("mpc", "lqr"):
            raise ParameterError(f"law: expected 'mpc' or 'lqr', got {self.law!r}")

    def replace(self, **changes: Any) -> LoopSettings:
        """A copy with some fields changed; ``bounds``/``rate_bounds`` merge per name, and a
        name set to ``None`` removes that bound."""
        for key in ("bounds", "rate_bounds"):
            if key in changes and isinstance(changes[key], Mapping):
                merged = {**getattr(self, key), **changes[key]}
                changes[key] = {k: v for k, v in merged.items() if v is not None}
        return _replace(self, changes)


@dataclass(frozen=True)
class ESOSettings:
    """Discrete extended state observers (thesis 4.24–4.34, 4.39).

    Attributes
    ----------
    Ts : float
        Observer sample time (s); 0.01 in the thesis.
    T_r : float
        Closed-loop 2 % settling time that sets ``s_CL = −6/T_r`` (4.22); 2 s in the thesis.
    k_eso : float
        Observer pole factor ``s_ESO = k_eso·s_CL`` (4.23); 5 in the thesis.
    form : {"current", "prediction"}
        Current (4.26–4.27, the thesis') or prediction (4.24) form.
    measure : {"position", "velocity"}
        What each channel's ESO is fed: its position or angle (the thesis' second-order
        ESO, which differentiates it twice) or its measured velocity or rate (a first-order
        ESO: far less noise for the same bandwidth).
    bandwidth : mapping of channel to rad/s
        Per-channel observer bandwidths ω_o (all poles at ``−ω_o``); channels left out use
        the thesis' ``6·k_eso/T_r``.
    """

    Ts: float = 0.01
    T_r: float = 2.0
    k_eso: float = 5.0
    form: Literal["current", "prediction"] = "current"
    measure: Literal["position", "velocity"] = "position"
    bandwidth: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("Ts", "T_r", "k_eso"):
            object.__setattr__(self, name, _number(getattr(self, name), name))
        if self.form not in ("current", "prediction"):
            raise ParameterError(f"form: expected 'current' or 'prediction', got {self.form!r}")
        if self.measure not in ("position", "velocity"):
            raise ParameterError(
                f"measure: expected 'position' or 'velocity', got {self.measure!r}"
            )
        object.__setattr__(self, "bandwidth", _channel_map(self.bandwidth, "bandwidth"))

    def channel_bandwidth(self, channel: str) -> float:
        """The observer bandwidth ω_o of a channel (rad/s): its own, or the thesis'
        ``6·k_eso/T_r`` (every pole at ``s_ESO = k_eso·s_CL``, 4.22–4.23)."""
        return self.bandwidth.get(channel, -self.k_eso * (-6.0 / self.T_r))


@dataclass(frozen=True)
class LuenbergerSettings:
    """Luenberger observer on the disturbance-augmented loop model (thesis 3.25–3.30).

    Attributes
    ----------
    pole : float
        Discrete observer poles are spread over ``[pole/2, pole]`` (inside the unit circle).
    """

    pole: float = 0.6

    def __post_init__(self) -> None:
        p = _number(self.pole, "pole")
        if p >= 1.0:
            raise ParameterError(f"pole: must lie inside the unit circle (< 1), got {p!r}")
        object.__setattr__(self, "pole", p)


@dataclass(frozen=True)
class KalmanSettings:
    """Steady-state Kalman filters on each channel's disturbance-augmented model (3.27).

    Each channel ``ÿ = −(c/m)·ẏ + b·u + f`` (its MPC model's drag included) with the
    disturbance ``f`` a random walk is observed from its measured position and velocity
    (angle and rate for the attitude channels); the gain solves the discrete Riccati
    equation once (:class:`~quadmpc.estimation.DisturbanceKalmanFilter`).

    Attributes
    ----------
    Ts : float
        Filter sample time (s).
    form : {"current", "prediction"}
    position_std, velocity_std, angle_std, rate_std : float
        Standard deviation of one measurement sample at the filter's rate (m, m/s, rad,
        rad/s): the sensors' noise.
    disturbance_rate : mapping of channel to float
        Drift σ_f of each channel's disturbance, in its acceleration units per √s; the
        tuning knob (larger tracks faster and passes more noise). Channels left out use
        0.3 m/s²/√s (translational) and 0.3·(kf·l/Ix) rad/s²/√s scaled to the vehicle
        (rotational).
    """

    Ts: float = 0.01
    form: Literal["current", "prediction"] = "current"
    position_std: float = 0.01
    velocity_std: float = 0.02
    angle_std: float = math.radians(0.2)
    rate_std: float = math.radians(0.5)
    disturbance_rate: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("Ts", "position_std", "velocity_std", "angle_std", "rate_std"):
            object.__setattr__(self, name, _number(getattr(self, name), name))
        if self.form not in ("current", "prediction"):
            raise ParameterError(f"form: expected 'current' or 'prediction', got {self.form!r}")
        object.__setattr__(
            self, "disturbance_rate", _channel_map(self.disturbance_rate, "disturbance_rate")
        )


@dataclass(frozen=True)
class EstimatorSettings:
    """Which disturbance estimator feeds the MPC prediction model (thesis 3.25, 4.38).

    Attributes
    ----------
    kind : {"none", "luenberger", "eso", "kalman"}
    channels : tuple of str
        Estimated channels among x, y, z, phi, theta, psi; the thesis estimates
        z, φ, θ, ψ (:data:`THESIS_CHANNELS`); add x, y for offset-free x/y.
    eso, luenberger, kalman
        The settings of each kind.
    use_state : bool
        Start the MPC loops' predictions from the estimator's filtered state of each
        estimated channel (ESO and Kalman kinds) instead of the raw measurement.
    """

    kind: EstimatorKind = "none"
    channels: tuple[Channel, ...] = THESIS_CHANNELS
    eso: ESOSettings = field(default_factory=ESOSettings)
    luenberger: LuenbergerSettings = field(default_factory=LuenbergerSettings)
    kalman: KalmanSettings = field(default_factory=KalmanSettings)
    use_state: bool = False

    def __post_init__(self) -> None:
        if self.kind not in ("none", "luenberger", "eso", "kalman"):
            raise ParameterError(
                f"kind: expected 'none', 'luenberger', 'eso' or 'kalman', got {self.kind!r}"
            )
        channels = tuple(self.channels)
        unknown = [c for c in channels if c not in CHANNELS]
        if unknown:
            raise ParameterError(f"channels: unknown {unknown}; allowed: {', '.join(CHANNELS)}")
        if len(set(channels)) != len(channels):
            raise ParameterError(f"channels: repeat: {list(channels)}")
        object.__setattr__(self, "channels", channels)


InputName = Literal["F", "tau_x", "tau_y", "tau_z"]
"""A body input's name (:data:`~quadmpc.model.INPUT_NAMES`)."""

DEFAULT_PRIORITY: tuple[tuple[InputName, ...], ...] = (("F",), ("tau_x", "tau_y"), ("tau_z",))
"""Thrust first, then roll and pitch together, then yaw (the order flight stacks keep)."""

LEVEL_WEIGHT = 100.0
"""Ratio of the QP allocator's channel weights between consecutive priority levels."""


@dataclass(frozen=True)
class AllocationSettings:
    """How body inputs are bounded and allocated to the rotors.

    Attributes
    ----------
    priority : tuple of tuple of str
        Priority levels of the body inputs (``F``, ``tau_x``, ``tau_y``, ``tau_z``), highest
        first, each input exactly once (:data:`DEFAULT_PRIORITY`).
    weights : mapping of input name to float
        The QP allocator's weight of each input's error, per unit of the input's full
        range; inputs left out get ``LEVEL_WEIGHT`` to the power of the number of levels
        below theirs (1e4, 1e2, 1 for the default levels).
    regularization : float
        The QP allocator's weight on ``‖w − w_hover‖²`` (keeps the QP strictly convex and
        picks one solution when several deliver the same inputs).
    """

    priority: tuple[tuple[str, ...], ...] = DEFAULT_PRIORITY
    weights: Mapping[str, float] = field(default_factory=dict)
    regularization: float = 1e-6

    def __post_init__(self) -> None:
        levels = tuple(tuple(level) for level in self.priority)
        flat = [c for level in levels for c in level]
        if sorted(flat) != sorted(INPUT_NAMES) or any(not level for level in levels):
            raise ParameterError(
                f"priority: expected non-empty levels holding each of {', '.join(INPUT_NAMES)} "
                f"exactly once, got {[list(level) for level in levels]}"
            )
        object.__setattr__(self, "priority", levels)
        weights = dict(self.weights or {})
        for name, value in weights.items():
            if name not in INPUT_NAMES:
                raise ParameterError(
                    f"weights.{name}: unknown input; allowed: {', '.join(INPUT_NAMES)}"
                )
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not (math.isfinite(value) and value > 0)
            ):
                raise ParameterError(f"weights.{name}: expected a finite number > 0, got {value!r}")
        object.__setattr__(self, "weights", {k: float(v) for k, v in weights.items()})
        reg = self.regularization
        if (
            isinstance(reg, bool)
            or not isinstance(reg, int | float)
            or not (math.isfinite(reg) and reg > 0)
        ):
            raise ParameterError(f"regularization: expected a finite number > 0, got {reg!r}")
        object.__setattr__(self, "regularization", float(reg))

    def channel_weights(self) -> np.ndarray:
        """The weight of each body input, in the order of ``INPUT_NAMES``."""
        depth = len(self.priority)
        out = np.empty(len(INPUT_NAMES))
        for k, level in enumerate(self.priority):
            for name in level:
                out[INPUT_NAMES.index(name)] = self.weights.get(
                    name, LEVEL_WEIGHT ** (depth - 1 - k)
                )
        return out


@dataclass(frozen=True)
class DetectorSettings:
    """The rotor fault detector and isolator (:class:`~quadmpc.control.faults.FaultDetector`).

    Attributes
    ----------
    Ts : float
        Its sample time (s).
    bandwidth : float
        Bandwidth (rad/s) of its first-order ESOs on the vertical speed and body rates.
    threshold : float
        Smallest loss of effectiveness it reports (fraction of a rotor's thrust).
    fit : float
        Largest share of the residual the isolated rotor may leave unexplained.
    confirm : float
        How long (s) the same rotor and a loss above ``threshold`` must persist.
    baseline : float
        Time constant (s) of the slow residual baseline (wind, model error) it subtracts.
    """

    Ts: float = 0.01
    bandwidth: float = 25.0
    threshold: float = 0.2
    fit: float = 0.35
    confirm: float = 0.3
    baseline: float = 5.0

    def __post_init__(self) -> None:
        for name in ("Ts", "bandwidth", "threshold", "fit", "confirm", "baseline"):
            object.__setattr__(self, name, _number(getattr(self, name), name))
        for name in ("threshold", "fit"):
            if getattr(self, name) >= 1:
                raise ParameterError(f"{name}: must be below 1, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class FaultSettings:
    """What the controller knows of rotor faults and what it does about them.

    Attributes
    ----------
    known : tuple of MotorFault
        Faults the controller is told of (rotor, efficiency, from ``t0``, until ``t1``): at
        each one's start it reconfigures its mixing and input bounds.
    detect : bool
        Run the fault detector and reconfigure for what it isolates.
    detector : DetectorSettings
    on_loss : {"land", "hold"}
        When full-attitude hover becomes impossible, yaw is given up and the position held
        where it was; ``land`` then descends after ``hold_time``, ``hold`` keeps holding.
    hold_time : float
        Seconds held before landing (``land``).
    land_speed : float
        Descent speed (m/s) when landing.
    ground : float
        Altitude (m) of the ground it lands on.
    """

    known: tuple[MotorFault, ...] = ()
    detect: bool = False
    detector: DetectorSettings = field(default_factory=DetectorSettings)
    on_loss: Literal["land", "hold"] = "land"
    hold_time: float = 5.0
    land_speed: float = 0.5
    ground: float = 0.0

    def __post_init__(self) -> None:
        known = tuple(self.known)
        for i, f in enumerate(known):
            if not isinstance(f, MotorFault):
                raise ParameterError(f"known[{i}]: expected MotorFault, got {type(f).__name__}")
        object.__setattr__(self, "known", known)
        if self.on_loss not in ("land", "hold"):
            raise ParameterError(f"on_loss: expected 'land' or 'hold', got {self.on_loss!r}")
        object.__setattr__(self, "hold_time", _number(self.hold_time, "hold_time", strict=False))
        object.__setattr__(self, "land_speed", _number(self.land_speed, "land_speed"))
        g = self.ground
        if isinstance(g, bool) or not isinstance(g, int | float) or not math.isfinite(g):
            raise ParameterError(f"ground: expected a finite number, got {g!r}")
        object.__setattr__(self, "ground", float(g))

    @property
    def active(self) -> bool:
        """Whether the controller manages faults at all."""
        return bool(self.known) or self.detect


@dataclass(frozen=True)
class ControllerSettings:
    """A quadrotor controller: architecture, MPC loops, estimator, mixing and logging.

    Attributes
    ----------
    architecture : {"siso", "cascade"}
        ``siso``: scheme 2 (3.3.2), six SISO loops; ``cascade``: scheme 1 (3.3.1).
    loops : mapping of loop name to LoopSettings
        Every loop of the architecture (:func:`thesis_loops` gives the thesis' set).
    estimator : EstimatorSettings
    yaw_compensation : bool
        Rotate the outer loops' tilt commands by the current yaw (exact at any heading).
    preview : bool
        Give the loops the trajectory over their horizon (this project's option, the
        default); false holds r(t) over it, as the thesis does.
    mixer : {"clip", "priority", "qp"}
        How body inputs beyond the rotors' range are mixed (SISO scheme): ``clip`` clips
        each rotor; ``priority`` gives up yaw torque first, then roll/pitch torque; ``qp``
        the centralized allocator, a weighted QP over the rotor box
        (:meth:`~quadmpc.control.allocation.RotorAllocation.allocate_qp`).
    input_bounds : {"fixed", "rotor"}
        The SISO loops' body-input bounds: ``fixed``, the thesis' boxes (Table 3.3, each
        input alone over the rotor box); ``rotor``, recomputed every tick from the rotor
        polytope by priority (:mod:`quadmpc.control.allocation`), so that the loops plan
        only what the rotors deliver together.
    allocation : AllocationSettings
        Priorities and weights of the rotor-feasible bounds and of the QP allocator.
    faults : FaultSettings
        Known faults, the fault detector, and what to do when hover is lost (SISO scheme).
    log_limit : int or None
        Per-solve records kept per loop: ``None`` keeps every solve, ``0`` none, ``n`` the
        latest n (memory stays bounded on long flights).
    timing : {"strict", "lenient"}
        ``strict``: :meth:`update` refuses a call that misses a loop or observer tick or
        serves it late (the caller's period is not compatible with the loops'); ``lenient``:
        a late call ticks then and counts the missed ticks in ``skipped_ticks``.
    model_motor_lag : bool
        For a vehicle with a motor time constant, the loops' prediction models carry the
        rotor lag as a state and the estimators are fed the input the rotors deliver (the
        controller's :class:`~quadmpc.control.actuators.RotorModel`); no effect when the
        vehicle's time constant is 0 (the thesis vehicle).
    """

    architecture: Architecture
    loops: Mapping[str, LoopSettings]
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)
    yaw_compensation: bool = True
    preview: bool = True
    mixer: Literal["clip", "priority", "qp"] = "clip"
    input_bounds: Literal["fixed", "rotor"] = "fixed"
    allocation: AllocationSettings = field(default_factory=AllocationSettings)
    faults: FaultSettings = field(default_factory=FaultSettings)
    log_limit: int | None = None
    timing: Literal["strict", "lenient"] = "strict"
    model_motor_lag: bool = True

    def __post_init__(self) -> None:
        if self.architecture not in LOOP_NAMES:
            raise ParameterError(
                f"architecture: expected 'siso' or 'cascade', got {self.architecture!r}"
            )
        names = LOOP_NAMES[self.architecture]
        loops = dict(self.loops)
        if set(loops) != set(names):
            missing = [n for n in names if n not in loops]
            extra = [n for n in loops if n not in names]
            raise ParameterError(
                f"loops: the {self.architecture} architecture has loops {', '.join(names)}"
                + (f"; missing {missing}" if missing else "")
                + (f"; unknown {extra}" if extra else "")
            )
        for name in names:
            if not isinstance(loops[name], LoopSettings):
                raise ParameterError(f"loops.{name}: expected LoopSettings")
        object.__setattr__(self, "loops", MappingProxyType({n: loops[n] for n in names}))
        if self.mixer not in ("clip", "priority", "qp"):
            raise ParameterError(f"mixer: expected 'clip', 'priority' or 'qp', got {self.mixer!r}")
        if self.input_bounds not in ("fixed", "rotor"):
            raise ParameterError(
                f"input_bounds: expected 'fixed' or 'rotor', got {self.input_bounds!r}"
            )
        for name, cls in (("allocation", AllocationSettings), ("faults", FaultSettings)):
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(f"{name}: expected {cls.__name__}")
        if self.architecture == "cascade" and (
            self.faults.active or self.input_bounds == "rotor" or self.mixer == "qp"
        ):
            raise ParameterError(
                "faults: known faults, the fault detector, rotor input bounds and the qp "
                "mixer are for the siso architecture (the cascade's inner MPC commands the "
                "rotors directly)"
            )
        if self.timing not in ("strict", "lenient"):
            raise ParameterError(f"timing: expected 'strict' or 'lenient', got {self.timing!r}")
        if self.log_limit is not None and (
            isinstance(self.log_limit, bool)
            or not isinstance(self.log_limit, int)
            or self.log_limit < 0
        ):
            raise ParameterError(
                f"log_limit: expected None or an integer >= 0, got {self.log_limit!r}"
            )

    @classmethod
    def thesis(cls, architecture: Architecture = "siso", **changes: Any) -> ControllerSettings:
        """The thesis' loops for ``architecture`` (:func:`thesis_loops`), some fields changed.

        The loops are the thesis' exactly (weights, horizons, sample times, Tables 3.1–3.3).
        The controller-level fields keep this class's defaults, which are this project's
        and shared by every scenario: in particular ``preview=True``, where the thesis' MPC
        holds r(t) over its horizon. ``preview=False`` gives the thesis' formulation, which
        is what the ``thesis-fig-*`` presets set (docs/conventions.md, "Options").

        ``estimator`` may be given as a kind (``"eso"``) and ``channels`` directly, e.g.
        ``ControllerSettings.thesis("siso", estimator="eso", channels=CHANNELS)``; ``loops``
        as a mapping of loop name to the fields to change (merged per loop, bounds per name).
        """
        loops = thesis_loops(architecture)
        for name, loop_changes in dict(changes.pop("loops", {}) or {}).items():
            if name not in loops:
                raise ParameterError(
                    f"loops: unknown loop {name!r} for architecture {architecture!r}; "
                    f"allowed: {', '.join(loops)}"
                )
            loops[name] = (
                loop_changes
                if isinstance(loop_changes, LoopSettings)
                else loops[name].replace(**loop_changes)
            )
        est = changes.pop("estimator", EstimatorSettings())
        channels = changes.pop("channels", None)
        if isinstance(est, str):
            est = EstimatorSettings(kind=est)  # type: ignore[arg-type]
        if channels is not None:
            est = dataclasses.replace(est, channels=tuple(channels))
        return cls(architecture=architecture, loops=loops, estimator=est, **changes)

    def replace(self, **changes: Any) -> ControllerSettings:
        """A copy with some fields changed (validated again)."""
        return _replace(self, changes)


LOOP_NAMES: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {"siso": ("x", "y", "theta", "phi", "psi", "z"), "cascade": ("outer", "inner")}
)
"""The loops of each architecture, outer loops first."""


def is_architecture(name: object) -> TypeGuard[Architecture]:
    """Whether ``name`` is an MPC architecture (a key of :data:`LOOP_NAMES`)."""
    return isinstance(name, str) and name in LOOP_NAMES


def thesis_loops(architecture: Architecture = "siso") -> dict[str, LoopSettings]:
    """The thesis' MPC loops of one architecture (Sections 3.3.1, 3.3.2; Tables 3.1–3.3).

    Scheme 2 (``siso``): outer x, y loops Ts = 0.3 s, N = 30, Q = 10, R = 1000; inner θ, φ
    Q = 1000, R = 0.01; ψ Q = 10, R = 0.1; z Q = 500, R = 0.01 (erratum 6), Ts = 0.1 s,
    N = 10. Scheme 1 (``cascade``): outer Ts = 0.3 s, N = 30, Q = diag(1, 1, 50),
    R = 100·I; inner Ts = 0.1 s, N = 10, Q = diag(50, 150, 150, 0.01), R = 0.1·I.

    The bounds are the tables' rows and nothing else: the cascade outer loop's ż command,
    which Table 3.1 does not bound, is explicitly free. Inputs the tables bound by the
    vehicle (U1 … U4 of Table 3.3, U2 of Table 3.2) get its physical limits in the loop.
    """
    if architecture == "siso":
        outer = partial(LoopSettings, Ts=0.3, N=30, Q=10.0, R=1000.0)
        inner = partial(LoopSettings, Ts=0.1, N=10)
        return {
            "x": outer(bounds={"x": (-5, 5), "vx": (-2, 2), "theta": _TILT}),
            "y": outer(bounds={"y": (-5, 5), "vy": (-2, 2), "phi": _TILT}),
            "theta": inner(Q=1000.0, R=0.01, bounds={"theta": _TILT, "q": _TILT_RATE}),
            "phi": inner(Q=1000.0, R=0.01, bounds={"phi": _TILT, "p": _TILT_RATE}),
            "psi": inner(Q=10.0, R=0.1, bounds={"r": _YAW_RATE}),
            "z": inner(Q=500.0, R=0.01, bounds={"z": (-1, 4), "vz": (-1, 1)}),
        }
    if architecture == "cascade":
        return {
            "outer": LoopSettings(
                Ts=0.3,
                N=30,
                Q=(1.0, 1.0, 50.0),
                R=100.0,
                bounds={
                    "x": (-5, 5),
                    "y": (-5, 5),
                    "z": (-1, 4),
                    "theta": _TILT,
                    "phi": _TILT,
                    "vz": _FREE,  # Table 3.1 has no ż row
                },
            ),
            "inner": LoopSettings(
                Ts=0.1,
                N=10,
                Q=(50.0, 150.0, 150.0, 0.01),
                R=0.1,
                bounds={
                    "vz": (-1, 1),
                    "phi": _TILT,
                    "theta": _TILT,
                    "p": _TILT_RATE,
                    "q": _TILT_RATE,
                    "r": _YAW_RATE,
                },
            ),
        }
    raise ParameterError(f"architecture: expected 'siso' or 'cascade', got {architecture!r}")


def _replace(obj: Any, changes: Mapping[str, Any]) -> Any:
    names = {f.name for f in dataclasses.fields(obj)}
    unknown = sorted(set(changes) - names)
    if unknown:
        raise ParameterError(
            f"{type(obj).__name__}: unknown field(s) {unknown}; allowed: {', '.join(sorted(names))}"
        )
    return dataclasses.replace(obj, **changes)


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def settings_to_dict(settings: ControllerSettings | LoopSettings) -> dict[str, Any]:
    """A controller's (or one loop's) settings as plain data (lists, dicts, numbers,
    strings)."""
    return _plain(settings)
