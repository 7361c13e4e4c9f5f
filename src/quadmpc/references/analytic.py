"""Trajectory references with analytic derivatives and yaw (thesis Section 3.4).

Every reference maps time to a position, its first two derivatives, a yaw angle and its
rate, in the world frame of docs/conventions.md (z up, SI units, radians). The derivatives are exact
(closed form), so an MPC loop can ask for the reference over its whole preview grid
``t + Ts·arange(N)`` in one vectorized call::

    ref = make_reference("circle", radius=1.5, period=20.0)
    r = ref.sample(t + 0.1 * np.arange(10))      # r.pos (10, 3), r.vel, r.acc, r.yaw, ...

Kinds (see each class for its parameters and defaults, sized for the thesis' 8 kg vehicle:
speeds below about 0.7 m/s, accelerations below about 0.5 m/s², i.e. a few degrees of tilt
against the ±10° limits of Table 3.3):

``step``
    Piecewise-constant setpoints (thesis Figs. 3.6, 3.9); derivatives are zero.
``pseudo-sine``
    The thesis' "pseudo sinusoidal reference" (Figs. 3.7, 3.10, 3.11, 3.14, 4.11). The thesis
    does not define it; here it is a sinusoid per channel (x, y, z, yaw) whose amplitude is
    faded in by a C²-smooth envelope, so the reference starts at rest at its start point::

        r_i(t) = c_i(t) + e(t)·a_i·sin(2π·t/T_i + φ_i),    e(t) = s(t / T_ramp)

    where ``s`` is the quintic smoothstep (below), ``c_x, c_y`` are the start point, ``c_z``
    climbs smoothly from the start height to ``altitude`` in ``climb_time`` and ``c_ψ`` is the
    start yaw.
``circle``, ``helix``
    A smooth vertical climb from the start point to the circle's plane, then a horizontal
    circle (thesis Figs. 3.12, 3.16) entered with a smoothly ramped angular rate; the helix
    adds a constant climb rate, ramped in with the angular rate.
``figure-eight``
    Lemniscate of Gerono ``x = A_x·sin θ``, ``y = A_y·sin 2θ`` after the same climb and entry.
``waypoints``
    Minimum-jerk (quintic) segments between waypoints, at rest at each waypoint (C²).
``path``
    Waypoints joined by lines with arc-rounded corners, flown at a commanded speed with
    acceleration-limited start, stop and corners (:mod:`quadmpc.references.path`); C¹ only.

Smoothness: all transitions use the quintic smoothstep ``s(u) = 10u³ − 15u⁴ + 6u⁵``
(``s(0) = 0``, ``s(1) = 1``, ``s'`` and ``s''`` zero at both ends), which is the
minimum-jerk rest-to-rest profile. Position, velocity and acceleration are therefore
continuous everywhere (the jerk is not) except for ``step``, which jumps by design.

Yaw is unwrapped (continuous, not reduced to [−π, π)), so that its numeric derivative is its
rate and a tracking loop never sees a 2π jump.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Sequence
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from quadmpc._validate import as_array, build_kind, positive
from quadmpc.errors import ParameterError, ShapeError
from quadmpc.references.base import Arrays5 as _Arrays5
from quadmpc.references.base import Reference
from quadmpc.references.path import PolylinePath


def _smoothstep(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Quintic smoothstep at ``u`` clipped to [0, 1]: its integral, value, 1st and 2nd derivative.

    The integral ``∫₀ᵘ s = 2.5u⁴ − 3u⁵ + u⁶`` is the phase of a rate ramped by ``s``; beyond
    ``u = 1`` callers extend it linearly (it equals 0.5 there).
    """
    u = np.clip(u, 0.0, 1.0)
    u2 = u * u
    return (
        u2 * u2 * (2.5 - 3.0 * u + u2),
        u2 * u * (10.0 - 15.0 * u + 6.0 * u2),
        30.0 * u2 * (1.0 - u) ** 2,
        60.0 * u * (1.0 - u) * (1.0 - 2.0 * u),
    )


def _timed_smoothstep(t: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``s(t/duration)`` and its first two time derivatives; for ``duration = 0`` a unit step
    at ``t = 0`` (a phase skipped: the motion starts at once)."""
    if duration == 0:
        zero = np.zeros_like(t)
        return (t >= 0).astype(float), zero, zero
    _, s, ds, dds = _smoothstep(t / duration)
    return s, ds / duration, dds / duration**2


def _scalar(value: object, name: str) -> float:
    """A finite float (ShapeError if not a scalar, NonFiniteError if NaN/inf)."""
    return float(as_array(value, name, ()))


def _is_list(value: object) -> bool:
    return isinstance(value, Sequence | np.ndarray) and not isinstance(value, str)


def _angle_deg(rad: float) -> str:
    return f"{math.degrees(rad):.3g}°"


class Step(Reference):
    """Piecewise-constant position and yaw setpoints (derivatives zero).

    Either a single step per channel, or a list of setpoints applied to every channel at
    once. A setpoint takes effect at its time (the reference is right-continuous).

    Parameters
    ----------
    start : array_like, shape (3,), default (0, 0, 0)
        Position held before the first step (m).
    start_yaw : float, default 0
        Yaw held before the first step (rad).
    target : array_like, shape (3,), default (1, 1, 1)
        Position after the step (m).
    target_yaw : float, default ``start_yaw``
        Yaw after the step (rad).
    time : float or array_like, shape (4,), default 1
        Step time (s), one for all channels or per channel ``(x, y, z, yaw)``.
    setpoints : sequence of (time, position, yaw), optional
        Strictly increasing times (s), positions shape (3,) (m) and yaws (rad); replaces
        ``target``, ``target_yaw`` and ``time`` (which must then be left unset).
    """

    kind = "step"

    def __init__(
        self,
        *,
        start: object = (0.0, 0.0, 0.0),
        start_yaw: float = 0.0,
        target: object | None = None,
        target_yaw: float | None = None,
        time: object | None = None,
        setpoints: Sequence[Sequence[object]] | None = None,
    ) -> None:
        first = np.append(as_array(start, "start", (3,)), _scalar(start_yaw, "start_yaw"))
        if setpoints is None:
            last = np.append(
                as_array((1.0, 1.0, 1.0) if target is None else target, "target", (3,)),
                first[3] if target_yaw is None else _scalar(target_yaw, "target_yaw"),
            )
            t_step = as_array(1.0 if time is None else time, "time")
            if t_step.shape not in ((), (4,)):
                raise ShapeError(f"time: expected a scalar or shape (4,), got {t_step.shape}")
            self._times = np.broadcast_to(t_step, (4,)).reshape(4, 1).copy()
            self._values = np.column_stack([first, last])
        else:
            given = [
                n
                for n, v in (("target", target), ("target_yaw", target_yaw), ("time", time))
                if v is not None
            ]
            if given:
                raise ParameterError(f"setpoints: cannot be combined with {', '.join(given)}")
            times, values = self._parse_setpoints(setpoints)
            self._times = np.tile(times, (4, 1))
            self._values = np.column_stack([first, values])

    @staticmethod
    def _parse_setpoints(setpoints: Sequence[Sequence[object]]) -> tuple[np.ndarray, np.ndarray]:
        if not _is_list(setpoints) or len(setpoints) == 0:
            raise ParameterError("setpoints: expected a non-empty list of (time, position, yaw)")
        times, values = [], []
        for i, entry in enumerate(setpoints):
            name = f"setpoints[{i}]"
            if not _is_list(entry) or len(entry) != 3:
                raise ParameterError(f"{name}: expected (time, position, yaw), got {entry!r}")
            times.append(_scalar(entry[0], f"{name}.time"))
            values.append(
                np.append(
                    as_array(entry[1], f"{name}.position", (3,)), _scalar(entry[2], f"{name}.yaw")
                )
            )
        t = np.array(times)
        if np.any(np.diff(t) <= 0):
            raise ParameterError(f"setpoints: times must be strictly increasing, got {times}")
        return t, np.array(values).T

    def evaluate(self, t: np.ndarray) -> _Arrays5:
        out = np.empty((t.size, 4))
        for c in range(4):
            out[:, c] = self._values[c, np.searchsorted(self._times[c], t, side="right")]
        zeros3 = np.zeros((t.size, 3))
        return out[:, :3], zeros3, zeros3.copy(), out[:, 3], np.zeros(t.size)

    @property
    def initial_position(self) -> np.ndarray:
        """The ``start`` position: a step at ``t = 0`` still starts the vehicle there."""
        return self._values[:3, 0].copy()

    @property
    def initial_yaw(self) -> float:
        """The ``start_yaw``."""
        return float(self._values[3, 0])

    def describe(self) -> str:
        first, last = self._values[:, 0], self._values[:, -1]
        times = np.unique(self._times)
        return (
            f"step: {np.round(first[:3], 3).tolist()} → {np.round(last[:3], 3).tolist()} m, "
            f"yaw {_angle_deg(first[3])} → {_angle_deg(last[3])}, "
            f"at t = {np.round(times, 3).tolist()} s"
        )


class PseudoSine(Reference):
    """The thesis' pseudo-sinusoidal reference: sinusoids faded in from rest.

    ``r_i(t) = c_i(t) + e(t)·a_i·sin(2π·t/T_i + φ_i)`` for the channels ``i = x, y, z, yaw``
    with the C² envelope ``e(t) = s(t/ramp_time)`` (module docstring), so that at ``t = 0``
    the reference is at rest at ``(start, start_yaw)``. ``c_z`` climbs from ``start[2]`` to
    ``altitude`` along ``s(t/climb_time)``; the oscillation of z is about that climb.

    Parameters
    ----------
    start : array_like, shape (3,), default (0, 0, 0)
        Start point (m).
    start_yaw : float, default 0
        Yaw about which the yaw channel oscillates (rad).
    altitude : float, default 1
        Height the z channel climbs to and oscillates about (m).
    climb_time : float, default 5
        Duration of the climb (s), > 0.
    amplitude : array_like, shape (4,), default (1, 1, 0.2, 10° = 0.1745)
        Amplitudes ``a_i`` (m, m, m, rad).
    period : array_like, shape (4,), default (20, 30, 15, 20)
        Periods ``T_i`` (s), > 0; the default sinusoids peak at 0.31, 0.21, 0.08 m/s.
    phase : array_like, shape (4,), default (0, 0, 0, 0)
        Phases ``φ_i`` (rad).
    ramp_time : float, default 10
        Duration of the amplitude fade-in (s), > 0.
    """

    kind = "pseudo-sine"

    def __init__(
        self,
        *,
        start: object = (0.0, 0.0, 0.0),
        start_yaw: float = 0.0,
        altitude: float = 1.0,
        climb_time: float = 5.0,
        amplitude: object = (1.0, 1.0, 0.2, math.radians(10.0)),
        period: object = (20.0, 30.0, 15.0, 20.0),
        phase: object = (0.0, 0.0, 0.0, 0.0),
        ramp_time: float = 10.0,
    ) -> None:
        self._start = np.append(as_array(start, "start", (3,)), _scalar(start_yaw, "start_yaw"))
        self._altitude = _scalar(altitude, "altitude")
        self._climb_time = positive(climb_time, "climb_time")
        self._amplitude = as_array(amplitude, "amplitude", (4,))
        self._period = as_array(period, "period", (4,))
        if np.any(self._period <= 0):
            raise ParameterError(f"period: every entry must be positive, got {self._period}")
        self._omega = 2.0 * np.pi / self._period
        self._phase = as_array(phase, "phase", (4,))
        self._ramp_time = positive(ramp_time, "ramp_time")

    def evaluate(self, t: np.ndarray) -> _Arrays5:
        tc = t[:, None]
        _, e, de, dde = (x[:, None] for x in _smoothstep(t / self._ramp_time))
        de = de / self._ramp_time
        dde = dde / self._ramp_time**2
        arg = self._omega * tc + self._phase
        g = self._amplitude * np.sin(arg)
        dg = self._amplitude * self._omega * np.cos(arg)
        ddg = -(self._omega**2) * g
        p = self._start + e * g
        v = de * g + e * dg
        a = dde * g + 2.0 * de * dg + e * ddg
        _, s, ds, dds = _smoothstep(t / self._climb_time)
        rise = self._altitude - self._start[2]
        p[:, 2] += rise * s
        v[:, 2] += rise * ds / self._climb_time
        a[:, 2] += rise * dds / self._climb_time**2
        return p[:, :3], v[:, :3], a[:, :3], p[:, 3], v[:, 3]

    def describe(self) -> str:
        a = self._amplitude
        return (
            f"pseudo-sine: amplitude {np.round(a[:3], 3).tolist()} m / {_angle_deg(a[3])}, "
            f"period {np.round(self._period, 3).tolist()} s, about "
            f"{np.round(self._start[:2], 3).tolist()} m at altitude {self._altitude:g} m, "
            f"fade-in {self._ramp_time:g} s"
        )


class _Loop(Reference):
    """Climb, then a closed planar curve ``center + f(θ)`` traversed with a ramped phase.

    The vehicle starts at rest at ``(center_xy + f_xy(0), start_z)``, climbs vertically to
    ``center + f(0)`` along ``s(t/climb_time)`` and then follows ``center + f(θ(t))`` with
    ``θ(t) = ω·ρ(t − climb_time)``, ``ω = ±2π/period``, where the phase ``ρ`` has the rate
    ``ρ' = s(τ/entry_time)`` — zero at the start of the entry, one after it — so position,
    velocity and acceleration are continuous at both boundaries. Subclasses define ``f`` and
    its first two θ-derivatives (:meth:`_curve`) and, for ``heading="tangent"``, the
    unwrapped direction of travel (:meth:`_tangent_heading`).
    """

    def __init__(
        self,
        *,
        center: object,
        start_z: float,
        climb_time: float,
        entry_time: float,
        period: float,
        clockwise: bool,
        heading: str,
        yaw: float,
    ) -> None:
        self._center = as_array(center, "center", (3,))
        self._start_z = _scalar(start_z, "start_z")
        self._climb_time = positive(climb_time, "climb_time", allow_zero=True)
        self._entry_time = positive(entry_time, "entry_time", allow_zero=True)
        self._period = positive(period, "period")
        if not isinstance(clockwise, bool):
            raise ParameterError(f"clockwise: expected true or false, got {clockwise!r}")
        self._omega = (-1.0 if clockwise else 1.0) * 2.0 * math.pi / self._period
        if heading not in ("constant", "tangent"):
            raise ParameterError(f"heading: must be 'constant' or 'tangent', got {heading!r}")
        self._heading = heading
        self._yaw = _scalar(yaw, "yaw")

    @abstractmethod
    def _curve(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``f(θ)``, ``df/dθ``, ``d²f/dθ²`` relative to the center, each shape (n, 3)."""

    @abstractmethod
    def _tangent_heading(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unwrapped heading of the direction of travel at ``θ`` and its θ-derivative."""

    def evaluate(self, t: np.ndarray) -> _Arrays5:
        tau = t - self._climb_time
        s, ds, _ = _timed_smoothstep(tau, self._entry_time)
        if self._entry_time > 0:
            S = _smoothstep(tau / self._entry_time)[0]
            rho = np.where(
                tau < self._entry_time, self._entry_time * S, tau - 0.5 * self._entry_time
            )
        else:  # no entry phase: the full angular rate from the end of the climb
            rho = np.maximum(tau, 0.0)
        theta = self._omega * rho
        dtheta = (self._omega * s)[:, None]
        ddtheta = (self._omega * ds)[:, None]
        f, df, ddf = self._curve(theta)
        pos = self._center + f
        vel = df * dtheta
        acc = ddf * dtheta**2 + df * ddtheta
        c, dc, ddc = _timed_smoothstep(t, self._climb_time)
        drop = self._start_z - self._center[2]
        pos[:, 2] += drop * (1.0 - c)
        vel[:, 2] -= drop * dc
        acc[:, 2] -= drop * ddc
        if self._heading == "constant":
            return pos, vel, acc, np.full(t.size, self._yaw), np.zeros(t.size)
        h, dh = self._tangent_heading(theta)
        return pos, vel, acc, h, dh * dtheta[:, 0]

    def _describe_motion(self) -> str:
        sense = " clockwise" if self._omega < 0 else ""
        yaw = "tangent" if self._heading == "tangent" else _angle_deg(self._yaw)
        return (
            f"period {self._period:g} s{sense}, center {np.round(self._center, 3).tolist()} m, "
            f"climb from z = {self._start_z:g} m in {self._climb_time:g} s, "
            f"entry {self._entry_time:g} s, yaw {yaw}"
        )


class Circle(_Loop):
    """Horizontal circle after a smooth climb; with a climb rate it is a helix.

    Parameters
    ----------
    center : array_like, shape (3,), default (0, 0, 1)
        Circle center; ``center[2]`` is the altitude of the circle's plane (m).
    radius : float, default 1.5
        Radius (m), > 0.
    period : float, default 20
        Time per revolution once entered (s), > 0: 0.47 m/s and 0.15 m/s² with the defaults.
    phase : float, default 0
        Angle of the entry point on the circle, measured from +x (rad); the start point is
        below it.
    start_z : float, default 0
        Height of the start point (m).
    climb_time : float, default 5
        Duration of the vertical climb from the start point to the entry point (s), ≥ 0;
        0 starts the vehicle on the curve (no climb).
    entry_time : float, default 5
        Duration of the angular-rate ramp from 0 to ``2π/period`` (s), ≥ 0; 0 enters at
        full speed (with ``climb_time = 0``: the vehicle starts on the curve at full speed).
    clockwise : bool, default False
        Sense of rotation seen from above.
    climb_rate : float, default 0 (``helix``: 0.05)
        Vertical speed once entered (m/s), ramped in with the angular rate.
    heading : {"constant", "tangent"}, default "constant"
        Yaw held at ``yaw``, or along the direction of travel (yaw ``phase ± π/2`` at rest,
        then turning at the angular rate).
    yaw : float, default 0
        Constant yaw (rad) for ``heading="constant"``.
    """

    kind = "circle"
    default_climb_rate: ClassVar[float] = 0.0

    def __init__(
        self,
        *,
        center: object = (0.0, 0.0, 1.0),
        radius: float = 1.5,
        period: float = 20.0,
        phase: float = 0.0,
        start_z: float = 0.0,
        climb_time: float = 5.0,
        entry_time: float = 5.0,
        clockwise: bool = False,
        climb_rate: float | None = None,
        heading: str = "constant",
        yaw: float = 0.0,
    ) -> None:
        super().__init__(
            center=center,
            start_z=start_z,
            climb_time=climb_time,
            entry_time=entry_time,
            period=period,
            clockwise=clockwise,
            heading=heading,
            yaw=yaw,
        )
        self._radius = positive(radius, "radius")
        self._phase = _scalar(phase, "phase")
        self._climb_rate = _scalar(
            self.default_climb_rate if climb_rate is None else climb_rate, "climb_rate"
        )

    def _curve(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ang = theta + self._phase
        c, s = self._radius * np.cos(ang), self._radius * np.sin(ang)
        rise = self._climb_rate / self._omega
        zero = np.zeros_like(theta)
        return (
            np.column_stack([c, s, rise * theta]),
            np.column_stack([-s, c, np.full_like(theta, rise)]),
            np.column_stack([-c, -s, zero]),
        )

    def _tangent_heading(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return theta + self._phase + math.copysign(0.5 * math.pi, self._omega), np.ones_like(theta)

    def describe(self) -> str:
        climb = f", climbing {self._climb_rate:g} m/s" if self._climb_rate else ""
        return f"{self.kind}: radius {self._radius:g} m{climb}, {self._describe_motion()}"


class Helix(Circle):
    """A :class:`Circle` whose default ``climb_rate`` is 0.05 m/s (+2 m in 40 s)."""

    kind = "helix"
    default_climb_rate: ClassVar[float] = 0.05


class FigureEight(_Loop):
    """Lemniscate of Gerono ``x = A_x·sin θ``, ``y = A_y·sin 2θ`` after a smooth climb.

    The curve starts (θ = 0) at its crossing point, the center. Parameters as for
    :class:`Circle` (``center``, ``period``, ``start_z``, ``climb_time``, ``entry_time``,
    ``clockwise``, ``heading``, ``yaw``), plus:

    Parameters
    ----------
    amplitude : array_like, shape (2,), default (1.5, 0.75)
        Half-width ``A_x`` and ``A_y`` (m), > 0. With the default period of 20 s the speed
        peaks at 0.67 m/s at the crossing and the acceleration at about 0.32 m/s².

    Notes
    -----
    ``clockwise=True`` reverses the direction of travel (θ decreasing). With
    ``heading="tangent"`` the yaw is the direction of travel; it never points opposite to
    the direction of travel at the rightmost point (θ = π/2), so measuring it from that
    direction gives a continuous, periodic yaw without unwrapping.
    """

    kind = "figure-eight"

    def __init__(
        self,
        *,
        center: object = (0.0, 0.0, 1.0),
        amplitude: object = (1.5, 0.75),
        period: float = 20.0,
        start_z: float = 0.0,
        climb_time: float = 5.0,
        entry_time: float = 5.0,
        clockwise: bool = False,
        heading: str = "constant",
        yaw: float = 0.0,
    ) -> None:
        super().__init__(
            center=center,
            start_z=start_z,
            climb_time=climb_time,
            entry_time=entry_time,
            period=period,
            clockwise=clockwise,
            heading=heading,
            yaw=yaw,
        )
        self._amplitude = as_array(amplitude, "amplitude", (2,))
        if np.any(self._amplitude <= 0):
            raise ParameterError(f"amplitude: both entries must be positive, got {self._amplitude}")

    def _curve(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ax, ay = self._amplitude
        s1, c1, s2, c2 = np.sin(theta), np.cos(theta), np.sin(2 * theta), np.cos(2 * theta)
        zero = np.zeros_like(theta)
        return (
            np.column_stack([ax * s1, ay * s2, zero]),
            np.column_stack([ax * c1, 2 * ay * c2, zero]),
            np.column_stack([-ax * s1, -4 * ay * s2, zero]),
        )

    def _tangent_heading(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        _, df, ddf = self._curve(theta)
        sign = math.copysign(1.0, self._omega)
        ref = -0.5 * math.pi * sign  # direction of travel at the rightmost point (θ = π/2)
        dx, dy = sign * df[:, 0], sign * df[:, 1]
        cr, sr = math.cos(ref), math.sin(ref)
        h = ref + np.arctan2(cr * dy - sr * dx, cr * dx + sr * dy)
        dh = (df[:, 0] * ddf[:, 1] - df[:, 1] * ddf[:, 0]) / (df[:, 0] ** 2 + df[:, 1] ** 2)
        return h, dh

    def describe(self) -> str:
        return (
            f"figure-eight: amplitude {np.round(self._amplitude, 3).tolist()} m, "
            f"{self._describe_motion()}"
        )


class Waypoints(Reference):
    """Minimum-jerk (quintic) segments between waypoints, at rest at every waypoint.

    Segment ``k`` runs ``p_k + (p_{k+1} − p_k)·s(τ/T_k)`` (and the same for yaw) with the
    quintic smoothstep ``s``, the minimum-jerk rest-to-rest motion; the reference is C² and
    holds the first waypoint before ``t = 0`` and the last after the end.

    Parameters
    ----------
    waypoints : array_like, shape (m, 3), m ≥ 2
        Positions (m). Default: climb to 1 m, then a 1 m square back to above the start.
    durations : array_like, shape (m − 1,), optional
        Segment durations (s), > 0. Default: ``max(1.875·distance/max_speed, min_duration)``
        — 1.875 is the peak-to-mean speed ratio of the quintic, so ``max_speed`` is the peak.
    yaw : array_like, shape (m,), optional
        Yaw at each waypoint (rad); default zeros.
    max_speed : float, default 0.5
        Peak speed used to derive the default durations (m/s), > 0.
    min_duration : float, default 1
        Shortest derived duration (s), > 0 (covers yaw-only or zero-length segments).
    """

    kind = "waypoints"

    def __init__(
        self,
        *,
        waypoints: object = (
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 1.0),
            (1.0, 0.0, 1.0),
            (1.0, 1.0, 1.0),
            (0.0, 1.0, 1.0),
            (0.0, 0.0, 1.0),
        ),
        durations: object | None = None,
        yaw: object | None = None,
        max_speed: float = 0.5,
        min_duration: float = 1.0,
    ) -> None:
        points = as_array(waypoints, "waypoints", (None, 3))
        m = points.shape[0]
        if m < 2:
            raise ParameterError(f"waypoints: need at least 2, got {m}")
        yaws = np.zeros(m) if yaw is None else as_array(yaw, "yaw", (m,))
        max_speed = positive(max_speed, "max_speed")
        min_duration = positive(min_duration, "min_duration")
        if durations is None:
            dist = np.linalg.norm(np.diff(points, axis=0), axis=1)
            T = np.maximum(1.875 * dist / max_speed, min_duration)
        else:
            T = as_array(durations, "durations", (m - 1,))
            if np.any(T <= 0):
                raise ParameterError(f"durations: every entry must be positive, got {T}")
        self._values = np.column_stack([points, yaws])  # (m, 4)
        self._delta = np.diff(self._values, axis=0)  # (m - 1, 4)
        self._durations = T
        self._knots = np.concatenate([[0.0], np.cumsum(T)])

    @property
    def duration(self) -> float:
        """Time at which the last waypoint is reached (s)."""
        return float(self._knots[-1])

    def evaluate(self, t: np.ndarray) -> _Arrays5:
        k = np.clip(np.searchsorted(self._knots, t, side="right") - 1, 0, self._durations.size - 1)
        T = self._durations[k][:, None]
        _, s, ds, dds = (x[:, None] for x in _smoothstep((t - self._knots[k]) / self._durations[k]))
        d = self._delta[k]
        p = self._values[k] + d * s
        v = d * ds / T
        a = d * dds / T**2
        return p[:, :3], v[:, :3], a[:, :3], p[:, 3], v[:, 3]

    def describe(self) -> str:
        return (
            f"waypoints: {self._values.shape[0]} points, {self.duration:.3g} s, "
            f"from {np.round(self._values[0, :3], 3).tolist()} "
            f"to {np.round(self._values[-1, :3], 3).tolist()} m"
        )


REFERENCE_KINDS: MappingProxyType[str, type[Reference]] = MappingProxyType(
    {
        cls.kind: cls
        for cls in (Step, PseudoSine, Circle, Helix, FigureEight, Waypoints, PolylinePath)
    }
)
"""Reference kinds by name, as accepted by :func:`make_reference`."""


def make_reference(kind: str, **params: Any) -> Reference:
    """Build a reference of the named kind.

    Parameters
    ----------
    kind : str
        One of :data:`REFERENCE_KINDS`: ``step``, ``pseudo-sine``, ``circle``, ``helix``,
        ``figure-eight``, ``waypoints``, ``path``.
    **params
        Keyword parameters of that kind's class; unset ones take their defaults.

    Raises
    ------
    ParameterError
        Unknown kind or parameter name (the message lists the allowed ones), or an invalid
        value (the message names the parameter). Wrong shapes and NaN raise the
        :class:`~quadmpc.errors.ShapeError` / ``NonFiniteError`` siblings, also ValueErrors.
    """
    return build_kind(REFERENCE_KINDS, kind, "reference", params)
