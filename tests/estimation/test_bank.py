"""Per-channel ESO banks: thesis gains, per-channel poles, equivalence with the members."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc.errors import ParameterError
from quadmpc.estimation import (
    ChannelModel,
    DiscreteESO,
    DisturbanceKalmanFilter,
    ObserverBank,
    eso_bank,
    settling_time_pole,
)
from quadmpc.model.params import QuadParams

G = 9.81


def test_thesis_channels_reproduce_4_39():
    p = QuadParams.preset("thesis")
    w = -5.0 * settling_time_pole(2.0)  # k_ESO = 5, T_r = 2 s → 15 rad/s
    b = (1 / p.mass, 1 / p.Ix, 1 / p.Iy, 1 / p.Iz)
    bank = eso_bank([ChannelModel(b_i, w) for b_i in b], 0.01)
    L = bank.gain
    for k in range(4):
        np.testing.assert_allclose(L[3 * k : 3 * k + 3, k], [0.3624, 5.4153, 27.0258], atol=1e-4)
    np.testing.assert_array_equal(bank.disturbance_index, [2, 5, 8, 11])


def test_each_channel_keeps_its_own_poles():
    Ts = 0.01
    channels = [
        ChannelModel(1 / 8, 15.0),
        ChannelModel(G, 8.0, drag=0.2, measured="velocity"),
        ChannelModel(0.1, 30.0),
    ]
    bank = eso_bank(channels, Ts)
    want = [math.exp(-15.0 * Ts)] * 3 + [math.exp(-8.0 * Ts)] * 2 + [math.exp(-30.0 * Ts)] * 3
    np.testing.assert_allclose(np.poly(bank.error_matrix), np.poly(want), atol=1e-10)
    assert bank.estimate.size == 8
    np.testing.assert_array_equal(bank.state_index, [0, 1, 3, 5, 6])


@pytest.mark.parametrize("form", ["current", "prediction"])
def test_bank_update_equals_the_members_run_alone(form):
    Ts = 0.01
    members = [
        DiscreteESO(2, 0.1, Ts, s_eso=-15.0, form=form),
        DiscreteESO(1, G, Ts, s_eso=-10.0, drag=0.3, form=form),
        DisturbanceKalmanFilter.for_channel(
            Ts, G, position_std=0.01, velocity_std=0.02, disturbance_rate_std=0.5, form=form
        ),
    ]
    bank = ObserverBank(members)
    rng = np.random.default_rng(2)
    for _ in range(30):
        ys = [rng.normal(size=1), rng.normal(size=1), rng.normal(size=2)]
        us = [rng.normal(size=1) for _ in members]
        est = bank.update(np.concatenate(ys), np.concatenate(us))
        alone = np.concatenate([m.update(y, u) for m, y, u in zip(members, ys, us, strict=True)])
        np.testing.assert_allclose(est, alone, atol=1e-12)
    np.testing.assert_allclose(
        bank.disturbance, [members[0].disturbance, members[1].disturbance, *members[2].disturbance]
    )
    np.testing.assert_allclose(bank.state, np.concatenate([m.state for m in members]))


def test_bad_input():
    with pytest.raises(ParameterError, match=r"^b: "):
        ChannelModel(0.0, 10.0)
    with pytest.raises(ParameterError, match=r"^bandwidth: "):
        ChannelModel(1.0, -10.0)
    with pytest.raises(ParameterError, match=r"^drag: "):
        ChannelModel(1.0, 10.0, drag=-1.0)
    with pytest.raises(ParameterError, match=r"^measured: "):
        ChannelModel(1.0, 10.0, measured="acceleration")
    with pytest.raises(ParameterError, match=r"^channels: "):
        eso_bank([], 0.01)
    with pytest.raises(ParameterError, match=r"^channels\[1\]: "):
        eso_bank([ChannelModel(1.0, 10.0), (1.0, 10.0)], 0.01)
    with pytest.raises(ParameterError, match=r"^Ts: "):
        eso_bank([ChannelModel(1.0, 10.0)], 0.0)
    with pytest.raises(ParameterError, match="one form"):
        ObserverBank(
            [
                DiscreteESO(2, 1.0, 0.01, s_eso=-10.0, form="current"),
                DiscreteESO(2, 1.0, 0.01, s_eso=-10.0, form="prediction"),
            ]
        )
    with pytest.raises(ParameterError, match=r"^observers\[0\]: "):
        ObserverBank([eso_bank([ChannelModel(1.0, 10.0)], 0.01)])


def _two_step_reference(A, B, C, L, form, x0, ys, us):
    """The textbook update (4.24, 4.26–4.27): prior, innovation, correction, in two steps."""
    x, innovation, out = x0.copy(), None, []
    for y, u in zip(ys, us, strict=True):
        if innovation is None:
            prior = x
        else:
            prior = A @ x + B @ u + (L @ innovation if form == "prediction" else 0.0)
        innovation = y - C @ prior
        x = prior + L @ innovation if form == "current" else prior
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("form", ["current", "prediction"])
@pytest.mark.parametrize("seed", range(4))
def test_the_one_product_update_equals_the_two_step_equations(form, seed):
    from quadmpc.estimation import DiscreteLuenberger

    rng = np.random.default_rng(seed)
    n, m, p = rng.integers(2, 7), rng.integers(1, 4), rng.integers(1, 3)
    A = np.eye(n) + 0.05 * rng.standard_normal((n, n))
    B, C = rng.standard_normal((n, m)), rng.standard_normal((p, n))
    L = 0.1 * rng.standard_normal((n, p))
    x0 = rng.standard_normal(n)
    ys, us = rng.standard_normal((60, p)), rng.standard_normal((60, m))
    obs = DiscreteLuenberger(A, B, C, L, form, x0)
    got = np.array([obs.update(y, u) for y, u in zip(ys, us, strict=True)])
    want = _two_step_reference(A, B, C, L, form, x0, ys, us)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    obs.reset()  # starts over: the first update again makes no propagation
    np.testing.assert_allclose(obs.update(ys[0], us[0]), want[0], rtol=1e-13, atol=1e-13)
