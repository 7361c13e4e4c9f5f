"""Plain settings of a baseline controller (what a scenario's ``controller`` block gives)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from quadmpc.control.design import DesignRules
from quadmpc.control.settings import EstimatorSettings
from quadmpc.errors import ParameterError

BaselineKind = Literal["pid", "se3", "lqr", "mpc-central", "ladrc", "nladrc", "nmpc"]
BASELINE_KINDS: tuple[str, ...] = (
    "pid", "se3", "lqr", "mpc-central", "ladrc", "nladrc", "nmpc"
)  # fmt: skip
"""The baselines: cascaded PID, geometric SE(3), LQR with integral action, centralized
linear MPC on the 12-state model, LADRC on every channel, LADRC with Han's nonlinear
tracking differentiator and error feedback on the attitude channels, and nonlinear MPC on
the full model (real-time iteration)."""


@dataclass(frozen=True)
class NonlinearADRC:
    """Han's nonlinear parts of the ``nladrc`` baseline
    (:mod:`quadmpc.control.baselines.nladrc`).

    Attributes
    ----------
    alpha : tuple of float
        ``(α₁, α₂)``: the exponents of ``fal`` on the angle and the rate errors, Han's
        ``0 < α₁ < 1 < α₂``.
    delta : float
        Half-width of the linear zone of the angle error (rad); the rate error's is the
        loop bandwidth times it.
    td_fraction : float
        The tracking differentiator's acceleration limit as a fraction of the rotors'
        single-axis angular acceleration at hover (0 < fraction <= 1; at 0.5 the thesis
        vehicle's setpoint, limited to 0.17 rad/s², lags its position loop into divergence
        on some gusty seeds).
    """

    alpha: tuple[float, float] = (0.75, 1.5)
    delta: float = 0.02
    td_fraction: float = 1.0

    def __post_init__(self) -> None:
        a1, a2 = self.alpha
        if not (0.0 < a1 < 1.0 < a2 <= 3.0):
            raise ParameterError(f"alpha: expected 0 < α₁ < 1 < α₂ <= 3, got {list(self.alpha)}")
        if not (math.isfinite(self.delta) and 0.0 < self.delta <= 1.0):
            raise ParameterError(f"delta: expected 0 < δ <= 1 rad, got {self.delta!r}")
        if not (0.0 < self.td_fraction <= 1.0):
            raise ParameterError(
                f"td_fraction: expected 0 < fraction <= 1, got {self.td_fraction!r}"
            )


@dataclass(frozen=True)
class BaselineSettings:
    """A baseline controller.

    Attributes
    ----------
    kind : {"pid", "se3", "lqr", "mpc-central", "ladrc", "nladrc", "nmpc"}
    Ts : float
        Sample time of the law (s).
    max_tilt : float or None
        Tilt bound told to the controller (rad); ``None``: the design rules' largest tilt.
    integral_ratio : float
        ε: integrator poles at ``ε·ω`` of their loop's bandwidth (PID, LQR, central MPC).
    horizon : int or None
        Prediction horizon of the central and nonlinear MPCs (steps); ``None``:
        ``horizon_periods`` time constants of the attitude loop, between 10 and 20 steps.
    estimator : EstimatorSettings
        Filtered state for the law (``kind`` none, eso or kalman); LADRC needs eso or
        kalman on every channel (its disturbance estimates).
    rules : DesignRules
        The design constants the default gains come from.
    nonlinear : NonlinearADRC
        Han's nonlinear parts (``nladrc`` only).
    mixer, log_limit, timing
        As :class:`~quadmpc.control.ControllerSettings`.
    """

    kind: BaselineKind
    Ts: float = 0.01
    max_tilt: float | None = None
    integral_ratio: float = 0.1
    horizon: int | None = None
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)
    rules: DesignRules = field(default_factory=DesignRules)
    nonlinear: NonlinearADRC = field(default_factory=NonlinearADRC)
    mixer: Literal["clip", "priority"] = "clip"
    log_limit: int | None = None
    timing: Literal["strict", "lenient"] = "strict"

    def __post_init__(self) -> None:
        if self.kind not in BASELINE_KINDS:
            raise ParameterError(
                f"kind: expected one of {', '.join(BASELINE_KINDS)}, got {self.kind!r}"
            )
        if not (isinstance(self.Ts, int | float) and math.isfinite(self.Ts) and self.Ts > 0):
            raise ParameterError(f"Ts: expected a sample time > 0 s, got {self.Ts!r}")
        if self.max_tilt is not None and not 0 < self.max_tilt < math.pi / 2:
            raise ParameterError(f"max_tilt: expected a tilt in (0, 90°), got {self.max_tilt!r}")
        if not 0 < self.integral_ratio <= 0.25:
            raise ParameterError(
                f"integral_ratio: expected 0 < ε <= 1/4, got {self.integral_ratio!r}"
            )
        if self.horizon is not None and not 1 <= self.horizon <= 200:
            raise ParameterError(f"horizon: expected 1 to 200 steps, got {self.horizon!r}")
        est = self.estimator
        if est.kind == "luenberger":
            raise ParameterError("estimator.kind: 'luenberger' needs MPC loops; use eso or kalman")
        if self.kind in ("ladrc", "nladrc") and (est.kind == "none" or len(est.channels) < 6):
            raise ParameterError(
                "estimator: LADRC needs the disturbance of every channel: kind eso or kalman "
                "with channels [x, y, z, phi, theta, psi]"
            )
        if self.mixer not in ("clip", "priority"):
            raise ParameterError(f"mixer: expected 'clip' or 'priority', got {self.mixer!r}")
        if self.timing not in ("strict", "lenient"):
            raise ParameterError(f"timing: expected 'strict' or 'lenient', got {self.timing!r}")
