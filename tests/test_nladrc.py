"""Han's nonlinear ADRC parts of the ``nladrc`` baseline against their analytic properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from quadmpc.control.baselines import BaselineSettings, NonlinearADRC
from quadmpc.control.baselines.nladrc import TrackingDifferentiator, fal, fhan
from quadmpc.errors import ConfigError, ParameterError
from quadmpc.io.scenario import load_scenario


@given(
    e=st.floats(-10, 10),
    alpha=st.floats(0.1, 2.0),
    delta=st.floats(1e-3, 1.0),
)
def test_fal_is_odd_continuous_and_linear_inside_its_zone(e, alpha, delta):
    d = np.array(delta)
    assert fal(-e, alpha, d) == pytest.approx(-fal(e, alpha, d), abs=1e-12)
    edge_in, edge_out = fal(delta, alpha, d), fal(delta * (1 + 1e-12), alpha, d)
    assert edge_in == pytest.approx(delta**alpha, rel=1e-9) and edge_out == pytest.approx(
        edge_in, rel=1e-9
    )
    if abs(e) <= delta:
        assert fal(e, alpha, d) == pytest.approx(e * delta ** (alpha - 1.0), abs=1e-12)
    else:
        assert fal(e, alpha, d) == pytest.approx(math.copysign(abs(e) ** alpha, e), rel=1e-12)


def test_td_reaches_a_step_in_the_minimum_time_without_overshoot():
    """h₀ = h: the time-optimal tracker of a double integrator bounded by r reaches a step
    Δ in 2·√(Δ/r) (bang-bang, peak rate √(r·Δ)), without overshoot beyond one step's r·h²."""
    r, h, step = 10.0, 1e-3, 1.0
    td = TrackingDifferentiator(np.full(3, r), h, np.full(3, h))
    td.reset(np.zeros(3))
    target = np.array([step, -step, 0.5 * step])
    v1s, v2s = [], []
    for _ in range(1500):
        v1, v2 = td.update(target)
        v1s.append(v1.copy())
        v2s.append(v2.copy())
    v1s, v2s = np.array(v1s), np.array(v2s)
    arrive = np.argmax(np.abs(v1s[:, 0] - step) < 1e-6) * h
    assert arrive == pytest.approx(2.0 * math.sqrt(step / r), abs=0.01)
    slack = r * h**2  # one step of the discrete synthesis
    assert v1s[:, 0].max() <= step + slack and v1s[:, 1].min() >= -step - slack
    assert np.abs(v2s[:, 0]).max() == pytest.approx(math.sqrt(r * step), rel=0.01)
    assert np.abs(np.diff(v2s[:, 0])).max() <= r * h * (1 + 1e-9)  # |v̇₂| <= r


def test_td_is_a_critically_damped_filter_for_small_changes():
    """Inside fhan's linear zone the TD is s² + 2s/h₀ + 1/h₀²: a small step gives
    1 − (1 + t/h₀)·e^(−t/h₀)."""
    h, h0, step = 1e-4, 0.05, 1e-6
    td = TrackingDifferentiator(np.full(3, 1e3), h, np.full(3, h0))
    td.reset(np.zeros(3))
    t = h * np.arange(1, 3001)
    v1 = np.array([td.update(np.full(3, step))[0][0] for _ in t])
    expected = step * (1.0 - (1.0 + t / h0) * np.exp(-t / h0))
    assert np.max(np.abs(v1 - expected)) <= 0.01 * step


def test_td_takes_the_heading_the_short_way():
    td = TrackingDifferentiator(np.full(3, 50.0), 0.01, np.full(3, 0.01))
    td.reset(np.array([0.0, 0.0, math.pi - 0.1]))
    for _ in range(200):
        v1, _ = td.update(np.array([0.0, 0.0, -math.pi + 0.1]))
    assert abs(math.remainder(v1[2] - (-math.pi + 0.1), 2 * math.pi)) < 1e-6
    assert abs(v1[2]) > 3.0  # never through zero


def test_fhan_is_bounded_by_r():
    for x1, x2 in [(5.0, 0.0), (-3.0, 2.0), (1e-6, 0.0), (0.2, -10.0)]:
        assert abs(fhan(x1, x2, 4.0, 0.01)) <= 4.0 + 1e-12


def test_bad_nonlinear_settings_name_the_field():
    with pytest.raises(ParameterError, match=r"^alpha: "):
        NonlinearADRC(alpha=(1.2, 1.5))
    with pytest.raises(ParameterError, match=r"^delta: "):
        NonlinearADRC(delta=2.0)
    with pytest.raises(ParameterError, match=r"^estimator: LADRC"):
        BaselineSettings("nladrc")
    with pytest.raises(ConfigError, match=r"^controller\.baseline\.nonlinear.*alpha") as err:
        load_scenario(
            "crazyflie-circle",
            {"controller.architecture": "nladrc", "controller.baseline.nonlinear.alpha": [2, 3]},
        )
    assert len(str(err.value).splitlines()) == 1
