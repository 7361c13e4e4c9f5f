"""Quadrotor control architectures (thesis Section 3.3) and their estimators.

:func:`build_controller` turns a scenario into a controller usable by
:func:`quadmpc.simulate` or by any hand-written loop (``reset`` then ``update``).
"""

from __future__ import annotations

from quadmpc.control.architectures import (
    CascadeController,
    Command,
    QuadController,
    SISOController,
    build_controller_from_config,
)
from quadmpc.errors import ConfigError
from quadmpc.io.scenario import QuadrotorScenario
from quadmpc.model.dynamics import Quadrotor


def build_controller(scenario: QuadrotorScenario) -> QuadController:
    """The controller a quadrotor scenario describes, for the scenario's vehicle."""
    if not isinstance(scenario, QuadrotorScenario):
        raise ConfigError(
            f"build_controller: needs a quadrotor scenario, got {type(scenario).__name__}"
        )
    return build_controller_from_config(Quadrotor(scenario.vehicle.params()), scenario.controller)


__all__ = [
    "CascadeController",
    "Command",
    "QuadController",
    "SISOController",
    "build_controller",
]
