"""Flight-ready control (issue 10): the designed controllers on realistic vehicles.

Motor lag, sensors with their own rates and noise, turbulence: robustness to the motor time
constant, drag modelled once, an envelope that says when a run has left it.
"""

import math

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quadmpc
from quadmpc.errors import ParameterError
from quadmpc.model import QuadParams
from quadmpc.result import Termination
from quadmpc.simulation import Envelope

CALM = {"disturbances": []}


def _fly(name: str, changes: dict) -> object:
    return quadmpc.simulate_scenario(quadmpc.load_scenario(name, changes))


def test_the_envelope_names_its_reason():
    env = Envelope()
    limit = env.error_limit(QuadParams.preset("crazyflie"))
    assert limit == 1.0  # max(1 m, 10 arm lengths) for a 46 mm arm
    assert env.error_limit(QuadParams.preset("thesis")) == pytest.approx(2.0)  # 0.2 m arm
    x, ref = np.zeros(12), np.zeros(3)
    assert env.check(x, 1.0, ref, limit) is None
    far = x.copy()
    far[0] = 1.5
    assert "1.5 m from the reference" in env.check(far, 2.0, ref, limit)
    tilted = x.copy()
    tilted[7] = math.radians(61.0)
    assert "pitch 61.0°" in env.check(tilted, 3.0, ref, limit)
    spinning = x.copy()
    spinning[11] = math.radians(800.0)
    assert "body rate 800°/s" in env.check(spinning, 4.0, ref, limit)
    away = x.copy()
    away[2] = 1001.0
    assert "beyond 1000 m from the origin" in env.check(away, 5.0, away[:3], limit)
    both = far.copy()
    both[7] = math.radians(61.0)
    assert "from the reference" in env.check(both, 6.0, ref, limit)  # the first reason
    assert env.check(np.full(12, np.nan), 7.0, ref, limit) is None  # the plant reports it
    with pytest.raises(ParameterError, match="max_tilt"):
        Envelope(max_tilt=0.0)


def test_a_run_that_leaves_the_envelope_ends_as_diverged():
    """A tilt limit tighter than the circle needs: the run stops at the first violation,
    with the reason, and its metrics say diverged."""
    r = _fly("crazyflie-circle", {**CALM, "duration": 8.0, "plant.max_tilt": "0.5 deg"})
    assert r.termination is Termination.DIVERGED
    assert "beyond 0.5°" in r.message
    assert r.metrics["termination"] == "diverged"
    assert r.t[-1] < 8.0


def test_crazyflie_calm_air_with_motor_lag_and_motion_capture():
    """The designed controller on the 72 ms motors with motion-capture noise: ≤ 2 cm."""
    r = _fly("crazyflie-circle", CALM)
    assert r.termination is Termination.COMPLETED
    assert r.metrics["rmse_position"] <= 0.02
    assert r.metrics["fallbacks_total"] == 0


def test_robust_to_the_motor_time_constant(preset_results):
    """The plant's motor time constant from 0 to twice the preset's (the controller keeps
    its model): the Crazyflie circle in turbulence degrades by at most 50 %."""
    nominal = preset_results["crazyflie-circle"].metrics["rmse_position"]
    tau = QuadParams.preset("crazyflie").motor_time_constant
    for plant_tau in (0.0, 2 * tau):
        r = _fly("crazyflie-circle", {"plant.mismatch": {"motor_time_constant": plant_tau}})
        assert r.termination is Termination.COMPLETED
        assert r.metrics["rmse_position"] <= 1.5 * nominal


def test_drag_is_modelled_once():
    """With modelled drag and no wind, the estimators have nothing to estimate: neither
    the Kalman filter nor the velocity ESO may make the circle worse than no estimator (up
    to the noise they pass, 2 %). Counting the drag twice made the ESO 3× worse."""
    base = {**CALM, "duration": 12.0, "vehicle.overrides.drag": [0.03, 0.03, 0.0]}
    rmse = {
        kind: _fly("crazyflie-circle", {**base, "controller.design.estimator": kind}).metrics[
            "rmse_position"
        ]
        for kind in ("none", "kalman", "eso")
    }
    assert rmse["kalman"] <= 1.02 * rmse["none"]
    assert rmse["eso"] <= 1.02 * rmse["none"]


@pytest.mark.slow
def test_priority_mixer_with_noise_is_honest():
    """The thesis' high-gain ESOs on every axis with noisy sensors and the priority mixer
    used to drift 260 m away and report 'completed': now the run either stays close or
    ends as diverged with its reason."""
    r = _fly(
        "thesis-fig-4.13-preview",
        {
            "duration": 15.0,
            "controller.mixer": "priority",
            "controller.estimator.channels": ["x", "y", "z", "phi", "theta", "psi"],
            "sensors.preset": "noisy",
        },
    )
    if r.termination is Termination.DIVERGED:
        assert r.message.startswith("diverged at t = ")
    else:
        assert r.metrics["max_error_position"] <= 0.5


VELOCITY_ESO = {
    "controller.estimator": {
        "kind": "eso",
        "channels": ["x", "y", "z", "phi", "theta", "psi"],
        "use_state": True,
        "eso": {"measure": "velocity", "bandwidth": {"x": 10, "y": 10, "z": 10}},
    }
}


@pytest.mark.slow
@pytest.mark.parametrize("estimator", ["kalman", "velocity-eso"])
def test_the_noisy_fig_4_13_circle(estimator):
    """Fig. 4.13 with 1 cm, 0.02 m/s, 0.2°, 0.5 °/s sensor noise and all six axes
    estimated (the thesis' position-fed ESOs: 1.1–2.5 m): mean RMSE over seeds 0–4 at most
    0.08 m, no seed above 0.10 m."""
    changes = {} if estimator == "kalman" else VELOCITY_ESO
    rmse = [
        _fly("noisy-circle", {**changes, "seed": seed}).metrics["rmse_position"]
        for seed in range(5)
    ]
    assert np.mean(rmse) <= 0.08, rmse
    assert max(rmse) <= 0.10, rmse


@settings(max_examples=300, deadline=None)
@given(
    x=hnp.arrays(np.float64, 12, elements=st.floats(-20.0, 20.0)),
    ref=hnp.arrays(np.float64, 3, elements=st.floats(-20.0, 20.0)),
    limit=st.floats(0.1, 30.0),
)
def test_the_envelope_is_left_exactly_where_its_limits_say(x, ref, limit):
    # the compiled check against the limits written out with Python's math
    env = Envelope(max_tilt=1.0, max_rate=12.0, max_distance=25.0)
    outside = (
        math.dist(x[:3], ref) > limit
        or math.hypot(*x[:3]) > env.max_distance
        or max(abs(x[6]), abs(x[7])) > env.max_tilt
        or max(abs(x[9]), abs(x[10]), abs(x[11])) > env.max_rate
    )
    reason = env.check(x, 1.0, ref, limit)
    assert (reason is not None) == outside
    if reason is not None:
        assert reason.startswith("diverged at t = 1.000 s")
