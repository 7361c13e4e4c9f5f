"""Baseline controllers to compare the MPC architectures with (issue 13), on the same
:class:`~quadmpc.control.Controller` contract and with default gains derived from the
vehicle (:mod:`quadmpc.control.baselines.gains`)::

    from quadmpc.control.baselines import BaselineSettings, build_baseline

    ctrl = build_baseline(QuadParams.preset("crazyflie"), BaselineSettings("pid"))
    ctrl.reset(x0, t0=0.0)
    cmd = ctrl.update(t, x, reference)          # every ctrl.base_period seconds
"""

from __future__ import annotations

from quadmpc._threads import one_blas_thread
from quadmpc.control.baselines.base import BaselineController
from quadmpc.control.baselines.central import CentralMPC
from quadmpc.control.baselines.gains import BaselineDesign, baseline_design
from quadmpc.control.baselines.ladrc import QuadLADRC
from quadmpc.control.baselines.lqr import IntegralLQR
from quadmpc.control.baselines.nladrc import QuadNLADRC
from quadmpc.control.baselines.nmpc import NonlinearMPC
from quadmpc.control.baselines.pid import CascadedPID
from quadmpc.control.baselines.se3 import GeometricSE3
from quadmpc.control.baselines.settings import BASELINE_KINDS, BaselineSettings, NonlinearADRC
from quadmpc.control.design import SensorNoise
from quadmpc.errors import ParameterError
from quadmpc.model import QuadParams, Quadrotor

_CLASSES: dict[str, type[BaselineController]] = {
    "pid": CascadedPID,
    "se3": GeometricSE3,
    "lqr": IntegralLQR,
    "mpc-central": CentralMPC,
    "ladrc": QuadLADRC,
    "nladrc": QuadNLADRC,
    "nmpc": NonlinearMPC,
}


def build_baseline(
    vehicle: QuadParams | Quadrotor,
    settings: BaselineSettings,
    noise: SensorNoise | None = None,
) -> BaselineController:
    """The baseline ``settings`` describe for ``vehicle``, its gains from the vehicle's
    :func:`~quadmpc.control.baselines.gains.baseline_design` (capped by the sensors'
    latency in ``noise``); built with one BLAS thread, as
    :func:`~quadmpc.control.build_controller` builds the MPC controllers."""
    if not isinstance(settings, BaselineSettings):
        raise ParameterError(f"settings: expected BaselineSettings, got {type(settings).__name__}")
    quad = vehicle if isinstance(vehicle, Quadrotor) else Quadrotor(vehicle)
    with one_blas_thread():
        design = baseline_design(quad.params, settings.Ts, settings.rules, noise)
        return _CLASSES[settings.kind](quad, design, settings)


__all__ = [
    "BASELINE_KINDS",
    "BaselineController",
    "BaselineDesign",
    "BaselineSettings",
    "CascadedPID",
    "CentralMPC",
    "GeometricSE3",
    "IntegralLQR",
    "NonlinearADRC",
    "NonlinearMPC",
    "QuadLADRC",
    "QuadNLADRC",
    "baseline_design",
    "build_baseline",
]
