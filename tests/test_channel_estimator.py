"""The controllers' estimator bank (ChannelEstimator): each channel's input as applied to
the plant, and a tick with a non-finite measurement skipped."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc.control.architectures import yaw_rotate
from quadmpc.io.scenario import load_scenario


@pytest.fixture
def estimator():
    """crazyflie-circle's bank: every channel, x and y driven by tilts."""
    ctrl = load_scenario("crazyflie-circle").make_controller()
    assert ctrl.estimator.channels == ("x", "y", "z", "phi", "theta", "psi")
    return ctrl.estimator


@pytest.mark.parametrize("seed", range(5))
def test_channel_inputs_are_the_body_inputs_and_the_tilts_at_the_heading(estimator, seed):
    rng = np.random.default_rng(seed)
    x, U = rng.standard_normal(12), rng.standard_normal(4)
    x[8] = rng.uniform(-math.pi, math.pi)
    u = estimator.channel_inputs(x, U)
    phi, theta, psi = x[6], x[7], x[8]
    expected_x = theta * math.cos(psi) + phi * math.sin(psi)  # ẍ ≈ g·(θ cψ + φ sψ)
    expected_y = phi * math.cos(psi) - theta * math.sin(psi)  # ÿ ≈ −g·(φ cψ − θ sψ)
    np.testing.assert_allclose(u, [expected_x, expected_y, *U], rtol=1e-15, atol=1e-15)
    # the inverse of the loops' yaw rotation: world tilts -> body pitch/roll -> back
    tx, ty = rng.standard_normal(2)
    x[7], x[6] = yaw_rotate(np.array(tx), np.array(ty), psi)
    np.testing.assert_allclose(estimator.channel_inputs(x, U)[:2], [tx, ty], atol=1e-14)


def test_a_non_finite_heading_or_measurement_skips_the_tick(estimator):
    x = np.zeros(12)
    estimator.reset(0.0, x, np.zeros(4))
    before = estimator.accel.copy()
    x[8] = math.nan
    assert np.isnan(estimator.channel_inputs(x, np.ones(4))[:2]).all()
    estimator.update(0.0, x, np.ones(4))
    x[8], x[0] = 0.0, math.inf
    estimator.update(estimator.schedule.period, x, np.ones(4))
    assert estimator.skipped == 2
    np.testing.assert_array_equal(estimator.accel, before)
    x[0] = 0.0
    for k in (2, 3):  # finite again: runs (the first update only starts the observers)
        estimator.update(k * estimator.schedule.period, x, np.ones(4))
    assert estimator.skipped == 2 and not np.array_equal(estimator.accel, before)
