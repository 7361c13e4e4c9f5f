"""Baseline controllers (issue 13): gains from the vehicle checked by eigenvalues, hover
equilibrium, step response, SE(3) attitude error properties, LQR optimality, central MPC ≡
LQR without active constraints, and short flights of the realistic presets."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmpc import simulate
from quadmpc.control import Controller
from quadmpc.control.baselines import (
    BASELINE_KINDS,
    BaselineSettings,
    baseline_design,
    build_baseline,
)
from quadmpc.control.baselines.base import attitude_error, desired_attitude, euler, rotation
from quadmpc.control.baselines.gains import cascade_gains
from quadmpc.control.baselines.lqr import hover_model, lqr_gain, lqr_weights
from quadmpc.control.settings import CHANNELS, EstimatorSettings
from quadmpc.errors import ConfigError, ParameterError
from quadmpc.model import QuadParams, Quadrotor
from quadmpc.references import make_reference
from quadmpc.simulation import make_disturbance

ESO = EstimatorSettings(kind="eso", channels=CHANNELS, use_state=True)


def _settings(kind: str, **changes) -> BaselineSettings:
    return BaselineSettings(
        kind, estimator=ESO if kind in ("ladrc", "nladrc") else EstimatorSettings(), **changes
    )


@pytest.mark.parametrize("omega", [0.7, 3.0, 14.0])
@pytest.mark.parametrize("ratio", [0.05, 0.1, 0.25])
def test_cascade_gains_place_the_poles(omega, ratio):
    """P → PI on ÿ = u: the closed loop's eigenvalues are {−ω, −ω, −εω}."""
    ko, ki, kint = cascade_gains(omega, ratio)
    # state [y, ẏ, ∫(v_sp − ẏ)], u = ki (ko (r − y) − ẏ) + kint ∫
    A = np.array([[0.0, 1.0, 0.0], [-ki * ko, -ki, kint], [-ko, -1.0, 0.0]])
    poles = np.sort(np.linalg.eigvals(A).real)
    np.testing.assert_allclose(poles, np.sort([-omega, -omega, -ratio * omega]), rtol=1e-5)


def test_gains_come_from_the_vehicle():
    """Two vehicles get different gains from the same rules; nothing is per preset."""
    cf = build_baseline(QuadParams.preset("crazyflie"), _settings("pid"))
    x5 = build_baseline(QuadParams.preset("x500"), _settings("pid"))
    assert not np.allclose(cf.gains.rate[0], x5.gains.rate[0])
    d = baseline_design(QuadParams.preset("crazyflie"), 0.01)
    assert cf.gains.attitude[0] == pytest.approx(cascade_gains(d.bandwidth["phi"], 0.1)[0])


@pytest.mark.parametrize("vehicle", ["thesis", "crazyflie", "x500"])
def test_lqr_is_stabilizing_and_optimal(vehicle):
    """The discrete closed loop's eigenvalues lie inside the unit circle, and K is the
    fixed point of the Riccati recursion iterated from zero (an independent computation)."""
    quad = Quadrotor(QuadParams.preset(vehicle))
    design = baseline_design(quad.params, 0.01)
    Ad, Bd = hover_model(quad, 0.01)
    Q, R = lqr_weights(design, 0.1)
    K, _ = lqr_gain(Ad, Bd, Q, R)
    assert np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K))) < 1.0
    P = np.zeros_like(Ad)
    for _ in range(20000):
        Kp = np.linalg.solve(np.diag(R) + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
        P_next = np.diag(Q) + Ad.T @ P @ (Ad - Bd @ Kp)
        if np.max(np.abs(P_next - P)) < 1e-12 * np.max(np.abs(P_next)):
            break
        P = P_next
    np.testing.assert_allclose(K, Kp, rtol=1e-4, atol=1e-6 * np.max(np.abs(K)))


def test_lqr_model_matches_a_numeric_jacobian():
    """The continuous 12-state part of the hover model is the plant's numeric Jacobian."""
    quad = Quadrotor(QuadParams.preset("thesis"))
    Ts = 0.01
    Ad, _ = hover_model(quad, Ts)
    x0, w0 = quad.hover()
    h = 1e-6
    J = np.column_stack(
        [
            (quad.derivative(x0 + h * e, w0) - quad.derivative(x0 - h * e, w0)) / (2 * h)
            for e in np.eye(12)
        ]
    )
    Ac = scipy.linalg.logm(Ad[:12, :12]).real / Ts  # the thesis vehicle has no motor lag
    np.testing.assert_allclose(Ac, J, atol=1e-5)


def test_central_mpc_equals_lqr_without_active_constraints():
    """On a hover reference with a small offset, the central MPC's first input is −K ξ."""
    params = QuadParams.preset("x500")
    mpc = build_baseline(params, _settings("mpc-central", horizon=15))
    lqr = build_baseline(params, _settings("lqr"))
    ref = make_reference("step", start=(0.0, 0.0, 1.0), target=(0.0, 0.0, 1.0))
    x = np.zeros(12)
    x[0:3] = [0.02, -0.01, 1.01]
    x[8] = 0.01
    for ctrl in (mpc, lqr):
        ctrl.reset(x, 0.0)
    w_mpc = mpc.update(0.0, x, ref).w
    w_lqr = lqr.update(0.0, x, ref).w
    assert mpc.mpc.iterations == 0  # the unconstrained optimum was feasible
    np.testing.assert_allclose(w_mpc, w_lqr, rtol=1e-6, atol=1e-9)


@given(
    st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(-3.0, 3.0),
    st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(-3.0, 3.0),
)  # fmt: skip
@settings(max_examples=60, deadline=None)
def test_attitude_error_properties(a, b, c, d, e, f):
    """e_R(R, R) = 0; e_R(R, Rd) = −e_R(Rd, R); Ψ = ½ tr(I − Rdᵀ R) ≥ 0 and ‖e_R‖² ≤ Ψ(2 − Ψ)
    (Lee et al. 2010, Prop. 1); for a small rotation R = Rd·exp(δ^) it is ≈ δ."""
    R, Rd = rotation(a, b, c), rotation(d, e, f)
    np.testing.assert_allclose(attitude_error(R, R), 0.0, atol=1e-12)
    np.testing.assert_allclose(attitude_error(R, Rd), -attitude_error(Rd, R), atol=1e-12)
    psi = 0.5 * np.trace(np.eye(3) - Rd.T @ R)
    eR = attitude_error(R, Rd)
    assert psi >= -1e-12
    assert eR @ eR <= psi * (2.0 - psi) + 1e-9
    delta = 1e-4 * np.array([a, b, c])
    hat = np.array([[0, -delta[2], delta[1]], [delta[2], 0, -delta[0]], [-delta[1], delta[0], 0]])
    np.testing.assert_allclose(attitude_error(Rd @ scipy.linalg.expm(hat), Rd), delta, atol=1e-11)


@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-3.0, 3.0))
@settings(max_examples=40, deadline=None)
def test_euler_inverts_rotation_and_desired_attitude_points_the_thrust(phi, theta, psi):
    np.testing.assert_allclose(euler(rotation(phi, theta, psi)), [phi, theta, psi], atol=1e-9)
    force = rotation(phi, theta, psi)[:, 2] * 3.0
    Rd = desired_attitude(force, psi)
    np.testing.assert_allclose(Rd[:, 2], force / 3.0, atol=1e-12)
    np.testing.assert_allclose(Rd.T @ Rd, np.eye(3), atol=1e-12)


@pytest.mark.parametrize("kind", BASELINE_KINDS)
def test_hover_is_an_equilibrium(kind):
    """At the reference's hover state every baseline commands the hover rotor speeds."""
    params = QuadParams.preset("crazyflie")
    ctrl = build_baseline(params, _settings(kind))
    assert isinstance(ctrl, Controller)
    ref = make_reference("step", start=(0.0, 0.0, 0.5), target=(0.0, 0.0, 0.5))
    x = np.zeros(12)
    x[2] = 0.5
    ctrl.reset(x, 0.0)
    w0 = Quadrotor(params).hover()[1]
    for k in range(5):
        cmd = ctrl.update(k * ctrl.base_period, x, ref)
    np.testing.assert_allclose(cmd.w, w0, rtol=1e-6)


@pytest.mark.parametrize("kind", BASELINE_KINDS)
def test_step_response_settles(kind):
    """A 0.5 m step in x on the X500 (position bandwidth 3 rad/s, 12.5 ms motors): the
    error is within 10 % of the step at 6 s and smaller than at 3 s, the overshoot below
    30 % (measured at 6 s: the others within 2 cm, the LQR 2.4 cm: its integrators are
    weighted by Bryson's rule and slow)."""
    params = QuadParams.preset("x500")
    ctrl = build_baseline(params, _settings(kind))
    ref = make_reference("step", start=(0.0, 0.0, 1.0), target=(0.5, 0.0, 1.0), time=0.5)
    res = simulate(params, ctrl, ref, duration=6.0, dt=0.005, seed=0)
    x = res.x[:, 0]
    assert np.all(np.isfinite(res.x))
    assert abs(x[-1] - 0.5) < 0.05
    assert abs(x[-1] - 0.5) < abs(x[np.searchsorted(res.t, 3.0)] - 0.5)
    assert x.max() < 0.5 * 1.3


def test_bad_settings_name_the_field():
    with pytest.raises(ParameterError, match=r"^kind: "):
        BaselineSettings("hinf")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=r"^estimator: LADRC"):
        BaselineSettings("ladrc")
    with pytest.raises(ParameterError, match=r"^max_tilt: "):
        BaselineSettings("pid", max_tilt=math.pi)


def test_scenario_selects_a_baseline_and_names_bad_fields():
    from quadmpc.io.scenario import load_scenario

    sc = load_scenario("crazyflie-circle", {"controller.architecture": "pid"})
    ctrl = sc.make_controller()
    assert ctrl.name == "pid"
    assert ctrl.settings.estimator.kind == "kalman"  # the designed estimator, as the MPC's
    with pytest.raises(ConfigError, match=r"controller\.baseline\.integral_ratio"):
        load_scenario("crazyflie-circle", {"controller.baseline.integral_ratio": 2.0})
    with pytest.raises(ConfigError, match=r"controller\.estimator: LADRC"):
        load_scenario("thesis-fig-3.9", {"controller.architecture": "ladrc"})


@pytest.mark.parametrize("preset", ["crazyflie-circle", "x500-figure-eight"])
@pytest.mark.parametrize("kind", BASELINE_KINDS)
def test_baselines_fly_the_realistic_presets(preset, kind):
    """Motor lag, sensors, wind: 4 s of each preset without leaving the envelope."""
    from quadmpc.io.scenario import load_scenario

    res = load_scenario(preset, {"duration": 4.0, "controller.architecture": kind}).run()
    assert res.termination.value == "completed", res.message
    assert res.metrics["rmse_position"] < 0.5


@pytest.fixture(scope="module")
def embedding():
    """The embedding example (a quaternion plant in a hand-written loop) as a module."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "embed_quaternion_plant.py"
    spec = importlib.util.spec_from_file_location("embed_quaternion_plant", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("kind", BASELINE_KINDS)
def test_conformance_contract_bounds_determinism_and_embedding(kind, embedding):
    """The controller conformance suite of issue 13 for every baseline: built without a
    scenario it flies the embedding example's quaternion plant (the thesis vehicle, its
    own 100 Hz loop, random wind) through the climb; the simulator's flight of the same
    parts in random wind is finite, within the rotor limits on every tick, and identical
    for one seed."""
    thesis = QuadParams.preset("thesis")
    flight = embedding.fly(3.0, controller=embedding.baseline_controller(thesis, kind))
    assert np.all(np.isfinite(flight.position)) and flight.rmse < 0.3
    ref = make_reference("step", start=(0.0, 0.0, 0.0), target=(0.5, 0.5, 1.0), time=0.5)

    def run():
        ctrl = embedding.baseline_controller(thesis, kind)
        wind = [make_disturbance("random-wind")]
        return simulate(thesis, ctrl, ref, disturbances=wind, duration=2.0, dt=0.001, seed=3)

    first, again = run(), run()
    np.testing.assert_array_equal(first.x, again.x)
    np.testing.assert_array_equal(first.w, again.w)
    assert np.all(np.isfinite(first.x)) and np.all(np.isfinite(first.w))
    assert first.w.min() >= thesis.w_min and first.w.max() <= thesis.w_max
