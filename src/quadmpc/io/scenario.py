"""Scenario files: one validated schema for presets and users' files (YAML or TOML).

A scenario says which vehicle flies which reference under which disturbances with which
controller, for how long, on which seed. Everything is validated before anything runs:
unknown fields are errors, and every error names its field path, the value and what is
allowed (:class:`~quadmpc.errors.ConfigError`). Files are read with safe loaders only.

Angles may be written in degrees wherever a bound or angle is expected, as a string:
``"10 deg"`` or ``"15 deg/s"``; plain numbers are SI (radians, metres, newtons).

The presets in ``quadmpc/scenarios/`` are files of this same schema; ``--set``-style
overrides address any field by its dotted path (``controller.loops.x.N=20``).
"""

from __future__ import annotations

import contextlib
import copy
import functools
import inspect
import math
import operator
import re
import reprlib
import time
import types
import typing
from collections.abc import Callable, Iterator, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal, cast

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    create_model,
    model_serializer,
    model_validator,
)

from quadmpc._threads import one_blas_thread
from quadmpc._validate import integer_multiple
from quadmpc.adrc import EXPERIMENTS, LadrcResult
from quadmpc.control import (
    ControllerSettings,
    ESOSettings,
    EstimatorSettings,
    KalmanSettings,
    LoopSettings,
    LuenbergerSettings,
    PathFollower,
    QuadController,
    build_controller,
    settings_to_dict,
    thesis_loops,
)
from quadmpc.control.baselines import (
    BASELINE_KINDS,
    BaselineController,
    BaselineSettings,
    NonlinearADRC,
    build_baseline,
)
from quadmpc.control.design import Design, DesignRules, SensorNoise, design_controller
from quadmpc.control.loops import check_loop
from quadmpc.control.settings import (
    DEFAULT_PRIORITY,
    AllocationSettings,
    Architecture,
    DetectorSettings,
    FaultSettings,
    InputName,
    is_architecture,
)
from quadmpc.errors import ConfigError, ParameterError
from quadmpc.io.readers import MAX_DEPTH, PARSERS, MalformedError, check_shape, read_text
from quadmpc.model import QuadParams, Quadrotor
from quadmpc.references import ReferenceLike, make_reference
from quadmpc.simulation import (
    Envelope,
    MotorFault,
    Plant,
    SensorSuite,
    SimResult,
    make_disturbance,
    simulate,
)
from quadmpc.simulation.disturbances import Disturbance

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]*$"
MAX_PLANT_STEPS = 1e7
"""Most plant steps of a flight: 2.8 h at 1 ms. Logged at the controller's 10 ms base rate a
run takes about 85 bytes a plant step beyond ~300 MB (the log at ~300 bytes a row, its
copies into files); logged at the plant rate about 650 bytes a step."""
MAX_LADRC_STEPS = 200_000
"""Most samples of one LADRC run (20 times the thesis' longest; about a minute)."""
MAX_LADRC_MAGNITUDE = 1e6
"""Largest magnitude of an LADRC experiment's parameter, and smallest of a non-zero one."""
MAX_FAMILY = 20
"""Most processes of a robustness family."""
SCENARIO_SUFFIXES = (".yaml", ".yml", ".toml")
_UNITS = {"deg": math.pi / 180, "deg/s": math.pi / 180, "rad": 1.0, "rad/s": 1.0}
_REFERENCE_SAMPLES = 100_001  # where the reference is checked against the loops' bounds


def _quantity(value: Any) -> Any:
    """Turn ``"10 deg"`` / ``"15 deg/s"`` into radians; leave numbers alone."""
    if isinstance(value, str):
        m = re.fullmatch(r"\s*([-+]?[0-9.eE+-]+)\s*([a-z/]+)\s*", value)
        if not m or m.group(2) not in _UNITS:
            raise ValueError(
                f"expected a number or '<number> deg' / '<number> deg/s', got {value!r}"
            )
        try:
            return float(m.group(1)) * _UNITS[m.group(2)]
        except ValueError:
            raise ValueError(f"not a number: {m.group(1)!r}") from None
    return value


Quantity = Annotated[float, BeforeValidator(_quantity), Field(allow_inf_nan=False)]
#: A bound: a quantity, or ±infinity (``.inf`` in YAML, ``inf`` in TOML) for none on that
#: side; NaN is refused where the pair is checked (:class:`~quadmpc.control.LoopSettings`).
Bound = Annotated[float, BeforeValidator(_quantity)]  # floats allow ±inf by default
PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Text = Annotated[str, Field(max_length=1000)]


def _bounded(value: Any) -> Any:
    """Refuse plain data too deep or too large (a free-form block's guard)."""
    try:
        check_shape(value)
    except MalformedError as exc:
        raise ValueError(str(exc)) from None
    return value


#: A free-form block handed to a builder that checks its names and values itself.
FreeForm = Annotated[dict[str, Any], BeforeValidator(_bounded)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _field_type(annotation: Any) -> Any:
    """The schema type of a :class:`~quadmpc.model.QuadParams` field: finite numbers,
    bounded text; the dataclass checks the ranges."""
    if annotation is float:
        return Annotated[float, Field(allow_inf_nan=False)]
    if annotation is str:
        return Text
    if typing.get_origin(annotation) is tuple:
        return types.GenericAlias(tuple, tuple(_field_type(a) for a in typing.get_args(annotation)))
    return annotation


class _SetFields(_Model):
    """A block of optional fields, written out with the fields that are set only."""

    @model_serializer(mode="wrap")
    def _set_only(self, handler: Any) -> dict[str, Any]:
        return {k: v for k, v in handler(self).items() if v is not None}


_VEHICLE_FIELDS: dict[str, Any] = {
    name: (_field_type(annotation) | None, None)
    for name, annotation in typing.get_type_hints(QuadParams).items()
    if not name.startswith("_")
}
if TYPE_CHECKING:  # the checker cannot follow create_model: to it, a block of unknown fields

    class VehicleFields(_SetFields): ...

else:
    #: Any fields of :class:`~quadmpc.model.QuadParams`, typed; unset ones (``None``) are kept.
    VehicleFields = create_model("VehicleFields", __base__=_SetFields, **_VEHICLE_FIELDS)


def _with_fields(params: QuadParams, fields: BaseModel, where: str) -> QuadParams:
    """``params`` with the set ``fields`` changed; an invalid value names ``where.field``."""
    changes = {k: getattr(fields, k) for k in fields.model_fields_set}
    try:
        return params.replace(**{k: v for k, v in changes.items() if v is not None})
    except ParameterError as exc:
        raise ValueError(str(exc).replace("QuadParams.", f"{where}.", 1)) from None


def _can_hover(params: QuadParams, fields: BaseModel, where: str, what: str) -> None:
    """Refuse a vehicle that cannot hover, naming the first of its changed fields that
    sets the thrust balance."""
    try:
        Quadrotor(params).hover()
    except ParameterError:
        changed = [k for k in ("mass", "g", "kf", "w_max", "w_min") if k in fields.model_fields_set]
        field = f"{where}.{changed[0]}" if changed else where
        weight, thrust = params.mass * params.g, 4 * params.kf * params.w_max
        raise ValueError(
            f"{field}: {what} cannot hover: its weight {weight:.4g} N is more than its "
            f"largest thrust {thrust:.4g} N (4·kf·w_max)"
        ) from None


class VehicleConfig(_Model):
    """Vehicle preset and field overrides (see :class:`~quadmpc.params.QuadParams`)."""

    preset: str = "thesis"
    overrides: VehicleFields = Field(default_factory=VehicleFields)
    """Fields of :class:`~quadmpc.model.QuadParams` to change, e.g. ``{mass: 8.8}``."""

    @model_validator(mode="after")
    def _check(self) -> VehicleConfig:
        _can_hover(self.params(), self.overrides, "overrides", "the vehicle")
        return self

    def params(self) -> QuadParams:
        """The validated vehicle parameters."""
        try:
            preset = QuadParams.preset(self.preset)
        except ParameterError as exc:
            raise ValueError(f"preset: {exc}") from None
        return _with_fields(preset, self.overrides, "overrides")


class SensorConfig(_Model):
    """One sensor (:class:`~quadmpc.simulation.Sensor`); unset fields keep the preset's."""

    rate: PosFloat | None = None
    """Sample rate (Hz)."""
    noise: Annotated[Quantity, Field(ge=0)] | tuple[Quantity, Quantity, Quantity] | None = None
    """Standard deviation per sample (m, m/s, rad or "… deg", rad/s or "… deg/s")."""
    bias: Quantity | tuple[Quantity, Quantity, Quantity] | None = None
    """Constant offset."""
    delay: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = None
    """Latency (s)."""


class SensorsConfig(_Model):
    """What the controllers measure (:class:`~quadmpc.simulation.SensorSuite`): a preset
    (``ideal``, ``motion-capture``, ``noisy``, ``gps``) and per-sensor changes."""

    preset: Literal["ideal", "motion-capture", "noisy", "gps"] = "ideal"
    position: SensorConfig | None = None
    velocity: SensorConfig | None = None
    attitude: SensorConfig | None = None
    rate: SensorConfig | None = None

    def suite(self) -> SensorSuite:
        """The sensor suite."""
        changes = {
            group: {k: v for k, v in cfg.model_dump().items() if v is not None}
            for group in ("position", "velocity", "attitude", "rate")
            if (cfg := getattr(self, group)) is not None
        }
        return SensorSuite.preset(self.preset, **changes)

    @model_validator(mode="after")
    def _check(self) -> SensorsConfig:
        self.suite()
        return self


class PlantConfig(_Model):
    """Plant integration, model mismatch and the termination limits of a run."""

    dt: PosFloat = 0.001
    """RK4 step of the plant (s)."""
    mismatch: VehicleFields = Field(default_factory=VehicleFields)
    """Vehicle fields that differ in the simulated plant only (e.g. ``{mass: 8.8}``): the
    controllers keep the nominal ``vehicle`` model."""
    max_error: PosFloat | None = None
    """A run stops as diverged when the vehicle is farther than this from its reference,
    beyond the reference's largest jump (m); default max(1 m, 10·arm length)."""
    max_tilt: Quantity = Field(default=math.radians(60.0), gt=0)
    """A run stops as diverged when |roll| or |pitch| exceeds this (rad or "… deg")."""
    max_rate: Quantity = Field(default=math.radians(720.0), gt=0)
    """A run stops as diverged when a body rate exceeds this (rad/s or "… deg/s")."""
    max_distance: PosFloat = 1000.0
    """A run stops as diverged when the vehicle is farther than this from the origin (m)."""


class LoopConfig(_Model):
    """One MPC loop (:class:`~quadmpc.control.LoopSettings`, thesis 3.2–3.16)."""

    Ts: PosFloat
    N: int
    Nu: int | None = None
    Q: float | list[float]
    R: float | list[float]
    bounds: dict[str, tuple[Bound, Bound]] = Field(default_factory=dict)
    """Bounds by state or input name; inputs left out get the vehicle's physical limits;
    ``[-.inf, .inf]`` leaves a virtual input free (the cascade's ż, Table 3.1)."""
    rate_bounds: dict[str, tuple[Quantity, Quantity]] = Field(default_factory=dict)
    """Bounds on the input change per sample (3.2), by input name."""
    soft: bool = True
    """State bounds soft (exact-penalty slack) or hard."""
    terminal: Literal["none", "dare"] = "none"
    """Terminal weight: none (the thesis' cost) or the DARE cost-to-go of the loop's weights."""
    law: Literal["mpc", "lqr"] = "mpc"
    """``mpc``; or ``lqr``, the saturated infinite-horizon LQR of the same model and weights."""

    def settings(self) -> LoopSettings:
        """The loop's :class:`~quadmpc.control.LoopSettings`."""
        data = self.model_dump()
        for key in ("Q", "R"):
            if isinstance(data[key], list):
                data[key] = tuple(data[key])
        return LoopSettings(**data)

    @model_validator(mode="after")
    def _check(self) -> LoopConfig:
        self.settings()  # a ParameterError names the field
        return self


class ESOConfig(_Model):
    """Discrete extended state observers (:class:`~quadmpc.control.ESOSettings`, 4.24–4.39)."""

    Ts: PosFloat = 0.01
    T_r: PosFloat = 2.0
    """Closed-loop 2 % settling time that sets s_CL = −6/T_r (4.22)."""
    k_eso: PosFloat = 5.0
    """Observer pole factor: s_ESO = k_eso·s_CL (4.23)."""
    form: Literal["current", "prediction"] = "current"
    measure: Literal["position", "velocity"] = "position"
    """Feed each ESO its position/angle (the thesis) or its velocity/rate."""
    bandwidth: dict[str, PosFloat] = Field(default_factory=dict)
    """Per-channel observer bandwidths (rad/s); others use 6·k_eso/T_r."""


class KalmanConfig(_Model):
    """Steady-state Kalman filters per channel (:class:`~quadmpc.control.KalmanSettings`)."""

    Ts: PosFloat = 0.01
    form: Literal["current", "prediction"] = "current"
    position_std: PosFloat = 0.01
    velocity_std: PosFloat = 0.02
    angle_std: Annotated[Quantity, Field(gt=0)] = math.radians(0.2)
    rate_std: Annotated[Quantity, Field(gt=0)] = math.radians(0.5)
    disturbance_rate: dict[str, PosFloat] = Field(default_factory=dict)
    """Drift σ_f of each channel's disturbance (acceleration units per √s)."""


class LuenbergerConfig(_Model):
    """Luenberger observer on the disturbance-augmented loop model (3.25–3.30)."""

    pole: Annotated[float, Field(gt=0, lt=1)] = 0.6
    """Discrete observer poles are spread around this radius (inside the unit circle)."""


class EstimatorConfig(_Model):
    """Which disturbance estimator feeds the MPC prediction model (3.25, 4.38)."""

    kind: Literal["none", "luenberger", "eso", "kalman"] = "none"
    channels: tuple[Literal["x", "y", "z", "phi", "theta", "psi"], ...] = (
        "z",
        "phi",
        "theta",
        "psi",
    )
    """Channels estimated; the thesis estimates z, φ, θ, ψ; add x, y for offset-free x/y."""
    eso: ESOConfig = Field(default_factory=ESOConfig)
    luenberger: LuenbergerConfig = Field(default_factory=LuenbergerConfig)
    kalman: KalmanConfig = Field(default_factory=KalmanConfig)
    use_state: bool = False
    """Start the MPC loops from the estimator's filtered state (eso, kalman)."""

    def settings(self) -> EstimatorSettings:
        """The :class:`~quadmpc.control.EstimatorSettings`."""
        return EstimatorSettings(
            kind=self.kind,
            channels=self.channels,
            eso=ESOSettings(**self.eso.model_dump()),
            luenberger=LuenbergerSettings(**self.luenberger.model_dump()),
            kalman=KalmanSettings(**self.kalman.model_dump()),
            use_state=self.use_state,
        )

    @model_validator(mode="after")
    def _check(self) -> EstimatorConfig:
        self.settings()
        return self


class DesignRulesConfig(_Model):
    """Changes to the design constants (:class:`~quadmpc.control.design.DesignRules`)."""

    thrust_margin: Annotated[float, Field(gt=1, allow_inf_nan=False)] | None = None
    max_tilt: Annotated[Quantity, Field(gt=0)] | None = None
    yaw_step: Annotated[Quantity, Field(gt=0)] | None = None
    position_step: PosFloat | None = None
    altitude_step: PosFloat | None = None
    separation: Annotated[float, Field(gt=1, allow_inf_nan=False)] | None = None
    samples_per_period: PosFloat | None = None
    horizon_periods: PosFloat | None = None
    observer_ratio: PosFloat | None = None
    noise_fraction: PosFloat | None = None
    delay_phase: PosFloat | None = None
    max_speed: PosFloat | None = None
    max_climb: PosFloat | None = None


class DesignConfig(_Model):
    """A controller designed for the vehicle (:func:`~quadmpc.control.design.design_controller`)."""

    estimator: Literal["kalman", "eso", "none"] = "kalman"
    Ts_outer: PosFloat = 0.05
    Ts_inner: PosFloat = 0.01
    Ts_observer: PosFloat | None = None
    rules: DesignRulesConfig = Field(default_factory=DesignRulesConfig)

    def design(self, vehicle: QuadParams, sensors: SensorSuite) -> Design:
        """The design for ``vehicle`` measured by ``sensors``."""
        return design_controller(
            vehicle,
            noise=sensor_noise(sensors),
            Ts_outer=self.Ts_outer,
            Ts_inner=self.Ts_inner,
            Ts_observer=self.Ts_observer,
            estimator=self.estimator,
            rules=self.design_rules(),
        )

    def design_rules(self) -> DesignRules:
        """The design constants with this file's changes."""
        changes = {k: v for k, v in self.rules.model_dump().items() if v is not None}
        return DesignRules(**changes)


def sensor_noise(sensors: SensorSuite) -> SensorNoise:
    """What the design rules need of the sensors: noise per sample, rates, delays."""
    groups = {"position": "position", "velocity": "velocity", "angle": "attitude", "rate": "rate"}
    parts = {name: getattr(sensors, group) for name, group in groups.items()}
    return SensorNoise(
        **{name: float(np.max(s.noise)) for name, s in parts.items()},
        rates={name: s.rate for name, s in parts.items() if s.rate is not None},
        delays={name: s.delay for name, s in parts.items()},
    )


class NonlinearADRCConfig(_Model):
    """Han's nonlinear parts of the ``nladrc`` baseline
    (:class:`~quadmpc.control.baselines.NonlinearADRC`)."""

    alpha: tuple[PosFloat, PosFloat] = (0.75, 1.5)
    """Exponents of ``fal`` on the angle and the rate errors, ``0 < α₁ < 1 < α₂ <= 3``."""
    delta: PosFloat = 0.02
    """Half-width of the angle error's linear zone (rad, at most 1)."""
    td_fraction: PosFloat = 1.0
    """Tracking differentiator's acceleration limit, a fraction (<= 1) of the rotors'."""

    def settings(self) -> NonlinearADRC:
        """The :class:`~quadmpc.control.baselines.NonlinearADRC` of this block."""
        return NonlinearADRC(tuple(self.alpha), self.delta, self.td_fraction)  # type: ignore[arg-type]

    @model_validator(mode="after")
    def _check(self) -> NonlinearADRCConfig:
        self.settings()  # a ParameterError names the field
        return self


class BaselineConfig(_Model):
    """Options of a baseline controller (:class:`~quadmpc.control.baselines.BaselineSettings`;
    its estimator is ``controller.estimator``, its design rules ``controller.design.rules``)."""

    Ts: PosFloat = 0.01
    """Sample time of the law (s)."""
    max_tilt: Annotated[Quantity, Field(gt=0)] | None = None
    """Tilt bound told to the controller (rad or "… deg"); default the design rules'."""
    integral_ratio: Annotated[float, Field(gt=0, le=0.25, allow_inf_nan=False)] = 0.1
    """Integrator poles at this fraction of their loop's bandwidth (PID, LQR, central and
    nonlinear MPC)."""
    horizon: Annotated[int, Field(ge=1, le=200)] | None = None
    """Horizon of the central and nonlinear MPCs (steps); default from the design rules."""
    nonlinear: NonlinearADRCConfig = Field(default_factory=NonlinearADRCConfig)
    """Han's tracking differentiator and error feedback of ``nladrc``."""


_INPUT = InputName


class AllocationConfig(_Model):
    """Priorities and weights of the rotor-feasible bounds and of the QP allocator
    (:class:`~quadmpc.control.settings.AllocationSettings`)."""

    priority: Annotated[list[list[_INPUT]], Field(min_length=1, max_length=4)] = Field(
        default_factory=lambda: [list(level) for level in DEFAULT_PRIORITY]
    )
    """Priority levels of the body inputs, highest first, each input once."""
    weights: dict[_INPUT, PosFloat] = Field(default_factory=dict)
    """The QP allocator's weight of each input (per unit of its range)."""
    regularization: PosFloat = 1e-6
    """The QP allocator's weight on the rotor commands' distance from hover."""

    def settings(self) -> AllocationSettings:
        """The :class:`~quadmpc.control.settings.AllocationSettings`."""
        return AllocationSettings(
            priority=tuple(tuple(level) for level in self.priority),
            weights=dict(self.weights.items()),
            regularization=self.regularization,
        )

    @model_validator(mode="after")
    def _check(self) -> AllocationConfig:
        self.settings()
        return self


class DetectorConfig(_Model):
    """The rotor fault detector (:class:`~quadmpc.control.settings.DetectorSettings`)."""

    Ts: PosFloat = 0.01
    bandwidth: PosFloat = 25.0
    """Bandwidth (rad/s) of its ESOs on the vertical speed and body rates."""
    threshold: Annotated[float, Field(gt=0, lt=1)] = 0.2
    """Smallest loss of effectiveness it reports."""
    fit: Annotated[float, Field(gt=0, lt=1)] = 0.35
    """Largest unexplained share of the residual."""
    confirm: PosFloat = 0.3
    """How long (s) an isolation must persist."""
    baseline: PosFloat = 5.0
    """Time constant (s) of the residual's slow baseline."""


class FaultsConfig(_Model):
    """What the controller knows of the scenario's rotor ``faults`` and does about them
    (:class:`~quadmpc.control.settings.FaultSettings`, SISO scheme)."""

    knowledge: Literal["unknown", "known", "detected"] = "unknown"
    """``unknown``: the controller is not told (its estimators absorb the fault);
    ``known``: it is told the scenario's faults at their times; ``detected``: its fault
    detector isolates them."""
    detector: DetectorConfig = Field(default_factory=DetectorConfig)
    on_loss: Literal["land", "hold"] = "land"
    """When full-attitude hover is lost: hold the position, then land (or only hold)."""
    hold_time: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 5.0
    """Seconds held before landing."""
    land_speed: PosFloat = 0.5
    """Descent speed (m/s)."""
    ground: Annotated[float, Field(allow_inf_nan=False)] = 0.0
    """Altitude of the ground (m)."""

    def settings(self, faults: Sequence[MotorFault]) -> FaultSettings:
        """The settings for a plant with ``faults``."""
        return FaultSettings(
            known=tuple(faults) if self.knowledge == "known" else (),
            detect=self.knowledge == "detected",
            detector=DetectorSettings(**self.detector.model_dump()),
            on_loss=self.on_loss,
            hold_time=self.hold_time,
            land_speed=self.land_speed,
            ground=self.ground,
        )


class ControllerConfig(_Model):
    """The control architecture, its MPC loops and its estimator
    (:class:`~quadmpc.control.ControllerSettings`); loops are merged over the thesis'."""

    architecture: Literal[
        "siso", "cascade", "pid", "se3", "lqr", "mpc-central", "ladrc", "nladrc", "nmpc"
    ] = "siso"
    """``siso``: scheme 2 (3.3.2), six SISO loops; ``cascade``: scheme 1 (3.3.1); or a
    baseline without MPC loops (:mod:`quadmpc.control.baselines`): ``pid`` (cascaded PID),
    ``se3`` (geometric), ``lqr`` (12-state LQR with integral action), ``mpc-central``
    (one linear MPC on the 12-state model), ``ladrc`` (LADRC on every channel), ``nladrc``
    (LADRC with Han's nonlinear parts on the attitude channels), ``nmpc`` (nonlinear MPC on
    the full model, one real-time iteration per tick)."""
    baseline: BaselineConfig = Field(default_factory=BaselineConfig)
    """Options of a baseline ``architecture``."""
    loops: dict[str, LoopConfig]
    estimator: EstimatorConfig = Field(default_factory=EstimatorConfig)
    yaw_compensation: bool = True
    """Rotate the outer loops' tilt commands by the current yaw (exact at any heading)."""
    preview: bool = True
    """Give the loops the trajectory over their horizon (this project's option); false
    holds r(t) over it, as the thesis does (the ``thesis-fig-*`` presets)."""
    mixer: Literal["clip", "priority", "qp"] = "clip"
    """How body inputs beyond the rotors' range are mixed (SISO scheme): ``clip`` clips
    each rotor (the thesis' saturation); ``priority`` gives up yaw torque first, then
    roll/pitch torque (:meth:`~quadmpc.model.Quadrotor.mix_prioritized`); ``qp`` the
    centralized allocator, a weighted QP over the rotor box."""
    input_bounds: Literal["fixed", "rotor"] = "fixed"
    """The SISO loops' body-input bounds: ``fixed``, the thesis' boxes (Table 3.3);
    ``rotor``, what the rotors deliver together, recomputed every tick by priority."""
    allocation: AllocationConfig = Field(default_factory=AllocationConfig)
    faults: FaultsConfig = Field(default_factory=FaultsConfig)
    log_limit: Annotated[int, Field(ge=0)] | None = None
    """Per-solve records kept per loop (None: all, 0: none, n: the latest n)."""
    model_motor_lag: bool = True
    """Model the vehicle's motor lag in the loops and estimators (no effect if it is 0)."""

    design: DesignConfig | None = None
    """Loops and estimator designed for the scenario's vehicle and sensors
    (:func:`quadmpc.control.design.design_controller`, SISO scheme) instead of the thesis'
    loops; ``loops`` and ``estimator`` then change the designed ones."""

    @model_validator(mode="before")
    @classmethod
    def _merge_defaults(cls, data: Any) -> Any:
        if not isinstance(data, Mapping):
            return data
        data = dict(data)
        arch = data.get("architecture", "siso")
        if arch in BASELINE_KINDS:
            if data.get("loops"):
                raise ValueError(f"loops: the {arch} baseline has no MPC loops")
            return {**data, "loops": {}}
        if data.get("design") is not None:
            return data  # designed by the scenario (QuadrotorScenario._apply_design)
        if not is_architecture(arch):
            return {**data, "loops": {}}  # the Literal check reports it; no loops to merge
        base = {name: settings_to_dict(loop) for name, loop in thesis_loops(arch).items()}
        data["loops"] = _merge_loops(base, data.get("loops"), arch)
        return data

    @property
    def is_baseline(self) -> bool:
        """Whether the architecture is a baseline (no MPC loops)."""
        return self.architecture in BASELINE_KINDS

    def baseline_settings(self) -> BaselineSettings:
        """The :class:`~quadmpc.control.baselines.BaselineSettings` of a baseline."""
        rules = DesignRules() if self.design is None else self.design.design_rules()
        return BaselineSettings(
            kind=self.architecture,  # type: ignore[arg-type]
            Ts=self.baseline.Ts,
            max_tilt=self.baseline.max_tilt,
            integral_ratio=self.baseline.integral_ratio,
            horizon=self.baseline.horizon,
            nonlinear=self.baseline.nonlinear.settings(),
            estimator=self.estimator.settings(),
            rules=rules,
            # BaselineSettings rejects "qp" (a ParameterError naming the field)
            mixer=cast(Literal["clip", "priority"], self.mixer),
            log_limit=self.log_limit,
        )

    def settings(self, faults: Sequence[MotorFault] = ()) -> ControllerSettings:
        """The :class:`~quadmpc.control.ControllerSettings` of this controller, for a plant
        with ``faults`` (told to it if ``faults.knowledge`` is ``known``)."""
        return ControllerSettings(
            # not a baseline (callers check is_baseline); ControllerSettings checks it
            architecture=cast(Architecture, self.architecture),
            loops={name: cfg.settings() for name, cfg in self.loops.items()},
            estimator=self.estimator.settings(),
            yaw_compensation=self.yaw_compensation,
            preview=self.preview,
            mixer=self.mixer,
            input_bounds=self.input_bounds,
            allocation=self.allocation.settings(),
            faults=self.faults.settings(faults),
            log_limit=self.log_limit,
            model_motor_lag=self.model_motor_lag,
        )

    @model_validator(mode="after")
    def _check(self) -> ControllerConfig:
        if self.architecture != "siso" and self.faults.knowledge != "unknown":
            raise ValueError(
                f"faults.knowledge: {self.faults.knowledge!r} is for the siso architecture "
                "(the cascade's inner MPC commands the rotors directly; a baseline does "
                "not reconfigure)"
            )
        if self.is_baseline:
            return self  # built and checked with the scenario (QuadrotorScenario)
        try:
            self.settings()
        except ParameterError as exc:
            raise ValueError(str(exc)) from None
        return self


def _merge_loops(base: dict[str, Any], given: Any, arch: str) -> dict[str, Any]:
    """``base`` loop settings (plain data) with a file's loop changes merged per loop;
    bounds merge per name, and a bound set to null is removed."""
    loops = dict(base)
    given = given or {}
    if not isinstance(given, Mapping):
        raise ValueError("loops: expected a mapping of loop name to settings")
    for name, cfg in given.items():
        if name not in loops:
            raise ValueError(
                f"loops: unknown loop {name!r} for architecture {arch!r}; "
                f"allowed: {', '.join(loops)}"
            )
        if isinstance(cfg, LoopConfig):
            cfg = cfg.model_dump()
        if not isinstance(cfg, Mapping):
            raise ValueError(f"loops.{name}: expected a mapping")
        merged = {**loops[name], **cfg}
        for key in ("bounds", "rate_bounds"):
            if isinstance(cfg.get(key), Mapping):
                both = {**loops[name].get(key, {}), **cfg[key]}
                merged[key] = {k: v for k, v in both.items() if v is not None}
        loops[name] = merged
    return loops


class MotorFaultConfig(_Model):
    """A rotor that delivers only a fraction of its commanded thrust and torque
    (:class:`~quadmpc.simulation.MotorFault`)."""

    rotor: Annotated[int, Field(ge=1, le=4)]
    """Rotor number (1–4, the layout's numbering)."""
    efficiency: Annotated[float, Field(ge=0, le=1)]
    """Fraction of the commanded ``w`` the rotor delivers (0: the rotor is lost)."""
    t0: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    """When the fault starts (s); it acts from the first controller call at or after t0."""
    t1: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    """When it ends (s); never if omitted."""

    def fault(self) -> MotorFault:
        """The plant's :class:`~quadmpc.simulation.MotorFault`."""
        return MotorFault(**self.model_dump())

    @model_validator(mode="after")
    def _check(self) -> MotorFaultConfig:
        self.fault()
        return self


class InitialConfig(_Model):
    """Initial state: at rest at the reference's start point and heading unless given."""

    position: tuple[float, float, float] | None = None
    velocity: tuple[float, float, float] | None = None
    """World velocity (m/s); default at rest."""
    yaw: Quantity | None = None


class LogConfig(_Model):
    """What a flight keeps of its time series (the metrics always use every plant step)."""

    rate: Literal["controller", "plant"] | PosFloat = "controller"
    """Logged samples per second: ``controller`` (its base rate), ``plant`` (every plant
    step) or a rate in Hz whose period is a multiple of ``plant.dt``."""
    precision: Literal["float64", "float32"] = "float64"
    """Floating type of the logged signals (``float32`` halves the log and its files)."""

    def period(self, dt: float) -> float | None:
        """Seconds between logged samples (None: the controller's base period)."""
        if self.rate == "controller":
            return None
        return dt if self.rate == "plant" else 1.0 / self.rate


class QuadrotorScenario(_Model):
    """A closed-loop quadrotor flight (thesis Chapter 3 and Section 4.7)."""

    kind: Literal["quadrotor"] = "quadrotor"
    name: Annotated[str, Field(pattern=NAME_PATTERN, max_length=100)]
    description: Text = ""
    figure: Text | None = None
    """The thesis figure(s) this scenario reproduces, e.g. ``"4.13"``."""
    duration: PosFloat
    seed: Annotated[int, Field(ge=0, strict=True)] = 0
    vehicle: VehicleConfig = Field(default_factory=VehicleConfig)
    plant: PlantConfig = Field(default_factory=PlantConfig)
    sensors: SensorsConfig = Field(default_factory=SensorsConfig)
    controller: ControllerConfig = Field(default_factory=lambda: ControllerConfig(loops={}))
    reference: FreeForm
    """``kind`` plus that kind's parameters (see :mod:`quadmpc.references`); a ``path``
    also takes ``follow`` (``time``: track its schedule, the default; ``path``: path
    following, :class:`~quadmpc.control.PathFollower`) and ``lookahead`` (m, > 0, default
    0.1: the path follower's largest lead; kept but unused with ``follow: time``)."""
    disturbances: Annotated[list[FreeForm], Field(max_length=100)] = Field(default_factory=list)
    """Each ``kind`` plus parameters (see :mod:`quadmpc.simulation.disturbances`)."""
    initial: InitialConfig = Field(default_factory=InitialConfig)
    faults: Annotated[list[MotorFaultConfig], Field(max_length=100)] = Field(default_factory=list)
    """Motor faults of the plant (the controller is told only with
    ``controller.faults.knowledge: known``)."""
    log: LogConfig = Field(default_factory=LogConfig)

    @model_validator(mode="before")
    @classmethod
    def _apply_design(cls, data: Any) -> Any:
        """Fill a designed controller's loops and estimator from the vehicle and sensors
        (a file's ``loops``/``estimator`` change the designed ones)."""
        if not isinstance(data, Mapping) or not isinstance(data.get("controller"), Mapping):
            return data
        ctrl = dict(data["controller"])
        if ctrl.get("design") is None:
            return data
        if ctrl.get("architecture") == "cascade":
            raise ValueError(
                "controller.architecture: cascade cannot be designed (controller.design "
                "designs the SISO scheme): use siso, or drop controller.design and give "
                "the cascade's loops"
            )
        try:
            design = DesignConfig.model_validate(ctrl["design"]).design(
                VehicleConfig.model_validate(data.get("vehicle", {})).params(),
                SensorsConfig.model_validate(data.get("sensors", {})).suite(),
            )
        except (ValidationError, ParameterError):
            return data  # the fields' own validation reports it
        designed = settings_to_dict(design.settings)
        if ctrl.get("architecture") not in BASELINE_KINDS:  # a baseline keeps the estimator
            ctrl["architecture"] = designed["architecture"]
            ctrl["loops"] = _merge_loops(designed["loops"], ctrl.get("loops"), "siso")
        estimator = designed["estimator"]
        for key, value in dict(ctrl.get("estimator") or {}).items():
            if isinstance(value, Mapping) and isinstance(estimator.get(key), Mapping):
                estimator[key] = {**estimator[key], **value}
            else:
                estimator[key] = value
        ctrl["estimator"] = estimator
        return {**data, "controller": ctrl}

    @model_validator(mode="after")
    def _check_parts(self) -> QuadrotorScenario:
        steps = self.duration / self.plant.dt
        if steps > MAX_PLANT_STEPS:
            raise ValueError(
                f"duration: {self.duration:g} s at plant.dt = {self.plant.dt:g} s is {steps:.3g} "
                f"plant steps; at most {MAX_PLANT_STEPS:.0e}"
            )
        period = self.log.period(self.plant.dt)
        if period is not None:
            try:
                integer_multiple(period, self.plant.dt, "log.rate")
            except ParameterError:
                raise ValueError(
                    f"log.rate: {self.log.rate:g} Hz is a period of {period:g} s, not a multiple "
                    f"of plant.dt = {self.plant.dt:g} s"
                ) from None
        _can_hover(self.plant_params(), self.plant.mismatch, "plant.mismatch", "the plant")
        self.make_reference()
        self.path_following()
        self.make_disturbances()
        if self.controller.is_baseline:
            try:
                self.make_controller()
            except ParameterError as exc:
                raise ValueError(f"controller.{exc}") from None
            return self
        quad = Quadrotor(self.vehicle.params())
        for name, loop in self.controller.settings().loops.items():
            try:
                check_loop(name, loop, quad)
            except ParameterError as exc:
                raise ValueError(f"controller.{exc}") from None
        return self

    def plant_params(self) -> QuadParams:
        """The simulated vehicle: the nominal one with ``plant.mismatch`` applied."""
        return _with_fields(self.vehicle.params(), self.plant.mismatch, "plant.mismatch")

    def warnings(self) -> list[str]:
        """What the run will not do as written: reference positions outside the position
        bounds of a loop, which hold the vehicle inside them (one line each)."""
        times = np.linspace(0.0, self.duration, _REFERENCE_SAMPLES)
        pos = self.make_reference().sample(times).pos
        out = []
        for name, loop in self.controller.loops.items():
            for axis, values in zip("xyz", pos.T, strict=True):
                if axis not in loop.bounds:
                    continue
                lo, hi = loop.bounds[axis]
                beyond = np.maximum(values - hi, lo - values)
                k = int(np.argmax(beyond))
                if beyond[k] > 0:
                    out.append(
                        f"reference: {axis} = {values[k]:g} m at t = {times[k]:g} s is outside "
                        f"controller.loops.{name}.bounds.{axis} = [{lo:g}, {hi:g}] m; the "
                        "loop keeps the vehicle inside its bounds, so it cannot follow"
                    )
        return out

    def make_plant(self) -> Plant:
        """The simulated vehicle with its faults."""
        return Plant(self.plant_params(), [f.fault() for f in self.faults])

    def make_controller(self) -> QuadController | BaselineController | PathFollower:
        """The controller, designed for the nominal vehicle (a baseline's gains capped by
        the sensors' latency as the MPC design's are), wrapped in a
        :class:`~quadmpc.control.PathFollower` for ``reference.follow: path``."""
        controller: QuadController | BaselineController
        if self.controller.is_baseline:
            controller = build_baseline(
                self.vehicle.params(),
                self.controller.baseline_settings(),
                sensor_noise(self.sensors.suite()),
            )
        else:
            faults = [f.fault() for f in self.faults]
            controller = build_controller(self.vehicle.params(), self.controller.settings(faults))
        lookahead = self.path_following()
        return controller if lookahead is None else PathFollower(controller, lookahead=lookahead)

    def path_following(self) -> float | None:
        """The path follower's ``lookahead`` (m) for ``reference.follow: path``, else None."""
        follow = self.reference.get("follow", "time")
        lookahead = self.reference.get("lookahead")
        if follow not in ("time", "path"):
            raise ValueError(
                f"reference.follow: expected 'time' or 'path', got {short_repr(follow)}"
            )
        if "follow" in self.reference and self.reference.get("kind") != "path":
            raise ValueError(
                f"reference.follow: only a path reference (kind 'path') has it, got kind "
                f"{short_repr(self.reference.get('kind'))}"
            )
        if lookahead is not None and (
            isinstance(lookahead, bool)
            or not isinstance(lookahead, int | float)
            or not 0 < lookahead < math.inf
        ):
            got = short_repr(lookahead)
            raise ValueError(f"reference.lookahead: expected a positive distance (m), got {got}")
        if follow == "time":
            return None
        return 0.1 if lookahead is None else float(lookahead)

    def make_reference(self) -> ReferenceLike:
        """Build the reference object described by ``reference`` (without ``follow`` and
        ``lookahead``: :meth:`path_following`)."""
        params = {k: v for k, v in self.reference.items() if k not in ("follow", "lookahead")}
        kind = params.pop("kind", None)
        if kind is None:
            raise ValueError("reference.kind: missing")
        try:
            return make_reference(kind, **params)
        except ParameterError as exc:
            raise ValueError(f"reference: {exc}") from None

    def make_disturbances(self) -> list[Disturbance]:
        """Build the disturbance objects described by ``disturbances``."""
        out = []
        for i, spec in enumerate(self.disturbances):
            params = dict(spec)
            kind = params.pop("kind", None)
            if kind is None:
                raise ValueError(f"disturbances.{i}.kind: missing")
            try:
                out.append(make_disturbance(kind, **params))
            except ParameterError as exc:
                raise ValueError(f"disturbances.{i}: {exc}") from None
        return out

    def initial_state(self, reference: ReferenceLike) -> np.ndarray:
        """The initial 12-state: ``initial`` where given, else at rest at the reference's
        start point and heading."""
        x0 = np.zeros(12)
        given = self.initial
        x0[0:3] = reference.initial_position if given.position is None else given.position
        if given.velocity is not None:
            x0[3:6] = given.velocity
        x0[8] = reference.initial_yaw if given.yaw is None else given.yaw
        return x0

    def run(
        self,
        progress: Callable[[float], None] | None = None,
        *,
        series_file: str | Path | None = None,
        controller: QuadController | BaselineController | PathFollower | None = None,
    ) -> SimResult:
        """Build every part and fly it (:func:`quadmpc.simulate`), with one BLAS thread
        (:func:`quadmpc._threads.one_blas_thread`); ``timing["build"]`` is the time taken
        to build the parts. ``series_file``: where the flight writes its time series as it
        goes (memory then stays flat in duration; :func:`quadmpc.simulate`).
        ``controller``: one :meth:`make_controller` of a scenario that differs from this one
        in its seed at most (:meth:`make_controller` does not read it), built before and
        flown again (the flight resets it) instead of a new one."""
        start = time.perf_counter()
        with config_errors(), one_blas_thread():
            ref = self.make_reference()
            controller = self.make_controller() if controller is None else controller
            build = time.perf_counter() - start
            result = simulate(
                self.make_plant(),
                controller,
                ref,
                duration=self.duration,
                dt=self.plant.dt,
                disturbances=self.make_disturbances(),
                sensors=self.sensors.suite(),
                x0=self.initial_state(ref),
                seed=self.seed,
                envelope=Envelope(
                    self.plant.max_error,
                    self.plant.max_tilt,
                    self.plant.max_rate,
                    self.plant.max_distance,
                ),
                name=self.name,
                meta={"figure": self.figure, "description": self.description},
                progress=progress,
                log_period=self.log.period(self.plant.dt),
                log_dtype=self.log.precision,
                series_file=series_file,
            )
        result.timing["build"] = build
        return result

    def to_dict(self) -> dict[str, Any]:
        """The fully resolved scenario as plain data (for ``scenario.yaml``)."""
        return self.model_dump(mode="json")


@contextlib.contextmanager
def config_errors() -> Iterator[None]:
    """Report a :class:`~quadmpc.errors.ParameterError` raised while building or flying a
    scenario's parts as the scenario's :class:`~quadmpc.errors.ConfigError`."""
    try:
        yield
    except ParameterError as exc:
        raise ConfigError(str(exc)) from None


def _ladrc_number(value: float) -> float:
    """Refuse NaN, and finite magnitudes beyond :data:`MAX_LADRC_MAGNITUDE` or below its
    inverse (other than 0): such a loop only overflows."""
    if math.isnan(value):
        raise ValueError("expected a number")
    if (
        math.isfinite(value)
        and value != 0
        and not (1 / MAX_LADRC_MAGNITUDE <= abs(value) <= MAX_LADRC_MAGNITUDE)
    ):
        raise ValueError(
            f"expected 0 or a magnitude between {1 / MAX_LADRC_MAGNITUDE:g} and "
            f"{MAX_LADRC_MAGNITUDE:g}"
        )
    return value


def _experiment_type(annotation: Any, default: Any) -> Any:
    """The schema type of an experiment's parameter: numbers bounded by
    :func:`_ladrc_number` (infinite only where the default is), sequences of at most
    :data:`MAX_FAMILY` values; the experiment checks the ranges."""
    origin = typing.get_origin(annotation)
    if annotation is float:
        infinite = isinstance(default, float) and math.isinf(default)
        return Annotated[float, Field(allow_inf_nan=infinite), AfterValidator(_ladrc_number)]
    if origin in (typing.Union, types.UnionType):
        members = [_experiment_type(a, default) for a in typing.get_args(annotation)]
        return functools.reduce(operator.or_, members)
    if origin is Sequence:
        (item,) = typing.get_args(annotation)
        return Annotated[
            types.GenericAlias(list, _experiment_type(item, None)),
            Field(min_length=1, max_length=MAX_FAMILY),
        ]
    return annotation


class _ExperimentParams(_Model):
    """The keyword parameters of an LADRC experiment, at most :data:`MAX_LADRC_STEPS`
    samples long."""

    @model_validator(mode="after")
    def _samples(self) -> _ExperimentParams:
        t_end = getattr(self, "t_end", None)
        step, name = (self.Ts, "Ts") if hasattr(self, "Ts") else (getattr(self, "dt", None), "dt")
        if t_end is not None and step is not None and t_end > 0 and step > 0:
            samples = t_end / step
            if samples > MAX_LADRC_STEPS:
                raise ValueError(
                    f"t_end: {t_end:g} s in steps of {name} = {step:g} s is {samples:.3g} "
                    f"samples; at most {MAX_LADRC_STEPS}"
                )
        return self


def _experiment_model(name: str, experiment: Callable[..., Any]) -> type[BaseModel]:
    """A schema of ``experiment``'s keyword parameters, from its signature."""
    fields: dict[str, Any] = {
        p.name: (
            _experiment_type(p.annotation, p.default),
            ... if p.default is inspect.Parameter.empty else p.default,
        )
        for p in inspect.signature(experiment, eval_str=True).parameters.values()
    }
    return create_model(f"{name.title()}Params", __base__=_ExperimentParams, **fields)


#: The parameter schema of each experiment of :data:`quadmpc.adrc.EXPERIMENTS`.
EXPERIMENT_PARAMS = {name: _experiment_model(name, fn) for name, fn in EXPERIMENTS.items()}


class LadrcScenario(_Model):
    """A thesis Chapter 4 LADRC experiment on the second-order process (4.12)."""

    kind: Literal["ladrc"]
    name: Annotated[str, Field(pattern=NAME_PATTERN, max_length=100)]
    description: Text = ""
    figure: Text | None = None
    experiment: Literal["continuous", "discrete", "robustness"]
    params: dict[str, Any] = Field(default_factory=dict)
    """Keyword arguments of the experiment in :data:`quadmpc.adrc.EXPERIMENTS` (the
    given ones; :data:`EXPERIMENT_PARAMS` types them)."""
    seed: Annotated[int, Field(ge=0, strict=True)] = 0

    @model_validator(mode="before")
    @classmethod
    def _typed_params(cls, data: Any) -> Any:
        if not isinstance(data, Mapping) or not isinstance(data.get("experiment"), str):
            return data  # the field checks report it
        schema = EXPERIMENT_PARAMS.get(data["experiment"])
        if schema is None:
            return data
        try:
            typed = schema.model_validate(data.get("params", {}))
        except ValidationError as exc:
            (path, msg), *more = validation_errors(exc)
            also = f" (and {len(more)} more errors)" if more else ""
            raise ValueError(f"{'.'.join(filter(None, ('params', path)))}: {msg}{also}") from None
        return {**data, "params": typed.model_dump(exclude_unset=True)}

    def warnings(self) -> list[str]:
        """None: the parameters say all there is to an experiment."""
        return []

    def run(
        self,
        progress: Callable[[float], None] | None = None,
        *,
        series_file: str | Path | None = None,
    ) -> LadrcResult:
        """Run the experiment (:data:`quadmpc.adrc.EXPERIMENTS`). Its series (at most
        200 000 samples) is kept in memory and saved with the result: ``series_file`` is
        accepted for the interface shared with flights and not written."""
        try:
            with np.errstate(all="ignore"):  # an unstable loop overflows; it is reported
                result = EXPERIMENTS[self.experiment](**self.params)
        except ParameterError as exc:
            raise ConfigError(f"params: {exc}") from None
        return result.named(self.name, figure=self.figure)

    def to_dict(self) -> dict[str, Any]:
        """The fully resolved scenario as plain data."""
        return self.model_dump(mode="json")


Scenario = QuadrotorScenario | LadrcScenario


# -- loading ---------------------------------------------------------------------------------
_FIELD_PREFIX = re.compile(r"^([A-Za-z_][\w\[\]]*(?:\.[\w\[\]]+)*): (.*)$", re.DOTALL)


_SHOWN = reprlib.Repr()  # keyword arguments need Python 3.12
_SHOWN.maxstring = _SHOWN.maxother = 60
_SHOWN.maxlong = 40
short_repr = _SHOWN.repr
"""``repr`` shortened for a one-line message."""


def validation_errors(exc: ValidationError) -> list[tuple[str, str]]:
    """Each error as its field's dotted path and its message with the offending value.

    A validator's message that starts with a field name (``"N: expected …"``, from the
    settings classes) is joined to the path (``controller.loops.x.N: expected …``); a long
    value is shown shortened.
    """
    out = []
    for err in exc.errors():
        path = ".".join(str(p) for p in err["loc"] if not str(p).startswith("function-"))
        msg = err["msg"].removeprefix("Value error, ")
        field = _FIELD_PREFIX.match(msg)
        if field:
            path, msg = ".".join(filter(None, (path, field.group(1)))), field.group(2)
        got = err.get("input")
        shown = "" if isinstance(got, dict | list) else f" (got {short_repr(got)})"
        out.append((path, f"{msg}{shown}"))
    return out


def format_validation_error(exc: ValidationError) -> str:
    """One line per error: the field's dotted path, the message, the offending value."""
    return "\n".join(f"{path}: {msg}" if path else msg for path, msg in validation_errors(exc))


def scenario_from_dict(data: Mapping[str, Any]) -> Scenario:
    """Validate plain data into a :data:`Scenario`; raise :class:`ConfigError` if invalid."""
    if not isinstance(data, Mapping):
        got = type(data).__name__
        raise ConfigError(f"scenario: expected a mapping at the top level, got {got}")
    model = LadrcScenario if data.get("kind") == "ladrc" else QuadrotorScenario
    try:
        return model.model_validate(dict(data))
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc)) from None
    except ParameterError as exc:
        raise ConfigError(str(exc)) from None


def read_data_file(path: Path, what: str = "scenario") -> dict[str, Any]:
    """Read a YAML or TOML file of plain data with the strict readers of
    :mod:`quadmpc.io.readers` (UTF-8, bounded, safe loader, no repeated keys).

    Raises
    ------
    ConfigError
        Naming the file: unreadable, of another type, not UTF-8, malformed, or not a mapping.
    """
    suffix = path.suffix.lower()
    if suffix not in SCENARIO_SUFFIXES:
        raise ConfigError(f"{path}: unknown {what} file type {suffix!r} (use .yaml or .toml)")
    try:
        text = read_text(path)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except MalformedError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    try:
        data = PARSERS[suffix](text)
    except MalformedError as exc:
        raise ConfigError(f"{path}: malformed file: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return data


def _preset_dir() -> Any:
    return resources.files("quadmpc") / "scenarios"


def list_scenarios() -> list[dict[str, str]]:
    """The preset scenarios: name, figure and description of each, in natural name order."""
    out = []

    def natural(entry: Any) -> list[Any]:  # thesis-fig-3.6, -3.6-preview, -3.10
        stem = entry.name.rsplit(".", 1)[0]
        return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", stem)]

    for entry in sorted(_preset_dir().iterdir(), key=natural):
        if entry.name.endswith((".yaml", ".toml")):
            data = read_data_file(Path(str(entry)))
            out.append(
                {
                    "name": data.get("name", ""),
                    "figure": str(data.get("figure") or ""),
                    "description": data.get("description", ""),
                    "file": entry.name,
                }
            )
    return out


def _resolve(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if path.suffix.lower() in SCENARIO_SUFFIXES:
        if not path.is_file():
            raise ConfigError(f"{path}: no such scenario file")
        return path
    name = str(name_or_path)
    if not re.fullmatch(NAME_PATTERN, name) or ".." in name:
        raise ConfigError(
            f"{name!r} is neither a scenario file (.yaml/.toml) nor a preset name "
            "(letters, digits, '.', '_', '-')"
        )
    for suffix in (".yaml", ".toml"):
        entry = _preset_dir() / f"{name}{suffix}"
        if entry.is_file():
            return Path(str(entry))
    known = ", ".join(s["name"] for s in list_scenarios())
    raise ConfigError(f"unknown scenario {name!r}; presets: {known}")


def set_path(data: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``data[a][b][c] = value`` for ``dotted = "a.b.c"`` (list indices allowed).

    Intermediate mappings are created where missing, so that the schema (which forbids
    unknown fields) is the one to say whether the path exists.
    """
    if not dotted or any(not part for part in dotted.split(".")):
        raise ConfigError(f"override {short_repr(dotted)}: empty path component")
    if dotted.count(".") >= MAX_DEPTH:
        raise ConfigError(f"override {short_repr(dotted)}: more than {MAX_DEPTH} path components")
    node: Any = data
    parts = dotted.split(".")
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            index_ok = part.isascii() and part.isdigit() and len(part) < 10
            if not index_ok or int(part) >= len(node):
                raise ConfigError(f"override {dotted!r}: {where} is not an index of the list")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                if node.get(part) is None:
                    node[part] = {}
                node = node[part]
        else:
            raise ConfigError(f"override {dotted!r}: {where} is not a mapping or list")


def read_scenario(name_or_path: str | Path) -> dict[str, Any]:
    """The plain data of a preset (by name) or a scenario file (by path), not validated."""
    return read_data_file(_resolve(name_or_path))


def scenario_with(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> Scenario:
    """Validate a copy of ``data`` with dotted-path ``overrides`` applied (:func:`set_path`)."""
    plain = copy.deepcopy(dict(data))
    for dotted, value in overrides.items():
        set_path(plain, dotted, value)
    return scenario_from_dict(plain)


def load_scenario(
    name_or_path: str | Path,
    overrides: Mapping[str, Any] | None = None,
    **kw: Any,
) -> Scenario:
    """Load a preset by name or a scenario file by path, apply overrides, validate.

    Parameters
    ----------
    name_or_path
        A preset name (see :func:`list_scenarios`) or a ``.yaml`` / ``.toml`` path.
    overrides
        Dotted paths to values, e.g. ``{"controller.estimator.kind": "eso"}``.
    **kw
        More overrides; ``__`` stands for ``.`` (``duration=5``,
        ``controller__estimator__kind="eso"``).
    """
    merged = dict(overrides or {})
    merged.update({k.replace("__", "."): v for k, v in kw.items()})
    return scenario_with(read_scenario(name_or_path), merged)
