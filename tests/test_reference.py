"""Trajectory references: analytic derivatives, continuity, start at rest, validation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmpc.errors import NonFiniteError, ParameterError, ShapeError
from quadmpc.model import QuadParams, Quadrotor
from quadmpc.model.frames import euler_rates
from quadmpc.references import (
    REFERENCE_KINDS,
    Circle,
    FigureEight,
    FunctionReference,
    Helix,
    PseudoSine,
    ReferenceSample,
    Step,
    Waypoints,
    make_reference,
    state_on_reference,
)

# Every smooth kind, with its tangent-yaw variant where there is one.
SMOOTH = {
    "pseudo-sine": PseudoSine(),
    "circle": Circle(),
    "circle-tangent-cw": Circle(heading="tangent", clockwise=True, phase=1.0),
    "helix-tangent": Helix(heading="tangent"),
    "figure-eight": FigureEight(),
    "figure-eight-tangent": FigureEight(heading="tangent", amplitude=(2.0, 0.5)),
    "figure-eight-tangent-cw": FigureEight(heading="tangent", clockwise=True),
    "waypoints": Waypoints(yaw=[0.0, 0.5, 0.5, -1.0, 0.0, 2.0]),
}
H = 1e-5  # central-difference step (s)


def _central(ref, t):
    plus, minus = ref.sample(t + H), ref.sample(t - H)
    return (
        (plus.pos - minus.pos) / (2 * H),
        (plus.vel - minus.vel) / (2 * H),
        (plus.yaw - minus.yaw) / (2 * H),
    )


@pytest.mark.parametrize("name", list(SMOOTH))
@settings(max_examples=25, deadline=None)
@given(t=st.lists(st.floats(-2.0, 80.0), min_size=1, max_size=20))
def test_analytic_derivatives_match_central_differences(name, t):
    # Truncation error h²/6·|jerk'| ≲ 1e-11; where the jerk jumps (phase boundaries) the
    # difference of vel is off by at most h·|Δjerk| ≈ 1e-5·0.3, hence 5e-6 on the acceleration.
    ref = SMOOTH[name]
    t = np.array(t)
    r = ref.sample(t)
    vel, acc, yaw_rate = _central(ref, t)
    np.testing.assert_allclose(r.vel, vel, rtol=0, atol=1e-8)
    np.testing.assert_allclose(r.acc, acc, rtol=0, atol=5e-6)
    np.testing.assert_allclose(r.yaw_rate, yaw_rate, rtol=0, atol=1e-7)


def test_dense_grid_has_no_jumps_in_yaw():
    # Unwrapped yaw: over a fine grid consecutive samples differ by at most max|rate|·dt.
    t = np.linspace(0.0, 100.0, 200_001)
    for ref in SMOOTH.values():
        r = ref.sample(t)
        assert np.max(np.abs(np.diff(r.yaw))) <= np.max(np.abs(r.yaw_rate)) * 5e-4 * 1.001 + 1e-15


@pytest.mark.parametrize(
    ("ref", "boundaries"),
    [
        (Circle(climb_time=4.0, entry_time=3.0), [4.0, 7.0]),
        (Helix(climb_time=2.0, entry_time=6.0, climb_rate=0.2), [2.0, 8.0]),
        (FigureEight(climb_time=5.0, entry_time=5.0), [5.0, 10.0]),
        (PseudoSine(climb_time=4.0, ramp_time=9.0), [4.0, 9.0]),
        (
            Waypoints(waypoints=[[0, 0, 0], [1, 0, 1], [1, 2, 1], [0, 0, 0]], durations=[2, 3, 4]),
            [2.0, 5.0, 9.0],
        ),
    ],
)
def test_pos_vel_acc_continuous_at_phase_boundaries(ref, boundaries):
    eps = 1e-9
    for tb in boundaries:
        before, after = ref.sample(tb - eps), ref.sample(tb + eps)
        for field, tol in (("pos", 1e-8), ("vel", 1e-8), ("acc", 1e-7), ("yaw", 1e-8)):
            np.testing.assert_allclose(
                getattr(after, field), getattr(before, field), rtol=0, atol=tol, err_msg=field
            )


def test_circle_phases_reach_their_targets():
    ref = Circle(
        center=(1.0, -2.0, 2.5),
        radius=2.0,
        period=16.0,
        phase=math.pi / 2,
        start_z=0.5,
        climb_time=4.0,
        entry_time=3.0,
    )
    np.testing.assert_allclose(ref.initial_position, [1.0, 0.0, 0.5], atol=1e-12)
    r = ref.sample([4.0, 100.0])
    np.testing.assert_allclose(r.pos[0], [1.0, 0.0, 2.5], atol=1e-12)  # top of the climb
    np.testing.assert_allclose(r.vel[0], 0.0, atol=1e-12)
    # once entered: on the circle at altitude, speed R·ω, centripetal acceleration R·ω²
    omega = 2 * math.pi / 16.0
    np.testing.assert_allclose(np.hypot(r.pos[1, 0] - 1.0, r.pos[1, 1] + 2.0), 2.0, rtol=1e-12)
    assert r.pos[1, 2] == pytest.approx(2.5, abs=1e-12)
    assert np.linalg.norm(r.vel[1]) == pytest.approx(2.0 * omega, rel=1e-12)
    assert np.linalg.norm(r.acc[1]) == pytest.approx(2.0 * omega**2, rel=1e-12)
    # phase after entry: θ = ω·(t − climb − entry/2); counter-clockwise from π/2
    theta = math.pi / 2 + omega * (100.0 - 4.0 - 1.5)
    np.testing.assert_allclose(r.pos[1, :2], [1 + 2 * math.cos(theta), -2 + 2 * math.sin(theta)])


def test_helix_climbs_at_its_rate_and_tangent_yaw_follows_velocity():
    ref = Helix(heading="tangent", climb_rate=0.1, clockwise=True)
    t = np.array([20.0, 35.0])
    r = ref.sample(t)
    np.testing.assert_allclose(r.vel[:, 2], 0.1, rtol=1e-12)
    assert r.pos[1, 2] - r.pos[0, 2] == pytest.approx(1.5, rel=1e-12)
    heading = np.arctan2(r.vel[:, 1], r.vel[:, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (r.yaw - heading))), 0.0, atol=1e-12)
    np.testing.assert_allclose(r.yaw_rate, -2 * math.pi / 20.0, rtol=1e-12)  # clockwise


def test_figure_eight_shape_and_tangent_yaw():
    ref = FigureEight(amplitude=(2.0, 1.0), period=10.0, heading="tangent", center=(0, 0, 1))
    r = ref.sample(np.linspace(10.0, 30.0, 2001))  # two full loops after climb and entry
    x, y = r.pos[:, 0], r.pos[:, 1]
    sin_theta = x / 2.0  # x = A_x·sin θ, y = A_y·sin 2θ = 2·A_y·sin θ·cos θ
    np.testing.assert_allclose(
        np.abs(y), np.abs(2 * sin_theta) * np.sqrt(np.clip(1 - sin_theta**2, 0, 1)), atol=1e-9
    )
    np.testing.assert_allclose(r.pos[:, 2], 1.0, atol=1e-12)
    assert x.max() == pytest.approx(2.0, abs=1e-3) and x.min() == pytest.approx(-2.0, abs=1e-3)
    fast = np.linalg.norm(r.vel[:, :2], axis=1) > 1e-6
    heading = np.arctan2(r.vel[fast, 1], r.vel[fast, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (r.yaw[fast] - heading))), 0, atol=1e-9)
    assert np.ptp(r.yaw) < 2 * math.pi  # periodic, not winding up


@pytest.mark.parametrize("name", ["pseudo-sine", "circle", "helix", "figure-eight", "waypoints"])
def test_smooth_kinds_start_at_rest_at_their_initial_position(name):
    ref = make_reference(name)
    r = ref.sample(0.0)
    np.testing.assert_allclose(r.pos[0], ref.initial_position, atol=0)
    np.testing.assert_allclose(r.vel, 0.0, atol=1e-15)
    np.testing.assert_allclose(r.acc, 0.0, atol=1e-15)
    assert r.yaw_rate[0] == 0.0
    # the reference holds still before t = 0 (the simulator may start early)
    np.testing.assert_allclose(ref.sample(-1.0).pos[0], ref.initial_position, atol=1e-15)


def test_default_speeds_and_accelerations_suit_the_thesis_vehicle():
    # ≲ 1 m/s, well inside the ±10° tilt limit (g·tan 10° = 1.73 m/s²) and, over a minute
    # (the helix climbs on for ever: 1 m + 0.05 m/s), inside the z range of Table 3.3.
    t = np.linspace(0.0, 60.0, 12_001)
    for kind in REFERENCE_KINDS:
        r = make_reference(kind).sample(t)
        assert np.linalg.norm(r.vel, axis=1).max() < 1.0, kind
        assert np.linalg.norm(r.acc[:, :2], axis=1).max() < 9.8 * math.tan(math.radians(3)), kind
        assert np.all((r.pos[:, 2] >= -1.0) & (r.pos[:, 2] <= 4.0)), kind  # Table 3.3


def test_pseudo_sine_is_the_documented_formula_after_the_fade_in():
    ref = PseudoSine(
        start=(1.0, 2.0, 0.0),
        start_yaw=0.3,
        altitude=1.5,
        amplitude=(1.0, 0.5, 0.2, 0.1),
        period=(20.0, 10.0, 5.0, 8.0),
        phase=(0.1, 0.2, 0.3, 0.4),
        ramp_time=6.0,
    )
    t = np.array([6.0, 13.7])
    r = ref.sample(t)
    w = 2 * np.pi / np.array([20.0, 10.0, 5.0, 8.0])
    g = np.array([1.0, 0.5, 0.2, 0.1]) * np.sin(np.outer(t, w) + np.array([0.1, 0.2, 0.3, 0.4]))
    np.testing.assert_allclose(r.pos, [1.0, 2.0, 1.5] + g[:, :3], atol=1e-12)
    np.testing.assert_allclose(r.yaw, 0.3 + g[:, 3], atol=1e-12)
    np.testing.assert_allclose(r.acc[:, :3], -(w[:3] ** 2) * g[:, :3], atol=1e-12)


def test_step_values_and_times():
    ref = Step(
        start=(0.0, 1.0, 0.0),
        start_yaw=0.1,
        target=(2.0, -1.0, 3.0),
        target_yaw=0.5,
        time=[1.0, 2.0, 3.0, 4.0],
    )
    r = ref.sample([0.0, 0.999, 1.0, 2.5, 3.0, 4.0, 10.0])
    np.testing.assert_array_equal(r.pos[:, 0], [0, 0, 2, 2, 2, 2, 2])
    np.testing.assert_array_equal(r.pos[:, 1], [1, 1, 1, -1, -1, -1, -1])
    np.testing.assert_array_equal(r.pos[:, 2], [0, 0, 0, 0, 3, 3, 3])
    np.testing.assert_array_equal(r.yaw, [0.1, 0.1, 0.1, 0.1, 0.1, 0.5, 0.5])
    for field in ("vel", "acc", "yaw_rate"):
        np.testing.assert_array_equal(getattr(r, field), 0.0)
    np.testing.assert_array_equal(ref.initial_position, [0.0, 1.0, 0.0])
    assert ref.initial_yaw == 0.1


def test_step_defaults_and_setpoint_list():
    r = Step().sample([0.5, 1.0])
    np.testing.assert_array_equal(r.pos, [[0, 0, 0], [1, 1, 1]])
    np.testing.assert_array_equal(r.yaw, [0.0, 0.0])
    ref = Step(start=(0, 0, 1), setpoints=[(2.0, (1, 0, 1), 0.0), (5.0, (1, 1, 2), 0.7)])
    r = ref.sample([1.9, 2.0, 4.9, 5.0, 50.0])
    np.testing.assert_array_equal(r.pos, [[0, 0, 1], [1, 0, 1], [1, 0, 1], [1, 1, 2], [1, 1, 2]])
    np.testing.assert_array_equal(r.yaw, [0, 0, 0, 0.7, 0.7])


def test_waypoints_pass_through_points_at_rest_at_the_knots():
    points = [[0, 0, 0], [0, 0, 1], [2, 0, 1]]
    ref = Waypoints(waypoints=points, yaw=[0.0, 0.0, 1.0], max_speed=0.5, min_duration=1.0)
    # derived durations: 1.875·1/0.5 = 3.75 s, 1.875·2/0.5 = 7.5 s
    assert ref.duration == pytest.approx(11.25)
    r = ref.sample([0.0, 3.75, 11.25, 20.0])
    np.testing.assert_allclose(r.pos, [points[0], points[1], points[2], points[2]], atol=1e-12)
    np.testing.assert_allclose(r.vel, 0.0, atol=1e-12)
    np.testing.assert_allclose(r.yaw, [0, 0, 1, 1], atol=1e-12)
    mid = ref.sample(3.75 + 7.5 / 2)  # peak speed in the middle of a quintic segment
    assert np.linalg.norm(mid.vel) == pytest.approx(0.5, rel=1e-12)
    np.testing.assert_allclose(mid.pos[0], [1.0, 0.0, 1.0], atol=1e-12)


@pytest.mark.parametrize("kind", list(REFERENCE_KINDS))
def test_vectorized_sample_equals_individual_samples(kind):
    ref = make_reference(kind)
    t = np.linspace(-1.0, 70.0, 37)
    r = ref.sample(t)
    assert isinstance(r, ReferenceSample)
    assert r.t.shape == r.yaw.shape == r.yaw_rate.shape == (37,)
    assert r.pos.shape == r.vel.shape == r.acc.shape == (37, 3)
    for k, tk in enumerate(t):
        one = ref.sample(tk)
        assert one.pos.shape == (1, 3) and one.yaw.shape == (1,)
        for field in ("pos", "vel", "acc", "yaw", "yaw_rate"):
            np.testing.assert_array_equal(getattr(one, field)[0], getattr(r, field)[k])


def test_describe_is_one_line_naming_the_kind():
    for kind in REFERENCE_KINDS:
        text = make_reference(kind).describe()
        assert text.startswith(kind + ":") and "\n" not in text


@pytest.mark.parametrize(
    ("kind", "params", "error", "name"),
    [
        ("circle", {"radius": -1.0}, ParameterError, "radius"),
        ("circle", {"period": 0.0}, ParameterError, "period"),
        ("helix", {"entry_time": -2.0}, ParameterError, "entry_time"),
        ("circle", {"center": (0.0, 0.0)}, ShapeError, "center"),
        ("circle", {"phase": math.nan}, NonFiniteError, "phase"),
        ("circle", {"heading": "north"}, ParameterError, "heading"),
        ("circle", {"clockwise": "yes"}, ParameterError, "clockwise"),
        ("figure-eight", {"amplitude": (1.0, -0.5)}, ParameterError, "amplitude"),
        ("pseudo-sine", {"period": (20.0, 30.0, -1.0, 20.0)}, ParameterError, "period"),
        ("pseudo-sine", {"amplitude": (1.0, 1.0, 0.2)}, ShapeError, "amplitude"),
        ("pseudo-sine", {"ramp_time": math.nan}, ParameterError, "ramp_time"),
        ("step", {"start": (0.0, 1.0)}, ShapeError, "start"),
        ("step", {"target": (0.0, math.nan, 1.0)}, NonFiniteError, "target"),
        ("step", {"time": (1.0, 2.0)}, ShapeError, "time"),
        ("step", {"setpoints": [(1.0, (0, 0, 1), 0.0)], "time": 2.0}, ParameterError, "setpoints"),
        (
            "step",
            {"setpoints": [(2.0, (0, 0, 1), 0), (1.0, (0, 0, 2), 0)]},
            ParameterError,
            "strictly increasing",
        ),
        ("step", {"setpoints": [(1.0, (0, 0), 0.0)]}, ShapeError, r"setpoints\[0\].position"),
        ("step", {"setpoints": [(1.0, (0, 0, 1))]}, ParameterError, r"setpoints\[0\]"),
        ("step", {"setpoints": 3.0}, ParameterError, "setpoints: expected a non-empty list"),
        ("step", {"setpoints": []}, ParameterError, "setpoints: expected a non-empty list"),
        ("waypoints", {"waypoints": [[0, 0, 0]]}, ParameterError, "waypoints"),
        ("waypoints", {"waypoints": [[0, 0], [1, 1]]}, ShapeError, "waypoints"),
        (
            "waypoints",
            {"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": [0.0]},
            ParameterError,
            "durations",
        ),
        ("waypoints", {"waypoints": [[0, 0, 0], [1, 0, 0]], "yaw": [0.0]}, ShapeError, "yaw"),
        ("waypoints", {"max_speed": -0.5}, ParameterError, "max_speed"),
        ("spiral", {}, ParameterError, "unknown reference kind 'spiral'"),
        ("circle", {"radus": 1.0}, ParameterError, "unknown parameter.*radus.*allowed.*radius"),
    ],
)
def test_bad_parameters_raise_naming_the_parameter(kind, params, error, name):
    with pytest.raises(error, match=name):
        make_reference(kind, **params)


@settings(max_examples=30, deadline=None)
@given(
    value=st.one_of(
        st.floats(allow_nan=True, allow_infinity=True).filter(lambda v: not v > 0 or v == math.inf),
        st.sampled_from(["", "one", None, [1.0], {}]),
    )
)
def test_any_non_positive_or_non_numeric_radius_is_rejected(value):
    with pytest.raises(ParameterError, match="radius"):
        Circle(radius=value)


def test_sample_rejects_bad_times():
    ref = Circle()
    with pytest.raises(ShapeError, match="t"):
        ref.sample(np.zeros((2, 2)))
    with pytest.raises(NonFiniteError, match="t"):
        ref.sample([0.0, math.nan])


# -- the vehicle's state on a reference (differential flatness) -----------------------------
DRAG_VEHICLE = QuadParams.preset("thesis").replace(drag=(0.4, 0.6, 0.8))


@pytest.mark.parametrize("name", ["circle-tangent-cw", "figure-eight-tangent", "pseudo-sine"])
def test_state_on_reference_flies_the_reference(name):
    """The flat state with the thrust ``m·‖a + g·e3 + (c/m)·v‖`` gives the reference's
    acceleration in the plant's equations (2.7–2.9, drag included), and its body rates turn
    the Euler angles as the state itself moves along the reference (2.28)."""
    ref, vehicle = SMOOTH[name], DRAG_VEHICLE
    t = np.linspace(6.0, 30.0, 9)
    x = state_on_reference(ref, t, vehicle)
    s = ref.sample(t)
    np.testing.assert_allclose(x[:, 0:3], s.pos)
    np.testing.assert_allclose(x[:, 3:6], s.vel)
    np.testing.assert_allclose(x[:, 8], s.yaw)
    specific = s.acc + np.array(vehicle.drag) / vehicle.mass * s.vel + [0.0, 0.0, vehicle.g]
    quad = Quadrotor(vehicle)
    for k in range(t.size):
        thrust = vehicle.mass * np.linalg.norm(specific[k])
        dx = quad.derivative_u(x[k], [thrust, 0.0, 0.0, 0.0])
        np.testing.assert_allclose(dx[3:6], s.acc[k], atol=1e-12)
    h = 1e-4
    change = state_on_reference(ref, t + h, vehicle) - state_on_reference(ref, t - h, vehicle)
    np.testing.assert_allclose(
        euler_rates(x[:, 6:9], x[:, 9:12]), change[:, 6:9] / (2 * h), rtol=0, atol=1e-6
    )


def test_state_on_reference_at_rest_and_its_shapes():
    ref = Circle()  # at rest at its start point: level, no rates
    x = state_on_reference(ref, 0.0, QuadParams.preset("thesis"))
    assert x.shape == (12,)
    np.testing.assert_allclose(x[0:3], ref.initial_position)
    np.testing.assert_allclose(x[3:], 0.0, atol=1e-9)
    assert state_on_reference(ref, [1.0, 2.0], QuadParams.preset("thesis")).shape == (2, 12)


def test_state_on_reference_refuses_free_fall():
    g = QuadParams.preset("thesis").g
    falling = FunctionReference(
        lambda t: np.column_stack([0 * t, 0 * t, -0.5 * g * t**2]),
        velocity=lambda t: np.column_stack([0 * t, 0 * t, -g * t]),
        acceleration=lambda t: np.tile([0.0, 0.0, -g], (t.size, 1)),
    )
    with pytest.raises(ParameterError, match="free fall at t = 0"):
        state_on_reference(falling, 0.0, QuadParams.preset("thesis"))
