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
import math
import re
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from quadmpc.errors import ConfigError, ParameterError
from quadmpc.model.dynamics import STATE_NAMES
from quadmpc.model.linearize import SUBSYSTEMS
from quadmpc.model.params import QuadParams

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


class NoiseConfig(_Model):
    """Standard deviations of white Gaussian noise on the measured state (full-state
    measurement). The controllers see the noisy state; metrics use the true one."""

    position: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    """On x, y, z (m)."""
    velocity: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    """On vx, vy, vz (m/s)."""
    angle: Annotated[Quantity, Field(ge=0)] = 0.0
    """On φ, θ, ψ (rad or "… deg")."""
    rate: Annotated[Quantity, Field(ge=0)] = 0.0
    """On p, q, r (rad/s or "… deg/s")."""

    def std(self) -> list[float]:
        """Per-state standard deviations in the order of the plant state."""
        return [self.position] * 3 + [self.velocity] * 3 + [self.angle] * 3 + [self.rate] * 3


class PlantConfig(_Model):
    """Plant integration, model mismatch, sensor noise and the termination limits of a run."""

    dt: PosFloat = 0.001
    """RK4 step of the plant (s)."""
    mismatch: dict[str, Any] = Field(default_factory=dict)
    """Vehicle fields that differ in the simulated plant only (e.g. ``{mass: 8.8}``): the
    controllers keep the nominal ``vehicle`` model."""
    noise: NoiseConfig = Field(default_factory=NoiseConfig)
    max_distance: PosFloat = 1000.0
    """A run stops as diverged when the vehicle is farther than this from the origin (m)."""
    max_tilt: Quantity = Field(default=math.radians(85.0), gt=0)
    """A run stops as diverged when |roll| or |pitch| exceeds this (rad or "… deg")."""


class LoopConfig(_Model):
    """One MPC loop: sample time, horizons, weights and constraints (3.2–3.16)."""

    Ts: PosFloat
    N: Annotated[int, Field(ge=1, le=500)]
    Nu: Annotated[int, Field(ge=1)] | None = None
    Q: PosFloat | list[Annotated[float, Field(ge=0, allow_inf_nan=False)]]
    R: PosFloat | list[PosFloat]
    bounds: dict[str, tuple[Quantity, Quantity]] = Field(default_factory=dict)
    """Bounds by state or input name; inputs left out get the vehicle's physical limits."""
    rate_bounds: dict[str, tuple[Quantity, Quantity]] = Field(default_factory=dict)
    """Bounds on the input change per sample (3.2), by input name."""
    soft: bool = True
    """State bounds soft (exact-penalty slack) or hard."""
    terminal: Literal["none", "dare"] = "none"
    """Terminal weight on the last predicted state: none (the thesis' cost) or the DARE
    cost-to-go of the loop's weights (the finite horizon then acts like the infinite one)."""
    law: Literal["mpc", "lqr"] = "mpc"
    """``mpc``; or ``lqr``, the baseline: the infinite-horizon LQR of the same model and
    weights (DARE), saturated to the input bounds, without state bounds or preview."""

    @model_validator(mode="after")
    def _check(self) -> LoopConfig:
        if self.Nu is not None and self.Nu > self.N:
            raise ValueError(f"Nu = {self.Nu} must not exceed N = {self.N}")
        for key, (lo, hi) in {**self.bounds, **self.rate_bounds}.items():
            if lo > hi:
                raise ValueError(f"bound {key!r}: lower {lo} > upper {hi}")
        for key, (lo, hi) in self.rate_bounds.items():
            if lo > 0 or hi < 0:
                raise ValueError(
                    f"rate_bounds {key!r}: need lower <= 0 <= upper (holding the input must be "
                    f"allowed), got [{lo}, {hi}]"
                )
        return self


def _siso_defaults() -> dict[str, dict[str, Any]]:
    outer = {"Ts": 0.3, "N": 30, "Q": 10.0, "R": 1000.0}
    inner = {"Ts": 0.1, "N": 10}
    tilt = ("-10 deg", "10 deg")
    tilt_rate = ("-15 deg/s", "15 deg/s")
    return {
        "x": {**outer, "bounds": {"x": (-5, 5), "vx": (-2, 2), "theta": tilt}},
        "y": {**outer, "bounds": {"y": (-5, 5), "vy": (-2, 2), "phi": tilt}},
        "theta": {**inner, "Q": 1000.0, "R": 0.01, "bounds": {"theta": tilt, "q": tilt_rate}},
        "phi": {**inner, "Q": 1000.0, "R": 0.01, "bounds": {"phi": tilt, "p": tilt_rate}},
        "psi": {**inner, "Q": 10.0, "R": 0.1, "bounds": {"r": ("-60 deg/s", "60 deg/s")}},
        "z": {**inner, "Q": 500.0, "R": 0.01, "bounds": {"z": (-1, 4), "vz": (-1, 1)}},
    }


def _cascade_defaults() -> dict[str, dict[str, Any]]:
    tilt = ("-10 deg", "10 deg")
    tilt_rate = ("-15 deg/s", "15 deg/s")
    return {
        "outer": {
            "Ts": 0.3,
            "N": 30,
            "Q": [1.0, 1.0, 50.0],
            "R": 100.0,
            "bounds": {
                "x": (-5, 5),
                "y": (-5, 5),
                "z": (-1, 4),
                "theta": tilt,
                "phi": tilt,
                "vz": (-1, 1),
            },
        },
        "inner": {
            "Ts": 0.1,
            "N": 10,
            "Q": [50.0, 150.0, 150.0, 0.01],
            "R": 0.1,
            "bounds": {
                "vz": (-1, 1),
                "phi": tilt,
                "theta": tilt,
                "p": tilt_rate,
                "q": tilt_rate,
                "r": ("-60 deg/s", "60 deg/s"),
            },
        },
    }


LOOP_DEFAULTS = {"siso": _siso_defaults, "cascade": _cascade_defaults}
# Which subsystem each loop uses, and which of its states are the loop's outputs.
LOOP_SUBSYSTEM = {
    "x": "x",
    "y": "y",
    "z": "z",
    "phi": "phi",
    "theta": "theta",
    "psi": "psi",
    "outer": "scheme1-outer",
    "inner": "scheme1-inner",
}
LOOP_OUTPUTS = {
    "x": ("x",),
    "y": ("y",),
    "z": ("z",),
    "phi": ("phi",),
    "theta": ("theta",),
    "psi": ("psi",),
    "outer": ("x", "y", "z"),
    "inner": ("vz", "phi", "theta", "psi"),
}


class ESOConfig(_Model):
    """Discrete extended state observers (4.24–4.34, 4.39)."""

    Ts: PosFloat = 0.01
    T_r: PosFloat = 2.0
    """Closed-loop 2 % settling time that sets s_CL = −6/T_r (4.22)."""
    k_eso: PosFloat = 5.0
    """Observer pole factor: s_ESO = k_eso·s_CL (4.23)."""
    form: Literal["current", "prediction"] = "current"


class LuenbergerConfig(_Model):
    """Luenberger observer on the disturbance-augmented loop model (3.25–3.30)."""

    pole: Annotated[float, Field(gt=0, lt=1)] = 0.6
    """Discrete observer poles are spread around this radius (inside the unit circle)."""


class EstimatorConfig(_Model):
    """Which disturbance estimator feeds the MPC prediction model (3.25, 4.38)."""

    kind: Literal["none", "luenberger", "eso"] = "none"
    channels: tuple[Literal["x", "y", "z", "phi", "theta", "psi"], ...] = (
        "z",
        "phi",
        "theta",
        "psi",
    )
    """Channels estimated; the thesis estimates z, φ, θ, ψ; add x, y for offset-free x/y."""
    eso: ESOConfig = Field(default_factory=ESOConfig)
    luenberger: LuenbergerConfig = Field(default_factory=LuenbergerConfig)

    @field_validator("channels")
    @classmethod
    def _unique(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        if len(set(v)) != len(v):
            raise ValueError(f"channels repeat: {list(v)}")
        return v


class ControllerConfig(_Model):
    """The control architecture, its MPC loops and its estimator."""

    architecture: Literal["siso", "cascade"] = "siso"
    """``siso``: scheme 2 (3.3.2), six SISO loops; ``cascade``: scheme 1 (3.3.1)."""
    loops: dict[str, LoopConfig]
    estimator: EstimatorConfig = Field(default_factory=EstimatorConfig)
    yaw_compensation: bool = True
    """Rotate the outer loops' tilt commands by the current yaw (exact at any heading)."""
    preview: bool = True
    """Give the loops the trajectory over their horizon; false holds r(t) over it."""
    mixer: Literal["clip", "priority"] = "clip"
    """How body inputs beyond the rotors' range are mixed (SISO scheme): ``clip`` clips
    each rotor (the thesis' saturation); ``priority`` gives up yaw torque first, then
    roll/pitch torque (:meth:`~quadmpc.dynamics.Quadrotor.mix_prioritized`)."""

    @model_validator(mode="before")
    @classmethod
    def _merge_defaults(cls, data: Any) -> Any:
        if not isinstance(data, Mapping):
            return data
        data = dict(data)
        arch = data.get("architecture", "siso")
        if arch not in LOOP_DEFAULTS:
            return data  # the Literal check reports it
        loops = LOOP_DEFAULTS[arch]()
        given = data.get("loops") or {}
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
            for key in ("bounds", "rate_bounds"):  # per-name merge; null removes a bound
                if isinstance(cfg.get(key), Mapping):
                    both = {**loops[name].get(key, {}), **cfg[key]}
                    merged[key] = {k: v for k, v in both.items() if v is not None}
            loops[name] = merged
        data["loops"] = loops
        return data

    @model_validator(mode="after")
    def _check_names(self) -> ControllerConfig:
        for loop, cfg in self.loops.items():
            states, inputs = SUBSYSTEMS[LOOP_SUBSYSTEM[loop]]
            for key in cfg.bounds:
                if key not in states and key not in inputs:
                    raise ValueError(
                        f"loops.{loop}.bounds: unknown name {key!r}; allowed: "
                        f"{', '.join(states + inputs)}"
                    )
            for key in cfg.rate_bounds:
                if key not in inputs:
                    raise ValueError(
                        f"loops.{loop}.rate_bounds: unknown input {key!r}; allowed: "
                        f"{', '.join(inputs)}"
                    )
            for key in inputs:
                if key in STATE_NAMES and key not in cfg.bounds:
                    raise ValueError(
                        f"loops.{loop}.bounds.{key}: required — {key} is a virtual input "
                        "(a command to an inner loop) and has no physical limit"
                    )
            n_out = len(LOOP_OUTPUTS[loop])
            if isinstance(cfg.Q, list) and len(cfg.Q) != n_out:
                raise ValueError(f"loops.{loop}.Q: expected {n_out} weights, got {len(cfg.Q)}")
            if isinstance(cfg.R, list) and len(cfg.R) != len(inputs):
                raise ValueError(
                    f"loops.{loop}.R: expected {len(inputs)} weights, got {len(cfg.R)}"
                )
        return self


class MotorFault(_Model):
    """A rotor that delivers only a fraction of its commanded thrust and torque."""

    rotor: Annotated[int, Field(ge=1, le=4)]
    """Rotor number (1–4, the layout's numbering)."""
    efficiency: Annotated[float, Field(ge=0, le=1)]
    """Fraction of the commanded ``w`` the rotor delivers (0: the rotor is lost)."""
    t0: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    """When the fault starts (s); it acts from the first controller call at or after t0."""
    t1: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    """When it ends (s); never if omitted."""

    @model_validator(mode="after")
    def _order(self) -> MotorFault:
        if self.t1 is not None and self.t1 <= self.t0:
            raise ValueError(f"t1 = {self.t1} must be after t0 = {self.t0}")
        return self

    def active(self, t: float) -> bool:
        """Whether the fault acts at time ``t``."""
        return t >= self.t0 and (self.t1 is None or t < self.t1)


class InitialConfig(_Model):
    """Initial state: at rest at the reference's start point and heading unless given."""

    position: tuple[float, float, float] | None = None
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
    controller: ControllerConfig = Field(default_factory=lambda: ControllerConfig(loops={}))
    reference: dict[str, Any]
    """``kind`` plus that kind's parameters (see :mod:`quadmpc.references`)."""
    disturbances: list[dict[str, Any]] = Field(default_factory=list)
    """Each ``kind`` plus parameters (see :mod:`quadmpc.simulation.disturbances`)."""
    initial: InitialConfig = Field(default_factory=InitialConfig)
    faults: list[MotorFault] = Field(default_factory=list)
    """Motor faults of the plant (the controllers are not told)."""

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
        self._check_input_bounds()
        return self

    def plant_params(self) -> QuadParams:
        """The simulated vehicle: the nominal one with ``plant.mismatch`` applied."""
        return _with_fields(self.vehicle.params(), self.plant.mismatch)

    def _check_input_bounds(self) -> None:
        """Input bounds must leave room inside the vehicle's physical limits."""
        from quadmpc.control.loops import input_limits
        from quadmpc.model.dynamics import Quadrotor

        limits = input_limits(Quadrotor(self.vehicle.params()))
        for loop, cfg in self.controller.loops.items():
            for key, (lo, hi) in cfg.bounds.items():
                if key in limits and (lo > limits[key][1] or hi < limits[key][0]):
                    raise ValueError(
                        f"controller.loops.{loop}.bounds.{key}: [{lo}, {hi}] lies outside the "
                        f"vehicle's limits [{limits[key][0]:.6g}, {limits[key][1]:.6g}]"
                    )

    def make_reference(self) -> Any:
        """Build the reference object described by ``reference``."""
        from quadmpc.references import make_reference

        params = dict(self.reference)
        kind = params.pop("kind", None)
        if kind is None:
            raise ValueError("reference.kind: missing")
        try:
            return make_reference(kind, **params)
        except ParameterError as exc:
            raise ValueError(f"reference: {exc}") from None

    def make_disturbances(self) -> list:
        """Build the disturbance objects described by ``disturbances``."""
        from quadmpc.simulation.disturbances import make_disturbance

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
    """Keyword arguments of the experiment runner in :mod:`quadmpc.adrc.experiments`."""
    seed: Annotated[int, Field(ge=0)] = 0

    @model_validator(mode="after")
    def _check_params(self) -> LadrcScenario:
        import inspect

        try:
            inspect.signature(self.runner()).bind(**self.params)
        except TypeError as exc:
            raise ValueError(f"params: {exc} for experiment {self.experiment!r}") from None
        return self

    def runner(self) -> Any:
        """The experiment function of :mod:`quadmpc.adrc.experiments` this scenario calls."""
        from quadmpc.adrc import experiments as adrc_examples

        return {
            "continuous": adrc_examples.continuous_example,
            "discrete": adrc_examples.discrete_example,
            "robustness": adrc_examples.robustness_family,
        }[self.experiment]

    def run(self) -> Any:
        """Run the experiment: a ``LoopResult`` (or a list of them for ``robustness``)."""
        return self.runner()(**self.params)

    def to_dict(self) -> dict[str, Any]:
        """The fully resolved scenario as plain data."""
        return self.model_dump(mode="json")


Scenario = QuadrotorScenario | LadrcScenario


# -- loading ---------------------------------------------------------------------------------
def format_validation_error(exc: ValidationError) -> str:
    lines = []
    for err in exc.errors():
        path = ".".join(str(p) for p in err["loc"] if not str(p).startswith("function-"))
        msg = err["msg"].removeprefix("Value error, ")
        got = err.get("input")
        shown = "" if isinstance(got, dict | list) else f" (got {got!r})"
        lines.append(f"{path or '<root>'}: {msg}{shown}")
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
    def natural(entry: Any) -> list[Any]:  # thesis-fig-3.6 before thesis-fig-3.10
        return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", entry.name)]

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
