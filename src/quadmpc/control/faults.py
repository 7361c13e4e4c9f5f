"""Rotor faults as the controller handles them: reconfiguration, detection, degraded modes.

A rotor that loses effectiveness delivers ``e·kf·w`` of thrust and ``e·km·w`` of torque
(``0 <= e <= 1``, :class:`~quadmpc.model.MotorFault`). The thesis (§1.1) argues that MPC
tolerates such faults "by modifying its input constraints": once the controller knows
``e`` — told by the scenario (:attr:`FaultSettings.known`) or isolated by
:class:`FaultDetector` — :class:`FaultManager` reconfigures at once the effective mixing
``M·diag(e)`` that allocates the loops' body inputs to the rotors, the rotor-feasible input
bounds derived from it (:class:`~quadmpc.control.allocation.RotorAllocation`) and the input
the estimators are told the rotors deliver. A fault it is not told of is absorbed, as any
input disturbance, by the estimators.

When the reconfigured rotors cannot hold hover with zero torques (on the thesis vehicle,
which hovers at w = 0.7, any loss beyond 30 % of one rotor), the controller says so and
gives up yaw: the yaw torque is left at what the rotors must produce (the value nearest
zero of its range), and the position where the vehicle was is held instead of the
reference — the relaxed-hover strategy for a quadrotor that loses a rotor (Mueller &
D'Andrea, "Stability and control of a quadrocopter despite the complete loss of one, two,
or three propellers", ICRA 2014), within the decentralized loops. With ``on_loss: land``
it descends after ``hold_time`` and reports ``landed`` on the ground. Such a run is never
reported as a plain success (:class:`~quadmpc.result.Termination`).
"""

from __future__ import annotations

import math

import numpy as np

from quadmpc.control.actuators import RotorModel
from quadmpc.control.allocation import RotorAllocation
from quadmpc.control.base import NOMINAL, ControllerEvent, Health
from quadmpc.control.loops import Schedule
from quadmpc.control.settings import DetectorSettings, FaultSettings
from quadmpc.estimation import ChannelModel, eso_bank
from quadmpc.model import Quadrotor, rotor_efficiency
from quadmpc.references import FunctionReference, ReferenceLike

_LANDED_HEIGHT = 0.05  # m above the ground
_LANDED_SPEED = 0.25  # m/s of descent at most
_STATE = {"vz": 5, "p": 9, "q": 10, "r": 11}


class FaultDetector:
    """Detects and isolates a loss of rotor effectiveness from the measured rates.

    Four first-order ESOs (:class:`~quadmpc.estimation.ChannelModel` fed the velocity, as
    in Chapter 4, eqs. 4.24–4.27 of the thesis, with bandwidth ``bandwidth``) estimate the
    accelerations of the vertical speed and the three body rates that the input the rotors
    should deliver — with the vehicle's *healthy* mixing ``M`` — and the rigid body's own
    coupling (Euler's ``(Iy − Iz)·q·r`` terms, 2.10–2.14: a yaw-spinning vehicle has large
    ones) do not explain. Times
    ``m, Ix, Iy, Iz`` it is a body-input residual ``r``; a slow baseline of it (time
    constant ``baseline``, frozen while a fault is suspected) takes out wind and model
    error. A loss ``δ_i`` of rotor ``i`` at command ``w_i`` changes the delivered inputs by
    ``−δ_i·w_i·M[:, i]``; for each rotor the least-squares ``δ_i`` of ``r − baseline`` along
    that signature is computed in inputs scaled by their ranges, and the rotor whose
    signature explains the residual best is isolated — from ``baseline`` seconds after the
    start on, while the baseline first learns the residual — when its ``δ`` exceeds ``threshold``,
    leaves at most ``fit`` of the residual unexplained, and does so for ``confirm``
    seconds. Afterwards it keeps estimating and reports again when the loss changes by more
    than half the threshold.

    Parameters
    ----------
    quad : Quadrotor
        The controller's vehicle model.
    settings : DetectorSettings
    strict : bool
        Timing of its schedule (:class:`~quadmpc.control.loops.Schedule`).
    """

    def __init__(self, quad: Quadrotor, settings: DetectorSettings, *, strict: bool = True) -> None:
        p = quad.params
        self.settings = settings
        self._M = quad.M
        self._scale = np.array([p.mass, p.Ix, p.Iy, p.Iz])
        self._gyro = np.array([p.Iy - p.Iz, p.Iz - p.Ix, p.Ix - p.Iy])  # Euler's terms (2.10–2.14)
        self._bank = eso_bank(
            [ChannelModel(1.0 / s, settings.bandwidth, 0.0, "velocity") for s in self._scale],
            settings.Ts,
        )
        self._f_index = self._bank.disturbance_index
        self._meas = np.array(list(_STATE.values()))
        span = (np.abs(quad.M) * (p.w_max - p.w_min)).sum(axis=1)
        self._W = 1.0 / span**2
        self._g = p.g
        self.schedule = Schedule(settings.Ts, "the fault detector", strict=strict)
        self.periods = (settings.Ts,)

    def reset(self, t0: float, x: np.ndarray, U: np.ndarray) -> None:
        """Start at time ``t0`` from the state ``x`` and the delivered inputs ``U``."""
        self.schedule.reset(t0)
        est = np.zeros(self._bank.estimate.size)
        est[self._bank.state_index] = x[self._meas]
        est[self._f_index[0]] = -self._g
        self._bank.reset(est)
        self._base = np.array([-self._g * self._scale[0], 0.0, 0.0, 0.0])
        self._alpha = 1.0 - math.exp(-self.settings.Ts / self.settings.baseline)
        self._candidate: int | None = None
        self._since = t0
        self._armed = t0 + self.settings.baseline  # the baseline learns the wind first
        self.loss = np.zeros(4)  # the losses reported so far

    def update(self, t: float, x: np.ndarray, w: np.ndarray) -> tuple[int, float] | None:
        """Run a tick if due with the measured state ``x`` and the delivered commands
        ``w``; return ``(rotor index, efficiency)`` when it isolates a new loss."""
        if not self.schedule.due(t):
            return None
        u = self._M @ w
        u[0] *= math.cos(x[6]) * math.cos(x[7])  # the vertical part of the thrust
        u[1:] += self._gyro * x[[10, 11, 9]] * x[[11, 9, 10]]  # (Iy−Iz)qr, (Iz−Ix)rp, (Ix−Iy)pq
        y = x[self._meas]
        if not math.isfinite(y.sum() + u.sum()):
            return None
        est = self._bank.update_unchecked(y, u)
        r = est[self._f_index] * self._scale - self._base
        # δ_i of each rotor along its signature −w_i·M[:, i], in scaled inputs
        sig = -self._M * w  # column i: the input lost per unit loss of rotor i
        norms = (self._W[:, None] * sig**2).sum(axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            delta = (self._W @ (sig * r[:, None])) / norms
            resid = self._W @ (r[:, None] - sig * delta) ** 2
        total = self._W @ r**2
        delta = np.where(norms > 0, delta, 0.0)
        i = int(np.argmin(np.where(norms > 0, resid, np.inf)))
        s = self.settings
        change = delta[i] - self.loss[i]
        quiet = total <= (0.25 * s.threshold) ** 2 * norms.max()
        if t < self._armed:
            self._base += self._alpha * r
            return None
        if quiet and not self.loss.any():
            self._base += self._alpha * r  # track slow disturbances while nothing is amiss
        explained = resid[i] <= s.fit**2 * total
        big = abs(change) >= (s.threshold if not self.loss[i] else 0.5 * s.threshold)
        if not (explained and big and 0.0 < delta[i] <= 1.0 + s.threshold):
            self._candidate = None
            return None
        if self._candidate != i:
            self._candidate, self._since = i, t
        if t - self._since + 1e-9 < s.confirm:
            return None
        self._candidate = None
        self.loss[i] = min(1.0, delta[i])
        return i, 1.0 - self.loss[i]


class FaultManager:
    """What a SISO controller knows of its rotors' faults, and its degraded modes.

    Parameters
    ----------
    quad : Quadrotor
    settings : FaultSettings
    allocation : RotorAllocation
        Reconfigured with the known efficiencies.
    rotors : RotorModel
        Told the effective mixing, so that the estimators are fed what the rotors deliver.
    strict : bool
        Timing of the detector.

    Attributes
    ----------
    events : list of ControllerEvent
    yaw_free : bool
        Yaw given up (degraded modes).
    """

    def __init__(
        self,
        quad: Quadrotor,
        settings: FaultSettings,
        allocation: RotorAllocation,
        rotors: RotorModel,
        *,
        strict: bool = True,
    ) -> None:
        self.settings = settings
        self._allocation = allocation
        self._rotors = rotors
        self.detector = (
            FaultDetector(quad, settings.detector, strict=strict) if settings.detect else None
        )
        self.periods = self.detector.periods if self.detector else ()
        self.reset(0.0, np.zeros(12))

    def reset(self, t0: float, x0: np.ndarray) -> None:
        """Healthy rotors at ``t0``: nominal mixing, no events."""
        self._efficiency = np.ones(4)
        self._apply(np.ones(4))
        self.events: list[ControllerEvent] = []
        self._mode, self._reason = "nominal", ""
        self._t = t0
        self.yaw_free = False
        self._target: ReferenceLike | None = None
        self._land_start = math.inf
        if self.detector is not None:
            self.detector.reset(t0, x0, self._rotors.U)

    def _apply(self, efficiency: np.ndarray) -> None:
        self._allocation.set_efficiency(efficiency)
        self._rotors.set_mixing(self._allocation.M)

    def update(self, t: float, x: np.ndarray) -> np.ndarray | None:
        """Learn of faults due at ``t`` (known or detected), reconfigure, run the modes.

        Returns
        -------
        numpy.ndarray (4,) or None
            For a detected fault, the change of the body inputs the rotors are now modelled
            to deliver — the estimators had absorbed it as a disturbance and must shift
            their estimates by it
            (:meth:`~quadmpc.control.estimators.ChannelEstimator.shift_input`); None otherwise
            (a known fault is learned at its onset, before any is absorbed).
        """
        eff = self._efficiency.copy()
        news: list[tuple[str, int]] = []
        if self.settings.known:
            told = rotor_efficiency(self.settings.known, t)
            for j in np.flatnonzero(told != self._efficiency):
                eff[j] = told[j]
                news.append(("fault-known", int(j)))
        if self.detector is not None:
            found = self.detector.update(t, x, self._rotors.w)
            if found is not None and found[1] != eff[found[0]]:
                eff[found[0]] = found[1]
                news.append(("fault-detected", found[0]))
        shift = None
        if news:
            M_old = self._allocation.M
            self._efficiency = eff
            self._apply(eff)
            found_idx = [i for kind, i in news if kind == "fault-detected"]
            if found_idx:
                dM = self._allocation.M[:, found_idx] - M_old[:, found_idx]
                shift = dM @ self._rotors.w[found_idx]
            for kind, i in news:
                how = "told" if kind == "fault-known" else "detected"
                self.events.append(
                    ControllerEvent(
                        t, kind, f"rotor {i + 1} at {eff[i]:.0%} ({how}): mixing and input "
                        "bounds reconfigured", rotor=i + 1, efficiency=float(eff[i]),
                    )
                )  # fmt: skip
            self._check_hover(t, x)
        self._modes(t, x)
        return shift

    def _check_hover(self, t: float, x: np.ndarray) -> None:
        check = self._allocation.hover_check()
        if check.full_attitude or self.yaw_free:
            return
        self.yaw_free = True
        hold = np.array(x[0:3], dtype=float)
        kind = "degraded" if check.yaw_free else "hover-impossible"
        self._set_target(hold, t)
        self._mode, self._reason = "degraded", check.reason
        self.events.append(ControllerEvent(t, kind, check.reason, position=_point(hold)))

    def _set_target(self, hold: np.ndarray, t: float) -> None:
        """Hold ``hold``; with ``on_loss: land`` descend from ``hold_time`` after ``t``."""
        s = self.settings
        start = t + s.hold_time if s.on_loss == "land" else math.inf
        drop = max(0.0, hold[2] - s.ground)

        def position(times: np.ndarray) -> np.ndarray:
            down = np.clip((times - start) * s.land_speed, 0.0, drop)
            return np.column_stack(
                [np.full_like(times, hold[0]), np.full_like(times, hold[1]), hold[2] - down]
            )

        def velocity(times: np.ndarray) -> np.ndarray:
            moving = (times >= start) & ((times - start) * s.land_speed < drop)
            return np.column_stack(
                [np.zeros_like(times), np.zeros_like(times), -s.land_speed * moving]
            )

        zeros = lambda times: np.zeros((np.size(times), 3))  # noqa: E731
        self._target = FunctionReference(position, velocity=velocity, acceleration=zeros)
        self._land_start = start

    def _modes(self, t: float, x: np.ndarray) -> None:
        """Degraded → landing → landed."""
        self._t = t
        if self._mode == "degraded" and t >= self._land_start:
            self._mode = "landing"
            held = self.target(t)
            assert held is not None  # the degraded mode set the target
            self.events.append(
                ControllerEvent(
                    t, "landing", f"landing at {self.settings.land_speed:g} m/s after holding "
                    f"{self.settings.hold_time:g} s", position=_point(held),
                )
            )  # fmt: skip
        elif (
            self._mode == "landing"
            and x[2] <= self.settings.ground + _LANDED_HEIGHT
            and abs(x[5]) <= _LANDED_SPEED
        ):
            self._mode, self._reason = "landed", f"landed at t = {t:.2f} s: {self._reason}"
            self.events.append(ControllerEvent(t, "landed", self._reason))

    @property
    def health(self) -> Health:
        """The mode, why, and the position flown to at the latest update."""
        if self._mode == "nominal":
            return NOMINAL
        return Health(self._mode, self._reason, self.target(self._t))

    def reference(self, reference: ReferenceLike) -> ReferenceLike:
        """What the loops track: the reference, or the held position in degraded modes."""
        return reference if self._target is None else self._target

    def target(self, t: float) -> np.ndarray | None:
        """The position the loops fly to at ``t`` instead of the reference, or None."""
        return None if self._target is None else self._target.sample(np.array([t])).pos[0]


def _point(p: np.ndarray) -> tuple[float, float, float]:
    """A position as the event's tuple of three floats."""
    return float(p[0]), float(p[1]), float(p[2])


__all__ = ["FaultDetector", "FaultManager"]
