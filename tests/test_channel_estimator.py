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


def test_loop_disturbances_are_each_loops_cd_plus_ed_times_the_estimates():
    """The stacked loop disturbances equal each loop's ``cd + Ed·â`` after a reset, every
    update and a bumpless input shift; a loop the bank was not built with gets the same."""
    ctrl = load_scenario("crazyflie-circle").make_controller()
    est, rng = ctrl.estimator, np.random.default_rng(3)

    def check():
        accel0 = np.nan_to_num(est.accel)
        for loop in ctrl.loops.values():
            got = est.loop_disturbance(loop, np.zeros(12), np.zeros(4))
            want = loop.model.cd + loop.model.Ed @ accel0
            np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-15)
        return got

    est.reset(0.0, np.zeros(12), np.zeros(4))
    check()
    for k in range(4):
        est.update(k * est.schedule.period, rng.standard_normal(12) * 0.1, rng.random(4))
        assert np.isfinite(est.accel[est._acc]).all()
        check()
    est.shift_input(np.array([0.1, 0.0, 0.02, 0.0]))
    check()
    other = load_scenario("crazyflie-circle").make_controller().loops["z"]  # not its own
    np.testing.assert_allclose(
        est.loop_disturbance(other, np.zeros(12), np.zeros(4)),
        other.model.cd + other.model.Ed @ np.nan_to_num(est.accel),
        rtol=1e-14,
        atol=1e-15,
    )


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


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("thesis-fig-4.13", {}),  # four position ESOs, current form
        ("crazyflie-circle", {}),  # six channels, x and y driven by tilts
        ("crazyflie-circle", {"controller.estimator.eso.form": "prediction"}),
        ("noisy-circle", {}),  # Kalman filters
    ],
)
def test_a_compiled_bank_tick_is_the_banks_checked_update(name, overrides):
    """ChannelEstimator.update (one compiled call once primed) gives the accelerations of
    the bank's public, checked update fed the measurements and the channels' inputs."""
    est = load_scenario(name, overrides).make_controller().estimator
    ref = load_scenario(name, overrides).make_controller().estimator
    bank, rng = ref._bank, np.random.default_rng(7)
    x0 = rng.standard_normal(12) * 0.1
    est.reset(0.0, x0, np.zeros(4))
    ref.reset(0.0, x0, np.zeros(4))
    for k in range(6):
        x, U = rng.standard_normal(12) * 0.1, rng.random(4)
        est.update(k * est.schedule.period, x, U)
        y, u = x[ref._meas], ref.channel_inputs(x, U)
        f = bank.update(y, u)[bank.disturbance_index] - ref._known
        np.testing.assert_allclose(est.accel[est._acc], f, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(est._bank.estimate, bank.estimate, rtol=1e-12, atol=1e-12)
        assert est.skipped == 0
    x[6] = np.nan  # a non-finite measurement: the compiled tick skips, nothing changes
    before = est._bank.estimate
    est.update(6 * est.schedule.period, x, U)
    assert est.skipped == 1
    np.testing.assert_array_equal(est._bank.estimate, before)


def test_an_estimator_never_reset_ticks_into_its_own_estimates():
    """Built and updated without a reset, the compiled tick writes the estimates the
    estimator shows (those it was built with); after a reset, the new ones."""
    est = load_scenario("crazyflie-circle").make_controller().estimator
    rng = np.random.default_rng(5)
    assert np.isnan(est.accel).all()
    for k in range(3):
        est.update(k * est.schedule.period, rng.standard_normal(12) * 0.1, rng.random(4))
    assert np.isfinite(est.accel[est._acc]).all()
    np.testing.assert_array_equal(est._accel0[est._acc], est.accel[est._acc])
    before = est.accel
    est.reset(0.0, np.zeros(12), np.zeros(4))
    assert est.accel is not before and not est.accel[est._acc].any()
    for k in range(3):
        est.update(k * est.schedule.period, rng.standard_normal(12) * 0.1, rng.random(4))
    assert np.isfinite(est.accel[est._acc]).all() and est.accel[est._acc].any()
    np.testing.assert_array_equal(est._accel0[est._acc], est.accel[est._acc])
