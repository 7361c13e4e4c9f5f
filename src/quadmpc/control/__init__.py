"""Quadrotor control architectures (thesis Section 3.3), built from plain parameters.

A controller is built from a vehicle and typed settings — nothing here reads files::

    from quadmpc.control import ControllerSettings, build_controller
    from quadmpc.model import QuadParams

    ctrl = build_controller(QuadParams.preset("thesis"), ControllerSettings.thesis("siso"))
    ctrl.reset(x0, t0=0.0)
    cmd = ctrl.update(t, x, reference)          # every ctrl.base_period seconds

See :mod:`quadmpc.control.base` for the contract every controller follows.
"""

from quadmpc.control.architectures import (
    CascadeController,
    QuadController,
    SISOController,
    build_controller,
    yaw_rotate,
)
from quadmpc.control.base import Command, Controller, LoopInfo
from quadmpc.control.loops import LOOP_OUTPUTS, LOOP_SUBSYSTEM, input_limits
from quadmpc.control.path_following import PathFollower
from quadmpc.control.settings import (
    CHANNELS,
    LOOP_NAMES,
    THESIS_CHANNELS,
    ControllerSettings,
    ESOSettings,
    EstimatorSettings,
    KalmanSettings,
    LoopSettings,
    LuenbergerSettings,
    settings_to_dict,
    thesis_loops,
)

__all__ = [
    "CHANNELS",
    "LOOP_NAMES",
    "LOOP_OUTPUTS",
    "LOOP_SUBSYSTEM",
    "THESIS_CHANNELS",
    "CascadeController",
    "Command",
    "Controller",
    "ControllerSettings",
    "ESOSettings",
    "EstimatorSettings",
    "KalmanSettings",
    "LoopInfo",
    "LoopSettings",
    "LuenbergerSettings",
    "PathFollower",
    "QuadController",
    "SISOController",
    "build_controller",
    "input_limits",
    "settings_to_dict",
    "thesis_loops",
    "yaw_rotate",
]
