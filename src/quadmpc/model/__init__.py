"""The vehicle: parameters and presets, the nonlinear model with its mixing, its linearization."""

from quadmpc.model.dynamics import (
    DISTURBANCE_NAMES,
    INPUT_NAMES,
    ROTOR_NAMES,
    STATE_NAMES,
    Quadrotor,
    mixing_matrix,
)
from quadmpc.model.linearize import SUBSYSTEMS, Subsystem, jacobians, subsystem, zoh
from quadmpc.model.params import QuadParams

__all__ = [
    "DISTURBANCE_NAMES",
    "INPUT_NAMES",
    "ROTOR_NAMES",
    "STATE_NAMES",
    "SUBSYSTEMS",
    "QuadParams",
    "Quadrotor",
    "Subsystem",
    "jacobians",
    "mixing_matrix",
    "subsystem",
    "zoh",
]
