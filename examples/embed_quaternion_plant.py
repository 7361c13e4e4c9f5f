"""Embedding a quadmpc controller in another simulator: a quaternion 6-DoF plant at 100 Hz.

The plant here is *not* quadmpc's: a rigid body whose attitude is a unit quaternion
``[w, x, y, z]`` (body → world, world z up, body FLU), with world position and velocity
and body rates, integrated by its own fixed-step RK4 in numpy. Its rotor forces and torques
come from the vehicle's geometry written out here (rotor hubs on the arms, spin
directions), and its rotors deliver their (clipped) command at once, as the thesis
vehicle's do. The controller is quadmpc's, built from a vehicle and typed settings
without any scenario, and driven by the hand-written loop of :func:`fly`: every 10 ms the
plant's state is converted to quadmpc's 12-state with :mod:`quadmpc.model.frames` and
handed to ``controller.update``; the rotor command it returns is held until the next call.

The wind is the built-in simulator's: a quadmpc disturbance sampled on the plant grid, the
i-th disturbance drawing from ``np.random.SeedSequence(seed).spawn(n + 1)[i]`` as
:func:`quadmpc.simulation.simulate` does, added as world accelerations ``d[0:3]`` and body
angular accelerations ``d[3:6]``.

Run it as ``python examples/embed_quaternion_plant.py [--duration 40] [--on-circle]
[--controller pid]``: the Fig. 4.13 circle under random wind with the controller of the
``thesis-fig-4.13-preview`` preset (SISO MPC, scheme 2, with reference preview, ESOs on
z, φ, θ, ψ), or a baseline built for the vehicle (``--controller``); ``--on-circle``
starts on the circle at full speed, the state built from the reference by differential
flatness (:func:`quadmpc.references.state_on_reference`).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from quadmpc.control import Controller, ControllerSettings, QuadController, build_controller
from quadmpc.control.baselines import BASELINE_KINDS, BaselineSettings, build_baseline
from quadmpc.control.settings import CHANNELS, EstimatorSettings
from quadmpc.model import QuadParams
from quadmpc.model.frames import state_from_rigid_body, state_to_rigid_body
from quadmpc.references import ReferenceLike, make_reference, state_on_reference
from quadmpc.simulation import make_disturbance
from quadmpc.simulation.disturbances import Disturbance

CALL_PERIOD = 0.01
"""The host simulator's controller period (s): 100 Hz."""
PLANT_STEP = 0.001
"""The plant's RK4 step (s), the grid the wind is sampled on."""

# Rotor hub angles from +x (deg) and spin directions (+1: clockwise seen from above, whose
# reaction torque on the body points along +z), rotor 1 first (docs/conventions.md).
_HUB_ANGLES = {"+": (0.0, 90.0, 180.0, 270.0), "x": (-45.0, -135.0, 135.0, 45.0)}
_SPIN = np.array([1.0, -1.0, 1.0, -1.0])


def fig_4_13_circle(*, on_circle: bool = False) -> ReferenceLike:
    """The Fig. 4.13 circle (radius 1.5 m at 1 m, 20 s a turn); ``on_circle`` skips the
    climb and the entry ramp, so the trajectory starts on the circle at full speed."""
    phases = {"climb_time": 0.0, "entry_time": 0.0} if on_circle else {}
    return make_reference("circle", center=[0.0, 0.0, 1.0], radius=1.5, period=20.0, **phases)


def fig_4_13_controller(vehicle: QuadParams) -> QuadController:
    """The controller of the ``thesis-fig-4.13-preview`` preset, without a scenario: the
    thesis' SISO loops with reference preview and discrete ESOs on z, φ, θ, ψ."""
    return build_controller(vehicle, ControllerSettings.thesis("siso", estimator="eso"))


def baseline_controller(vehicle: QuadParams, kind: str) -> Controller:
    """A baseline (``pid``, ``se3``, … of :data:`quadmpc.control.baselines.BASELINE_KINDS`)
    built for ``vehicle``, its gains from the vehicle, with ESOs on all six channels."""
    estimator = EstimatorSettings(kind="eso", channels=CHANNELS, use_state=True)
    return build_baseline(vehicle, BaselineSettings(kind, estimator=estimator))  # type: ignore[arg-type]


class QuaternionQuadrotor:
    """A quadrotor as a 6-DoF rigid body with a unit-quaternion attitude.

    State ``s = [p (3), v (3), q (4), ω (3)]``: world position and velocity, body → world
    quaternion (scalar first), body rates. Equations (thesis 2.7–2.14 in vector form)::

        ṗ = v
        v̇ = (F/m)·R(q)·e3 − g·e3 − (c/m)⊙v + a_wind
        q̇ = ½·q ⊗ (0, ω)
        ω̇ = I⁻¹·(τ − ω × I·ω) + α_wind

    with ``[F, τ] = W·w`` for rotor commands ``w`` (normalized squared speeds).

    Parameters
    ----------
    vehicle : QuadParams
        Mass, inertia, drag, rotor coefficients and geometry.
    """

    def __init__(self, vehicle: QuadParams) -> None:
        angles = np.radians(_HUB_ANGLES[vehicle.layout])
        hubs = vehicle.arm_length * np.column_stack([np.cos(angles), np.sin(angles), np.zeros(4)])
        lift = vehicle.kf * np.array([0.0, 0.0, 1.0])
        torques = np.cross(hubs, lift) + np.outer(_SPIN * vehicle.km, [0.0, 0.0, 1.0])
        self.wrench = np.vstack([np.full(4, vehicle.kf), torques.T])
        """(4, 4): ``[F, τx, τy, τz] = wrench @ w``, from the hubs and spins."""
        self.vehicle = vehicle
        self._mass_gravity = (vehicle.mass, vehicle.g)
        self._inertia = vehicle.inertia
        self._drag = tuple(c / vehicle.mass for c in vehicle.drag)

    def derivative(self, s: np.ndarray, wrench: np.ndarray, d: np.ndarray) -> np.ndarray:
        """``ṡ`` for the body wrench ``[F, τx, τy, τz]`` and the wind accelerations ``d`` (6,)."""
        _, _, _, vx, vy, vz, qw, qx, qy, qz, p, q, r = s.tolist()
        F, tx, ty, tz = wrench.tolist()
        ax, ay, az, alx, aly, alz = d.tolist()
        (m, g), (Ix, Iy, Iz), (cx, cy, cz) = self._mass_gravity, self._inertia, self._drag
        lift = F / m  # along R(q)·e3, the body z axis in the world
        return np.array(
            [
                vx,
                vy,
                vz,
                lift * 2 * (qx * qz + qw * qy) - cx * vx + ax,
                lift * 2 * (qy * qz - qw * qx) - cy * vy + ay,
                lift * (1 - 2 * (qx * qx + qy * qy)) - g - cz * vz + az,
                0.5 * (-qx * p - qy * q - qz * r),
                0.5 * (qw * p + qy * r - qz * q),
                0.5 * (qw * q - qx * r + qz * p),
                0.5 * (qw * r + qx * q - qy * p),
                (tx - (Iz - Iy) * q * r) / Ix + alx,  # τ − ω × I·ω, component by component
                (ty - (Ix - Iz) * r * p) / Iy + aly,
                (tz - (Iy - Ix) * p * q) / Iz + alz,
            ]
        )

    def body_wrench(self, w: np.ndarray) -> np.ndarray:
        """``[F, τx, τy, τz]`` of the rotor commands ``w``, clipped to the rotors' range."""
        return self.wrench @ np.clip(w, self.vehicle.w_min, self.vehicle.w_max)

    def step(self, s: np.ndarray, wrench: np.ndarray, d: np.ndarray, dt: float) -> np.ndarray:
        """One classical RK4 step with the body wrench and the wind held."""
        k1 = self.derivative(s, wrench, d)
        k2 = self.derivative(s + 0.5 * dt * k1, wrench, d)
        k3 = self.derivative(s + 0.5 * dt * k2, wrench, d)
        k4 = self.derivative(s + dt * k3, wrench, d)
        out = s + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[6:10] /= np.linalg.norm(out[6:10])
        return out


@dataclass(frozen=True)
class Flight:
    """A flight logged on the plant grid: time (n,), positions and references (n, 3)."""

    t: np.ndarray
    position: np.ndarray
    reference: np.ndarray

    @property
    def error(self) -> np.ndarray:
        """Distance from the reference (m), shape (n,)."""
        return np.linalg.norm(self.position - self.reference, axis=1)

    @property
    def rmse(self) -> float:
        """RMS of the 3-D position error (m), as quadmpc's ``rmse_position``."""
        return float(np.sqrt(np.mean(self.error**2)))


def fly(
    duration: float = 40.0,
    *,
    reference: ReferenceLike | None = None,
    x0: np.ndarray | None = None,
    call_period: float = CALL_PERIOD,
    disturbances: Sequence[Disturbance] | None = None,
    seed: int = 1,
    controller: Controller | None = None,
) -> Flight:
    """Fly the Fig. 4.13 controller on :class:`QuaternionQuadrotor` from a hand-written loop.

    Parameters
    ----------
    duration : float
        Flight time (s), a multiple of the plant step.
    reference : ReferenceLike, optional
        Default: :func:`fig_4_13_circle`.
    x0 : numpy.ndarray, shape (12,), optional
        Initial 12-state; default at rest at the reference's start point and heading.
    call_period : float
        How often the loop calls ``controller.update`` (s), a multiple of the plant step.
        A period the controller's loops cannot follow raises
        :class:`quadmpc.errors.TimingError` from ``update``.
    disturbances : sequence of quadmpc disturbances, optional
        The wind; default the thesis' random wind (``make_disturbance("random-wind")``),
        ``()`` for still air.
    seed : int
        Seed of the disturbances (the built-in simulator's convention).
    controller : Controller, optional
        Any quadmpc controller for the thesis vehicle; default :func:`fig_4_13_controller`.
    """
    vehicle = QuadParams.preset("thesis")
    plant = QuaternionQuadrotor(vehicle)
    controller = fig_4_13_controller(vehicle) if controller is None else controller
    reference = fig_4_13_circle() if reference is None else reference
    n = round(duration / PLANT_STEP)
    per_call = round(call_period / PLANT_STEP)
    if not math.isclose(per_call * PLANT_STEP, call_period) or per_call < 1:
        raise ValueError(f"call_period: must be a multiple of {PLANT_STEP:g} s")
    t = np.arange(n + 1) * PLANT_STEP
    winds = [make_disturbance("random-wind")] if disturbances is None else list(disturbances)
    children = np.random.SeedSequence(seed).spawn(len(winds) + 1)
    d = np.zeros((n + 1, 6))
    for wind, child in zip(winds, children, strict=False):
        d += wind.sample(t, np.random.default_rng(child))

    if x0 is None:
        x0 = np.zeros(12)
        x0[0:3], x0[8] = reference.initial_position, reference.initial_yaw
    body = state_to_rigid_body(x0)  # quaternion scalar first, world velocity
    s = np.concatenate([body.position, body.velocity, body.quaternion, body.body_rates])
    controller.reset(x0, 0.0)
    position = np.empty((n + 1, 3))
    position[0] = s[0:3]
    for k in range(n):
        if k % per_call == 0:
            x = state_from_rigid_body(s[0:3], s[3:6], s[6:10], s[10:13], scalar_first=True)
            wrench = plant.body_wrench(controller.update(k * PLANT_STEP, x, reference).w)
        s = plant.step(s, wrench, d[k], PLANT_STEP)
        position[k + 1] = s[0:3]
    return Flight(t, position, reference.sample(t).pos)


def main(argv: Sequence[str] | None = None) -> Flight:
    """Command line: fly, print the tracking error, return the flight."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--duration", type=float, default=40.0, help="flight time (s)")
    parser.add_argument(
        "--on-circle", action="store_true", help="start on the circle at full speed"
    )
    parser.add_argument(
        "--controller",
        choices=["mpc", *BASELINE_KINDS],
        default="mpc",
        help="the Fig. 4.13 MPC or a baseline built for the vehicle",
    )
    args = parser.parse_args(argv)
    reference = fig_4_13_circle(on_circle=args.on_circle)
    vehicle = QuadParams.preset("thesis")
    x0 = state_on_reference(reference, 0.0, vehicle) if args.on_circle else None
    ctrl = None if args.controller == "mpc" else baseline_controller(vehicle, args.controller)
    flight = fly(args.duration, reference=reference, x0=x0, controller=ctrl)
    print(
        f"quaternion plant, {args.controller}, {args.duration:g} s: "
        f"RMSE {100 * flight.rmse:.2f} cm, largest error {100 * flight.error.max():.2f} cm"
    )
    return flight


if __name__ == "__main__":
    main()
