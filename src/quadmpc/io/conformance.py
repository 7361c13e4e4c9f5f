"""The conformance report: every simulated figure of the thesis against what the thesis says.

:func:`build_report` flies the thesis presets — and the variants and companion presets a
statement needs (the same flight without wind, without the estimator, with all six axes
estimated) — and checks each statement the thesis makes about a figure (Chapters 3 and 4,
quoted with their sections) by a stated rule (:data:`RULES`). :func:`render` writes the
page (``docs/conformance.md``, ``quadmpc conformance``). Every verdict — *matches*,
*differs* or *not stated in the thesis* — is computed from the runs, and each *differs*
carries its measured cause: for a tracking error, the closed-loop response of the loop
that tracks the channel, computed from the controller's own model and weights
(:func:`loop_law`); for the wind, what the flight loses to it with and without the
estimator. The page depends on nothing but the runs (no timings, no dates), so it
regenerates byte for byte for a seed.

The thesis' statements are qualitative; the rules read them as stated in :data:`RULES`
with the tolerances below. The thesis' printed numbers (K_P, K_D, β of 4.39, t = 10 s)
are compared with the values the code computes, to the thesis' printed digits.
"""

from __future__ import annotations

import inspect
import json
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np

from quadmpc.adrc import LadrcResult
from quadmpc.control import (
    CHANNELS,
    LOOP_NAMES,
    LOOP_OUTPUTS,
    THESIS_CHANNELS,
    QuadController,
    settings_to_dict,
    thesis_loops,
)
from quadmpc.control.loops import MPCLoop
from quadmpc.control.settings import is_architecture
from quadmpc.errors import ConfigError, ParameterError
from quadmpc.estimation import thesis_quadrotor_esos
from quadmpc.io.scenario import QuadrotorScenario, Scenario, list_scenarios, load_scenario
from quadmpc.model import DISTURBANCE_NAMES, wrap_angle
from quadmpc.mpc import SolveStatus
from quadmpc.references import REFERENCE_KINDS
from quadmpc.simulation import SimResult

# -- rules -----------------------------------------------------------------------------------
BAND = 0.02
"""The 2 % band of "reaches" (the settling band of the step metrics) and of the LADRC checks."""
TRACKING_TOL = 0.10
"""Rules T and W: an RMS deviation up to 10 % of the reference's RMS excursion is small."""
CONSTRAINT_TOL = 0.01
"""Rule C: an excursion beyond a bound up to 1 % of the bound's width respects it."""

RULES: Mapping[str, str] = {
    "R": "*reaches the reference*: every stepped axis settles into the 2 % band of its step "
    "before the end of the flight.",
    "O": "*noticeable* (scheme 1, Fig. 3.6) and *small* (scheme 2, Fig. 3.9) overshoot are "
    "read against each other, the thesis giving no numbers: both schemes overshoot and the "
    "largest overshoot of scheme 1 (x, y, z) exceeds that of scheme 2.",
    "T": "*follows / tracks the reference*: the RMS position error is at most 10 % of the "
    "reference's RMS excursion about its mean position, and so is the RMS yaw error of the "
    "yaw reference's (when the yaw reference moves).",
    "W": "*the wind's effect*: the RMS distance between the flight and the same flight "
    "without wind, against 10 % of the reference's RMS excursion — above it the controller "
    "*does not perform well under disturbances*; at most that, it *follows the path despite "
    "the disturbances*.",
    "C": "*constraints respected*: no state or input of any MPC loop goes beyond its bound "
    "by more than 1 % of the bound's width, and no rotor command beyond its range.",
    "V": "*a number the thesis prints*: the value the code computes, rounded to the "
    "thesis' printed digits, equals it.",
    "S": "*a desired 2 % settling time T_r* (4.22): the step settles into its 2 % band within T_r.",
    "E": "*the estimate becomes closer and closer to reality*: at the end of the run the "
    "total-disturbance estimate is within 2 % of the largest |f| of the run.",
    "D": "*rejects the disturbance*: after the input-disturbance step the output returns "
    "into the 2 % band of the reference step and stays there.",
}
"""The rules by which a statement's verdict is computed (the page lists them)."""


class Verdict(StrEnum):
    """A statement's or a figure's verdict."""

    MATCHES = "matches"
    DIFFERS = "differs"
    NOT_STATED = "not stated in the thesis"


# -- the thesis' statements ------------------------------------------------------------------
@dataclass(frozen=True)
class Quote:
    """A sentence of the thesis about its figures, verbatim, and where it stands."""

    section: str
    text: str


Q_341 = Quote(
    "§3.4.1",
    "The outputs of positions and angles are shown in Figures Fig.3.6,3.7. It is clear that "
    "it reaches the reference point, but with a noticeable overshoot.",
)
Q_342 = Quote(
    "§3.4.2",
    "The positions and angles are represented in the figures above 3.10,3.9. Follows the "
    "target reference with good tracking, although with a small overshoot.",
)
Q_343 = Quote(
    "§3.4.3",
    "Although the control technique yields a good path following the performance, it does "
    "not perform well under disturbances as shown in Fig.3.12, To increase the predictive "
    "controller’s ability to resist disturbances by adding a disturbance estimator.",
)
Q_352 = Quote(
    "§3.5.2",
    "As seen in Fig.3.14, both positions and angles follow the desired path with a little "
    "deviation, proving that the quadrotor follows the desired path despite the presence "
    "of disturbances.",
)
Q_436 = Quote(
    "§4.3.6",
    "ADRC parameters, b0 = K/T² = 1, T_r = 1, s_ESO = 10 s_CL. The parameters of the PD "
    "controller are, following equation.4.22, set to K_P = 36 and K_D = 12.",
)
Q_434 = Quote(
    "§4.3.4",
    "one practical approach is to tune the closed loop to a critically damped behavior and "
    "a desired 2% settling time T_r",
)
Q_436_ESTIMATE = Quote(
    "§4.3.6", "The estimate of the disturbance becomes closer and closer to reality."
)
Q_454 = Quote(
    "§4.5.4",
    "The parameters of the PD controller are, set to K_P = 36 and K_D = 12. […] Input "
    "disturbance was effective from t = 10. […] The simulation results in Fig.4.6 clearly "
    "demonstrate the ADRC's ability to reject disturbances.",
)
Q_47 = Quote(
    "§4.7",
    "The observers gain parameters values: β_θ,φ,ψ,z = [0.3624, 5.4153, 27.0258]ᵀ (4.39)",
)
Q_5 = Quote(
    "Chapter 5",
    "the trajectory objective was successful even under unknown external disturbances "
    "applied to the quadrotor and the constraints was always respected.",
)
THESIS_GAINS = ("0.3624", "5.4153", "27.0258")
"""The ESO gains β₁, β₂, β₃ the thesis prints in (4.39), as printed."""

COMPANIONS: Mapping[str, Mapping[str, Any]] = {
    "preview": {"controller.preview": True},
    "all-axes": {"controller.estimator.channels": list(CHANNELS)},
}
"""A companion preset ``<thesis preset>-<suffix>`` is the thesis preset with these
overrides: one of this project's options switched on (docs/conventions.md)."""

_VARIANTS: Mapping[str, Mapping[str, Any]] = {
    "calm": {"disturbances": []},
    "none": {"controller.estimator.kind": "none", "controller.estimator.channels": THESIS_CHANNELS},
    "six": {"controller.estimator.channels": list(CHANNELS)},
}
"""The variants of a preset the checks fly (combinable): without wind, without the
estimator, with all six axes estimated."""
_ESTIMATORS = {"eso": "ESOs", "luenberger": "Luenberger observers"}
STEP_PAIR = ("thesis-fig-3.6", "thesis-fig-3.9")
"""The step presets of scheme 1 and scheme 2, whose overshoots rule O compares."""


# -- runs ------------------------------------------------------------------------------------
class Runs:
    """Every run of the report, flown once: presets and variants, cached by content.

    Two scenarios that differ only in name, description and figure (a preset and another
    preset's variant, e.g. Fig. 3.16 without its estimator and Fig. 3.12) are flown once.

    Parameters
    ----------
    seed
        Seed of every run; ``None`` keeps each preset's own.
    duration_scale
        Factor on every flight's duration, rounded to whole plant steps (the LADRC
        experiments keep theirs: their step times are part of the statements).
    progress
        Called with the run's label before each new run.
    """

    def __init__(
        self,
        *,
        seed: int | None = None,
        duration_scale: float = 1.0,
        progress: Callable[[str], None] | None = None,
    ) -> None:
        if not (math.isfinite(duration_scale) and duration_scale > 0):
            raise ConfigError(f"duration scale: expected a positive number, got {duration_scale}")
        self.seed = seed
        self.duration_scale = duration_scale
        self.progress = progress
        self.seeds: set[int] = set()
        self._cache: dict[str, Any] = {}

    def scenario(self, preset: str, *variants: str) -> Scenario:
        """A preset, or a variant of it (:data:`_VARIANTS`), as the report flies it."""
        scenario = load_scenario(preset)
        overrides: dict[str, Any] = {}
        for variant in variants:
            overrides.update(_VARIANTS[variant])
        if self.seed is not None:
            overrides["seed"] = self.seed
        if isinstance(scenario, QuadrotorScenario):  # whole plant steps, at least one
            steps = max(1, round(scenario.duration * self.duration_scale / scenario.plant.dt))
            overrides["duration"] = steps * scenario.plant.dt
        return load_scenario(preset, overrides) if overrides else scenario

    def get(self, preset: str, *variants: str) -> Any:
        """The result of a preset or variant (:class:`SimResult` or :class:`LadrcResult`)."""
        scenario = self.scenario(preset, *variants)
        content = {
            k: v
            for k, v in scenario.to_dict().items()
            if k not in ("name", "description", "figure")
        }
        key = json.dumps(content, sort_keys=True, default=str)
        if key not in self._cache:
            if self.progress is not None:
                self.progress(" + ".join((preset, *variants)))
            self._cache[key] = scenario.run()
            if isinstance(scenario, QuadrotorScenario):  # an LADRC experiment draws nothing
                self.seeds.add(scenario.seed)
        return self._cache[key]


# -- loop analysis ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Mode:
    """A closed-loop pole (pair) of a loop: discrete pole, natural frequency, damping ratio."""

    z: complex
    omega_n: float
    zeta: float

    @property
    def envelope(self) -> float:
        """Time constant ``1/(ζ·ω_n)`` of the mode's envelope (s)."""
        return 1.0 / (self.zeta * self.omega_n)


@dataclass(frozen=True)
class LoopLaw:
    """One MPC loop closed on its own model by its unconstrained, preview-free law.

    Without preview and with no bound active, the loop's first input is linear in the
    state and the (held) reference, ``u = u_s + K_x (x − x_s) + K_r (r − r_s)``, so on the
    loop's discrete model the loop is ``x⁺ = A x + B r`` with ``A = A_d + B_d K_x``,
    ``B = B_d K_r``, ``y = C x`` (thesis 3.1, 3.11 with r held over the horizon).

    Attributes
    ----------
    name : str
    Ts : float
        The loop's sample time (s).
    states, outputs : tuple of str
    A, B, C : numpy.ndarray
    """

    name: str
    Ts: float
    states: tuple[str, ...]
    outputs: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray

    def response(self, omega: float, output: str) -> complex:
        """Gain from the reference of ``output`` to ``output`` at ``omega`` (rad/s)."""
        i = self.outputs.index(output)
        z = np.exp(1j * omega * self.Ts)
        T = self.C @ np.linalg.solve(z * np.eye(self.A.shape[0]) - self.A, self.B)
        return complex(T[i, i])

    def mode(self, states: Sequence[str]) -> Mode:
        """The slowest closed-loop pole (pair) whose eigenvector lies mostly on ``states``."""
        evals, evecs = np.linalg.eig(self.A)
        rows = [self.states.index(s) for s in states]
        share = np.sum(np.abs(evecs[rows]) ** 2, axis=0) / np.sum(np.abs(evecs) ** 2, axis=0)
        own = np.flatnonzero(share > 0.5)
        candidates = own if own.size else np.array([int(np.argmax(share))])
        k = candidates[np.argmax(np.abs(evals[candidates]))]
        z = complex(evals[k])
        s = np.log(z) / self.Ts
        return Mode(z, float(abs(s)), float(-s.real / abs(s)))


def loop_law(loop: MPCLoop, *, step: float = 1e-4) -> LoopLaw:
    """The preview-free law of a loop (:class:`LoopLaw`), read from the loop's own MPC.

    The gains are the MPC's answers to unit changes of each state and reference about
    the trim point (where the unconstrained optimum holds: each probe is checked to have
    needed no active bound), scaled by ``step``; the law being linear there, they are exact.

    Raises
    ------
    ParameterError
        If the loop's model carries states beyond its subsystem's (rotor lag), or a probe
        met an active bound.
    """
    model, mpc = loop.model, loop.mpc
    n, p = len(model.states), len(loop.outputs)
    if mpc.n != n:
        raise ParameterError(
            f"loop {loop.name}: the analysis needs a model without rotor-lag states"
        )
    x0, d = model.x_trim, model.cd
    r0 = mpc.C @ x0

    def first_input(x: np.ndarray, r: np.ndarray) -> np.ndarray:
        mpc.reset()
        sol = mpc.solve(x, r, d)
        if sol.status is not SolveStatus.OPTIMAL or sol.iterations or sol.fallback:
            raise ParameterError(f"loop {loop.name}: a bound is active about the trim point")
        return sol.u0

    u0 = first_input(x0, r0)
    Kx = np.column_stack([(first_input(x0 + step * e, r0) - u0) / step for e in np.eye(n)])
    Kr = np.column_stack([(first_input(x0, r0 + step * e) - u0) / step for e in np.eye(p)])
    mpc.reset()
    return LoopLaw(
        loop.name,
        loop.settings.Ts,
        model.states,
        loop.outputs,
        mpc.A + mpc.B @ Kx,
        mpc.B @ Kr,
        mpc.C,
    )


_CHANNEL_STATES = {"x": ("x", "vx"), "y": ("y", "vy"), "z": ("z", "vz"), "psi": ("psi", "r")}
_CHANNEL_INDEX = {"x": 0, "y": 1, "z": 2, "psi": 8}


def tracking_loop(architecture: str, channel: str) -> str:
    """The loop that tracks a trajectory channel (x, y, z, psi): the outermost with it."""
    return next(name for name in LOOP_NAMES[architecture] if channel in LOOP_OUTPUTS[name])


def reference_sinusoids(reference: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
    """``channel → (amplitude, ω)`` of a pseudo-sine's or circle's sinusoids (rad, rad/s).

    The scenario's parameters over the reference class' defaults; other kinds have none.
    """
    kind = reference["kind"]
    params = {
        name: p.default for name, p in inspect.signature(REFERENCE_KINDS[kind]).parameters.items()
    }
    params.update({k: v for k, v in reference.items() if k != "kind"})
    if kind == "pseudo-sine":
        amp = np.broadcast_to(np.asarray(params["amplitude"], dtype=float), (4,))
        period = np.broadcast_to(np.asarray(params["period"], dtype=float), (4,))
        return {
            ch: (float(a), 2.0 * math.pi / float(T))
            for ch, a, T in zip(("x", "y", "z", "psi"), amp, period, strict=True)
            if a != 0.0
        }
    if kind == "circle":
        omega = 2.0 * math.pi / float(params["period"])
        return {"x": (float(params["radius"]), omega), "y": (float(params["radius"]), omega)}
    return {}


# -- measurements ----------------------------------------------------------------------------
def _g(value: float, digits: int = 3) -> str:
    """A number to ``digits`` significant digits (whole from 1000 on); ∞ for infinity."""
    if math.isinf(value):
        return "∞" if value > 0 else "-∞"
    return f"{value:.0f}" if abs(value) >= 10**digits else f"{value:.{digits}g}"


def _excursion(signal: np.ndarray) -> float:
    """RMS distance of a (n,) or (n, k) signal from its mean."""
    dev = signal - np.mean(signal, axis=0)
    return float(np.sqrt(np.mean(np.sum(np.reshape(dev, (len(signal), -1)) ** 2, axis=1))))


def _ratio(part: float, whole: float) -> float:
    """``part / whole``; against a reference that does not move, 0 or ∞."""
    if whole > 0.0:
        return part / whole
    return math.inf if part > 0.0 else 0.0


def _channel(result: SimResult, channel: str) -> tuple[np.ndarray, np.ndarray]:
    """A channel's output and its reference."""
    y = result.x[:, _CHANNEL_INDEX[channel]]
    r = result.ref_yaw if channel == "psi" else result.ref_pos[:, _CHANNEL_INDEX[channel]]
    return y, r


def _error(result: SimResult, channel: str) -> np.ndarray:
    """A channel's tracking error (the yaw error wrapped to [−π, π))."""
    y, r = _channel(result, channel)
    return wrap_angle(y - r) if channel == "psi" else y - r


def wind_deviation(windy: SimResult, calm: SimResult) -> tuple[float, float]:
    """RMS distance between a flight and the same flight without wind (m), and the share
    of its mean square that is horizontal (x, y)."""
    dev = windy.x[:, 0:3] - calm.x[:, 0:3]
    total = float(np.mean(np.sum(dev**2, axis=1)))
    horizontal = float(np.mean(np.sum(dev[:, 0:2] ** 2, axis=1)))
    return math.sqrt(total), horizontal / total if total > 0 else 0.0


# -- statements checked ----------------------------------------------------------------------
@dataclass(frozen=True)
class Claim:
    """One statement checked: what it says, by which rule, what was measured, the verdict.

    Attributes
    ----------
    statement : str
        The part of the quote this claim checks.
    rule : str
        The key of :data:`RULES`.
    measured : str
        What the runs show (one sentence).
    verdict : Verdict
    cause : str
        For *differs*, its measured cause (empty otherwise, or when not analysed).
    details : tuple of str
        The cause's parts, one per channel or variant, when it has several.
    """

    statement: str
    rule: str
    measured: str
    verdict: Verdict
    cause: str = ""
    details: tuple[str, ...] = ()


Check = Callable[["Context", str], Claim]


@dataclass
class Context:
    """What the checks share: the runs, and whether to analyse the causes of differences."""

    runs: Runs
    explain: bool = True

    def flight(self, preset: str, *variants: str) -> SimResult:
        """A flight of the report."""
        result = self.runs.get(preset, *variants)
        if not isinstance(result, SimResult):
            raise ConfigError(f"{preset}: expected a quadrotor flight")
        return result

    def wind_effect(self, preset: str, *variants: str) -> tuple[float, float]:
        """:func:`wind_deviation` of a flight from the same flight without wind."""
        return wind_deviation(
            self.flight(preset, *variants), self.flight(preset, *variants, "calm")
        )

    def experiment(self, preset: str) -> LadrcResult:
        """An LADRC experiment of the report."""
        result = self.runs.get(preset)
        if not isinstance(result, LadrcResult):
            raise ConfigError(f"{preset}: expected an LADRC experiment")
        return result


def _verdict(ok: bool) -> Verdict:
    return Verdict.MATCHES if ok else Verdict.DIFFERS


def _stepped(metrics: Mapping[str, Any]) -> list[str]:
    return [ax for ax in "xyz" if f"settling_time_{ax}" in metrics]


def reaches(statement: str) -> Check:
    """Rule R on the preset's step."""

    def check(ctx: Context, preset: str) -> Claim:
        m = ctx.flight(preset).metrics
        axes = _stepped(m)
        measured = "; ".join(
            f"{ax}: overshoot {_g(m[f'overshoot_pct_{ax}'])} %, "
            + _settled(m[f"settling_time_{ax}"])
            for ax in axes
        )
        measured = measured or "no step within the flight"
        never = [ax for ax in axes if not math.isfinite(m[f"settling_time_{ax}"])]
        cause = (
            f"{', '.join(never)} still outside the 2 % band at the end of the "
            f"{_g(m['duration'])} s flight"
            if never
            else ""
        )
        return Claim(statement, "R", measured, _verdict(bool(axes) and not never), cause)

    return check


def _settled(settling: float) -> str:
    return (
        f"settled {_g(settling)} s after the step"
        if math.isfinite(settling)
        else "not settled within the flight"
    )


def _largest_overshoot(metrics: Mapping[str, Any]) -> tuple[float, str]:
    """The largest overshoot of the stepped axes (%), and its axis (0 and "-" for none)."""
    axes = _stepped(metrics)
    if not axes:
        return 0.0, "-"
    ax = max(axes, key=lambda a: metrics[f"overshoot_pct_{a}"])
    return float(metrics[f"overshoot_pct_{ax}"]), ax


@dataclass(frozen=True)
class StepOrder:
    """Rule O's numbers for one pair of step presets: (overshoot %, axis, settling s) each."""

    presets: tuple[str, str]
    scheme1: tuple[float, str, float]
    scheme2: tuple[float, str, float]

    @property
    def holds(self) -> bool:
        """The thesis' ordering: scheme 1 overshoots more than scheme 2, which overshoots."""
        return self.scheme1[0] > self.scheme2[0] > 0.0


def _step(ctx: Context, preset: str) -> tuple[float, str, float]:
    m = ctx.flight(preset).metrics
    overshoot, axis = _largest_overshoot(m)
    return overshoot, axis, float(m.get(f"settling_time_{axis}", math.inf))


def step_order(ctx: Context, suffix: str = "") -> StepOrder:
    """Rule O's numbers for the step presets (with a companion suffix, its companions)."""
    one, two = (b + suffix for b in STEP_PAIR)
    return StepOrder((one, two), _step(ctx, one), _step(ctx, two))


def overshoot_order(statement: str) -> Check:
    """Rule O: scheme 1's largest overshoot above scheme 2's, both above zero."""

    def check(ctx: Context, preset: str) -> Claim:
        suffix = next((preset[len(b) :] for b in STEP_PAIR if preset.startswith(b)), "")
        order = step_order(ctx, suffix)
        (o1, a1, _), (o2, a2, _) = order.scheme1, order.scheme2
        measured = (
            f"largest overshoot: scheme 1 (`{order.presets[0]}`) {_g(o1)} % ({a1}), "
            f"scheme 2 (`{order.presets[1]}`) {_g(o2)} % ({a2})"
        )
        cause = ""
        if not order.holds:
            cause = (
                "scheme 2 does not overshoot"
                if o2 <= 0.0
                else f"scheme 1 overshoots {_g(o2 - o1)} points less than scheme 2"
            )
        return Claim(statement, "O", measured, _verdict(order.holds), cause)

    return check


def _weights(value: float | tuple[float, ...]) -> str:
    """A loop weight as the thesis writes it: a number, or diag(…) for one per output."""
    if isinstance(value, tuple):
        return "diag(" + ", ".join(_g(v) for v in value) + ")"
    return _g(value)


def _channel_causes(ctx: Context, preset: str, result: SimResult) -> tuple[str, ...]:
    """Per sinusoidal channel: its tracking loop's mode and response at the reference's
    frequency (:func:`loop_law`), the steady-state error they predict, the error measured
    over the second half of the flight. Empty with preview (the analysis is preview-free)."""
    scenario = ctx.runs.scenario(preset)
    if not isinstance(scenario, QuadrotorScenario) or scenario.controller.preview:
        return ()
    controller = scenario.make_controller()
    if not isinstance(controller, QuadController):  # a baseline has no MPC loops
        return ()
    half = result.t >= 0.5 * result.t[-1]
    out = []
    for ch, (amp, omega) in reference_sinusoids(scenario.reference).items():
        loop = controller.loops[tracking_loop(scenario.controller.architecture, ch)]
        law = loop_law(loop)
        T = law.response(omega, ch)
        mode = law.mode([s for s in _CHANNEL_STATES[ch] if s in law.states])
        predicted = abs(1.0 - T) * amp / math.sqrt(2.0)
        measured = float(np.sqrt(np.mean(_error(result, ch)[half] ** 2)))
        y, r = _channel(result, ch)
        reach = float(np.max(np.abs(r - r[0])))
        peak = (
            f"; its peak {_g(float(np.max(np.abs(y - y[0]))) / reach)}× the reference's"
            if reach
            else ""
        )
        unit, scale = ("°", 180.0 / math.pi) if ch == "psi" else (" m", 1.0)
        out.append(
            f"{ch}, tracked by the {loop.name} loop (Q = {_weights(loop.settings.Q)} on "
            f"{', '.join(loop.outputs)}, R = {_weights(loop.settings.R)}): closed-loop mode "
            f"ζ = {_g(mode.zeta)} at "
            f"ω_n = {_g(mode.omega_n)} rad/s (envelope time constant {_g(mode.envelope)} s); "
            f"at the reference's {_g(omega)} rad/s its gain is {_g(abs(T))} and its phase "
            f"{_g(math.degrees(np.angle(T)))}° (a lag of {_g(-np.angle(T) / omega)} s): a "
            f"steady-state error of {_g(predicted * scale)}{unit} RMS predicted, "
            f"{_g(measured * scale)}{unit} measured over the second half{peak}"
        )
    return tuple(out)


def tracking(statement: str, *, calm: bool = False) -> Check:
    """Rule T on the flight (``calm``: on the same flight without wind)."""

    def check(ctx: Context, preset: str) -> Claim:
        result = ctx.flight(preset, "calm") if calm else ctx.flight(preset)
        m = result.metrics
        ratios = {"position": _ratio(m["rmse_position"], _excursion(result.ref_pos))}
        texts = [
            f"position error {_g(m['rmse_position'])} m RMS, {_g(100 * ratios['position'])} % "
            f"of the reference's {_g(_excursion(result.ref_pos))} m RMS excursion"
        ]
        yaw_excursion = _excursion(result.ref_yaw)
        if yaw_excursion > 0.0:
            ratios["yaw"] = m["rmse_psi"] / yaw_excursion
            texts.append(
                f"yaw error {_g(math.degrees(m['rmse_psi']))}° RMS, {_g(100 * ratios['yaw'])} % "
                f"of the yaw reference's {_g(math.degrees(yaw_excursion))}°"
            )
        if calm:
            texts[0] = "without wind: " + texts[0]
        ok = all(v <= TRACKING_TOL for v in ratios.values())
        details = _channel_causes(ctx, preset, result) if not ok and ctx.explain else ()
        cause = (
            "each channel's loop without preview, closed on its model by its unconstrained "
            "law (loop analysis), on the reference's sinusoid"
            if details
            else ""
        )
        return Claim(statement, "T", "; ".join(texts), _verdict(ok), cause, details)

    return check


def _change(before: float, after: float) -> str:
    """``removes N % of it`` (or ``adds N % to it``): from ``before`` to ``after``."""
    if before == 0.0:
        return "leaves it at 0" if after == 0.0 else f"adds {_g(after)} m to none"
    share = 100 * (1 - after / before)
    return f"removes {_g(share)} % of it" if share >= 0 else f"adds {_g(-share)} % to it"


def wind(statement: str, *, harmful: bool) -> Check:
    """Rule W: the wind's effect above (``harmful``) or within the tolerance."""

    def check(ctx: Context, preset: str) -> Claim:
        result = ctx.flight(preset)
        dev, horizontal = ctx.wind_effect(preset)
        excursion = _excursion(result.ref_pos)
        ratio = _ratio(dev, excursion)
        texts = [
            f"the wind moves the flight {_g(dev)} m RMS from the same flight without wind, "
            f"{_g(100 * ratio)} % of the reference's {_g(excursion)} m RMS excursion"
        ]
        estimator = _flight_scenario(ctx, preset).controller.estimator
        six = None
        if estimator.kind != "none":
            none, _ = ctx.wind_effect(preset, "none")
            texts.append(
                f"without the estimator {_g(none)} m: estimating {', '.join(estimator.channels)} "
                f"with {_ESTIMATORS[estimator.kind]} {_change(none, dev)}"
            )
            if set(estimator.channels) != set(CHANNELS):
                six, _ = ctx.wind_effect(preset, "six")
                clipped = ctx.flight(preset, "six").metrics["saturation_fraction"]
                texts.append(
                    f"estimating all six axes {_g(six)} m ({_change(none, six)}"
                    + (f"; its rotors clip {_g(100 * clipped)} % of the time" if clipped else "")
                    + ")"
                )
        ok = ratio > TRACKING_TOL if harmful else ratio <= TRACKING_TOL
        cause = ""
        if not ok and harmful:
            cause = "the controller holds the path within the tolerance under this wind"
        elif not ok:
            unestimated = [ax for ax in ("x", "y") if ax not in estimator.channels]
            cause = f"{_g(100 * horizontal)} % of the wind's effect is horizontal (x, y)"
            if unestimated and estimator.kind != "none":
                cause += f", which the estimator's channels leave out ({', '.join(unestimated)})"
            if six is not None:
                cause += (
                    f"; estimating them too leaves {_g(six)} m"
                    if six < dev
                    else f"; estimating them too does not help this estimator ({_g(six)} m)"
                )
        return Claim(statement, "W", "; ".join(texts), _verdict(ok), cause)

    return check


def constraints(statement: str) -> Check:
    """Rule C over every bound of every loop and the rotor range."""

    def check(ctx: Context, preset: str) -> Claim:
        result = ctx.flight(preset)
        m = result.metrics
        excess: list[tuple[float, str]] = []
        for loop, info in result.loop_info.items():
            for name, (lo, hi) in info.bounds.items():
                value = m.get(f"violation_{loop}_{name}", 0.0)
                width = hi - lo
                limit = CONSTRAINT_TOL * width if math.isfinite(width) else 0.0
                if value > limit:
                    excess.append((value, f"{loop}.{name} by {_g(value)}"))
        if m["violation_rotor"] > 0.0:
            excess.append((m["violation_rotor"], f"rotor commands by {_g(m['violation_rotor'])}"))
        count = sum(len(info.bounds) for info in result.loop_info.values()) + 1
        measured = (
            f"largest excursion beyond a bound {_g(max((v for v, _ in excess), default=0.0))} "
            f"({count} bounds checked)"
        )
        cause = "beyond: " + ", ".join(text for _, text in excess) if excess else ""
        return Claim(statement, "C", measured, _verdict(not excess), cause)

    return check


def _printed(value: float, printed: str) -> bool:
    """Whether ``value`` rounds to the number the thesis prints, at its printed digits."""
    decimals = len(printed.partition(".")[2])
    return abs(value - float(printed)) <= 0.5 * 10.0**-decimals * (1 + 1e-9)


def _values(
    statement: str, values: Callable[[Context, str], list[tuple[str, float, str]]]
) -> Check:
    """Rule V on ``(name, computed, printed)`` triples."""

    def check(ctx: Context, preset: str) -> Claim:
        triples = values(ctx, preset)
        measured = "computed " + ", ".join(
            f"{name} = {value:.{len(printed.partition('.')[2])}f}"
            for name, value, printed in triples
        )
        wrong = [
            f"{name} = {value:.6g} where the thesis prints {printed}"
            for name, value, printed in triples
            if not _printed(value, printed)
        ]
        return Claim(statement, "V", measured, _verdict(not wrong), "; ".join(wrong))

    return check


def _ladrc_settings(ctx: Context, preset: str) -> Mapping[str, float]:
    (run,) = ctx.experiment(preset).runs
    return run.settings


def pd_gains(statement: str, *, disturbance_time: bool = False) -> Check:
    """Rule V on K_P = 36, K_D = 12 (4.22, T_r = 1) and, optionally, the disturbance at t = 10."""

    def values(ctx: Context, preset: str) -> list[tuple[str, float, str]]:
        s = _ladrc_settings(ctx, preset)
        out = [("K_P", s["K_P"], "36"), ("K_D", s["K_D"], "12")]
        return out + (
            [("the disturbance step time", s["d_time"], "10")] if disturbance_time else []
        )

    return _values(statement, values)


def _flight_scenario(ctx: Context, preset: str) -> QuadrotorScenario:
    """The quadrotor scenario of a flight preset (a check on flights asks only those)."""
    scenario = ctx.runs.scenario(preset)
    if not isinstance(scenario, QuadrotorScenario):
        raise ConfigError(f"{preset}: a flight check asked of an LADRC experiment")
    return scenario


def eso_gains(statement: str) -> Check:
    """Rule V on the ESO gains (4.39), computed from the preset's ESO settings."""

    def values(ctx: Context, preset: str) -> list[tuple[str, float, str]]:
        scenario = _flight_scenario(ctx, preset)
        eso = scenario.controller.estimator.eso
        banks = thesis_quadrotor_esos(
            scenario.vehicle.params(), Ts=eso.Ts, T_r=eso.T_r, k_eso=eso.k_eso, form=eso.form
        )
        groups: dict[tuple[float, ...], list[str]] = {}  # channels sharing their gains
        for channel, observer in banks.items():
            groups.setdefault(tuple(float(g) for g in observer.gains), []).append(channel)
        return [
            (f"β{i + 1} ({', '.join(channels)})", gain, printed)
            for gains, channels in groups.items()
            for i, (gain, printed) in enumerate(zip(gains, THESIS_GAINS, strict=True))
        ]

    return _values(statement, values)


def design_settling(statement: str) -> Check:
    """Rule S: the step settles into its 2 % band within T_r."""

    def check(ctx: Context, preset: str) -> Claim:
        (run,) = ctx.experiment(preset).runs
        T_r, ts = run.settings["T_r"], run.metrics["settling_time"]
        measured = (
            f"2 % settling time {_g(ts)} s for T_r = {_g(T_r)} s "
            f"(overshoot {_g(run.metrics['overshoot_pct'])} %)"
        )
        ok = ts <= T_r
        cause = "" if ok else f"{_g(ts - T_r)} s later than T_r"
        return Claim(statement, "S", measured, _verdict(ok), cause)

    return check


def converges(statement: str) -> Check:
    """Rule E: the final total-disturbance estimate within 2 % of the largest |f|."""

    def check(ctx: Context, preset: str) -> Claim:
        (run,) = ctx.experiment(preset).runs
        final, peak = run.metrics["estimate_error_final"], float(np.max(np.abs(run.f)))
        measured = (
            f"|f − f̂| at the end {_g(final)}, {_g(100 * final / peak)} % of the largest "
            f"|f| = {_g(peak)} (RMS over the run {_g(run.metrics['estimate_error_rms'])})"
        )
        ok = final <= BAND * peak
        return Claim(statement, "E", measured, _verdict(ok), "" if ok else "the estimate lags")

    return check


def rejects(statement: str) -> Check:
    """Rule D: back into the 2 % band after the input-disturbance step."""

    def check(ctx: Context, preset: str) -> Claim:
        (run,) = ctx.experiment(preset).runs
        m = run.metrics
        recovery = m["disturbance_recovery_time"]
        measured = (
            f"after the disturbance step (t = {_g(run.settings['d_time'])} s) the output "
            f"deviates by {_g(m['disturbance_peak'])} at most and "
            + (
                "never leaves the 2 % band"
                if recovery == 0.0
                else f"is back in the 2 % band {_g(recovery)} s later"
            )
        )
        ok = math.isfinite(m["disturbance_recovery_time"])
        cause = "" if ok else "the output is still outside the 2 % band at the end of the run"
        return Claim(statement, "D", measured, _verdict(ok), cause)

    return check


# -- measured where the thesis states nothing ------------------------------------------------
def flight_estimates(ctx: Context, preset: str) -> list[str]:
    """Each estimated channel's estimate error against the true disturbance, RMS."""
    result = ctx.flight(preset)
    out = []
    for i, name in enumerate(DISTURBANCE_NAMES):
        est = result.d_est[:, i]
        if not np.all(np.isfinite(est)):
            continue
        unit = "m/s²" if i < 3 else "rad/s²"
        error = float(np.sqrt(np.mean((est - result.d_true[:, i]) ** 2)))
        size = float(np.sqrt(np.mean(result.d_true[:, i] ** 2)))
        share = f" ({_g(100 * error / size)} % of it)" if size > 0 else ""
        out.append(
            f"{name}: estimate error {_g(error)} {unit} RMS against the disturbance's "
            f"{_g(size)} {unit}{share}"
        )
    return out


def experiment_estimate(ctx: Context, preset: str) -> list[str]:
    """The LADRC run's total-disturbance estimate error."""
    (run,) = ctx.experiment(preset).runs
    m, peak = run.metrics, float(np.max(np.abs(run.f)))
    return [
        f"total-disturbance estimate error {_g(m['estimate_error_rms'])} RMS over the run, "
        f"{_g(m['estimate_error_final'])} at its end (largest |f| = {_g(peak)})"
    ]


# -- the figures -----------------------------------------------------------------------------
@dataclass(frozen=True)
class FigureSpec:
    """A thesis figure: its preset, what the thesis says about it and how that is checked."""

    figure: str
    preset: str
    title: str
    quotes: tuple[Quote, ...] = ()
    checks: tuple[Check, ...] = ()
    extra: Callable[[Context, str], list[str]] | None = None


_C5 = constraints("the constraints was always respected")
FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec(
        "3.6",
        "thesis-fig-3.6",
        "scheme 1 (cascade MPC), 1 m step in x, y, z",
        (Q_341, Q_5),
        (reaches("it reaches the reference point"), overshoot_order("a noticeable overshoot"), _C5),
    ),
    FigureSpec(
        "3.7",
        "thesis-fig-3.7",
        "scheme 1, pseudo-sinusoidal reference",
        (Q_341, Q_5),
        (tracking("it reaches the reference point"), _C5),
    ),
    FigureSpec(
        "3.9",
        "thesis-fig-3.9",
        "scheme 2 (SISO MPC), 1 m step in x, y, z",
        (Q_342, Q_5),
        (reaches("follows the target reference"), overshoot_order("a small overshoot"), _C5),
    ),
    FigureSpec(
        "3.10",
        "thesis-fig-3.10",
        "scheme 2, pseudo-sinusoidal reference",
        (Q_342, Q_5),
        (tracking("follows the target reference with good tracking"), _C5),
    ),
    FigureSpec(
        "3.11",
        "thesis-fig-3.11",
        "scheme 2, pseudo-sinusoidal reference in random wind, no estimator",
        (Q_343, Q_5),
        (
            tracking("a good path following", calm=True),
            wind("it does not perform well under disturbances", harmful=True),
            _C5,
        ),
    ),
    FigureSpec(
        "3.12",
        "thesis-fig-3.12",
        "scheme 2, circle in random wind, no estimator",
        (Q_343, Q_5),
        (
            tracking("a good path following", calm=True),
            wind("it does not perform well under disturbances", harmful=True),
            _C5,
        ),
    ),
    FigureSpec(
        "3.14",
        "thesis-fig-3.14",
        "scheme 2 with Luenberger estimators, pseudo-sinusoidal reference in wind",
        (Q_352, Q_5),
        (
            tracking("both positions and angles follow the desired path with a little deviation"),
            wind("follows the desired path despite the presence of disturbances", harmful=False),
            _C5,
        ),
    ),
    FigureSpec(
        "3.15",
        "thesis-fig-3.15",
        "disturbances, true and estimated by the Luenberger estimators (the run of Fig. 3.14)",
        extra=flight_estimates,
    ),
    FigureSpec(
        "3.16",
        "thesis-fig-3.16",
        "scheme 2 with Luenberger estimators, circle in wind",
        (Q_343, Q_5),
        (
            wind("with the estimator, the ability to resist disturbances", harmful=False),
            _C5,
        ),
    ),
    FigureSpec(
        "4.3",
        "thesis-fig-4.3",
        "continuous LADRC on the second-order process: actual and estimated outputs",
        (Q_436, Q_434),
        (pd_gains("K_P = 36 and K_D = 12"), design_settling("a desired 2% settling time T_r")),
    ),
    FigureSpec(
        "4.4",
        "thesis-fig-4.3",
        "continuous LADRC: actual and estimated disturbances",
        (Q_436_ESTIMATE,),
        (converges("the estimate becomes closer and closer to reality"),),
    ),
    FigureSpec(
        "4.6",
        "thesis-fig-4.6",
        "discrete LADRC (Ts = 0.01 s): step response and reaction on the disturbance",
        (Q_454, Q_434),
        (
            pd_gains("K_P = 36, K_D = 12, disturbance from t = 10", disturbance_time=True),
            design_settling("a desired 2% settling time T_r"),
            rejects("the ADRC's ability to reject disturbances"),
        ),
    ),
    FigureSpec(
        "4.7",
        "thesis-fig-4.6",
        "discrete LADRC: actual and estimated disturbances",
        extra=experiment_estimate,
    ),
    FigureSpec(
        "4.11",
        "thesis-fig-4.11",
        "scheme 2 with four discrete ESOs, pseudo-sinusoidal reference in wind",
        (Q_47, Q_5),
        (
            eso_gains("β = [0.3624, 5.4153, 27.0258]"),
            wind("the trajectory objective was successful even under disturbances", harmful=False),
            _C5,
        ),
    ),
    FigureSpec(
        "4.12",
        "thesis-fig-4.12",
        "disturbances, true and estimated by the discrete ESOs (the run of Fig. 4.11)",
        extra=flight_estimates,
    ),
    FigureSpec(
        "4.13",
        "thesis-fig-4.13",
        "scheme 2 with four discrete ESOs, circle in wind",
        (Q_5,),
        (
            wind("the trajectory objective was successful even under disturbances", harmful=False),
            _C5,
        ),
    ),
)
"""Every simulated figure of the thesis: the twelve MPC flights and Figs. 4.3, 4.4, 4.6, 4.7."""


# -- the report ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Evaluation:
    """A preset's claims for one figure: the thesis preset's or a companion's."""

    preset: str
    formulation: str
    claims: tuple[Claim, ...]
    extra: tuple[str, ...] = ()

    @property
    def verdict(self) -> Verdict:
        """*not stated* without claims; *differs* if any claim differs; else *matches*."""
        if not self.claims:
            return Verdict.NOT_STATED
        return _verdict(all(c.verdict is Verdict.MATCHES for c in self.claims))


@dataclass(frozen=True)
class FigureFinding:
    """A figure's spec, its thesis preset's evaluation and its companions'."""

    spec: FigureSpec
    thesis: Evaluation
    companions: tuple[Evaluation, ...] = ()

    @property
    def verdict(self) -> Verdict:
        """The thesis preset's verdict."""
        return self.thesis.verdict


@dataclass(frozen=True)
class Report:
    """Everything the page shows."""

    figures: tuple[FigureFinding, ...]
    orders: tuple[StepOrder, ...]
    seeds: tuple[int, ...]
    seed: int | None
    duration_scale: float


def companions(preset: str) -> list[tuple[str, str]]:
    """``(companion preset, suffix)`` of the presets ``<preset>-<suffix>`` (:data:`COMPANIONS`)."""
    names = {s["name"] for s in list_scenarios()}
    return [(f"{preset}-{sfx}", sfx) for sfx in COMPANIONS if f"{preset}-{sfx}" in names]


def formulation(scenario: Scenario) -> str:
    """What a preset flies, against the thesis' formulation (computed from its settings)."""
    if not isinstance(scenario, QuadrotorScenario):
        params = ", ".join(
            f"{k} = {_g(v) if isinstance(v, float) else v}" for k, v in scenario.params.items()
        )
        return f"{scenario.experiment} LADRC experiment ({params})"
    c = scenario.controller
    if not is_architecture(c.architecture):
        return f"the {c.architecture} baseline (no MPC loops)"
    thesis = {name: settings_to_dict(loop) for name, loop in thesis_loops(c.architecture).items()}
    changed = [
        f"{name}.{key}"
        for name, loop in c.settings().loops.items()
        for key, value in settings_to_dict(loop).items()
        if value != thesis[name][key]
    ]
    est = c.estimator
    parts = [
        "scheme 1 (cascade)" if c.architecture == "cascade" else "scheme 2 (SISO loops)",
        "the thesis' loops (Tables 3.1–3.3)"
        if not changed
        else f"loops changed from the thesis': {', '.join(changed)}",
        "reference preview on (this project's option)"
        if c.preview
        else "no reference preview (r(t) held over the horizon, as the thesis)",
        "no estimator"
        if est.kind == "none"
        else f"{_ESTIMATORS[est.kind]} on {', '.join(est.channels)}",
    ]
    if scenario.disturbances:
        parts.append("disturbances: " + ", ".join(d["kind"] for d in scenario.disturbances))
    return "; ".join(parts)


def _evaluate(ctx: Context, spec: FigureSpec, preset: str) -> Evaluation:
    return Evaluation(
        preset,
        formulation(ctx.runs.scenario(preset)),
        tuple(check(ctx, preset) for check in spec.checks),
        tuple(spec.extra(ctx, preset)) if spec.extra else (),
    )


def build_report(
    *,
    seed: int | None = None,
    duration_scale: float = 1.0,
    progress: Callable[[str], None] | None = None,
) -> Report:
    """Fly every run the statements need and check them (see the module docstring).

    Parameters
    ----------
    seed
        Seed of every run; ``None`` keeps each preset's own.
    duration_scale
        Factor on every flight's duration (tests use short flights; the page then states
        it — the numbers are no longer the figures').
    progress
        Called with each run's label before it flies.
    """
    runs = Runs(seed=seed, duration_scale=duration_scale, progress=progress)
    ctx = Context(runs)
    companion_ctx = Context(runs, explain=False)
    figures = tuple(
        FigureFinding(
            spec,
            _evaluate(ctx, spec, spec.preset),
            tuple(_evaluate(companion_ctx, spec, name) for name, _ in companions(spec.preset)),
        )
        for spec in FIGURES
    )
    suffixes = [""] + [f"-{sfx}" for sfx in COMPANIONS]
    names = {s["name"] for s in list_scenarios()}
    orders = tuple(
        step_order(ctx, sfx) for sfx in suffixes if all(p + sfx in names for p in STEP_PAIR)
    )
    return Report(figures, orders, tuple(sorted(runs.seeds)), seed, duration_scale)


# -- rendering -------------------------------------------------------------------------------
_MARK = {Verdict.MATCHES: "✓", Verdict.DIFFERS: "✗", Verdict.NOT_STATED: "–"}


def _claim_lines(claim: Claim) -> Iterator[str]:
    yield (f"- *{claim.statement}* (rule {claim.rule}): {claim.measured} — **{claim.verdict}**.")
    if claim.cause:
        yield f"  - Cause: {claim.cause}" + (":" if claim.details else ".")
    yield from (f"    - {detail}." for detail in claim.details)


def _order_text(order: StepOrder) -> str:
    (o1, a1, s1), (o2, a2, s2) = order.scheme1, order.scheme2
    return (
        f"scheme 1 (`{order.presets[0]}`) overshoots {_g(o1)} % ({a1}, settled {_g(s1)} s "
        f"after the step), scheme 2 (`{order.presets[1]}`) {_g(o2)} % ({a2}, {_g(s2)} s): "
        f"the thesis' ordering — *noticeable* against *small* — "
        f"**{'holds' if order.holds else 'does not hold'}**"
    )


def command(report: Report) -> str:
    """The command line that regenerates the report."""
    args = "" if report.seed is None else f" --seed {report.seed}"
    if report.duration_scale != 1.0:
        args += f" --duration-scale {report.duration_scale:g}"
    return f"quadmpc conformance{args}"


def render(report: Report) -> str:
    """The Markdown page of a report (deterministic: the same report gives the same bytes)."""
    seeds = ", ".join(str(s) for s in report.seeds)
    seed_text = (
        f"seed {report.seed} for every run"
        if report.seed is not None
        else f"each preset's own seed ({seeds})"
    )
    duration_text = (
        "the presets' durations"
        if report.duration_scale == 1.0
        else f"flights shortened to {_g(report.duration_scale)} of the presets' durations — "
        "a test run: its numbers are not the figures'"
    )
    out = [
        "# Conformance with the thesis",
        "",
        "<!-- Generated by `quadmpc conformance` (src/quadmpc/io/conformance.py); "
        "do not edit by hand. -->",
        "",
        "Every simulated figure of the thesis *MPC & ADRC Control for robots* against what "
        "the thesis says about it: the thesis' statement (quoted, with its section), what the "
        "preset measures, and a verdict computed from the runs by the rules below — "
        "**matches**, **differs** (with its measured cause) or **not stated in the thesis**. "
        "The `thesis-fig-*` presets are the thesis' formulation (Tables 3.1–3.3, no reference "
        "preview); a companion preset `<preset>-preview` or `<preset>-all-axes` switches on "
        "one of this project's options, and its verdicts follow the figure's. The errata, the "
        "departures and the choices the thesis leaves open are in "
        "[conventions.md](conventions.md).",
        "",
        f"Generated by `{command(report)}`: {seed_text}, {duration_text}. The same command "
        "regenerates it byte for byte.",
        "",
        "## Rules",
        "",
        *(f"- **{key}** — {text}" for key, text in RULES.items()),
        "",
        "A cause computed by the *loop analysis* closes the loop that tracks the channel on "
        "its own discrete model with the MPC's first input, which without preview and with "
        "no bound active is linear in the state and the held reference (read from the "
        "controller's MPC itself): its poles give ζ and ω_n, its frequency response the "
        "steady-state error on the reference's sinusoid.",
        "",
        "## Summary",
        "",
        "| figure | preset | verdict | claims |",
        "|---|---|---|---|",
    ]
    for f in report.figures:
        marks = " ".join(f"{c.rule} {_MARK[c.verdict]}" for c in f.thesis.claims) or "–"
        out.append(f"| {f.spec.figure} | `{f.thesis.preset}` | {f.verdict} | {marks} |")
    out += ["", "## The step: scheme 1 against scheme 2 (Figs. 3.6, 3.9)", ""]
    for order in report.orders:
        label = (
            "With reference preview"
            if "-preview" in order.presets[0]
            else ("Without preview (the thesis' formulation)")
        )
        out.append(f"- {label}: {_order_text(order)}.")
    for f in report.figures:
        out += ["", f"## Fig. {f.spec.figure} — {f.spec.title}", ""]
        out.append(f"Preset `{f.thesis.preset}`: {f.thesis.formulation}.")
        out += ["", f"Verdict: **{f.verdict}**."]
        out.append("")
        for quote in f.spec.quotes:
            out += [f"> {quote.text} ({quote.section})", ""]
        if not f.spec.quotes:
            out += ["The thesis states nothing about this figure.", ""]
        for claim in f.thesis.claims:
            out += list(_claim_lines(claim))
        out += [f"- Measured: {line}." for line in f.thesis.extra]
        for comp in f.companions:
            out += [
                "",
                f"Companion `{comp.preset}` ({comp.formulation}). Verdict: **{comp.verdict}**.",
                "",
            ]
            out += [line for c in comp.claims for line in _claim_lines(c) if line.startswith("-")]
            out += [f"- Measured: {line}." for line in comp.extra]
    return "\n".join(out) + "\n"
