"""Scenario schema: presets, overrides, units, and errors that name the field."""

import math
import re

import pytest

import quadmpc
from quadmpc.errors import ConfigError
from quadmpc.io.scenario import load_scenario, scenario_from_dict


def test_presets_load_and_are_described():
    names = [s["name"] for s in quadmpc.list_scenarios()]
    assert len(names) == len(set(names)) >= 16
    for s in quadmpc.list_scenarios():
        assert s["description"]
        assert load_scenario(s["name"]).name == s["name"]


def test_siso_defaults_are_the_thesis_tables():
    sc = load_scenario("thesis-fig-4.13")
    loops = sc.controller.loops
    assert (loops["x"].Ts, loops["x"].N, loops["x"].Q, loops["x"].R) == (0.3, 30, 10.0, 1000.0)
    assert (loops["theta"].Ts, loops["theta"].N, loops["theta"].Q) == (0.1, 10, 1000.0)
    assert (loops["psi"].Q, loops["psi"].R, loops["z"].Q, loops["z"].R) == (10.0, 0.1, 500.0, 0.01)
    assert loops["theta"].bounds["theta"] == pytest.approx((-math.radians(10), math.radians(10)))
    assert loops["theta"].bounds["q"] == pytest.approx((-math.radians(15), math.radians(15)))
    assert loops["psi"].bounds["r"] == pytest.approx((-math.radians(60), math.radians(60)))


def test_cascade_defaults_are_tables_3_1_and_3_2():
    sc = load_scenario("thesis-fig-3.6")
    outer, inner = sc.controller.loops["outer"], sc.controller.loops["inner"]
    assert (outer.Ts, outer.N, outer.Q, outer.R) == (0.3, 30, [1.0, 1.0, 50.0], 100.0)
    assert (inner.Ts, inner.N, inner.Q, inner.R) == (0.1, 10, [50.0, 150.0, 150.0, 0.01], 0.1)
    assert outer.bounds["z"] == (-1.0, 4.0)


def test_overrides_by_dotted_path_and_kwargs():
    sc = load_scenario("thesis-fig-4.13", {"controller.loops.x.N": 20}, duration=5)
    assert sc.controller.loops["x"].N == 20
    assert sc.controller.loops["y"].N == 30  # other loops keep their defaults
    assert sc.duration == 5.0
    sc = load_scenario("thesis-fig-4.13", controller__estimator__kind="none")
    assert sc.controller.estimator.kind == "none"


def test_degrees_where_the_field_says_so():
    sc = load_scenario("thesis-fig-4.13", {"controller.loops.theta.bounds.theta": ["-5 deg", 0.1]})
    assert sc.controller.loops["theta"].bounds["theta"] == pytest.approx((-math.radians(5), 0.1))


def test_resolved_scenario_roundtrips():
    sc = load_scenario("thesis-fig-3.14")
    again = scenario_from_dict(sc.to_dict())
    assert again == sc


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ({"duration": -1}, "duration"),
        ({"durations": 3}, "durations"),
        ({"controller.loops.x.N": "many"}, "controller.loops.x.N"),
        ({"controller.loops.q": {"Ts": 0.1}}, "unknown loop 'q'"),
        ({"controller.loops.x.bounds.omega": [0, 1]}, "unknown name 'omega'"),
        ({"controller.loops.x.bounds.x": [5, -5]}, "lower 5.0 > upper -5.0"),
        ({"controller.loops.x.Q": [1, 2]}, "expected 1 weights"),
        ({"controller.estimator.kind": "particle"}, "controller.estimator.kind"),
        ({"controller.estimator.channels": ["z", "z"]}, "repeat"),
        ({"vehicle.overrides.mass": -2}, "vehicle.overrides.mass: must be finite and positive"),
        ({"vehicle.preset": "boeing"}, "unknown vehicle preset"),
        ({"reference.radius": -1.0}, "radius"),
        ({"reference.kind": "spiral"}, "spiral"),
        ({"disturbances": [{"kind": "random-wind", "std": -1}]}, "disturbances.0"),
        ({"controller.loops.theta.bounds.theta": ["10 furlongs", 1]}, "deg"),
        ({"plant.dt": 0}, "plant.dt"),
    ],
)
def test_invalid_values_name_the_field(override, fragment):
    with pytest.raises(ConfigError) as err:
        load_scenario("thesis-fig-4.13", override)
    assert fragment in str(err.value)


def test_bad_names_and_files(tmp_path):
    with pytest.raises(ConfigError, match="neither a scenario file"):
        load_scenario("../etc/passwd")
    with pytest.raises(ConfigError, match="unknown scenario"):
        load_scenario("thesis-fig-9.99")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="malformed"):
        load_scenario(bad)
    evil = tmp_path / "evil.yaml"
    evil.write_text("!!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(ConfigError, match="malformed"):
        load_scenario(evil)
    toml = tmp_path / "mine.toml"
    toml.write_text(
        'name = "mine"\nduration = 2.0\n[reference]\nkind = "step"\ntarget = [0.5, 0, 1]\n'
    )
    sc = load_scenario(toml)
    assert sc.name == "mine" and sc.reference["target"] == [0.5, 0, 1]


def test_ladrc_scenario_params_checked():
    with pytest.raises(ConfigError, match="params"):
        load_scenario("thesis-fig-4.3", {"params.gain": 3})
    res = load_scenario("thesis-fig-4.3").run()
    assert res.metrics["settling_time"] < 1.2  # T_r = 1 s, 2 % band


def test_overriding_one_bound_keeps_the_others():
    sc = load_scenario("thesis-fig-4.13", {"controller.loops.x.bounds.x": [-3, 3]})
    b = sc.controller.loops["x"].bounds
    assert b["x"] == (-3.0, 3.0)
    assert b["vx"] == (-2.0, 2.0) and b["theta"] == pytest.approx((-0.17453, 0.17453), abs=1e-5)
    sc = load_scenario("thesis-fig-4.13", {"controller.loops.x.bounds.vx": None})
    assert "vx" not in sc.controller.loops["x"].bounds


def test_virtual_inputs_must_stay_bounded():
    with pytest.raises(ConfigError, match=r"loops\.x\.bounds\.theta: required"):
        load_scenario("thesis-fig-4.13", {"controller.loops.x.bounds.theta": None})


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ({"controller.loops.z.rate_bounds.F": [1, 2]}, "lower <= 0 <= upper"),
        ({"controller.loops.z.bounds.F": [500, 600]}, "controller.loops.z.bounds.F"),
    ],
)
def test_input_bounds_checked_against_vehicle(override, fragment):
    with pytest.raises(ConfigError, match=re.escape(fragment)):
        load_scenario("thesis-fig-4.13", override)


def test_plant_mismatch_validated():
    with pytest.raises(ConfigError, match=r"^plant\.mismatch\.mass: must be finite and positive"):
        load_scenario("thesis-fig-3.9", {"plant.mismatch": {"mass": 0}})
    with pytest.raises(ConfigError, match=r"plant\.mismatch\.weight: Extra inputs"):
        load_scenario("thesis-fig-3.9", {"plant.mismatch": {"weight": 9}})


def test_yaml_12_floats_and_strict_seed(tmp_path):
    sc = load_scenario("thesis-fig-3.9", {"vehicle.overrides.mass": 8e0})
    assert sc.vehicle.params().mass == 8.0
    from quadmpc.io.readers import load_yaml

    assert load_yaml("a: 1e3\nb: -2.5E-2\nc: 1.0e1\nd: 12\ne: 1e\n") == {
        "a": 1000.0,
        "b": -0.025,
        "c": 10.0,
        "d": 12,
        "e": "1e",
    }
    with pytest.raises(ConfigError, match="seed"):
        load_scenario("thesis-fig-3.9", {"seed": True})


def test_presets_listed_in_natural_order():
    names = [s["name"] for s in quadmpc.list_scenarios()]
    assert names.index("thesis-fig-3.6") < names.index("thesis-fig-3.10")


@pytest.mark.parametrize("architecture", [None, "mpc-central"])
def test_a_scenario_builds_the_same_controller_whatever_the_blas_threads_of_its_caller(
    architecture,
):
    """OpenBLAS splits its larger products between threads, and on some CPUs the split
    moves their last bits: a controller built by a caller with BLAS threads of its own
    (a campaign that keeps its controllers) flies as the one :meth:`run` builds, an MPC
    scheme (build_controller) as a baseline (build_baseline)."""
    import numpy as np
    from threadpoolctl import threadpool_limits

    changes: dict = {"duration": 0.5}
    if architecture is not None:  # a baseline instead of the preset's designed SISO MPC
        changes["controller"] = {"architecture": architecture}
    sc = load_scenario("crazyflie-circle", changes)
    with threadpool_limits(limits=2, user_api="blas"):
        threaded = sc.make_controller()
    with threadpool_limits(limits=1, user_api="blas"):
        single = sc.make_controller()
    a, b = sc.run(controller=threaded), sc.run(controller=single)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.w, b.w)
