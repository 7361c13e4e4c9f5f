"""What a flight logs (issue 12, item 4): a log rate per run, float32 on request, metrics
over every plant step whatever the log rate, full-rate buffers that do not grow with the
flight, and one BLAS thread inside a run (item 3)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from threadpoolctl import threadpool_info

import quadmpc
from quadmpc.errors import ConfigError
from quadmpc.simulation import simulator
from quadmpc.simulation.metrics import _StepTracker, step_response


def _fly(name: str, **changes):
    return quadmpc.simulate_scenario(quadmpc.load_scenario(name, changes))


def _step_response_whole(t, y, r):
    """The figures by their definition on the whole signal (independent of the streaming
    tracker): overshoot past the final value, last sample outside the 2 % band."""
    changes = np.flatnonzero(np.abs(np.diff(r)) > 1e-12)
    if changes.size == 0:
        return None
    k = changes[-1] + 1
    amp = r[-1] - r[k - 1]
    overshoot = max(0.0, float(np.max((y[k:] - r[-1]) * np.sign(amp)) / abs(amp) * 100))
    outside = np.flatnonzero(np.abs(y[k:] - r[-1]) > 0.02 * abs(amp))
    if outside.size == 0:
        return {"overshoot_pct": overshoot, "settling_time": 0.0}
    if outside[-1] == len(y) - k - 1:
        return {"overshoot_pct": overshoot, "settling_time": np.inf}
    return {"overshoot_pct": overshoot, "settling_time": float(t[k + outside[-1] + 1] - t[k])}


@settings(max_examples=60, deadline=None)
@given(
    steps=st.lists(st.tuples(st.integers(0, 59), st.floats(-2, 2)), max_size=3),
    cuts=st.lists(st.integers(1, 59), max_size=4),
    seed=st.integers(0, 1000),
)
def test_step_response_in_chunks_equals_the_whole_signal(steps, cuts, seed):
    t = np.arange(60) * 0.1
    r = np.zeros(60)
    for k, value in steps:
        r[k:] = value
    y = r + np.random.default_rng(seed).normal(0.0, 0.05, 60)
    want = _step_response_whole(t, y, r)
    assert step_response(t, y, r) == want
    tracker = _StepTracker()
    for part in np.split(np.arange(60), sorted(set(cuts))):
        tracker.add(t[part], y[part], r[part])
    assert tracker.result() == want


@pytest.mark.parametrize("name", ["thesis-fig-3.6", "noisy-circle"])
def test_metrics_do_not_depend_on_the_log_rate(name):
    # noisy-circle: sensors with latency read states before the current tick.
    short = {"duration": 12.0}
    full = _fly(name, **short, **{"log.rate": "plant"})
    logged = _fly(name, **short)
    period = quadmpc.load_scenario(name).make_controller().base_period
    assert len(full.t) == round(12.0 / 0.001) + 1
    np.testing.assert_allclose(logged.t, np.arange(len(logged.t)) * period, atol=1e-12)
    at = np.searchsorted(full.t, logged.t)
    for field in ("x", "U", "w", "saturated", "d_true", "d_est", "ref_pos", "ref_yaw"):
        np.testing.assert_array_equal(getattr(logged, field), getattr(full, field)[at])
    for key, value in full.metrics.items():
        if key.startswith(("solve_us", "wall", "real_time")):
            continue
        if isinstance(value, float):
            assert logged.metrics[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
        else:
            assert logged.metrics[key] == value, key


def test_buffers_of_any_length_give_the_same_run(monkeypatch):
    sc = quadmpc.load_scenario("noisy-circle", {"duration": 3.0, "log.rate": "plant"})
    whole = quadmpc.simulate_scenario(sc)
    monkeypatch.setattr(simulator, "CHUNK_STEPS", 37)  # a window of a few ticks
    chunked = quadmpc.simulate_scenario(sc)
    for field in ("t", "x", "U", "w", "d_est"):
        np.testing.assert_array_equal(getattr(chunked, field), getattr(whole, field), field)


def test_float32_log_and_an_explicit_rate():
    r = _fly("thesis-fig-3.6", duration=2.0, **{"log.precision": "float32", "log.rate": 50})
    assert r.x.dtype == np.float32 and r.d_est.dtype == np.float32
    np.testing.assert_allclose(r.t, np.arange(101) * 0.02, atol=1e-12)
    base = _fly("thesis-fig-3.6", duration=2.0, **{"log.rate": "plant"})
    np.testing.assert_allclose(r.x, base.x[::20], rtol=1e-6, atol=1e-7)
    assert r.metrics["rmse_z"] == base.metrics["rmse_z"]  # full rate, float64 either way


def test_a_rate_off_the_plant_grid_names_its_field():
    with pytest.raises(ConfigError, match=r"^log\.rate: 300 Hz .* not a multiple of plant\.dt"):
        quadmpc.load_scenario("thesis-fig-3.6", {"log.rate": 300})
    with pytest.raises(ConfigError, match=r"log\.rate"):
        quadmpc.load_scenario("thesis-fig-3.6", {"log.rate": -1})


def test_a_run_uses_one_blas_thread_and_restores_the_limits(monkeypatch):
    before = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    seen = []
    real_update = quadmpc.control.QuadController.update

    def spy(self, t, x, reference):
        if not seen:
            seen.extend(lib["num_threads"] for lib in threadpool_info())
        return real_update(self, t, x, reference)

    monkeypatch.setattr(quadmpc.control.QuadController, "update", spy)
    _fly("thesis-fig-3.6", duration=0.1)
    assert seen and set(seen) == {1}
    after = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    assert after == before
