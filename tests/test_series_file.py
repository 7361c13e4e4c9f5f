"""A flight writing its time series to a file as it goes (issue 12: flat memory).

The file holds exactly the rows an in-memory run logs; the result keeps every k-th logged
row (and the last), at most ``KEPT_ROWS``; the file is valid however the run ends; saving
puts it in place without rewriting it.
"""

from __future__ import annotations

import hypothesis.extra.numpy as hnp
import hypothesis.strategies as st
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings

import quadmpc.simulation.series as series
import quadmpc.simulation.simulator as simulator
from quadmpc.errors import ShapeError
from quadmpc.io import load_result, load_scenario, save_result, simulate_scenario
from quadmpc.result import Termination


@pytest.fixture
def small_buffers(monkeypatch):
    """Keep at most 50 rows in memory; row groups of at least 120 rows."""
    monkeypatch.setattr(simulator, "KEPT_ROWS", 50)
    monkeypatch.setattr(series, "ROW_GROUP", 120)


def _scenario(**changes):
    return load_scenario("thesis-fig-3.9", {"duration": 30.0, **changes})


def test_the_file_holds_every_logged_row_and_memory_every_kth(small_buffers, tmp_path):
    sc = _scenario()
    memory = simulate_scenario(sc)
    streamed = simulate_scenario(sc, series_file=tmp_path / "s.parquet")
    whole = memory.to_pandas()
    assert len(whole) > 50  # more rows than are kept
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "s.parquet"), whole)
    pd.testing.assert_frame_equal(streamed.to_pandas(), whole)
    # every k-th logged row and the last, k the smallest stride leaving at most 50 (+ last)
    k = -(-(len(whole) + 1) // 50)
    rows = [*range(0, len(whole), k)]
    rows += [] if rows[-1] == len(whole) - 1 else [len(whole) - 1]
    assert np.array_equal(streamed.t, memory.t[rows])
    assert np.array_equal(streamed.x, memory.x[rows])
    assert len(streamed.t) <= 51
    assert pq.ParquetFile(tmp_path / "s.parquet").metadata.num_row_groups >= 2
    assert streamed.metrics["rmse_position"] == memory.metrics["rmse_position"]


def test_float32_logs_stream_as_float32(tmp_path):
    sc = _scenario(log={"precision": "float32"})
    frame = simulate_scenario(sc, series_file=tmp_path / "s.parquet").to_pandas()
    assert frame["x"].dtype == np.float32 and frame["t"].dtype == np.float64
    pd.testing.assert_frame_equal(frame, simulate_scenario(sc).to_pandas())


def test_an_interrupted_flight_leaves_a_valid_file_of_what_it_flew(tmp_path):
    calls = []

    def progress(fraction: float) -> None:
        calls.append(fraction)
        if len(calls) == 40:
            raise KeyboardInterrupt

    sc = _scenario()
    result = sc.run(progress, series_file=tmp_path / "s.parquet")
    assert result.termination is Termination.INTERRUPTED
    frame = pd.read_parquet(tmp_path / "s.parquet")
    assert 0 < frame["t"].iloc[-1] < 30.0
    assert frame["t"].iloc[-1] == pytest.approx(result.t[-1])


def test_saving_puts_the_file_in_place(tmp_path):
    sc = _scenario()
    in_place = tmp_path / "run"
    in_place.mkdir()
    result = simulate_scenario(sc, series_file=in_place / "timeseries.parquet")
    before = (in_place / "timeseries.parquet").stat().st_mtime_ns
    save_result(result, in_place, scenario=sc)
    assert (in_place / "timeseries.parquet").stat().st_mtime_ns == before  # not rewritten
    elsewhere = tmp_path / "copy"
    save_result(result, elsewhere, scenario=sc, csv=True)
    for folder in (in_place, elsewhere):
        loaded = load_result(folder)
        pd.testing.assert_frame_equal(loaded.to_pandas(), result.to_pandas())
    assert len(pd.read_csv(elsewhere / "timeseries.csv")) == len(result.to_pandas())


def test_the_envelope_samples_the_reference_a_chunk_of_calls_at_a_time(monkeypatch):
    # the reference at every controller call, for the tracking-error check, is sampled in
    # chunks (flat memory); the positions and the largest jump are those of the whole grid
    monkeypatch.setattr(simulator, "CALL_CHUNK", 333)
    reference = load_scenario("thesis-fig-4.13").make_reference()
    whole = reference.sample(np.arange(0, 40_000, 10) * 0.001).pos
    calls = simulator._CallPositions(reference, 40_000, 10, 0.001)
    jump = float(np.max(np.linalg.norm(np.diff(whole, axis=0), axis=1)))
    assert calls.largest_jump() == jump > 0
    assert all(np.array_equal(calls[j], whole[j]) for j in (0, 332, 333, 3999, 1, 2000))


def test_a_reference_whose_positions_are_not_rows_of_three_is_refused_before_the_flight():
    # the envelope's compiled check reads three coordinates of each sampled row unchecked
    class Planar:
        def __init__(self, reference):
            self._reference = reference

        def __getattr__(self, name):
            return getattr(self._reference, name)

        def sample(self, t):
            s = self._reference.sample(t)
            return type("Sample", (), {"pos": s.pos[:, :2], "yaw": s.yaw})()

    scenario = _scenario()
    plant, controller = scenario.make_plant(), scenario.make_controller()
    planar = Planar(scenario.make_reference())
    with pytest.raises(
        ShapeError, match=r"reference.sample\(t\).pos: expected shape \(10, 3\), got \(10, 2\)$"
    ):
        simulator.simulate(plant, controller, planar, duration=1.0)


def test_a_flight_that_raises_still_closes_its_file(monkeypatch, tmp_path):
    # a bug mid-flight (here in the metrics, after the first stretch was logged) propagates,
    # and the file holds, valid, what was logged before it
    real = simulator.PlantRateMetrics.add
    calls = []

    def add(self, *args):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("a bug")
        return real(self, *args)

    monkeypatch.setattr(simulator.PlantRateMetrics, "add", add)
    with pytest.raises(RuntimeError, match="a bug"):
        simulate_scenario(_scenario(), series_file=tmp_path / "s.parquet")
    frame = pd.read_parquet(tmp_path / "s.parquet")
    assert 0 < len(frame) < 301 and frame["t"].iloc[0] == 0.0


@pytest.mark.parametrize("max_rows", [1000, 97, 3001, 10**6, 7])
def test_a_saved_flight_read_every_kth_row_for_drawing(tmp_path, monkeypatch, max_rows):
    monkeypatch.setattr("quadmpc.io.files.READ_BATCH", 50)  # the stride crosses batches
    sc = _scenario(duration=3.0, log={"rate": "plant"})
    save_result(simulate_scenario(sc), tmp_path)
    whole = load_result(tmp_path)
    drawn = load_result(tmp_path, max_rows=max_rows)
    assert len(whole.t) == 3001
    every = -(-3001 // max_rows)
    assert len(drawn.t) <= max_rows
    for name in ("t", "x", "U", "w", "saturated", "d_true", "d_est", "ref_pos", "ref_yaw"):
        np.testing.assert_array_equal(getattr(drawn, name), getattr(whole, name)[::every])
    assert drawn.metrics == whole.metrics
    if every == 1:
        pd.testing.assert_frame_equal(drawn.to_pandas(), whole.to_pandas())
    # each loop's solves stride by themselves, as thinning the whole run strides them
    assert sum(len(log["t"]) for log in whole.loops.values()) > 50  # across batches
    thinned = whole.thinned(max_rows).loops
    assert drawn.loops.keys() == thinned.keys()
    for loop, log in thinned.items():
        assert len(log["t"]) <= max_rows
        for key, column in log.items():
            np.testing.assert_array_equal(drawn.loops[loop][key], column, f"{loop}.{key}")


def test_a_saved_run_of_a_controller_without_loops_is_read_for_drawing(tmp_path):
    # its loop table has no columns: nothing to stride loop by loop
    from dataclasses import replace

    result = simulate_scenario(_scenario(duration=0.5))
    save_result(replace(result, loops={}, loop_info={}), tmp_path)
    drawn = load_result(tmp_path, max_rows=100)
    assert drawn.loops == {} and len(drawn.t) <= 100


def test_an_ladrc_experiment_is_read_whole_whatever_max_rows(tmp_path):
    result = simulate_scenario(load_scenario("thesis-fig-4.3"))
    save_result(result, tmp_path)
    pd.testing.assert_frame_equal(
        load_result(tmp_path, max_rows=10).to_pandas(), load_result(tmp_path).to_pandas()
    )


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "10"])
def test_max_rows_must_be_a_positive_integer(tmp_path, bad):
    from quadmpc.errors import ParameterError

    with pytest.raises(ParameterError, match="max_rows: expected a positive integer"):
        load_result(tmp_path, max_rows=bad)


@settings(max_examples=60, deadline=None)
@given(
    values=hnp.arrays(
        st.sampled_from([np.float64, np.float32, np.int64, np.int32, np.bool_]),
        st.integers(0, 40),
    ),
    stride=st.integers(1, 3),
)
def test_a_numpy_column_becomes_the_array_pandas_would_give_pyarrow(values, stride):
    # built from its buffers (no pandas import) yet the array of a data frame's column:
    # NaN as null, as pandas writes it
    column = values[::stride]
    built = series.arrow_array(column)
    expected = pa.Table.from_pandas(pd.DataFrame({"c": column}), preserve_index=False)["c"]
    expected = expected.combine_chunks()
    assert built.type == expected.type
    assert built.null_count == expected.null_count
    assert built.is_null().to_pylist() == expected.is_null().to_pylist()
    assert built.equals(expected)


def test_other_columns_go_to_pyarrow_and_a_table_needs_columns():
    swapped = np.array([1.5, 2.5]).astype(">f8")  # not this machine's byte order
    assert series.arrow_array(swapped).to_pylist() == [1.5, 2.5]
    assert series.arrow_array(np.array(["a", "b"], dtype=object)).to_pylist() == ["a", "b"]
    with pytest.raises(ShapeError, match="one-dimensional"):
        series.arrow_array(np.zeros((2, 2)))
    frame = pd.DataFrame({"t": [0.0, 0.5], "ok": [True, False]})
    assert series.as_table(frame).to_pydict() == {"t": [0.0, 0.5], "ok": [True, False]}


@settings(max_examples=40, deadline=None)
@given(
    words=st.lists(st.text(max_size=6), min_size=1, max_size=5, unique=True),
    data=st.data(),
)
def test_a_text_column_reads_back_as_its_categories(words, data):
    codes = np.array(data.draw(st.lists(st.integers(0, len(words) - 1), max_size=30)), int)
    column = series.arrow_categories(codes, words)
    assert column.dictionary.to_pylist() == words
    assert column.to_pylist() == [words[c] for c in codes]
    frame = pa.table({"c": column}).to_pandas()
    assert list(frame["c"].cat.categories) == words
