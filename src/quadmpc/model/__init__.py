"""The vehicle: parameters and presets, the nonlinear model with its mixing and motor
dynamics, its linearization, and attitude/state conversions (:mod:`quadmpc.model.frames`)."""

from quadmpc.model.actuators import CommandDelay, MotorFault, rotor_efficiency
from quadmpc.model.dynamics import Quadrotor, mixing_matrix
from quadmpc.model.frames import wrap_angle
from quadmpc.model.linearize import (
    SUBSYSTEMS,
    Subsystem,
    jacobians,
    subsystem,
    zoh,
    zoh_stack,
)
from quadmpc.model.names import DISTURBANCE_NAMES, INPUT_NAMES, ROTOR_NAMES, STATE_NAMES
from quadmpc.model.params import QuadParams

__all__ = [
    "DISTURBANCE_NAMES",
    "INPUT_NAMES",
    "ROTOR_NAMES",
    "STATE_NAMES",
    "SUBSYSTEMS",
    "CommandDelay",
    "MotorFault",
    "QuadParams",
    "Quadrotor",
    "Subsystem",
    "jacobians",
    "mixing_matrix",
    "rotor_efficiency",
    "subsystem",
    "wrap_angle",
    "zoh",
    "zoh_stack",
]
