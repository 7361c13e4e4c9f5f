"""The plant-rate metrics (:class:`quadmpc.simulation.metrics.PlantRateMetrics`), folded
chunk by chunk in one compiled pass, against their definitions on the whole signal."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quadmpc
from quadmpc.model import DISTURBANCE_NAMES, INPUT_NAMES, STATE_NAMES
from quadmpc.simulation.metrics import PlantRateMetrics, median_p95

_N = 240
_SCENARIO = quadmpc.load_scenario("thesis-fig-4.13")
_PARAMS = _SCENARIO.plant_params()
_LOOPS = _SCENARIO.make_controller().loop_info()


def _signals(seed: int, with_cmd: bool) -> dict[str, np.ndarray | None]:
    rng = np.random.default_rng(seed)
    x = rng.normal(0.0, 0.3, (_N, 12))
    x[:, 8] = rng.uniform(-10.0, 10.0, _N)  # headings many turns apart from the reference
    d_est = rng.normal(0.0, 1.0, (_N, 6))
    d_est[:, 1] = np.nan  # a channel not estimated
    d_est[rng.integers(_N), 4] = np.inf  # one estimate that blew up
    return {
        "x": x,
        "ref_pos": rng.normal(0.0, 0.3, (_N, 3)),
        "ref_yaw": rng.uniform(-4.0, 4.0, _N),
        "w": rng.uniform(0.9 * _PARAMS.w_min, 1.05 * _PARAMS.w_max, (_N, 4)),
        "saturated": rng.random((_N, 4)) < 0.05,
        "d_true": rng.normal(0.0, 1.0, (_N, 6)),
        "d_est": d_est,
        "U": rng.normal(0.0, 1.0, (_N, 4)),
        "U_cmd": rng.normal(0.0, 1.0, (_N, 4)) if with_cmd else None,
    }


def _by_definition(s: dict[str, np.ndarray | None]) -> dict[str, float]:
    """The metrics by their definitions (the module docstring), with numpy on the whole."""
    x, ref = s["x"], s["ref_pos"]
    err = x[:, 0:3] - ref
    yaw = x[:, 8] - s["ref_yaw"]
    yaw = np.arctan2(np.sin(yaw), np.cos(yaw))  # the short way round, independently
    m: dict[str, float] = {}
    for i, ax in enumerate("xyz"):
        m[f"rmse_{ax}"] = np.sqrt(np.mean(err[:, i] ** 2))
        m[f"max_error_{ax}"] = np.max(np.abs(err[:, i]))
    m["rmse_psi"], m["max_error_psi"] = np.sqrt(np.mean(yaw**2)), np.max(np.abs(yaw))
    m["rmse_position"] = np.sqrt(np.mean(np.sum(err**2, axis=1)))
    for loop, info in _LOOPS.items():
        for name, (lo, hi) in info.bounds.items():
            if name in STATE_NAMES and name not in info.inputs:
                v = x[:, STATE_NAMES.index(name)]
                m[f"violation_{loop}_{name}"] = max(0.0, np.max(v - hi), np.max(lo - v))
    w = s["w"]
    m["violation_rotor"] = max(0.0, np.max(w - _PARAMS.w_max), np.max(_PARAMS.w_min - w))
    m["tilt_max"] = np.arccos(np.min(np.cos(x[:, 6]) * np.cos(x[:, 7])))
    w0 = quadmpc.model.Quadrotor(_PARAMS).hover()[1]
    m["effort_w_rms"] = np.sqrt(np.mean((w - w0) ** 2))
    m["saturation_fraction"] = np.mean(np.any(s["saturated"], axis=1))
    for i, ch in enumerate(DISTURBANCE_NAMES):
        if np.all(np.isfinite(s["d_est"][:, i])):
            m[f"disturbance_rmse_{ch}"] = np.sqrt(
                np.mean((s["d_est"][:, i] - s["d_true"][:, i]) ** 2)
            )
    if s["U_cmd"] is not None:
        short = s["U_cmd"] - s["U"]
        for i, name in enumerate(INPUT_NAMES):
            m[f"shortfall_rms_{name}"] = np.sqrt(np.mean(short[:, i] ** 2))
            m[f"shortfall_max_{name}"] = np.max(np.abs(short[:, i]))
    return m


@settings(max_examples=40, deadline=None)
@given(
    cuts=st.lists(st.integers(1, _N - 1), max_size=5),
    seed=st.integers(0, 10_000),
    with_cmd=st.booleans(),
)
def test_chunked_plant_metrics_are_their_definitions_on_the_whole_signal(cuts, seed, with_cmd):
    s = _signals(seed, with_cmd)
    t = np.arange(_N) * 0.001
    acc = PlantRateMetrics(_PARAMS, _LOOPS, step=False)
    for part in np.split(np.arange(_N), sorted(set(cuts))):
        acc.add(t[part], *(None if s[f] is None else s[f][part] for f in acc.FIELDS))
    got = acc.metrics()
    want = _by_definition(s)
    assert got["duration"] == t[-1]
    assert set(got) - {"duration"} == set(want)
    for key, value in want.items():
        assert got[key] == pytest.approx(value, rel=1e-12, abs=1e-12), key
    assert "disturbance_rmse_ay" not in got and "disturbance_rmse_alpha_y" not in got


def test_a_chunk_in_float32_or_strided_is_folded_as_float64():
    s = _signals(3, True)
    t = np.arange(_N) * 0.001
    plain = PlantRateMetrics(_PARAMS, _LOOPS, step=False)
    plain.add(t, *(s[f] for f in plain.FIELDS))
    other = PlantRateMetrics(_PARAMS, _LOOPS, step=False)
    wide = {f: np.repeat(s[f], 2, axis=0)[::2] for f in other.FIELDS}  # strided views
    wide["d_true"] = s["d_true"].astype(np.float32)
    other.add(t, *(wide[f] for f in other.FIELDS))
    assert other.metrics()["rmse_x"] == plain.metrics()["rmse_x"]
    got, want = other.metrics(), plain.metrics()
    assert got["disturbance_rmse_az"] == pytest.approx(want["disturbance_rmse_az"], rel=1e-6)


@settings(max_examples=200, deadline=None)
@given(
    values=st.lists(
        st.floats(0.0, 1e6, allow_nan=False) | st.sampled_from([0.0, 1.0, 2.5]),
        min_size=1,
        max_size=300,
    )
)
def test_the_median_and_p95_of_one_sort_are_numpys(values):
    # solve times: repeated values, single ones, any order
    a = np.array(values)
    median, p95 = median_p95(a)
    np.testing.assert_allclose(median, np.median(a), rtol=1e-14, atol=0)
    np.testing.assert_allclose(p95, np.percentile(a, 95), rtol=1e-14, atol=0)
    assert np.array_equal(a, np.array(values))  # the input is not sorted in place


def _whole_tick_sums(loops):
    """The per-tick solve-time sums of every loop, joined whole (the definition)."""
    t = np.concatenate([log["t"] for log in loops.values()])
    st = np.concatenate([log["solve_time"] for log in loops.values()]) * 1e6
    _, tick = np.unique(t, return_inverse=True)
    return median_p95(np.bincount(tick, weights=st))


@settings(max_examples=200, deadline=None)
@given(
    periods=st.lists(st.integers(1, 6), min_size=1, max_size=5),
    ticks=st.integers(0, 80),
    window=st.integers(1, 9),
    seed=st.integers(0, 2**32 - 1),
)
def test_tick_solve_times_in_windows_are_those_of_the_whole_logs(periods, ticks, window, seed):
    """Summed a window of ticks at a time, the per-tick solve times are the sums of the
    whole logs joined, bit for bit, whatever the loops' periods and the window."""
    from unittest import mock

    from quadmpc.simulation import metrics

    rng = np.random.default_rng(seed)
    loops = {}
    for i, period in enumerate(periods):
        t = 0.01 * np.arange(0, ticks, period)
        loops[f"l{i}"] = {"t": t, "solve_time": rng.uniform(1e-6, 1e-4, t.size)}
    with mock.patch.object(metrics, "_TICK_WINDOW", window):
        got = metrics._tick_solve_times(loops)
    if not any(log["t"].size for log in loops.values()):
        assert got == {}
    else:
        assert (got["solve_us_median"], got["solve_us_p95"]) == _whole_tick_sums(loops)


def test_a_flights_tick_solve_times_are_those_of_the_whole_logs():
    result = quadmpc.simulate_scenario(quadmpc.load_scenario("thesis-fig-4.13", {"duration": 3.0}))
    m = result.metrics
    assert (m["solve_us_median"], m["solve_us_p95"]) == _whole_tick_sums(result.loops)
