"""Nonlinear model: trim, free fall, sign conventions, mixing, RK4 conservation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from quadmpc import QuadParams, Quadrotor
from quadmpc.errors import NonFiniteError, ParameterError, ShapeError

THESIS = Quadrotor(QuadParams.preset("thesis"))
QUADS = [THESIS, Quadrotor(QuadParams.preset("crazyflie"))]


def test_hover_thesis_w0_is_0_7_and_derivative_zero():
    x0, w0 = THESIS.hover()
    np.testing.assert_allclose(w0, 0.7, rtol=0, atol=1e-12)
    assert np.max(np.abs(THESIS.derivative(x0, w0))) < 1e-12


@pytest.mark.parametrize("quad", QUADS, ids=lambda q: q.params.name)
def test_hover_any_position_and_yaw(quad):
    x0, w0 = quad.hover(position=(1.0, -2.0, 3.0), yaw=0.7)
    assert np.max(np.abs(quad.derivative(x0, w0))) < 1e-12
    np.testing.assert_allclose(
        quad.unmix(w0), [quad.params.mass * quad.params.g, 0, 0, 0], atol=1e-12
    )


def test_hover_impossible_is_an_error():
    heavy = Quadrotor(QuadParams.preset("thesis").replace(mass=100.0))
    with pytest.raises(ParameterError, match="cannot hover"):
        heavy.hover()


def test_free_fall():
    x = np.zeros(12)
    x[3:6] = [0.3, -0.2, 0.1]
    dx = THESIS.derivative(x, np.zeros(4))
    expected = np.zeros(12)
    expected[0:3] = x[3:6]
    expected[5] = -THESIS.params.g
    np.testing.assert_allclose(dx, expected, atol=1e-15)


def _hover_with(angle_index, angle):
    x0, w0 = THESIS.hover()
    x0[angle_index] = angle
    return THESIS.derivative(x0, w0)


def test_positive_pitch_accelerates_plus_x():
    dx = _hover_with(7, 0.05)
    assert dx[3] > 0
    np.testing.assert_allclose(dx[3], THESIS.params.g * np.sin(0.05), rtol=1e-12)
    assert abs(dx[4]) < 1e-15


def test_positive_roll_accelerates_minus_y():
    dx = _hover_with(6, 0.05)
    assert dx[4] < 0
    assert abs(dx[3]) < 1e-15


def test_pure_yaw_torque_turns_only_psi():
    x0, _ = THESIS.hover()
    U = np.array([THESIS.params.mass * THESIS.params.g, 0.0, 0.0, 2.0])
    dx = THESIS.derivative_u(x0, U)
    assert dx[11] == pytest.approx(2.0 / THESIS.params.Iz)
    others = np.delete(dx, 11)
    assert np.max(np.abs(others)) < 1e-12
    # Integrated: only psi and r move.
    x = x0.copy()
    w = THESIS.mix(U)
    for _ in range(200):
        x = THESIS.step(x, w, 0.005)
    moved = np.abs(x - x0) > 1e-12
    assert moved[8] and moved[11]
    assert not np.any(np.delete(moved, [8, 11]))


def test_mixing_matches_design_conventions():
    p = THESIS.params
    w = np.array([0.1, 0.2, 0.3, 0.4])
    F, tx, ty, tz = THESIS.unmix(w)
    assert F == pytest.approx(p.kf * w.sum())
    assert tx == pytest.approx(p.kf * p.arm_length * (w[1] - w[3]))
    assert ty == pytest.approx(p.kf * p.arm_length * (w[2] - w[0]))
    assert tz == pytest.approx(p.km * (w[0] - w[1] + w[2] - w[3]))


def test_x_layout_mixing_from_geometry():
    cf = QUADS[1]
    p = cf.params
    a = p.arm_length / np.sqrt(2)
    w = np.array([1.0, 0.0, 0.0, 0.0])  # front-right rotor alone
    F, tx, ty, tz = cf.unmix(w)
    assert F == pytest.approx(p.kf)
    assert tx == pytest.approx(-p.kf * a)  # right side up -> roll left (negative)
    assert ty == pytest.approx(-p.kf * a)  # front up -> pitch nose up is negative about +y
    assert tz == pytest.approx(p.km)


@pytest.mark.parametrize("quad", QUADS, ids=lambda q: q.params.name)
@settings(max_examples=50, deadline=None)
@given(
    w=arrays(float, 4, elements=st.floats(0, 1)), U=arrays(float, 4, elements=st.floats(-50, 50))
)
def test_mix_unmix_roundtrip(quad, w, U):
    np.testing.assert_allclose(quad.mix(quad.unmix(w)), w, atol=1e-9)
    np.testing.assert_allclose(quad.unmix(quad.mix(U)), U, atol=1e-9 * (1 + np.abs(U).max()))


def test_saturation_reports_rotors():
    w_sat, mask = THESIS.saturate([-0.1, 0.5, 1.2, 1.0])
    np.testing.assert_array_equal(w_sat, [0.0, 0.5, 1.0, 1.0])
    np.testing.assert_array_equal(mask, [True, False, True, False])
    w_sat, mask = THESIS.mix_saturated([400.0, 0, 0, 0])
    assert np.all(mask) and np.all(w_sat == 1.0)


def test_rk4_conserves_energy_and_momentum_torque_free():
    x = np.zeros(12)
    x[9:12] = [1.5, -0.8, 0.6]  # rad/s, tumbling with distinct inertias
    I = np.array([THESIS.params.Ix, THESIS.params.Iy, THESIS.params.Iz])
    quad = Quadrotor(THESIS.params.replace(Iy=12.0))  # asymmetric body: all couplings live
    I[1] = 12.0
    E0 = 0.5 * np.sum(I * x[9:12] ** 2)
    L0 = np.linalg.norm(I * x[9:12])
    w_free = np.zeros(4)  # no thrust, no torque: free fall and free rotation
    xs = x.copy()
    for _ in range(10_000):  # 10 s at 1 ms
        xs = quad.step(xs, w_free, 1e-3)
    omega = xs[9:12]
    assert abs(0.5 * np.sum(I * omega**2) - E0) / E0 < 1e-6
    assert abs(np.linalg.norm(I * omega) - L0) / L0 < 1e-6
    assert np.max(np.abs(omega - x[9:12])) > 0.1  # the rates really did change


def test_advance_matches_repeated_step():
    x0, w0 = THESIS.hover()
    x0[9] = 0.2
    d = np.tile([0.1, 0, -0.2, 0.01, 0, 0], (50, 1))
    out = np.empty((50, 12))
    n = THESIS.advance(x0, THESIS.unmix(w0), d, 1e-3, out)
    assert n == 50
    x = x0
    for k in range(50):
        x = THESIS.step(x, w0, 1e-3, d[k])
    np.testing.assert_allclose(out[-1], x, rtol=0, atol=1e-13)


def test_advance_stops_at_nonfinite():
    x0, w0 = THESIS.hover()
    d = np.zeros((10, 6))
    d[3, 0] = np.inf
    out = np.empty((10, 12))
    assert THESIS.advance(x0, THESIS.unmix(w0), d, 1e-3, out) == 3


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: THESIS.derivative(np.zeros(11), np.zeros(4)), r"x: expected shape \(12\)"),
        (lambda: THESIS.derivative(np.zeros(12), np.zeros(3)), r"w: expected shape \(4\)"),
        (
            lambda: THESIS.derivative(np.zeros(12), np.zeros(4), np.zeros(3)),
            r"d: expected shape \(6\)",
        ),
        (lambda: THESIS.derivative_u(np.zeros((12, 1)), np.zeros(4)), r"x: expected shape"),
        (lambda: THESIS.mix(np.zeros(5)), r"U: expected shape \(4\)"),
    ],
)
def test_wrong_shapes_name_expected_shape(call, message):
    with pytest.raises(ShapeError, match=message):
        call()


def test_nonfinite_state_rejected():
    x = np.zeros(12)
    x[2] = np.nan
    with pytest.raises(NonFiniteError, match="x"):
        THESIS.derivative(x, np.zeros(4))


def test_bad_step_and_params_type():
    with pytest.raises(ParameterError, match="dt"):
        THESIS.step(np.zeros(12), np.zeros(4), 0.0)
    with pytest.raises(ParameterError, match="QuadParams"):
        Quadrotor({"mass": 1.0})  # type: ignore[arg-type]


U_LIMITS = st.tuples(st.floats(0, 120), st.floats(-8, 8), st.floats(-8, 8), st.floats(-30, 30)).map(
    np.array
)


@settings(max_examples=200, deadline=None)
@given(U=U_LIMITS)
def test_prioritized_mixing_stays_in_limits_and_gives_up_yaw_first(U):
    w, sat = THESIS.mix_prioritized(U)
    assert np.all(w >= 0.0) and np.all(w <= 1.0)
    exact = THESIS.mix(U)
    if np.all((exact >= 0) & (exact <= 1)):
        np.testing.assert_array_equal(w, exact)
        assert not sat.any()
        return
    got = THESIS.unmix(w)
    no_yaw = THESIS.mix([U[0], U[1], U[2], 0.0])
    if np.all((no_yaw >= 0) & (no_yaw <= 1)):
        # Thrust, roll and pitch kept exactly; yaw scaled down, same sign.
        np.testing.assert_allclose(got[:3], U[:3], atol=1e-9)
        assert 0 <= got[3] / U[3] <= 1 + 1e-12
        # ... and by the least amount: a slightly larger yaw share would not fit.
        bigger = THESIS.mix([*U[:3], got[3] + 1e-6 * np.sign(U[3])])
        assert np.any((bigger < 0) | (bigger > 1))


def test_prioritized_mixing_example():
    # Hover thrust, a roll torque, and a yaw torque that needs rotor 1 above full command.
    U = np.array([78.4, 3.0, 0.0, 20.0])
    assert THESIS.mix(U)[0] > 1.0
    w, sat = THESIS.mix_prioritized(U)
    F, tx, ty, tz = THESIS.unmix(w)
    assert (F, tx, ty) == pytest.approx((78.4, 3.0, 0.0))
    # Rotor 1 ends exactly at its limit: 0.7 + α·20/(4·km) = 1.
    assert tz == pytest.approx(20.0 * 0.3 / (20.0 / (4 * 11.0)))
    assert w[0] == pytest.approx(1.0) and sat[0]
