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

import copy
import inspect
import math
import re
import tomllib
from collections.abc import Callable, Mapping
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    model_validator,
)

from quadmpc.adrc import EXPERIMENTS, LadrcResult
from quadmpc.control import (
    ControllerSettings,
    ESOSettings,
    EstimatorSettings,
    KalmanSettings,
    LoopSettings,
    LuenbergerSettings,
    QuadController,
    build_controller,
    settings_to_dict,
    thesis_loops,
)
from quadmpc.control.design import Design, DesignRules, SensorNoise, design_controller
from quadmpc.control.loops import check_loop
from quadmpc.errors import ConfigError, ParameterError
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
MAX_PLANT_STEPS = 1e7  # a 2.8 h flight at 1 ms; its log is about 2.6 GB
_UNITS = {"deg": math.pi / 180, "deg/s": math.pi / 180, "rad": 1.0, "rad/s": 1.0}


class _SafeLoader(yaml.SafeLoader):
    """PyYAML's safe loader, also reading YAML 1.2 floats such as ``1e9`` (YAML 1.1 reads
    a float without a dot as a string)."""


_SafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def safe_load_yaml(text: str) -> Any:
    """Parse YAML with the safe loader (no Python object tags), YAML 1.2 floats included."""
    return yaml.load(text, Loader=_SafeLoader)  # a SafeLoader subclass: no object tags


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


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _with_fields(params: QuadParams, changes: Mapping[str, Any]) -> QuadParams:
    """``params`` with some fields changed (lists accepted for ``drag``), validated."""
    over = dict(changes)
    if isinstance(over.get("drag"), list):
        over["drag"] = tuple(over["drag"])
    return params.replace(**over)


class VehicleConfig(_Model):
    """Vehicle preset and field overrides (see :class:`~quadmpc.params.QuadParams`)."""

    preset: str = "thesis"
    overrides: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _check(self) -> VehicleConfig:
        self.params()  # raises a ParameterError naming the field
        return self

    def params(self) -> QuadParams:
        """The validated vehicle parameters."""
        return _with_fields(QuadParams.preset(self.preset), self.overrides)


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
    mismatch: dict[str, Any] = Field(default_factory=dict)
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
        groups = {
            "position": "position",
            "velocity": "velocity",
            "angle": "attitude",
            "rate": "rate",
        }
        parts = {name: getattr(sensors, group) for name, group in groups.items()}
        noise = SensorNoise(
            **{name: float(np.max(s.noise)) for name, s in parts.items()},
            rates={name: s.rate for name, s in parts.items() if s.rate is not None},
            delays={name: s.delay for name, s in parts.items()},
        )
        changes = {k: v for k, v in self.rules.model_dump().items() if v is not None}
        return design_controller(
            vehicle,
            noise=noise,
            Ts_outer=self.Ts_outer,
            Ts_inner=self.Ts_inner,
            Ts_observer=self.Ts_observer,
            estimator=self.estimator,
            rules=DesignRules(**changes),
        )


class ControllerConfig(_Model):
    """The control architecture, its MPC loops and its estimator
    (:class:`~quadmpc.control.ControllerSettings`); loops are merged over the thesis'."""

    architecture: Literal["siso", "cascade"] = "siso"
    """``siso``: scheme 2 (3.3.2), six SISO loops; ``cascade``: scheme 1 (3.3.1)."""
    loops: dict[str, LoopConfig]
    estimator: EstimatorConfig = Field(default_factory=EstimatorConfig)
    yaw_compensation: bool = True
    """Rotate the outer loops' tilt commands by the current yaw (exact at any heading)."""
    preview: bool = True
    """Give the loops the trajectory over their horizon (this project's option); false
    holds r(t) over it, as the thesis does (the ``thesis-fig-*`` presets)."""
    mixer: Literal["clip", "priority"] = "clip"
    """How body inputs beyond the rotors' range are mixed (SISO scheme): ``clip`` clips
    each rotor (the thesis' saturation); ``priority`` gives up yaw torque first, then
    roll/pitch torque (:meth:`~quadmpc.model.Quadrotor.mix_prioritized`)."""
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
        if data.get("design") is not None or arch not in ("siso", "cascade"):
            return data  # designed by the scenario; or the Literal check reports it
        base = {name: settings_to_dict(loop) for name, loop in thesis_loops(arch).items()}
        data["loops"] = _merge_loops(base, data.get("loops"), arch)
        return data

    def settings(self) -> ControllerSettings:
        """The :class:`~quadmpc.control.ControllerSettings` of this controller."""
        return ControllerSettings(
            architecture=self.architecture,
            loops={name: cfg.settings() for name, cfg in self.loops.items()},
            estimator=self.estimator.settings(),
            yaw_compensation=self.yaw_compensation,
            preview=self.preview,
            mixer=self.mixer,
            log_limit=self.log_limit,
            model_motor_lag=self.model_motor_lag,
        )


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


class QuadrotorScenario(_Model):
    """A closed-loop quadrotor flight (thesis Chapter 3 and Section 4.7)."""

    kind: Literal["quadrotor"] = "quadrotor"
    name: Annotated[str, Field(pattern=NAME_PATTERN, max_length=100)]
    description: str = ""
    figure: str | None = None
    """The thesis figure(s) this scenario reproduces, e.g. ``"4.13"``."""
    duration: PosFloat
    seed: Annotated[int, Field(ge=0, strict=True)] = 0
    vehicle: VehicleConfig = Field(default_factory=VehicleConfig)
    plant: PlantConfig = Field(default_factory=PlantConfig)
    sensors: SensorsConfig = Field(default_factory=SensorsConfig)
    controller: ControllerConfig = Field(default_factory=lambda: ControllerConfig(loops={}))
    reference: dict[str, Any]
    """``kind`` plus that kind's parameters (see :mod:`quadmpc.references`)."""
    disturbances: list[dict[str, Any]] = Field(default_factory=list)
    """Each ``kind`` plus parameters (see :mod:`quadmpc.simulation.disturbances`)."""
    initial: InitialConfig = Field(default_factory=InitialConfig)
    faults: list[MotorFaultConfig] = Field(default_factory=list)
    """Motor faults of the plant (the controllers are not told)."""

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
        try:
            design = DesignConfig.model_validate(ctrl["design"]).design(
                VehicleConfig.model_validate(data.get("vehicle", {})).params(),
                SensorsConfig.model_validate(data.get("sensors", {})).suite(),
            )
        except (ValidationError, ParameterError):
            return data  # the fields' own validation reports it
        designed = settings_to_dict(design.settings)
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
                f"plant steps; at most {MAX_PLANT_STEPS:.0e} (the log takes ~260 bytes a step)"
            )
        self.plant_params()
        self.make_reference()
        self.make_disturbances()
        quad = Quadrotor(self.vehicle.params())
        for name, loop in self.controller.settings().loops.items():
            try:
                check_loop(name, loop, quad)
            except ParameterError as exc:
                raise ValueError(f"controller.{exc}") from None
        return self

    def plant_params(self) -> QuadParams:
        """The simulated vehicle: the nominal one with ``plant.mismatch`` applied."""
        return _with_fields(self.vehicle.params(), self.plant.mismatch)

    def make_plant(self) -> Plant:
        """The simulated vehicle with its faults."""
        return Plant(self.plant_params(), [f.fault() for f in self.faults])

    def make_controller(self) -> QuadController:
        """The controller, designed for the nominal vehicle."""
        return build_controller(self.vehicle.params(), self.controller.settings())

    def make_reference(self) -> ReferenceLike:
        """Build the reference object described by ``reference``."""
        params = dict(self.reference)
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

    def run(self, progress: Callable[[float], None] | None = None) -> SimResult:
        """Build every part and fly it (:func:`quadmpc.simulate`)."""
        ref = self.make_reference()
        try:
            return simulate(
                self.make_plant(),
                self.make_controller(),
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
            )
        except ParameterError as exc:
            raise ConfigError(str(exc)) from None

    def to_dict(self) -> dict[str, Any]:
        """The fully resolved scenario as plain data (for ``scenario.yaml``)."""
        return self.model_dump(mode="json")


class LadrcScenario(_Model):
    """A thesis Chapter 4 LADRC experiment on the second-order process (4.12)."""

    kind: Literal["ladrc"]
    name: Annotated[str, Field(pattern=NAME_PATTERN, max_length=100)]
    description: str = ""
    figure: str | None = None
    experiment: Literal["continuous", "discrete", "robustness"]
    params: dict[str, Any] = Field(default_factory=dict)
    """Keyword arguments of the experiment in :data:`quadmpc.adrc.EXPERIMENTS`."""
    seed: Annotated[int, Field(ge=0)] = 0

    @model_validator(mode="after")
    def _check_params(self) -> LadrcScenario:
        try:
            inspect.signature(EXPERIMENTS[self.experiment]).bind(**self.params)
        except TypeError as exc:
            raise ValueError(f"params: {exc} for experiment {self.experiment!r}") from None
        return self

    def run(self, progress: Callable[[float], None] | None = None) -> LadrcResult:
        """Run the experiment (:data:`quadmpc.adrc.EXPERIMENTS`)."""
        try:
            result = EXPERIMENTS[self.experiment](**self.params)
        except (ParameterError, TypeError) as exc:
            raise ConfigError(f"params: {exc}") from None
        return result.named(self.name, figure=self.figure)

    def to_dict(self) -> dict[str, Any]:
        """The fully resolved scenario as plain data."""
        return self.model_dump(mode="json")


Scenario = QuadrotorScenario | LadrcScenario


# -- loading ---------------------------------------------------------------------------------
_FIELD_PREFIX = re.compile(r"^([A-Za-z_][\w\[\]]*(?:\.[\w\[\]]+)*): (.*)$", re.DOTALL)


def format_validation_error(exc: ValidationError) -> str:
    """One line per error: the field's dotted path, the message, the offending value.

    A validator's message that starts with a field name (``"N: expected …"``, from the
    settings classes) is joined to the path (``controller.loops.x.N: expected …``).
    """
    lines = []
    for err in exc.errors():
        path = ".".join(str(p) for p in err["loc"] if not str(p).startswith("function-"))
        msg = err["msg"].removeprefix("Value error, ")
        field = _FIELD_PREFIX.match(msg)
        if path and field:
            path, msg = f"{path}.{field.group(1)}", field.group(2)
        got = err.get("input")
        shown = "" if isinstance(got, dict | list) else f" (got {got!r})"
        lines.append(f"{path}: {msg}{shown}" if path else f"{msg}{shown}")
    return "\n".join(lines)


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


def read_scenario_file(path: Path) -> dict[str, Any]:
    """Read a YAML or TOML file with a safe loader (no Python object tags)."""
    suffix = path.suffix.lower()
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        if suffix == ".toml":
            data = tomllib.loads(text)
        elif suffix in (".yaml", ".yml"):
            data = safe_load_yaml(text)
        else:
            raise ConfigError(f"{path}: unknown scenario file type {suffix!r} (use .yaml or .toml)")
    except (yaml.YAMLError, tomllib.TOMLDecodeError) as exc:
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
            data = read_scenario_file(Path(str(entry)))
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
    if path.suffix.lower() in (".yaml", ".yml", ".toml"):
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
        raise ConfigError(f"override {dotted!r}: empty path component")
    node: Any = data
    parts = dotted.split(".")
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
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
    data = copy.deepcopy(read_scenario_file(_resolve(name_or_path)))
    merged = dict(overrides or {})
    merged.update({k.replace("__", "."): v for k, v in kw.items()})
    for dotted, value in merged.items():
        set_path(data, dotted, value)
    return scenario_from_dict(data)
