"""Sensors: what the controllers measure of the plant state, at which rate, how noisily.

A :class:`SensorSuite` has four sensors, one per group of the 12-state: ``position``
(x, y, z), ``velocity`` (vx, vy, vz, world frame), ``attitude`` (φ, θ, ψ) and ``rate``
(p, q, r, body frame). Each :class:`Sensor` samples its states at its own rate from the
true plant state (of ``delay`` seconds ago), adds white Gaussian noise of a given standard
deviation *per sample* and a constant bias, and holds the value until its next sample.
The noise is drawn per sensor sample, so its statistics depend on the sensor, never on how
often a controller reads it. The controllers see only these measurements; metrics use the
true state.

Presets (:data:`SENSOR_PRESETS`): ``ideal`` (every state exact at every plant step),
``motion-capture`` (an optical tracking system and a gyroscope, sub-millimetre),
``noisy`` (the noise levels of issue 10's acceptance: 1 cm, 0.02 m/s, 0.2°, 0.5 °/s) and
``gps`` (GPS-like position and velocity at 10 Hz for outdoor vehicles).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

import numba
import numpy as np

from quadmpc._validate import as_array, integer_multiple
from quadmpc.errors import ParameterError

GROUPS: Mapping[str, slice] = MappingProxyType(
    {
        "position": slice(0, 3),
        "velocity": slice(3, 6),
        "attitude": slice(6, 9),
        "rate": slice(9, 12),
    }
)
"""The state indices each sensor group measures."""

_CHUNK = 4096  # noise samples drawn at a time: memory stays flat on long flights


def _triple(value: object, name: str, *, nonneg: bool) -> np.ndarray:
    arr = as_array(value, name)
    arr = np.full(3, float(arr)) if arr.ndim == 0 else as_array(arr, name, (3,))
    if nonneg and np.any(arr < 0):
        raise ParameterError(f"{name}: must be non-negative, got {arr.tolist()}")
    return arr


@dataclass(frozen=True)
class Sensor:
    """One sensor of three states.

    Attributes
    ----------
    rate : float or None
        Sample rate (Hz); its period must be a multiple of the plant step. ``None``: every
        plant step.
    noise : float or tuple of 3 floats
        Standard deviation of the white noise per sample (SI units: m, m/s, rad, rad/s).
    bias : float or tuple of 3 floats
        Constant offset added to every sample.
    delay : float
        Latency (s): a sample taken at ``t`` shows the state of ``t − delay``; a multiple
        of the plant step.
    """

    rate: float | None = None
    noise: float | tuple[float, float, float] = 0.0
    bias: float | tuple[float, float, float] = 0.0
    delay: float = 0.0

    def __post_init__(self) -> None:
        if self.rate is not None and not (math.isfinite(self.rate) and self.rate > 0):
            raise ParameterError(f"rate: expected a positive rate in Hz or None, got {self.rate!r}")
        _triple(self.noise, "noise", nonneg=True)
        _triple(self.bias, "bias", nonneg=False)
        if not (math.isfinite(self.delay) and self.delay >= 0):
            raise ParameterError(f"delay: expected a time >= 0, got {self.delay!r}")

    @property
    def ideal(self) -> bool:
        """No noise, no bias, no delay, every plant step."""
        return (
            self.rate is None
            and not np.any(_triple(self.noise, "noise", nonneg=True))
            and not np.any(_triple(self.bias, "bias", nonneg=False))
            and self.delay == 0
        )


_DEG = math.pi / 180.0

SENSOR_PRESETS: Mapping[str, Mapping[str, Sensor]] = MappingProxyType(
    {
        "ideal": {g: Sensor() for g in GROUPS},
        # Optical motion capture at 100 Hz (sub-millimetre, a few ms of latency) and a MEMS
        # gyroscope at 500 Hz.
        "motion-capture": {
            "position": Sensor(rate=100.0, noise=0.5e-3, delay=0.005),
            "velocity": Sensor(rate=100.0, noise=0.01, delay=0.005),
            "attitude": Sensor(rate=100.0, noise=0.1 * _DEG, delay=0.005),
            "rate": Sensor(rate=500.0, noise=0.2 * _DEG),
        },
        # The noise levels of issue 10's acceptance, at 100 Hz.
        "noisy": {
            "position": Sensor(rate=100.0, noise=0.01),
            "velocity": Sensor(rate=100.0, noise=0.02),
            "attitude": Sensor(rate=100.0, noise=0.2 * _DEG),
            "rate": Sensor(rate=100.0, noise=0.5 * _DEG),
        },
        # GPS-like position and velocity at 10 Hz with 0.1 s latency; an attitude estimate
        # and a gyroscope from an IMU.
        "gps": {
            "position": Sensor(rate=10.0, noise=0.05, delay=0.1),
            "velocity": Sensor(rate=10.0, noise=0.05, delay=0.1),
            "attitude": Sensor(rate=200.0, noise=0.3 * _DEG),
            "rate": Sensor(rate=500.0, noise=0.5 * _DEG),
        },
    }
)
"""Named sensor suites (see the module docstring)."""


@dataclass(frozen=True)
class SensorSuite:
    """The four sensors of the 12-state (see the module docstring).

    Attributes
    ----------
    position, velocity, attitude, rate : Sensor
    """

    position: Sensor = field(default_factory=Sensor)
    velocity: Sensor = field(default_factory=Sensor)
    attitude: Sensor = field(default_factory=Sensor)
    rate: Sensor = field(default_factory=Sensor)

    @classmethod
    def preset(cls, name: str, **changes: Sensor | Mapping[str, Any]) -> SensorSuite:
        """A named suite (:data:`SENSOR_PRESETS`), optionally with some sensors or some of
        their fields changed (``preset("noisy", position={"noise": 0.005})``)."""
        try:
            sensors = dict(SENSOR_PRESETS[name])
        except KeyError:
            raise ParameterError(
                f"preset: unknown sensor suite {name!r}; known: {', '.join(SENSOR_PRESETS)}"
            ) from None
        for group, change in changes.items():
            if group not in GROUPS:
                raise ParameterError(f"{group}: unknown sensor; known: {', '.join(GROUPS)}")
            sensors[group] = (
                change if isinstance(change, Sensor) else replace(sensors[group], **dict(change))
            )
        return cls(**sensors)

    @property
    def ideal(self) -> bool:
        """Every sensor ideal: the controllers see the true state."""
        return all(getattr(self, g).ideal for g in GROUPS)

    def sampler(self, dt: float, rng: np.random.Generator) -> SensorSampler:
        """A sampler for a run at plant step ``dt`` (one child generator per sensor)."""
        return SensorSampler(self, dt, rng)


class SensorSampler:
    """The measurements of one run: sample grids, lazily drawn noise, held values.

    Sensor ``g`` measures the states ``3g … 3g + 2`` (:data:`GROUPS`); its sample ``j`` is
    taken at step ``j·period`` of the state at ``j·period − delay`` (the first state before
    that), plus noise ``j`` and the bias. The samples' errors are drawn a chunk of
    ``_CHUNK`` samples at a time per sensor (its own generator), as the reads reach them.
    """

    def __init__(self, suite: SensorSuite, dt: float, rng: np.random.Generator) -> None:
        rngs = rng.spawn(len(GROUPS))
        self._parts: list[_SampleErrors] = []
        periods: list[int] = []
        delays: list[int] = []
        for (group, cols), child in zip(GROUPS.items(), rngs, strict=True):
            s: Sensor = getattr(suite, group)
            try:
                periods.append(1 if s.rate is None else integer_multiple(1.0 / s.rate, dt, "rate"))
                delays.append(0 if s.delay == 0 else integer_multiple(s.delay, dt, "delay"))
            except ParameterError as exc:
                raise ParameterError(f"sensors.{group}.{exc} (plant dt = {dt:g} s)") from None
            assert cols == slice(3 * len(self._parts), 3 * len(self._parts) + 3)
            self._parts.append(
                _SampleErrors(
                    _triple(s.noise, "noise", nonneg=True),
                    _triple(s.bias, "bias", nonneg=False),
                    child,
                )
            )
        self._periods = np.array(periods, dtype=np.int64)
        self._delays = np.array(delays, dtype=np.int64)
        # each sensor's current chunk of samples' errors, and the index of its first sample
        self._errors = np.stack([part.draw() for part in self._parts])
        self._starts = np.zeros(len(self._parts), dtype=np.int64)
        # what the compiled measurement reads (the chunks and starts change in place)
        self._state = (self._periods, self._delays, self._errors, self._starts)

    @property
    def history(self) -> int:
        """How many plant steps before ``k`` :meth:`measure` may read (sampling period less
        one, plus the latency, of the slowest sensor)."""
        return int((self._periods - 1 + self._delays).max())

    def measure(self, k: int, x_log: np.ndarray, offset: int = 0) -> np.ndarray:
        """The measured 12-state at plant step ``k``; ``x_log[i - offset]`` is the true
        state at step ``i``, for the :attr:`history` steps before ``k`` and ``k`` itself.
        Read ``k`` in increasing order (the errors of earlier chunks are let go)."""
        out = np.empty(12)
        while (g := _measure_into(k, x_log, offset, *self._state, out)) >= 0:
            self._starts[g] += _CHUNK  # sensor g's sample is past its chunk: the next one
            self._errors[g] = self._parts[g].draw()
        return out


class _SampleErrors:
    """One sensor's errors: noise drawn per sample from its own generator, plus the bias."""

    def __init__(self, std: np.ndarray, bias: np.ndarray, rng: np.random.Generator) -> None:
        self._std, self._bias, self._rng = std, bias, rng
        self._noisy = bool(np.any(std))

    def draw(self) -> np.ndarray:
        """The next chunk of samples' errors: noise plus bias, shape ``(_CHUNK, 3)``."""
        if not self._noisy:
            return np.broadcast_to(self._bias, (_CHUNK, 3))
        return self._rng.standard_normal((_CHUNK, 3)) * self._std + self._bias


@numba.njit(cache=True)
def _measure_into(
    k: int,
    x_log: np.ndarray,
    offset: int,
    periods: np.ndarray,
    delays: np.ndarray,
    errors: np.ndarray,
    starts: np.ndarray,
    out: np.ndarray,
) -> int:  # pragma: no cover - compiled
    """The measured 12-state at plant step ``k`` into ``out`` (:meth:`SensorSampler.measure`)
    and ``-1``; or, writing nothing, the first sensor whose sample ``k // period`` lies
    past its chunk of errors (``errors[g]`` holds samples ``starts[g] …``)."""
    for g in range(periods.shape[0]):
        if k // periods[g] >= starts[g] + errors.shape[1]:
            return g
    for g in range(periods.shape[0]):
        j = k // periods[g]
        source = max(0, j * periods[g] - delays[g]) - offset
        for c in range(3):
            out[3 * g + c] = x_log[source, 3 * g + c] + errors[g, j - starts[g], c]
    return -1
