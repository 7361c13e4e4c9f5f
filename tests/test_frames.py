"""Attitude conversions and the 12-state bridge, against independent references."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from quadmpc import QuadParams, Quadrotor
from quadmpc.errors import NonFiniteError, ParameterError, ShapeError
from quadmpc.model import frames

QUAD = Quadrotor(QuadParams.preset("thesis"))


def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def project_R(phi, theta, psi):
    """The README convention, built by hand: R = Rz(ψ)·Ry(θ)·Rx(φ), body → world."""
    return rz(psi) @ ry(theta) @ rx(phi)


def hamilton(a, b):
    """Quaternion product, scalar first."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def axis_quat(axis, angle):
    """Scalar-first quaternion of a rotation by ``angle`` about a unit ``axis``."""
    return np.array([np.cos(angle / 2), *(np.sin(angle / 2) * np.asarray(axis, float))])


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


# Away from gimbal lock, where the ZYX angles are unique.
regular_euler = st.tuples(
    st.floats(-np.pi + 1e-6, np.pi - 1e-6),
    st.floats(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3),
    st.floats(-np.pi + 1e-6, np.pi - 1e-6),
).map(np.array)
any_euler = arrays(float, 3, elements=st.floats(-10.0, 10.0))
vec3 = arrays(float, 3, elements=st.floats(-20.0, 20.0))


# -- the convention itself ------------------------------------------------------------------
@settings(max_examples=100, deadline=None)
@given(eta=any_euler)
def test_matrix_is_rz_ry_rx(eta):
    np.testing.assert_allclose(frames.euler_to_matrix(eta), project_R(*eta), atol=1e-14)


@settings(max_examples=50, deadline=None)
@given(eta=any_euler, F=st.floats(0.0, 200.0))
def test_thrust_direction_is_the_plants(eta, F):
    """The plant accelerates along R·e3 (2.7–2.9, corrected): the same R as here."""
    x = np.zeros(12)
    x[6:9] = eta
    acc = QUAD.derivative_u(x, [F, 0, 0, 0])[3:6]
    expected = F / QUAD.params.mass * frames.euler_to_matrix(eta)[:, 2]
    expected[2] -= QUAD.params.g
    np.testing.assert_allclose(acc, expected, atol=1e-12)


def test_sign_checks():
    ez = np.array([0.0, 0.0, 1.0])
    # Positive pitch tilts the thrust towards +x, positive roll towards −y.
    thrust = frames.euler_to_matrix([0.0, 0.2, 0.0]) @ ez
    assert thrust[0] > 0 and thrust[1] == 0
    thrust = frames.euler_to_matrix([0.2, 0.0, 0.0]) @ ez
    assert thrust[1] < 0 and thrust[0] == 0
    # Positive yaw turns the nose (body x) from +x towards +y.
    nose = frames.euler_to_matrix([0.0, 0.0, 0.3]) @ [1.0, 0.0, 0.0]
    np.testing.assert_allclose(nose, [np.cos(0.3), np.sin(0.3), 0.0], atol=1e-15)


def test_known_quaternions_both_orders():
    h = np.sqrt(0.5)
    for eta, wxyz in [
        ([0, 0, np.pi / 2], [h, 0, 0, h]),  # yaw 90° about +z
        ([0, np.pi / 2 - 1e-12, 0], [h, 0, h, 0]),  # pitch ≈ 90° about +y
        ([np.pi / 3, 0, 0], [np.cos(np.pi / 6), np.sin(np.pi / 6), 0, 0]),  # roll 60°
        ([0, 0, 0], [1, 0, 0, 0]),
    ]:
        np.testing.assert_allclose(frames.euler_to_quaternion(eta), wxyz, atol=1e-12)
        np.testing.assert_allclose(
            frames.euler_to_quaternion(eta, scalar_first=False), np.roll(wxyz, -1), atol=1e-12
        )


@settings(max_examples=100, deadline=None)
@given(eta=any_euler)
def test_quaternion_is_the_composition_of_the_three_rotations(eta):
    """q = q_z(ψ) ⊗ q_y(θ) ⊗ q_x(φ), built with a hand-written Hamilton product."""
    phi, theta, psi = eta
    ref = hamilton(
        hamilton(axis_quat([0, 0, 1], psi), axis_quat([0, 1, 0], theta)),
        axis_quat([1, 0, 0], phi),
    )
    ref = ref if ref[0] >= 0 else -ref
    got = frames.euler_to_quaternion(eta)
    assert got[0] >= 0  # canonical
    np.testing.assert_allclose(got, ref, atol=1e-12)
    np.testing.assert_allclose(frames.quaternion_to_matrix(got), project_R(*eta), atol=1e-12)


# -- round trips ----------------------------------------------------------------------------
@settings(max_examples=100, deadline=None)
@given(eta=regular_euler)
def test_euler_round_trips_away_from_gimbal_lock(eta):
    np.testing.assert_allclose(frames.matrix_to_euler(frames.euler_to_matrix(eta)), eta, atol=1e-9)
    for first in (True, False):
        q = frames.euler_to_quaternion(eta, scalar_first=first)
        np.testing.assert_allclose(
            frames.quaternion_to_euler(q, scalar_first=first), eta, atol=1e-9
        )


@settings(max_examples=100, deadline=None)
@given(eta=any_euler)
def test_rotation_round_trips_for_any_angles(eta):
    """Angles outside the principal ranges come back wrapped, the rotation unchanged."""
    R = project_R(*eta)
    back = frames.matrix_to_euler(R)
    assert -np.pi / 2 <= back[1] <= np.pi / 2
    assert np.all(np.abs(back[[0, 2]]) <= np.pi)
    np.testing.assert_allclose(project_R(*back), R, atol=1e-9)
    q = frames.matrix_to_quaternion(R)
    np.testing.assert_allclose(frames.quaternion_to_matrix(q), R, atol=1e-12)


def test_vectorised_over_leading_dimensions():
    rng = np.random.default_rng(3)
    eta = rng.uniform(-1.2, 1.2, size=(2, 5, 3))
    R = frames.euler_to_matrix(eta)
    q = frames.euler_to_quaternion(eta, scalar_first=False)
    assert R.shape == (2, 5, 3, 3) and q.shape == (2, 5, 4)
    for i in range(2):
        for j in range(5):
            np.testing.assert_allclose(R[i, j], project_R(*eta[i, j]), atol=1e-14)
    np.testing.assert_allclose(frames.quaternion_to_euler(q, scalar_first=False), eta, atol=1e-12)
    np.testing.assert_allclose(frames.matrix_to_euler(R), eta, atol=1e-12)


# -- gimbal lock ----------------------------------------------------------------------------
@pytest.mark.parametrize(("theta", "combo"), [(np.pi / 2, -1.0), (-np.pi / 2, 1.0)])
def test_gimbal_lock_puts_the_rotation_in_psi(theta, combo):
    phi, psi = 0.3, 0.7
    R = project_R(phi, theta, psi)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning leaks out
        back = frames.matrix_to_euler(R)
        back_q = frames.quaternion_to_euler(frames.matrix_to_quaternion(R))
    for b in (back, back_q):
        assert b[0] == 0.0
        assert b[1] == pytest.approx(theta, abs=1e-7)
        # Only ψ ∓ φ is defined there: ψ − φ at θ = +π/2, ψ + φ at θ = −π/2.
        assert wrap(b[2] - (psi + combo * phi)) == pytest.approx(0.0, abs=1e-7)
        np.testing.assert_allclose(project_R(*b), R, atol=1e-7)


@pytest.mark.parametrize("theta", [np.pi / 2, -np.pi / 2])
def test_euler_rate_map_refused_at_gimbal_lock(theta):
    with pytest.raises(ParameterError, match="gimbal lock"):
        frames.euler_rates([0.1, theta, 0.2], [0.1, 0.2, 0.3])
    with pytest.raises(ParameterError, match="gimbal lock"):
        frames.body_rates([[0.0, 0.0, 0.0], [0.1, theta, 0.2]], np.ones((2, 3)))


# -- body rates and Euler rates (2.28) ------------------------------------------------------
@settings(max_examples=100, deadline=None)
@given(eta=regular_euler, omega=vec3)
def test_euler_rates_give_the_body_rates_of_the_rotation(eta, omega):
    """Independent check: Rᵀ·Ṙ = [ω]× with Ṙ by central differences along η̇ = W·ω."""
    eta_dot = frames.euler_rates(eta, omega)
    h = 1e-6
    dR = (project_R(*(eta + h * eta_dot)) - project_R(*(eta - h * eta_dot))) / (2 * h)
    skew = project_R(*eta).T @ dR
    np.testing.assert_allclose(skew, -skew.T, atol=1e-6 * (1 + np.abs(eta_dot).max()))
    got = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
    np.testing.assert_allclose(got, omega, atol=1e-5 * (1 + np.abs(eta_dot).max()))


@settings(max_examples=100, deadline=None)
@given(eta=regular_euler, omega=vec3)
def test_euler_rates_are_the_plants_kinematics_and_invert(eta, omega):
    x = np.zeros(12)
    x[6:9], x[9:12] = eta, omega
    np.testing.assert_allclose(
        frames.euler_rates(eta, omega), QUAD.derivative(x, np.zeros(4))[6:9], rtol=1e-14
    )
    rates = frames.euler_rates(eta, omega)
    np.testing.assert_allclose(
        frames.body_rates(eta, rates), omega, atol=1e-9 * (1 + np.abs(rates).max())
    )


def test_euler_rates_at_level_attitude_are_the_body_rates():
    np.testing.assert_allclose(frames.euler_rates([0, 0, 1.0], [0.1, 0.2, 0.3]), [0.1, 0.2, 0.3])


# -- the 12-state bridge --------------------------------------------------------------------
@settings(max_examples=100, deadline=None)
@given(pos=vec3, vel=vec3, eta=regular_euler, omega=vec3, first=st.booleans())
def test_state_round_trip_world_velocity(pos, vel, eta, omega, first):
    x = np.concatenate([pos, vel, eta, omega])
    rb = frames.state_to_rigid_body(x, scalar_first=first)
    np.testing.assert_allclose(rb.position, pos)
    np.testing.assert_allclose(rb.velocity, vel)
    np.testing.assert_allclose(rb.body_rates, omega)
    np.testing.assert_allclose(
        frames.quaternion_to_matrix(rb.quaternion, scalar_first=first),
        project_R(*eta),
        atol=1e-12,
    )
    back = frames.state_from_rigid_body(*rb, scalar_first=first)
    np.testing.assert_allclose(back, x, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(vel=vec3, eta=any_euler)
def test_body_frame_velocity_is_rotated(vel, eta):
    R = project_R(*eta)
    x = np.zeros(12)
    x[3:6], x[6:9] = vel, eta
    rb = frames.state_to_rigid_body(x, velocity_frame="body")
    np.testing.assert_allclose(rb.velocity, R.T @ vel, atol=1e-12)
    back = frames.state_from_rigid_body(
        rb.position, rb.velocity, rb.quaternion, rb.body_rates, velocity_frame="body"
    )
    np.testing.assert_allclose(back[3:6], vel, atol=1e-11)
    np.testing.assert_allclose(project_R(*back[6:9]), R, atol=1e-9)


def test_state_from_rigid_body_batched_and_known_values():
    h = np.sqrt(0.5)
    q = np.array([[1.0, 0, 0, 0], [h, 0, 0, h]])  # level; yawed 90°
    v_body = np.array([[1.0, 0, 0], [1.0, 0, 0]])  # flying forward
    x = frames.state_from_rigid_body(
        np.zeros((2, 3)), v_body, q, np.zeros((2, 3)), velocity_frame="body"
    )
    assert x.shape == (2, 12)
    np.testing.assert_allclose(x[:, 3:6], [[1, 0, 0], [0, 1, 0]], atol=1e-15)
    np.testing.assert_allclose(x[:, 6:9], [[0, 0, 0], [0, 0, np.pi / 2]], atol=1e-15)


# -- non-unit quaternions, bad matrices, bad input ------------------------------------------
def test_non_unit_quaternion_refused_or_normalised_on_request():
    q = np.array([2.0, 0.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match="quaternion: not a unit quaternion"):
        frames.quaternion_to_euler(q)
    np.testing.assert_allclose(frames.quaternion_to_euler(q, normalize=True), [0, 0, 0])
    # Rounding-level deviations (float32 storage) are accepted and renormalised.
    q32 = frames.euler_to_quaternion([0.1, 0.2, 0.3]).astype(np.float32).astype(float)
    np.testing.assert_allclose(frames.quaternion_to_euler(q32), [0.1, 0.2, 0.3], atol=1e-6)
    with pytest.raises(ParameterError, match="zero quaternion"):
        frames.quaternion_to_matrix(np.zeros(4), normalize=True)
    with pytest.raises(ParameterError, match="quaternion"):
        frames.state_from_rigid_body(np.zeros(3), np.zeros(3), [0, 0, 0, 3.0], np.zeros(3))


def test_scalar_order_matters():
    """A scalar-last quaternion read as scalar-first is a different rotation."""
    q_last = frames.euler_to_quaternion([0.0, 0.0, 0.5], scalar_first=False)
    np.testing.assert_allclose(frames.quaternion_to_euler(q_last, scalar_first=False)[2], 0.5)
    assert not np.allclose(frames.quaternion_to_euler(q_last, scalar_first=True), [0, 0, 0.5])


def test_bad_rotation_matrices_refused():
    with pytest.raises(ParameterError, match="R: not orthonormal"):
        frames.matrix_to_euler(2 * np.eye(3))
    with pytest.raises(ParameterError, match="R: determinant"):
        frames.matrix_to_quaternion(np.diag([1.0, 1.0, -1.0]))


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        (
            lambda: frames.euler_to_matrix(np.zeros(4)),
            ShapeError,
            r"euler: expected shape \(\.\.\., 3\)",
        ),
        (
            lambda: frames.matrix_to_euler(np.eye(4)),
            ShapeError,
            r"R: expected shape \(\.\.\., 3, 3\)",
        ),
        (lambda: frames.quaternion_to_euler(np.ones(3)), ShapeError, r"quaternion: expected"),
        (lambda: frames.euler_to_quaternion([np.nan, 0, 0]), NonFiniteError, "euler"),
        (lambda: frames.quaternion_to_matrix([1, 0, np.inf, 0]), NonFiniteError, "quaternion"),
        (lambda: frames.euler_rates(np.zeros(3), np.zeros(2)), ShapeError, "body_rates"),
        (lambda: frames.euler_rates(np.zeros(3), np.zeros((2, 3))), ShapeError, "shapes differ"),
        (lambda: frames.body_rates(np.zeros(3), [0, np.nan, 0]), NonFiniteError, "euler_rates"),
        (lambda: frames.state_to_rigid_body(np.zeros(11)), ShapeError, r"x: expected shape"),
        (
            lambda: frames.state_from_rigid_body(
                np.zeros((2, 3)), np.zeros(3), [1, 0, 0, 0], np.zeros(3)
            ),
            ShapeError,
            "position: leading shape",
        ),
        (
            lambda: frames.state_from_rigid_body(
                np.zeros(3), [0, np.nan, 0], [1, 0, 0, 0], np.zeros(3)
            ),
            NonFiniteError,
            "velocity",
        ),
        (
            lambda: frames.state_to_rigid_body(np.zeros(12), velocity_frame="ned"),
            ParameterError,
            "velocity_frame",
        ),
    ],
)
def test_errors_name_the_argument(call, error, message):
    with pytest.raises(error, match=message):
        call()


@settings(max_examples=200, deadline=None)
@given(st.floats(-1e4, 1e4))
def test_wrap_angle_is_the_same_direction_in_minus_pi_to_pi(a):
    from quadmpc.model import wrap_angle

    w = wrap_angle(np.array([a]))[0]
    assert -np.pi <= w < np.pi
    tol = 1e-12 * max(1.0, abs(a))
    assert abs(np.cos(w) - np.cos(a)) <= tol and abs(np.sin(w) - np.sin(a)) <= tol
    assert abs(abs(w) - abs(np.angle(np.exp(1j * a)))) <= tol or abs(abs(w) - np.pi) <= tol
