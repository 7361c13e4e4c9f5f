"""Path references, path following and the path metrics (issue 13, deliverable 3)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmpc.control import PathFollower
from quadmpc.errors import ConfigError, ParameterError
from quadmpc.io.scenario import load_scenario
from quadmpc.model import QuadParams
from quadmpc.references import Circle, PolylinePath, advance, make_reference
from quadmpc.simulation.metrics import PlantRateMetrics

RECT = [[0, 0, 1], [4, 0, 1], [4, 2, 1], [0, 2, 1], [0, 0, 1]]


def test_straight_line_is_the_trapezoidal_profile():
    # rest to rest over L = 3 m at V = 1 m/s, a = 0.5 m/s²: V/a to accelerate, as long to
    # stop, and (L − V²/a)/V cruising, so L/V + V/a = 5 s in all
    ref = PolylinePath(waypoints=[[0, 0, 0], [3, 0, 0]], speed=1.0, max_acceleration=0.5)
    assert ref.length == pytest.approx(3.0, abs=1e-12)
    assert ref.duration == pytest.approx(5.0, abs=1e-4)
    r = ref.sample(np.array([1.0, 2.5, 4.0]))
    np.testing.assert_allclose(r.vel[:, 0], [0.5, 1.0, 0.5], atol=1e-3)
    np.testing.assert_allclose(r.pos[:, 0], [0.25, 1.5, 2.75], atol=1e-3)


def test_rectangle_geometry_and_limits():
    r_c, v, a, a_lat = 0.25, 1.0, 1.0, 1.0
    ref = PolylinePath(
        waypoints=RECT, speed=v, max_acceleration=a, lateral_acceleration=a_lat, corner_radius=r_c
    )
    # three rounded interior corners (the closed course starts and ends at rest, unrounded)
    assert ref.length == pytest.approx(12 - 6 * r_c + 3 * (math.pi / 2) * r_c, rel=1e-12)
    t = np.linspace(-1.0, ref.duration + 1.0, 40_001)
    s = ref.sample(t)
    speed = np.linalg.norm(s.vel, axis=1)
    assert speed.max() == pytest.approx(v, rel=1e-9)
    tangent = s.vel / np.maximum(speed, 1e-12)[:, None]
    along = np.sum(s.acc * tangent, axis=1)
    lateral = np.linalg.norm(s.acc - along[:, None] * tangent, axis=1)
    assert np.max(np.abs(along[speed > 1e-9])) <= a * (1 + 1e-9)
    assert lateral.max() <= a_lat * (1 + 1e-9)
    np.testing.assert_allclose(s.pos[0], RECT[0], atol=1e-12)  # at rest at both ends
    np.testing.assert_allclose(s.pos[-1], RECT[-1], atol=1e-12)
    assert speed[0] == speed[-1] == 0.0
    # the arcs pass the corners at r·(√2 − 1)
    for corner in RECT[1:4]:
        gap = np.min(np.linalg.norm(s.pos - corner, axis=1))
        assert gap == pytest.approx(r_c * (math.sqrt(2) - 1), abs=1e-3)


@settings(max_examples=30, deadline=None)
@given(t=st.lists(st.floats(-1.0, 30.0), min_size=1, max_size=20))
def test_velocity_is_the_derivative_of_position(t):
    ref = make_reference("path")
    t = np.array(t)
    h = 1e-6
    fd = (ref.sample(t + h).pos - ref.sample(t - h).pos) / (2 * h)
    np.testing.assert_allclose(ref.sample(t).vel, fd, atol=1e-5)


def test_projection_against_a_dense_sampling_and_time_inverse():
    ref = make_reference("path")
    rng = np.random.default_rng(3)
    points = rng.uniform([-1, -1, 0], [5, 3, 2], (100, 3))
    dense = ref.sample(np.linspace(0.0, ref.duration, 20_001)).pos  # about 0.6 mm apart
    brute = np.min(np.linalg.norm(points[:, None, :] - dense[None], axis=2), axis=1)
    s, dist = ref.project(points)
    np.testing.assert_allclose(dist, brute, atol=1e-3)
    assert np.all(dist <= brute + 1e-12)  # never farther than a sampled point
    np.testing.assert_allclose(ref.sample(ref.time_at(s)).pos - points, 0.0, atol=dist.max() + 1e-9)
    t = np.linspace(0.01, ref.duration - 0.01, 500)
    np.testing.assert_allclose(ref.time_at(ref.arc_length(t)), t, atol=1e-9)


def test_progress_is_monotone_and_does_not_jump_across_a_closed_course():
    ref = make_reference("path")  # closed: starts and ends at (0, 0, 1)
    t = np.linspace(0.0, ref.duration, 3000)
    pos = ref.sample(t).pos + np.array([0.0, 0.05, 0.0])
    s = advance(ref, pos, 0.0)
    assert s[0] < 0.1  # the start, not the end that lies at the same point
    assert np.all(np.diff(s) >= 0)
    assert s[-1] == pytest.approx(ref.length, abs=0.06)


def test_cross_track_and_progress_metrics_of_an_offset_flight():
    ref = PolylinePath(waypoints=[[0, 0, 1], [5, 0, 1]], speed=1.0)
    t = np.linspace(0.0, ref.duration, 2001)
    n = t.size
    x = np.zeros((n, 12))
    x[:, 0:3] = ref.sample(t).pos + np.array([0.0, 0.03, -0.04])  # 5 cm off the line
    acc = PlantRateMetrics(QuadParams.preset("thesis"), {}, step=False, path=ref)
    z4, z6 = np.zeros((n, 4)), np.zeros((n, 6))
    acc.add(t, x, x[:, 0:3], np.zeros(n), z4 + 500, z4 > 0, z6, z6, z4, None)
    m = acc.metrics()
    assert m["cross_track_rms"] == pytest.approx(0.05, rel=1e-9)
    assert m["cross_track_max"] == pytest.approx(0.05, rel=1e-9)
    assert m["path_progress"] == pytest.approx(1.0, abs=1e-9)
    assert m["progress_lag_max"] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(
    ("params", "field"),
    [
        ({"waypoints": [[0, 0, 0]]}, "waypoints"),
        ({"waypoints": [[0, 0, 0], [0, 0, 0]]}, "waypoints"),
        ({"speed": 0.0}, "speed"),
        ({"max_acceleration": -1.0}, "max_acceleration"),
        ({"lateral_acceleration": math.nan}, "lateral_acceleration"),
        ({"corner_radius": -0.1}, "corner_radius"),
    ],
)
def test_bad_path_parameters_name_their_field(params, field):
    with pytest.raises(ValueError, match=f"^{field}"):
        PolylinePath(**params)


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"reference.follow": "clock"}, "reference.follow"),
        ({"reference.lookahead": 0.0}, "reference.lookahead"),
        ({"reference.lookahead": "far"}, "reference.lookahead"),
        ({"reference.speed": -1.0}, "reference"),
        ({"reference": {"kind": "circle", "follow": "path"}}, "reference.follow"),
    ],
)
def test_bad_path_following_fields_are_one_line_errors_naming_the_field(overrides, field):
    with pytest.raises(ConfigError) as err:
        load_scenario("path-rectangle", overrides)
    message = str(err.value)
    assert message.startswith(f"{field}:") and "\n" not in message


def test_path_follower_needs_a_path_reference():
    scenario = load_scenario("path-rectangle")
    follower = scenario.make_controller()
    assert isinstance(follower, PathFollower)
    follower.reset(np.zeros(12))
    with pytest.raises(ParameterError, match=r"^reference: path following"):
        follower.update(0.0, np.zeros(12), Circle())


def _flight(follow, seed, duration, **more):
    overrides = {"reference.follow": follow, "seed": seed, "duration": duration, **more}
    return load_scenario("path-rectangle", overrides).run()


def test_on_schedule_path_following_is_time_tracking():
    # without wind the vehicle stays within the look-ahead of its reference point, so the
    # follower hands the controller the time-parameterised reference unchanged
    calm = {"disturbances": []}
    a, b = _flight("time", 1, 6.0, **calm), _flight("path", 1, 6.0, **calm)
    assert a.metrics["progress_lag_max"] < 0.1
    np.testing.assert_array_equal(a.x, b.x)


def test_path_following_cuts_the_cross_track_error_in_wind():
    # Acceptance (issue 13): over 5 seeds of turbulence, on the rectangle with the head-wind
    # gust before the first corner, the cross-track RMS error of path following is at least
    # 30 % below that of the same controller on the schedule (the first 8 s: the gust, the
    # corner and the recovery; README has the full course)
    rms = {
        follow: [_flight(follow, seed, 8.0).metrics["cross_track_rms"] for seed in range(1, 6)]
        for follow in ("time", "path")
    }
    assert np.mean(rms["path"]) <= 0.7 * np.mean(rms["time"]), rms
    assert all(p < t for p, t in zip(rms["path"], rms["time"], strict=True)), rms
