"""Result files: round trip, strict JSON, atomic writes, paths kept inside the folder."""

import json
import math

import numpy as np
import pandas as pd
import pytest
import yaml

from quadmpc.errors import ConfigError
from quadmpc.io import simulate_scenario
from quadmpc.io.files import (
    METRICS_FILE,
    atomic_path,
    inside,
    load_result,
    save_result,
    write_failure,
    write_json,
)
from quadmpc.io.scenario import load_scenario
from quadmpc.result import Termination
from quadmpc.simulation import SimResult

SCENARIO = load_scenario("thesis-fig-4.13", duration=2)

ARRAYS = ("t", "x", "U", "w", "saturated", "d_true", "d_est", "ref_pos", "ref_yaw")


@pytest.fixture(scope="module")
def result() -> SimResult:
    return simulate_scenario(SCENARIO)


def test_round_trip_rebuilds_the_same_arrays(result, tmp_path):
    written = save_result(result, tmp_path, scenario=SCENARIO, csv=True)
    names = [p.name for p in written]
    assert names == [
        "scenario.yaml",
        "timeseries.parquet",
        "timeseries.csv",
        "loops.parquet",
        "metrics.json",
        "manifest.json",
    ]
    back = load_result(tmp_path)
    for name in ARRAYS:
        a, b = getattr(result, name), getattr(back, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        np.testing.assert_array_equal(a, b, err_msg=name)
    assert list(back.loops) == list(result.loops)
    for loop, log in result.loops.items():
        for key, arr in log.items():
            np.testing.assert_array_equal(back.loops[loop][key], arr, err_msg=f"{loop}.{key}")
    assert back.loop_info == result.loop_info and back.params == result.params
    assert back.name == result.name and back.meta == result.meta
    assert back.metrics == result.metrics
    assert back.termination is Termination.COMPLETED
    # The CSV holds the same numbers; NaN where a channel is not estimated (x, y here).
    csv = pd.read_csv(tmp_path / "timeseries.csv")
    np.testing.assert_allclose(csv["z"], result.x[:, 2], rtol=1e-12)
    assert csv["dhat_ax"].isna().all() and csv["dhat_az"].notna().all()


def test_saved_scenario_is_the_resolved_one(result, tmp_path):
    save_result(result, tmp_path, scenario=SCENARIO)
    again = load_scenario(tmp_path / "scenario.yaml")
    assert again == SCENARIO
    data = yaml.safe_load((tmp_path / "scenario.yaml").read_text())
    assert data["controller"]["loops"]["x"]["N"] == 30  # defaults are written out
    assert math.isclose(
        data["controller"]["loops"]["theta"]["bounds"]["theta"][1], math.radians(10)
    )


def test_metrics_json_is_strict_and_says_why(result, tmp_path):
    save_result(result, tmp_path)

    def reject(token):
        raise AssertionError(f"non-standard JSON number {token}")

    record = json.loads((tmp_path / METRICS_FILE).read_text(), parse_constant=reject)
    assert record["termination"] == "completed" and record["message"] == "completed"
    assert record["metrics"]["rmse_x"] == pytest.approx(result.metrics["rmse_x"])
    assert set(record["timing"]) == set(result.timing) >= {"wall", "plant", "controller"}
    write_json(tmp_path, "x.json", {"a": math.inf, "b": [np.float64(-math.inf), np.int64(3)]})
    assert json.loads((tmp_path / "x.json").read_text()) == {"a": "inf", "b": ["-inf", 3]}


def test_a_run_that_stops_early_keeps_its_partial_series(tmp_path):
    res = simulate_scenario(
        load_scenario("thesis-fig-4.13", duration=2, plant__max_tilt="0.05 deg")
    )
    assert res.termination is Termination.DIVERGED
    save_result(res, tmp_path)
    record = json.loads((tmp_path / METRICS_FILE).read_text())
    assert record["termination"] == "diverged"
    assert record["message"].startswith("diverged at t = ")
    back = load_result(tmp_path)
    assert 1 < len(back.t) < 2001
    np.testing.assert_array_equal(back.x, res.x)


def test_failure_record_and_show_refuses_it(result, tmp_path):
    write_failure(tmp_path, SCENARIO, OSError("disk full"), stage="saving")
    record = json.loads((tmp_path / METRICS_FILE).read_text())
    assert record["termination"] == "error"
    assert record["message"] == "stopped during saving: OSError: disk full"
    with pytest.raises(ConfigError, match="did not finish"):
        load_result(tmp_path)


def test_atomic_path_leaves_nothing_on_error(tmp_path):
    final = tmp_path / "data.bin"
    final.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_path(final) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("boom")
    assert final.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.bin"]
    with atomic_path(final) as tmp:
        tmp.write_bytes(b"new")
    assert final.read_bytes() == b"new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.bin"]
    plain = tmp_path / "plain.bin"
    plain.write_bytes(b"")
    assert final.stat().st_mode == plain.stat().st_mode  # the umask applies, not 0600


@pytest.mark.parametrize("name", ["../x", "a/b", "/etc/passwd", "..", ""])
def test_inside_refuses_names_that_leave_the_folder(tmp_path, name):
    with pytest.raises(ConfigError, match="plain file name"):
        inside(tmp_path, name)


def test_inside_refuses_a_symlink_out(tmp_path):
    (tmp_path / "link").symlink_to("/tmp")
    with pytest.raises(ConfigError):
        inside(tmp_path, "link")
    assert inside(tmp_path, "ok.json") == tmp_path.resolve() / "ok.json"


def test_ladrc_round_trip(tmp_path):
    res = simulate_scenario(load_scenario("thesis-fig-4.6", overrides={"params.t_end": 12.0}))
    assert len(res.runs) == 1
    save_result(res, tmp_path)
    back = load_result(tmp_path)
    (run,), (orig,) = back.runs, res.runs
    for column in ("t", "r", "y", "y_hat", "u", "d", "f", "f_hat"):
        np.testing.assert_array_equal(getattr(run, column), getattr(orig, column))
    assert run.process == orig.process and run.settings == orig.settings
    assert run.metrics == orig.metrics
    assert back.metrics["settling_time"] == pytest.approx(orig.metrics["settling_time"])


def test_only_a_durable_write_waits_for_the_disk(tmp_path, monkeypatch):
    import os

    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real(fd)))
    write_json(tmp_path, "a.json", {"x": 1.0})
    assert len(synced) == 1
    write_json(tmp_path, "b.json", {"x": 2.0}, durable=False)  # a checksummed record
    assert len(synced) == 1
    assert (tmp_path / "b.json").read_text() == '{\n  "x": 2.0\n}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.json"]


def test_a_text_write_that_fails_leaves_the_old_file_and_nothing_else(tmp_path, monkeypatch):
    import os

    from quadmpc.io.files import write_text

    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real(fd)))
    write_text(tmp_path, "a.txt", "ünïcode\n")
    assert (tmp_path / "a.txt").read_text(encoding="utf-8") == "ünïcode\n" and len(synced) == 1
    with pytest.raises(UnicodeEncodeError):
        write_text(tmp_path, "a.txt", "half \ud800")  # a lone surrogate cannot be written
    assert (tmp_path / "a.txt").read_text(encoding="utf-8") == "ünïcode\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
    with atomic_path(tmp_path / "b.bin") as tmp:  # written by path, synced by the descriptor
        tmp.write_bytes(b"by path")
    assert (tmp_path / "b.bin").read_bytes() == b"by path" and len(synced) == 2
