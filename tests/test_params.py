"""Vehicle parameters: presets and validation."""

import math

import pytest

from quadmpc import QuadParams
from quadmpc.errors import ParameterError


def test_presets_listed_and_loadable():
    names = QuadParams.presets()
    assert {"thesis", "crazyflie"} <= set(names)
    for name in names:
        p = QuadParams.preset(name)
        assert p.name == name
        assert p.source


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
