"""Vehicle parameters: presets and validation."""

import math

import pytest

from quadmpc import QuadParams
from quadmpc.errors import ParameterError


def test_presets_listed_and_loadable():
    names = QuadParams.presets()
    assert {"thesis", "crazyflie", "x500"} <= set(names)
    for name in names:
        p = QuadParams.preset(name)
        assert p.name == name
        assert p.source


@pytest.mark.parametrize("name", QuadParams.presets())
def test_every_preset_hovers_at_a_plausible_command(name):
    p = QuadParams.preset(name)
    hover = p.mass * p.g / (4 * p.kf)
    assert 0.3 <= hover <= 0.7 + 1e-12  # the thesis vehicle hovers at 0.7
    assert p.w_min <= hover <= p.w_max


def test_motor_time_constants_of_the_presets():
    assert QuadParams.preset("thesis").motor_time_constant == 0.0  # instantaneous rotors
    # Measured or modelled lags of real vehicles: tens of milliseconds, well above the
    # 1 ms plant step and below the 0.1 s attitude loops.
    for name in ("crazyflie", "x500"):
        tau = QuadParams.preset(name).motor_time_constant
        assert 0.005 < tau < 0.1
    assert all(QuadParams.preset(n).motor_delay == 0.0 for n in QuadParams.presets())


def test_x500_is_a_mid_size_x_quad():
    p = QuadParams.preset("x500")
    assert p.layout == "x"
    assert 1.0 <= p.mass <= 2.0
    assert 0.4 <= 2 * p.arm_length <= 0.55  # motor-to-motor diagonal, 450–500 mm class
    assert p.Ix == p.Iy < p.Iz
    assert p.km / p.kf == pytest.approx(0.016)  # the model's momentConstant (m)


def test_thesis_preset_matches_table_3_4():
    p = QuadParams.preset("thesis")
    assert (p.mass, p.arm_length, p.g) == (8.0, 0.2, 9.8)
    assert p.inertia == (10.0, 10.0, 15.0)
    assert (p.kf, p.km, p.layout) == (28.0, 11.0, "+")


def test_crazyflie_can_hover_with_margin():
    p = QuadParams.preset("crazyflie")
    hover = p.mass * p.g / (4 * p.kf)
    assert 0.3 < hover < 0.6  # a real Crazyflie hovers near 40-50 % of full thrust
    assert p.layout == "x"


def test_params_frozen():
    p = QuadParams.preset("thesis")
    with pytest.raises(AttributeError):
        p.mass = 1.0  # type: ignore[misc]


@pytest.mark.parametrize("field", ["mass", "arm_length", "g", "Ix", "Iy", "Iz", "kf", "km"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "heavy"])
def test_bad_positive_field_names_field_and_value(field, bad):
    with pytest.raises(ParameterError) as err:
        QuadParams.preset("thesis").replace(**{field: bad})
    assert field in str(err.value)
    assert repr(bad) in str(err.value)


@pytest.mark.parametrize("field", ["motor_time_constant", "motor_delay"])
@pytest.mark.parametrize("bad", [-0.01, math.nan, math.inf, "slow", True])
def test_bad_motor_field_names_field_and_value(field, bad):
    with pytest.raises(ParameterError) as err:
        QuadParams.preset("thesis").replace(**{field: bad})
    assert field in str(err.value)
    assert repr(bad) in str(err.value)


@pytest.mark.parametrize("field", ["motor_time_constant", "motor_delay"])
def test_motor_fields_default_zero_and_accept_values(field):
    p = QuadParams.preset("thesis")
    assert getattr(p, field) == 0.0
    assert getattr(p.replace(**{field: 0.02}), field) == 0.02
    assert getattr(p.replace(**{field: 0}), field) == 0.0
    assert field in p.to_dict()


def test_inverted_rotor_limits_rejected():
    with pytest.raises(ParameterError, match="w_min"):
        QuadParams.preset("thesis").replace(w_min=1.0, w_max=0.5)


def test_bad_layout_and_drag_rejected():
    with pytest.raises(ParameterError, match="layout"):
        QuadParams.preset("thesis").replace(layout="h")
    with pytest.raises(ParameterError, match="drag"):
        QuadParams.preset("thesis").replace(drag=(0.1, -1.0, 0.0))


def test_unknown_preset_and_field():
    with pytest.raises(ParameterError, match=r"known: .*thesis"):
        QuadParams.preset("nope")
    with pytest.raises(ParameterError, match="unknown field"):
        QuadParams.preset("thesis").replace(mas=3.0)
