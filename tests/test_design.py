"""Controllers designed for the vehicle (issue 10): each rule against an independent reference.

The authority at hover against a linear program over the rotor box, the loops' bandwidths
against the closed-loop eigenvalues of the controller's own MPCs, the observers' noise
against the stated budget, the sample- and latency caps, and bad inputs.
"""

import math

import numpy as np
import pytest
import scipy.optimize

from quadmpc import load_scenario
from quadmpc.control import build_controller
from quadmpc.control.design import DesignRules, SensorNoise, design_controller, hover_authority
from quadmpc.control.loops import with_actuator_lag
from quadmpc.errors import ConfigError, ParameterError
from quadmpc.estimation import ChannelModel, DisturbanceKalmanFilter
from quadmpc.estimation.analysis import estimate_noise_std
from quadmpc.model import QuadParams, Quadrotor, subsystem

VEHICLES = ("thesis", "crazyflie", "x500")
MOCAP = SensorNoise(position=5e-4, velocity=5e-3, angle=math.radians(0.1), rate=math.radians(0.5))


@pytest.mark.parametrize("name", VEHICLES)
def test_hover_authority_against_a_linear_program(name):
    """The largest single-axis torque at hover thrust, and the thrust range, from an LP
    over the rotor box ``w_min ≤ w ≤ w_max`` with ``M·w = (m·g, τ_x, 0, 0)`` etc."""
    p = QuadParams.preset(name)
    quad = Quadrotor(p)
    auth = hover_authority(p, margin=1.3)
    bounds = [(p.w_min, p.w_max)] * 4
    for j, key in enumerate(("alpha_x", "alpha_y", "alpha_z")):
        c = -quad.M[j + 1]  # maximise the torque of axis j
        rows = [0] + [i for i in (1, 2, 3) if i != j + 1]
        b_eq = np.zeros(len(rows))
        b_eq[0] = p.mass * p.g
        lp = scipy.optimize.linprog(c, A_eq=quad.M[rows], b_eq=b_eq, bounds=bounds)
        assert lp.status == 0
        assert auth[key] == pytest.approx(-lp.fun / p.inertia[j], rel=1e-9)
    f_max = float(quad.M[0] @ np.full(4, p.w_max))
    assert auth["accel_up"] == pytest.approx(f_max / p.mass - p.g, rel=1e-12)
    # The tilt keeps 1.3 × the hover thrust vertical at full thrust.
    assert f_max * math.cos(auth["max_tilt"]) == pytest.approx(1.3 * p.mass * p.g, rel=1e-9)


def test_a_vehicle_that_cannot_hover_is_refused():
    p = QuadParams.preset("crazyflie")
    with pytest.raises(ParameterError, match="cannot hover"):
        hover_authority(p.replace(mass=10 * p.mass))


def _closed_loop_bandwidth(loop) -> float:
    """The slowest closed-loop pole |s| of a loop closed by its MPC's first input, the
    linear gain probed from the MPC itself about the trim point (no bound active)."""
    mpc, model = loop.mpc, loop.model
    n = mpc.n
    lagged = with_actuator_lag(model, 1.0)[2] if n > len(model.states) else []
    x0 = np.concatenate([model.x_trim, model.u_trim[lagged]])
    d = np.concatenate([model.cd, np.zeros(len(lagged))])
    r0 = mpc.C @ x0

    def first_input(x):
        mpc.reset()
        sol = mpc.solve(x, r0, d)
        assert not sol.iterations, "a bound was active about the trim point"
        return sol.u0

    step = 1e-5
    u0 = first_input(x0)
    K = np.column_stack([(first_input(x0 + step * e) - u0) / step for e in np.eye(n)])
    z = np.linalg.eigvals(mpc.A + mpc.B @ K)
    return float(np.min(np.abs(np.log(z.astype(complex))) / loop.settings.Ts))


@pytest.mark.parametrize("name", VEHICLES)
def test_designed_loops_close_at_their_bandwidth(name):
    """Each loop's MPC (finite horizon, DARE terminal weight, motor lag as a state) puts its
    slowest closed-loop pole at the bandwidth the rules chose, and the rules hold:
    position ≤ attitude/separation, inner loops ≤ the motor pole, ≤ the sample cap."""
    p = QuadParams.preset(name)
    rules = DesignRules()
    design = design_controller(p, noise=MOCAP, estimator="none", rules=rules)
    ctrl = build_controller(p, design.settings)
    bw = design.bandwidth
    for loop_name, loop in ctrl.loops.items():
        if p.motor_time_constant > 0 and loop_name not in ("x", "y"):
            assert loop.mpc.n > len(loop.model.states), "the motor lag is modelled"
        assert _closed_loop_bandwidth(loop) == pytest.approx(bw[loop_name], rel=0.02)
    assert bw["x"] <= bw["theta"] / rules.separation * (1 + 1e-12)
    if p.motor_time_constant > 0:
        for inner in ("theta", "phi", "psi", "z"):
            assert bw[inner] <= 1.0 / p.motor_time_constant * (1 + 1e-12)
    for loop_name, omega in bw.items():
        Ts = design.settings.loops[loop_name].Ts
        assert omega <= 2 * math.pi / (rules.samples_per_period * Ts) * (1 + 1e-12)


def test_the_motor_pole_bounds_the_attitude_loops():
    """A slower motor lowers the attitude bandwidth to the motor pole; without lag the
    attitude loops are limited by authority and sampling only."""
    p = QuadParams.preset("crazyflie")
    slow = design_controller(p.replace(motor_time_constant=0.2), estimator="none")
    assert slow.bandwidth["theta"] == pytest.approx(5.0, rel=1e-9)
    fast = design_controller(p.replace(motor_time_constant=0.0), estimator="none")
    assert fast.bandwidth["theta"] > slow.bandwidth["theta"]


def test_sensor_latency_caps_the_bandwidths():
    """``ω ≤ delay_phase / latency`` with latency = delay + half a sample period."""
    p = QuadParams.preset("x500")
    noise = SensorNoise(position=0.3, velocity=0.05, rates={"position": 10.0},
                        delays={"position": 0.1, "velocity": 0.1})  # fmt: skip
    rules = DesignRules()
    d = design_controller(p, noise=noise, estimator="none", rules=rules)
    latency = noise.latency("position", "velocity")
    assert latency == pytest.approx(0.1 + 0.05)
    for c in ("x", "y", "z"):
        assert d.bandwidth[c] <= rules.delay_phase / latency * (1 + 1e-12)
    assert any("latency" in note for note in d.notes)


@pytest.mark.parametrize("estimator", ["kalman", "eso"])
@pytest.mark.parametrize("name", VEHICLES)
def test_designed_observers_keep_their_noise_within_budget(name, estimator):
    """Each channel's disturbance estimate has a noise std (steady state under the sensors'
    white noise) of at most ``noise_fraction`` of the channel's acceleration authority, and
    its bandwidth is at most ``observer_ratio`` times the loop's."""
    p = QuadParams.preset(name)
    noise = SensorNoise(position=0.01, velocity=0.02, angle=math.radians(0.2),
                        rate=math.radians(0.5))  # fmt: skip
    rules = DesignRules()
    d = design_controller(p, noise=noise, estimator=estimator, rules=rules)
    est = d.settings.estimator
    Ts = 0.01
    auth = d.authority
    authority = {"x": auth["tilt_accel"], "y": auth["tilt_accel"],
                 "z": min(auth["accel_up"], auth["accel_down"]), "phi": auth["alpha_x"],
                 "theta": auth["alpha_y"], "psi": auth["alpha_z"]}  # fmt: skip
    quad = Quadrotor(p)
    for c in est.channels:
        model = subsystem(quad, c, Ts)
        b, drag = model.B[1, 0], -model.A[1, 1]
        angular = c in ("phi", "theta", "psi")
        stds = (noise.angle, noise.rate) if angular else (noise.position, noise.velocity)
        if estimator == "kalman":
            obs = DisturbanceKalmanFilter.for_channel(
                Ts, b, drag=drag, position_std=stds[0], velocity_std=stds[1],
                disturbance_rate_std=est.kalman.disturbance_rate[c],
            )  # fmt: skip
            sigma = estimate_noise_std(obs, list(stds))[-1]
        else:
            obs = ChannelModel(b, est.eso.bandwidth[c], drag, "velocity").observer(Ts)
            sigma = estimate_noise_std(obs, [stds[1]])[-1]
        assert sigma <= rules.noise_fraction * authority[c] * (1 + 1e-6)
        assert d.observer_bandwidth[c] <= rules.observer_ratio * d.bandwidth[c] * 1.01


def test_noisier_sensors_give_slower_observers():
    p = QuadParams.preset("crazyflie")
    quiet = design_controller(p, noise=MOCAP, estimator="kalman")
    loud = design_controller(p, noise=SensorNoise(position=0.05, velocity=0.2), estimator="kalman")
    assert loud.observer_bandwidth["x"] < quiet.observer_bandwidth["x"]


def test_sensor_noise_at_an_observer_rate():
    """A sensor slower than the observer is read n times per sample: std × √n."""
    noise = SensorNoise(position=0.01, velocity=0.02, rates={"position": 25.0})
    seen = noise.at(0.01)  # 100 Hz observer, 25 Hz sensor: 4 reads per sample
    assert seen["position"] == pytest.approx(0.02)
    assert seen["velocity"] == pytest.approx(0.02)  # read at the observer's rate
    assert noise.at(0.1)["position"] == pytest.approx(0.01)  # slower observer: no change


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"position": -1.0}, "noise.position"),
        ({"angle": math.nan}, "noise.angle"),
        ({"rates": {"gyro": 10.0}}, "noise.rates.gyro"),
        ({"rates": {"rate": 0.0}}, "noise.rates.rate"),
        ({"delays": {"position": -0.1}}, "noise.delays.position"),
    ],
)
def test_bad_sensor_noise_names_the_field(kwargs, field):
    with pytest.raises(ParameterError, match=field.replace(".", r"\.")):
        SensorNoise(**kwargs)


def test_a_designed_cascade_is_refused_not_flown_as_siso():
    """The design rules make the SISO scheme; asking for the cascade with them is refused
    with the field's path instead of silently flying SISO (also via compare's variants)."""
    with pytest.raises(ConfigError) as err:
        load_scenario("crazyflie-circle", {"controller.architecture": "cascade"})
    assert str(err.value).startswith("controller.architecture: cascade cannot be designed")
    assert len(str(err.value).splitlines()) == 1
    assert load_scenario("crazyflie-circle").controller.architecture == "siso"


@pytest.mark.parametrize("tau", [0.0, 0.05])
@pytest.mark.parametrize("loop", ["theta", "z", "x"])
@pytest.mark.parametrize("name", VEHICLES)
def test_the_lqr_bandwidth_is_defined_and_decreasing_over_the_whole_weight_search(name, loop, tau):
    """The weight search spans twelve decades of ``r``: at each the Riccati equation is
    solved (with Q = CᵀC unscaled it failed at r ≈ 1e8 on one LAPACK) and the bandwidth
    falls as the input gets dearer."""
    from quadmpc.control.design import _weight_search

    quad = Quadrotor(QuadParams.preset(name).replace(motor_time_constant=tau))
    bandwidth, lo, hi = _weight_search(quad, loop, 0.01, 10.0, tau)
    omegas = np.array([bandwidth(r) for r in np.geomspace(lo, hi, 49)])
    assert np.all(np.isfinite(omegas)) and np.all(omegas > 0)
    assert np.all(np.diff(omegas) <= 1e-9 * omegas[:-1]), omegas
    assert omegas[0] > 10.0 > omegas[-1]  # the target lies inside the range searched
