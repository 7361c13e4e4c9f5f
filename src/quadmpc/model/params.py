"""Vehicle parameters and their presets.

A :class:`QuadParams` is frozen and validated when it is made: every mass, length,
inertia and coefficient must be finite and positive, the motor time constant and delay
finite and non-negative, the rotor command limits ordered, and an invalid value raises
:class:`~quadmpc.errors.ParameterError` naming the field and the value.

Every preset value carries its source in a comment.

Rotor commands are the thesis' normalized squared speeds ``w_i = ω_i²`` in
``[w_min, w_max]`` (``[0, 1]`` by default), so ``kf`` is the thrust of one rotor at
``w = 1`` (N) and ``km`` its yaw reaction torque at ``w = 1`` (N·m) — docs/conventions.md erratum 5.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from quadmpc.errors import ParameterError

Layout = Literal["+", "x"]

_POSITIVE = ("mass", "arm_length", "g", "Ix", "Iy", "Iz", "kf", "km")
_NON_NEGATIVE = ("w_min", "w_max", "motor_time_constant", "motor_delay")


@dataclass(frozen=True)
class QuadParams:
    """Physical parameters of a quadrotor.

    Attributes
    ----------
    name : str
        Label used in logs and result files.
    mass : float
        Total mass m (kg).
    arm_length : float
        Distance l from the centre of mass to each rotor axis (m).
    g : float
        Gravitational acceleration (m/s²).
    Ix, Iy, Iz : float
        Principal moments of inertia about body x, y, z (kg·m²); the inertia matrix is
        diagonal (thesis 2.11).
    kf : float
        Thrust of one rotor per unit of normalized command w (N), thesis (2.16).
    km : float
        Yaw reaction torque of one rotor per unit of w (N·m), thesis (2.17).
    w_min, w_max : float
        Rotor command limits (normalized squared speed).
    layout : {"+", "x"}
        Rotor layout: "+" (thesis: rotor 1 on +x, 2 on +y, 3 on −x, 4 on −y) or "x"
        (Crazyflie: rotor 1 front-right, then clockwise seen from above).
    drag : tuple of 3 floats
        Linear translational drag coefficients (N·s/m) along world x, y, z; the plant
        adds the force −drag·v. Zero in the thesis model.
    motor_time_constant : float
        Time constant τ (s) of each rotor's first-order speed lag,
        ``ω̇ = (ω_cmd − ω)/τ`` (:meth:`~quadmpc.model.dynamics.Quadrotor.advance_motors`);
        0 (default, the thesis) for rotors that follow their command at once.
    motor_delay : float
        Transport delay (s) from a rotor command to the motors (0 by default); the plant
        step must divide it (:class:`~quadmpc.model.actuators.CommandDelay`).
    source : str
        Where the values come from.
    """

    name: str
    mass: float
    arm_length: float
    g: float
    Ix: float
    Iy: float
    Iz: float
    kf: float
    km: float
    w_min: float = 0.0
    w_max: float = 1.0
    layout: Layout = "+"
    drag: tuple[float, float, float] = (0.0, 0.0, 0.0)
    motor_time_constant: float = 0.0
    motor_delay: float = 0.0
    source: str = ""

    _PRESETS: ClassVar[dict[str, dict[str, Any]]] = {}

    def __post_init__(self) -> None:
        for name in _POSITIVE + _NON_NEGATIVE:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ParameterError(f"QuadParams.{name}: expected a number, got {value!r}")
            strict = name in _POSITIVE
            if not math.isfinite(value) or value < 0 or (strict and value == 0):
                need = "positive" if strict else "non-negative"
                raise ParameterError(f"QuadParams.{name}: must be finite and {need}, got {value!r}")
            object.__setattr__(self, name, float(value))
        if not self.w_min < self.w_max:
            raise ParameterError(
                f"QuadParams.w_min/w_max: need w_min < w_max, got {self.w_min!r} >= {self.w_max!r}"
            )
        if self.layout not in ("+", "x"):
            raise ParameterError(f"QuadParams.layout: must be '+' or 'x', got {self.layout!r}")
        drag = tuple(self.drag)
        if len(drag) != 3 or not all(
            isinstance(c, int | float) and math.isfinite(c) and c >= 0 for c in drag
        ):
            raise ParameterError(
                f"QuadParams.drag: expected 3 finite non-negative numbers, got {self.drag!r}"
            )
        object.__setattr__(self, "drag", tuple(float(c) for c in drag))

    @classmethod
    def preset(cls, name: str) -> QuadParams:
        """Return the named preset (see :meth:`presets`)."""
        try:
            values = cls._PRESETS[name]
        except KeyError:
            known = ", ".join(sorted(cls._PRESETS))
            raise ParameterError(f"unknown vehicle preset {name!r}; known: {known}") from None
        return cls(name=name, **values)

    @classmethod
    def presets(cls) -> tuple[str, ...]:
        """Names of the built-in presets."""
        return tuple(sorted(cls._PRESETS))

    def replace(self, **changes: Any) -> QuadParams:
        """Return a copy with some fields changed (validated again)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ParameterError(f"QuadParams: unknown field(s) {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    @property
    def inertia(self) -> tuple[float, float, float]:
        """Diagonal of the inertia matrix (Ix, Iy, Iz)."""
        return (self.Ix, self.Iy, self.Iz)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data view (for result files)."""
        data = dataclasses.asdict(self)
        data["drag"] = list(self.drag)
        return data


# Thesis Table 3.4, with the units corrected as in docs/conventions.md erratum 5: inertias in kg·m²,
# kf and km per unit of the normalized command w = ω² ∈ [0, 1].
QuadParams._PRESETS["thesis"] = {
    "mass": 8.0,  # kg, Table 3.4
    "arm_length": 0.2,  # m, Table 3.4
    "g": 9.8,  # m/s², Table 3.4
    "Ix": 10.0,  # kg·m², Table 3.4
    "Iy": 10.0,  # kg·m², Table 3.4
    "Iz": 15.0,  # kg·m², Table 3.4
    "kf": 28.0,  # N at w = 1, Table 3.4
    "km": 11.0,  # N·m at w = 1, Table 3.4
    "layout": "+",
    "motor_time_constant": 0.0,  # s: the thesis' rotors act at once (2.16–2.17, 2.37)
    "source": "Makhloufi & Sahli, MPC & ADRC Control for robots, Table 3.4",
}

# Crazyflie 2.0 nano quadrotor (Bitcraze), "x" layout. Values from J. Förster, "System
# Identification of the Crazyflie 2.0 Nano Quadrocopter", BSc thesis, ETH Zurich, 2015
# (cited by Bitcraze's firmware documentation, "PWM to thrust").
_CF_MAX_THRUST = 2.130295e-11 * 65535**2 + 1.032633e-6 * 65535 + 5.484560e-4
QuadParams._PRESETS["crazyflie"] = {
    "mass": 0.027,  # kg, Förster 2015 (flight configuration)
    "arm_length": 0.046,  # m, centre to motor axis (92 mm motor-to-motor diagonal)
    "g": 9.81,  # m/s²
    "Ix": 16.571710e-6,  # kg·m², Förster 2015, inertia matrix diagonal
    "Iy": 16.655602e-6,  # kg·m², Förster 2015
    "Iz": 29.261652e-6,  # kg·m², Förster 2015
    # N per rotor at full command: Förster's static thrust map f(PWM) at PWM = 65535.
    "kf": _CF_MAX_THRUST,
    # N·m per rotor at full command: Förster's torque/thrust ratio 0.005964552 m.
    "km": 0.005964552 * _CF_MAX_THRUST,
    "layout": "x",
    # s, first-order lag of the rotor speed identified from flight data: J. Eschmann,
    # D. Albani, G. Loianno, "Data-Driven System Identification of Quadrotors Subject to
    # Motor Delays", IROS 2024 (arXiv:2404.07837), ≈ 72 ms for the Crazyflie; consistent
    # with Bitcraze's measured M1 step response ("Measuring propeller RPM, part 3", 2015:
    # 0 → 25k rpm in about 180 ms ≈ 2.5 τ).
    "motor_time_constant": 0.072,
    "source": "J. Förster, System Identification of the Crazyflie 2.0 Nano Quadrocopter, "
    "ETH Zurich 2015; motor time constant: Eschmann, Albani & Loianno, IROS 2024",
}

# Holybro X500 class quadrotor as PX4 simulates it: the "x500" model of PX4's Gazebo
# (gz-sim) models, PX4-gazebo-models, models/x500_base/model.sdf (body) and
# models/x500/model.sdf (MulticopterMotorModel plugins). Rotors sit at (±0.174, ±0.174) m:
# an "x" layout. PX4 numbers them 0 front-right, 1 rear-left, 2 front-left, 3 rear-right,
# with the front-right/rear-left pair counter-clockwise; quadmpc's "x" layout numbers 1
# front-right, 2 rear-right, 3 rear-left, 4 front-left and spins rotor 1 clockwise — the
# mirror spin pattern, which changes which diagonal makes +τz and nothing else
# (faults and logs use quadmpc's numbering).
_X500_MAX_SPEED = 1000.0  # rad/s, <maxRotVelocity>: w = 1 is this speed
_X500_KF = 8.54858e-06 * _X500_MAX_SPEED**2  # N: <motorConstant> (N/(rad/s)²) · ω_max²
QuadParams._PRESETS["x500"] = {
    # kg, base_link <mass> (the four 16 g rotor links of the model, 3 %, not included)
    "mass": 2.0,
    "arm_length": math.hypot(0.174, 0.174),  # m, rotor joint poses (±0.174, ±0.174, ·)
    "g": 9.81,  # m/s²
    "Ix": 0.02166666666666667,  # kg·m², base_link <ixx>
    "Iy": 0.02166666666666667,  # kg·m², base_link <iyy>
    "Iz": 0.04000000000000001,  # kg·m², base_link <izz>
    "kf": _X500_KF,  # N per rotor at w = 1 (8.55 N; hover at w = 0.57)
    "km": 0.016 * _X500_KF,  # N·m per rotor at w = 1: <momentConstant> 0.016 m · thrust
    "layout": "x",
    # s, the motor model's first-order rotor-speed filter, <timeConstantUp>; its
    # <timeConstantDown> (0.025 s, spin-down) is not represented (one τ per vehicle).
    "motor_time_constant": 0.0125,
    "source": "PX4 Gazebo (gz-sim) model x500, PX4-gazebo-models: models/x500_base/model.sdf "
    "and models/x500/model.sdf",
}

__all__ = ["Layout", "QuadParams"]
