"""Campaigns: expansion, validation, executors that agree, resume without loss or duplicates."""

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from quadmpc import cli
from quadmpc.errors import ConfigError
from quadmpc.io import campaign as cmp
from quadmpc.io import simulate_scenario as simulate
from quadmpc.io.files import load_result, load_scenario_of
from quadmpc.io.scenario import QuadrotorScenario, list_scenarios, load_scenario

EXAMPLE = Path(__file__).parents[1] / "examples" / "campaign-estimators.yaml"
ENV = {**os.environ, "MPLBACKEND": "Agg", "COLUMNS": "200"}
EXECUTE = cmp.execute_run
#: Metrics that measure the machine, not the flight.
TIMING = ["wall_time", "real_time_factor"]
#: A cheap flight whose metrics depend on the seed: a 1 s step in random wind.
TINY = {
    "name": "tiny",
    "scenario": "thesis-fig-3.9",
    "duration": 1.0,
    "set": {"controller.estimator.kind": "none", "disturbances": [{"kind": "random-wind"}]},
    "seeds": [0, 1],
    "variants": {"none": {}, "eso": {"controller.estimator.kind": "eso"}},
}


@pytest.fixture(scope="module")
def tiny() -> cmp.Campaign:
    return cmp.campaign_from_dict(TINY)


@pytest.fixture(scope="module")
def serial_table(tiny, tmp_path_factory) -> pd.DataFrame:
    return cmp.run_campaign(tiny, tmp_path_factory.mktemp("serial"), executor="serial")


def _flight(table: pd.DataFrame) -> pd.DataFrame:
    """The table without the columns that measure the machine."""
    return table.drop(columns=TIMING).reset_index(drop=True)


def _mtimes(folder: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in (folder / "results").iterdir()}


def _tree(folder: Path) -> dict[str, float]:
    return {str(p.relative_to(folder)): p.stat().st_mtime for p in folder.rglob("*")}


class Spy:
    """``execute_run`` that counts its calls and can stop the campaign after ``stop_after``."""

    def __init__(self, stop_after: int | None = None) -> None:
        self.calls = 0
        self.stop_after = stop_after

    def __call__(self, *args):
        if self.calls == self.stop_after:
            raise KeyboardInterrupt
        self.calls += 1
        return EXECUTE(*args)


# -- expansion -------------------------------------------------------------------------------
SWEEP = {
    "name": "sweep",
    "scenario": "flight.yaml",
    "duration": 5.0,
    "set": {"duration": 2.0, "controller.loops.x.N": 25},
    "seeds": {"start": 3, "count": 2},
    "grid": {"controller.loops.x.N": [20, 30], "controller.mixer": ["clip", "priority"]},
    "variants": {"a": {}, "b": {"controller.estimator.kind": "eso", "duration": 1.0}},
}
SWEEP_TOML = """\
name = "sweep"
scenario = "flight.yaml"
duration = 5.0
seeds = {start = 3, count = 2}
[set]
duration = 2.0
"controller.loops.x.N" = 25
[grid]
"controller.loops.x.N" = [20, 30]
"controller.mixer" = ["clip", "priority"]
[variants.a]
[variants.b]
"controller.estimator.kind" = "eso"
duration = 1.0
"""


def test_expansion_is_variants_by_grid_by_seeds_with_deterministic_ids(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "flight.yaml").write_text(yaml.safe_dump(load_scenario("thesis-fig-3.9").to_dict()))
    (sub / "sweep.yaml").write_text(yaml.safe_dump(SWEEP, sort_keys=False))
    (sub / "sweep.toml").write_text(SWEEP_TOML)
    runs = cmp.load_campaign(sub / "sweep.yaml").runs()

    assert len(runs) == 2 * (2 * 2) * 2
    assert [r.seed for r in runs[:4]] == [3, 4, 3, 4]
    assert [r.variant for r in runs] == ["a"] * 8 + ["b"] * 8
    assert runs[2].group == "a, controller.loops.x.N=20, controller.mixer=priority"
    assert runs[2].id.startswith("a-N-20-mixer-priority-s3-")
    assert len({r.id for r in runs}) == len(runs)
    # the same content gives the same ids, from either file format (and in another process:
    # see the command-line test, which resumes in-process what a subprocess ran)
    assert [r.id for r in cmp.load_campaign(sub / "sweep.toml").runs()] == [r.id for r in runs]
    # precedence: file < duration < set < grid < variant; the seed last
    first = runs[2].scenario
    assert first["duration"] == 2.0 and first["seed"] == 3
    assert first["controller"]["loops"]["x"]["N"] == 20
    assert first["controller"]["mixer"] == "priority"
    b = [r for r in runs if r.variant == "b"]
    assert {r.scenario["duration"] for r in b} == {1.0}
    assert {r.scenario["controller"]["estimator"]["kind"] for r in b} == {"eso"}
    # the caller's overrides come after ``set``, before the variant: only a's runs change
    shifted = cmp.load_campaign(sub / "sweep.yaml", {"duration": 3.0}).runs()
    assert [r.scenario["duration"] for r in shifted] == [3.0] * 8 + [1.0] * 8
    assert [r.id == s.id for r, s in zip(runs, shifted, strict=True)] == [False] * 8 + [True] * 8
    # ``quadmpc run`` with a run's overrides flies that run's scenario
    again = load_scenario(sub / "flight.yaml", runs[5].overrides)
    assert again.to_dict() == runs[5].scenario


def test_seeds_default_to_the_scenarios_own():
    (run,) = cmp.campaign_from_dict({"name": "one", "scenario": "thesis-fig-3.9"}).runs()
    assert run.seed == load_scenario("thesis-fig-3.9").seed == 1
    assert run.id.startswith("one-s1-") and run.group == "one"


def test_deeper_paths_do_not_write_into_the_campaign():
    data = {
        "name": "alias",
        "scenario": "thesis-fig-3.9",
        "set": {"reference": {"kind": "step", "start": [0, 0, 0], "target": [1, 1, 1]}},
        "grid": {"reference.time": [1.0, 2.0]},
    }
    campaign = cmp.campaign_from_dict(data)
    assert [r.scenario["reference"]["time"] for r in campaign.runs()] == [1.0, 2.0]
    assert "time" not in campaign.to_dict()["set"]["reference"]


def test_the_example_campaign():
    campaign = cmp.load_campaign(EXAMPLE)
    runs = campaign.runs()
    assert len(runs) == 4 * 5
    assert list(dict.fromkeys(r.group for r in runs)) == [
        "none",
        "luenberger",
        "eso",
        "eso-all-axes",
    ]
    assert {r.seed for r in runs} == set(range(5))
    assert {r.scenario["duration"] for r in runs} == {20.0}
    six = [r.scenario["controller"]["estimator"] for r in runs if r.group == "eso-all-axes"]
    assert {tuple(e["channels"]) for e in six} == {("x", "y", "z", "phi", "theta", "psi")}


BAD = [
    ({"bogus": 1}, "bogus: Extra inputs are not permitted"),
    ({"name": "a b"}, "name: String should match pattern"),
    ({"seeds": [1, 1]}, "seeds: expected distinct seeds"),
    ({"seeds": {"start": 0}}, "seeds.range.count: Field required"),
    ({"grid": {"duration": [1.0, 1.0]}}, "grid.duration: values repeat"),
    ({"set": {"seed": 4}}, "set.seed: the seeds are set by 'seeds'"),
    ({"variants": {"../up": {}}}, "variants.../up"),
    ({"grid": {"duration": [1.0, 2.0]}, "variants": {"v": {"duration": 3.0}}}, "v.duration"),
    ({"scenario": "missing.yaml"}, "missing.yaml: no such scenario file"),
    (
        {"variants": {"ok": {}, "bad": {"controller.estimator.kind": "particle"}}},
        "run 'bad, seed 0': controller.estimator.kind: Input should be 'none', 'luenberger'",
    ),
    (
        {"grid": {"plant.dt": [0.001, -1]}},
        "run 'none, plant.dt=-1, seed 0': plant.dt: Input should be greater than 0",
    ),
    ({"grid": {"controller.nope": [1]}}, "controller.nope: Extra inputs are not permitted"),
]


@pytest.mark.parametrize(("change", "message"), BAD, ids=[m for _, m in BAD])
def test_invalid_campaigns_name_the_field_and_the_run(change, message):
    with pytest.raises(ConfigError) as info:
        cmp.campaign_from_dict({**TINY, **change})
    assert message in str(info.value)


def test_an_ladrc_experiment_campaign_runs_its_grid(tmp_path):
    campaign = cmp.campaign_from_dict(
        {"name": "ladrc", "scenario": "thesis-fig-4.6", "grid": {"params.k_eso": [3.0, 10.0]},
         "metrics": ["settling_time", "overshoot_pct"]}
    )  # fmt: skip
    table = cmp.run_campaign(campaign, tmp_path, executor="serial")
    assert set(table["termination"]) == {"completed"}
    fast, slow = table["settling_time"]
    assert np.isfinite(fast) and np.isfinite(slow) and fast != slow


# -- executors -------------------------------------------------------------------------------
def test_serial_table_and_files(tiny, serial_table):
    table = serial_table
    assert list(table["id"]) == [r.id for r in tiny.runs()]
    assert list(table.columns[:7]) == ["id", "group", "variant", "seed", *cmp._OUTCOME]
    assert set(table["termination"]) == {"completed"}
    assert {"rmse_position", "rmse_x", "fallbacks_total", "real_time_factor"} <= set(table)
    assert "disturbance_rmse_az" in table and np.isnan(table["disturbance_rmse_az"][0])
    # the seed reaches the wind: the two seeds of a variant fly differently
    assert table["rmse_position"][0] != table["rmse_position"][1]
    # a run of the campaign is the same flight as ``quadmpc run`` with its overrides
    run = tiny.runs()[3]
    direct = simulate(load_scenario("thesis-fig-3.9", run.overrides)).metrics
    assert table["rmse_position"][3] == direct["rmse_position"]


def test_tables_on_disk_and_summary(tiny, serial_table, tmp_path):
    out = tmp_path / "again"
    table = cmp.run_campaign(tiny, out, executor="serial")
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), table)
    csv = pd.read_csv(out / "results.csv")
    np.testing.assert_array_equal(csv["rmse_position"], table["rmse_position"])
    assert yaml.safe_load((out / "campaign.yaml").read_text()) == tiny.to_dict()
    summary = pd.read_csv(out / "summary.csv")
    row = summary[(summary["group"] == "eso") & (summary["metric"] == "rmse_z")].iloc[0]
    values = table.loc[table["group"] == "eso", "rmse_z"].to_numpy()
    assert row["count"] == 2
    np.testing.assert_allclose(
        [row["mean"], row["std"], row["min"], row["max"]],
        [values.mean(), values.std(ddof=1), values.min(), values.max()],
    )
    assert set(summary["metric"]) >= {"rmse_position", "wall_time"}
    assert "seed" not in set(summary["metric"])


def test_local_processes_give_the_serial_table(tiny, serial_table, tmp_path):
    environ = dict(os.environ)
    table = cmp.run_campaign(tiny, tmp_path / "local", executor="local", workers=2)
    pd.testing.assert_frame_equal(_flight(table), _flight(serial_table), check_exact=True)
    assert dict(os.environ) == environ  # the workers' one-thread settings are not left behind


def test_save_runs_keeps_each_full_result(tmp_path):
    campaign = cmp.campaign_from_dict({**TINY, "seeds": [0], "variants": {}, "save_runs": True})
    (run,) = campaign.runs()
    table = cmp.run_campaign(campaign, tmp_path, executor="serial")
    saved = load_result(tmp_path / "runs" / run.id)
    assert saved.metrics["rmse_position"] == table["rmse_position"][0]
    assert load_scenario_of(tmp_path / "runs" / run.id).to_dict() == run.scenario


# -- resume ----------------------------------------------------------------------------------
def test_an_interrupted_campaign_resumes_without_loss_or_duplicates(
    tiny, serial_table, tmp_path, monkeypatch
):
    monkeypatch.setattr(cmp, "execute_run", Spy(stop_after=3))
    progress: list[tuple[int, int]] = []
    with pytest.raises(KeyboardInterrupt):
        cmp.run_campaign(tiny, tmp_path, executor="serial", progress=lambda *a: progress.append(a))
    assert progress == [(0, 4), (1, 4), (2, 4), (3, 4)]
    partial = pd.read_parquet(tmp_path / "results.parquet")
    assert len(partial) == 3  # the table holds what was done
    before = _mtimes(tmp_path)

    spy = Spy()
    monkeypatch.setattr(cmp, "execute_run", spy)
    table = cmp.run_campaign(tiny, tmp_path, executor="serial")
    assert spy.calls == 1
    assert _mtimes(tmp_path).items() >= before.items()  # the finished runs' files untouched
    assert table["id"].is_unique
    pd.testing.assert_frame_equal(_flight(table), _flight(serial_table), check_exact=True)

    (tmp_path / "results" / f"{tiny.runs()[0].id}.json").unlink()
    table = cmp.run_campaign(tiny, tmp_path, executor="serial")
    assert spy.calls == 2 and len(table) == 4


def test_a_failing_run_is_recorded_and_retried_only_on_request(tiny, tmp_path, monkeypatch):
    real_run = QuadrotorScenario.run

    def flaky(scenario, progress=None, **kwargs):
        if scenario.seed == 1 and scenario.controller.estimator.kind == "eso":
            raise RuntimeError("solver on fire")
        return real_run(scenario, progress, **kwargs)

    monkeypatch.setattr(QuadrotorScenario, "run", flaky)
    table = cmp.run_campaign(tiny, tmp_path, executor="serial")
    bad = table[table["termination"] == "error"]
    assert list(bad["id"]) == [tiny.runs()[3].id]
    assert bad["message"].iloc[0] == "RuntimeError: solver on fire"
    assert np.isnan(bad["rmse_position"].iloc[0])
    summary = cmp.summarize(table)
    eso = summary[(summary["group"] == "eso") & (summary["metric"] == "rmse_position")]
    assert eso["count"].iloc[0] == 1
    counts = cmp.outcomes(table).set_index("group")
    assert list(counts.columns) == ["runs", "completed", "error"]
    assert counts.loc["eso"].tolist() == [2, 1, 1]
    assert (counts["runs"] == counts["completed"] + counts["error"]).all()
    assert pd.read_csv(tmp_path / cmp.OUTCOMES_FILE).equals(counts.reset_index())

    spy = Spy()
    monkeypatch.setattr(cmp, "execute_run", spy)
    monkeypatch.setattr(QuadrotorScenario, "run", real_run)
    assert cmp.run_campaign(tiny, tmp_path, executor="serial")["termination"].iloc[3] == "error"
    assert spy.calls == 0
    before = _mtimes(tmp_path)
    table = cmp.run_campaign(tiny, tmp_path, executor="serial", retry_errors=True)
    assert spy.calls == 1 and set(table["termination"]) == {"completed"}
    after = _mtimes(tmp_path)
    assert [name for name in before if before[name] != after[name]] == [f"{tiny.runs()[3].id}.json"]


def test_the_output_folder_and_executor_are_checked_before_writing(tiny, tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    other = cmp.campaign_from_dict({**TINY, "name": "other", "seeds": [0], "variants": {}})
    cmp.run_campaign(other, tmp_path / "other", executor="serial")
    cases = [
        ({"out_dir": foreign}, "holds no campaign.yaml"),
        ({"out_dir": tmp_path / "other"}, "holds the campaign 'other', not 'tiny'"),
        ({"executor": "slurm"}, "allowed: local, dask, serial"),
        ({"executor": "local", "scheduler": "tcp://127.0.0.1:8786"}, "only for --executor dask"),
        ({"executor": "serial", "workers": 2}, "serial executor"),
    ]
    before = _tree(tmp_path)
    for kwargs, message in cases:
        with pytest.raises(ConfigError, match=message):
            cmp.run_campaign(tiny, **{"out_dir": tmp_path / "new", **kwargs})
    assert _tree(tmp_path) == before


# -- command line ----------------------------------------------------------------------------
def test_cli_end_to_end_and_resume(tmp_path, monkeypatch):
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump({**TINY, "duration": 2.0}, sort_keys=False))
    args = ["campaign", "tiny.yaml", "--out", "out", "--set", "duration=1"]
    proc = subprocess.run(
        [sys.executable, "-m", "quadmpc.cli", *args, "--workers", "1"],
        cwd=tmp_path,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "out"
    assert {p.name for p in out.iterdir()} == {
        "campaign.yaml",
        "results",
        "results.csv",
        "results.parquet",
        "summary.csv",
        "outcomes.csv",
    }
    table = pd.read_parquet(out / "results.parquet")
    assert len(table) == 4 and set(table["termination"]) == {"completed"}
    assert yaml.safe_load((out / "campaign.yaml").read_text())["set"]["duration"] == 1
    lines = proc.stdout.splitlines()
    assert [s.strip() for s in lines if s[:1] not in "┏┃┡│└"] == ["none", "eso", "outcomes"]
    assert sum(line.startswith("│ rmse_position ") for line in lines) == 2
    done = [line.split("│")[1:-1] for line in lines if line.startswith(("│ none ", "│ eso "))]
    assert [[c.strip() for c in row] for row in done] == [["none", "2", "2"], ["eso", "2", "2"]]
    assert "saved to out" in proc.stderr

    before = _mtimes(out)
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(cli.app, [*args, "--executor", "serial"])
    assert result.exit_code == 0, result.output
    assert "resuming: 4 of 4 runs already done" in result.output
    assert _mtimes(out) == before


def test_cli_interrupted_exits_130_and_keeps_what_is_done(tmp_path, monkeypatch):
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(TINY, sort_keys=False))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(cmp, "execute_run", Spy(stop_after=1))
    args = ["campaign", "tiny.yaml", "--out", "out", "--executor", "serial"]
    result = CliRunner().invoke(cli.app, args)
    assert result.exit_code == 130
    assert "run the same command again to resume" in result.output
    assert len(pd.read_parquet(tmp_path / "out" / "results.parquet")) == 1


def test_cli_help_has_an_example():
    result = CliRunner().invoke(cli.app, ["campaign", "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0
    assert "Example: quadmpc campaign examples/campaign-estimators.yaml" in result.output


CLI_BAD = [
    (["campaign", "bad.yaml"], "bogus: Extra inputs are not permitted"),
    (["campaign", "missing.yaml"], "missing.yaml: no such campaign file"),
    (["campaign", "good.yaml", "--set", "controller.estimator.kind=particle"], "run 'tiny, seed"),
    (["campaign", "good.yaml", "--set", "seed=3"], "override seed"),
    (["campaign", "good.yaml", "--executor", "slurm"], "--executor 'slurm'"),
    (["campaign", "good.yaml", "--out", "taken"], "holds no campaign.yaml"),
]


@pytest.mark.parametrize(("args", "message"), CLI_BAD, ids=[m for _, m in CLI_BAD])
def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path, monkeypatch, args, message):
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump({**TINY, "bogus": 1}))
    (tmp_path / "good.yaml").write_text(yaml.safe_dump({**TINY, "variants": {}, "seeds": [0]}))
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "notes.txt").write_text("mine")
    monkeypatch.chdir(tmp_path)
    before = _tree(tmp_path)
    result = CliRunner().invoke(cli.app, args, env={"COLUMNS": "200"})
    assert result.exit_code == 2, result.output
    assert result.output.startswith("error: ") and message in result.output
    assert _tree(tmp_path) == before


# -- dask ------------------------------------------------------------------------------------
def test_dask_cluster_gives_the_serial_table(tiny, serial_table, tmp_path):
    from dask.distributed import LocalCluster

    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        table = cmp.run_campaign(
            tiny, tmp_path, executor="dask", scheduler=cluster.scheduler_address
        )
    pd.testing.assert_frame_equal(_flight(table), _flight(serial_table), check_exact=True)
    assert json.loads((tmp_path / "results" / f"{tiny.runs()[0].id}.json").read_text())[
        "overrides"
    ] == json.loads(json.dumps(tiny.runs()[0].overrides))


def test_dask_starts_its_own_loopback_cluster(tiny, serial_table, tmp_path):
    table = cmp.run_campaign(tiny, tmp_path, executor="dask", workers=1)
    pd.testing.assert_frame_equal(_flight(table), _flight(serial_table), check_exact=True)


def test_an_interrupted_run_is_never_saved_as_done(tmp_path, monkeypatch):
    from quadmpc.result import Termination

    real_run = QuadrotorScenario.run

    def cut_short(scenario, progress=None, **kwargs):
        result = real_run(scenario, progress, **kwargs)
        result.termination = Termination.INTERRUPTED  # as if Ctrl-C hit mid-run
        return result

    monkeypatch.setattr(QuadrotorScenario, "run", cut_short)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        cmp.run_campaign(cmp.campaign_from_dict(TINY), out, executor="serial")
    assert not list((out / "results").glob("*.json"))  # nothing recorded as finished
    monkeypatch.setattr(QuadrotorScenario, "run", real_run)
    table = cmp.run_campaign(cmp.campaign_from_dict(TINY), out, executor="serial")
    assert len(table) == 4 and set(table["termination"]) == {"completed"}


def test_dask_executor_names_the_extra_when_dask_is_missing(monkeypatch):
    real = cmp.importlib.util.find_spec
    monkeypatch.setattr(
        cmp.importlib.util, "find_spec", lambda name: None if name == "distributed" else real(name)
    )
    with pytest.raises(ConfigError, match=r"pip install 'quadmpc\[distributed\]'"):
        cmp._check_executor("dask", None, None)


def test_summary_of_infinite_metrics_warns_nothing_and_outcomes_follow_the_enum():
    """A fault never detected has detection_delay = inf: its mean is inf, its std NaN, and
    no RuntimeWarning reaches the user; outcome columns follow Termination's order."""
    table = pd.DataFrame(
        {
            "id": ["a", "b", "c"],
            "group": ["g", "g", "h"],
            "termination": ["diverged", "completed", "degraded"],
            "message": ["", "", ""],
            "wall_time": [1.0, 2.0, 3.0],
            "detection_delay": [np.inf, np.inf, 0.3],
        }
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        summary = cmp.summarize(table)
    g = summary[(summary["group"] == "g") & (summary["metric"] == "detection_delay")].iloc[0]
    assert g["mean"] == np.inf and np.isnan(g["std"]) and g["count"] == 2
    counts = cmp.outcomes(table)
    assert list(counts.columns) == ["group", "runs", "completed", "diverged", "degraded"]
    assert counts.values.tolist() == [["g", 2, 1, 1, 0], ["h", 1, 0, 0, 1]]


def test_the_comparison_table_script_summarises_and_marks_the_best():
    """examples/compare/table.py: per controller, runs completed, means, the largest tilt
    of any seed in degrees, and the best value of each column in bold."""
    import importlib.util
    import math

    path = Path(__file__).resolve().parents[1] / "examples" / "compare" / "table.py"
    spec = importlib.util.spec_from_file_location("compare_table", path)
    table = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(table)
    runs = pd.DataFrame(
        {
            "variant": ["mpc", "mpc", "pid", "pid"],
            "termination": ["completed", "completed", "completed", "diverged"],
            "rmse_position": [0.1, 0.3, 0.4, 0.6],
            "max_error_x": [0.5, 0.7, 0.9, 1.0],
            "max_error_y": [0.6, 0.2, 0.1, 1.5],
            "tilt_max": [0.1, 0.2, 0.15, 0.12],
        }
    )
    summary = table.case_table(runs)
    assert summary.loc["mpc", "completed"] == 2 and summary.loc["pid", "completed"] == 1
    assert summary.loc["mpc", "rmse_position"] == pytest.approx(0.2)
    assert summary.loc["pid", "max_error"] == pytest.approx(1.2)  # mean of 0.9 and 1.5
    assert summary.loc["mpc", "tilt_max"] == pytest.approx(math.degrees(0.2))
    text = table.markdown(summary, 2).splitlines()
    assert text[2].startswith("| mpc | **2/2** | **0.2** | **0.65** |")
    assert text[3].startswith("| pid | 1/2 | 0.5 | 1.2 | **8.59** |")


def _kept(sc):
    """The controller a worker flies for ``sc`` (kept from its last run, or new)."""
    return cmp._controller(*cmp._validated(sc.to_dict()))


_QUAD_PRESETS = [
    s["name"] for s in list_scenarios() if load_scenario(s["name"]).kind == "quadrotor"
]
_TIMING_METRICS = ("wall_time", "real_time_factor", "solve_us")


@pytest.mark.parametrize("name", _QUAD_PRESETS)
def test_a_kept_controller_flies_the_next_seed_as_a_new_one_would(name):
    # a campaign worker keeps its last run's controller for the next run of the same design
    changes: dict = {"duration": 1.0}
    if name.startswith(
        "motor-fault"
    ):  # its fault, at 10 s, moved just past the detector arming (5 s)
        changes = {"duration": 6.0, "faults": [{"rotor": 1, "efficiency": 0.5, "t0": 5.2}]}
    sc = load_scenario(name, {**changes, "seed": 1})
    other = load_scenario(name, {**changes, "seed": 2})
    fresh = sc.run()
    if name.startswith("motor-fault"):
        assert any(e["kind"] == "fault-detected" for e in fresh.events), fresh.events
    kept = _kept(other)
    other.run(controller=kept)  # flown once before, on another seed
    assert _kept(sc) is kept
    again = sc.run(controller=kept)
    assert again.termination == fresh.termination
    for field in ("t", "x", "U", "w", "saturated", "d_est", "d_true"):
        np.testing.assert_array_equal(getattr(again, field), getattr(fresh, field), field)
    assert again.loops.keys() == fresh.loops.keys()
    for loop, log in fresh.loops.items():
        for key, column in log.items():
            if key != "solve_time":
                np.testing.assert_array_equal(again.loops[loop][key], column, f"{loop}.{key}")
    assert again.events == fresh.events
    timing = [k for k in fresh.metrics if k.startswith(_TIMING_METRICS)]
    strip = lambda m: {k: v for k, v in m.items() if k not in timing}  # noqa: E731
    assert strip(again.metrics) == strip(fresh.metrics)


def test_a_worker_builds_anew_for_another_design_another_thread_or_after_a_failure():
    import threading

    sc = load_scenario("thesis-fig-3.9", {"duration": 0.5})
    first = _kept(sc)
    assert _kept(load_scenario("thesis-fig-3.9", {"duration": 0.5, "seed": 9})) is first
    changed = load_scenario("thesis-fig-3.9", {"duration": 0.5, "controller.loops.x.N": 20})
    assert _kept(changed) is not first
    assert _kept(sc) is not first  # only the last design is kept
    kept = _kept(sc)
    elsewhere: list[object] = []
    thread = threading.Thread(target=lambda: elsewhere.append(_kept(sc)))
    thread.start()
    thread.join()
    assert elsewhere[0] is not kept  # a thread of an in-process cluster has its own
    assert _kept(sc) is kept
    ladrc = cmp.execute_run(load_scenario("thesis-fig-4.3").to_dict(), ["*"])
    assert ladrc["termination"] == "completed"
    assert _kept(sc) is kept  # an LADRC experiment in between keeps it

    def boom(*args, **kwargs):
        raise RuntimeError("a bug")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(QuadrotorScenario, "run", boom)
        out = cmp.execute_run(sc.to_dict(), ["rmse_*"])
    assert out["termination"] == "error" and "a bug" in out["message"]
    assert _kept(sc) is not kept  # the failed run's controller is not flown again


def test_a_serial_campaign_lets_go_of_its_last_controller(tiny, tmp_path):
    # the calling thread keeps nothing of the campaign once it has run (a few MB)
    kept: list[object] = []
    real = cmp._controller

    def spy(sc, design):
        kept.append(real(sc, design))
        return kept[-1]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cmp, "_controller", spy)
        cmp.run_campaign(tiny, tmp_path, executor="serial")
    assert len(kept) == 4 and len({id(c) for c in kept}) == 2  # kept from seed to seed
    assert vars(cmp._BUILT) == {}


def test_a_worker_validates_only_what_differs_from_its_last_run_but_the_seed():
    from quadmpc.io.scenario import scenario_from_dict

    base = load_scenario("thesis-fig-3.9", {"duration": 0.5}).to_dict()
    first, _ = cmp._validated(base)
    for seed in (0, 7, 2**40):
        data = {**base, "seed": seed}
        got, _ = cmp._validated(data)
        assert got == scenario_from_dict(data) and got.seed == seed
    assert cmp._validated(base)[0] is not first  # a copy on its seed, never the kept one itself
    for bad_seed in (-1, 1.5, True, "3"):  # refused as a new scenario would be
        with pytest.raises(ConfigError, match="seed"):
            cmp._validated({**base, "seed": bad_seed})
    changed = {**base, "duration": 0.25}
    assert cmp._validated(changed)[0].duration == 0.25
    broken = {**base, "duration": -1.0}
    with pytest.raises(ConfigError, match="duration"):
        cmp._validated(broken)
    with pytest.raises(ConfigError, match="duration"):
        cmp._validated({**broken, "seed": 3})  # a failed validation is not kept


@pytest.mark.parametrize(("wall", "largest"), [(0.001, cmp.MAX_BATCH), (0.05, 5), (2.0, 1)])
def test_runs_are_sent_in_batches_of_about_a_quarter_second(wall, largest):
    from concurrent.futures import Future

    in_flight, sizes, peak = [], [], [0]

    def submit(batch):
        sizes.append(len(batch))
        future: Future = Future()
        future.set_result([{"wall_time": wall, "seed": args[0]["seed"]} for args in batch])
        in_flight.append(future)
        peak[0] = max(peak[0], len(in_flight))
        return future

    def wait_first(futures):
        done = futures[:1]
        in_flight.remove(done[0])
        return done

    tasks = [(f"run-{i}", ({"seed": i}, [], None)) for i in range(200)]
    for runs in (None, len(tasks)):
        sizes.clear()
        got = list(cmp._bounded(tasks, submit, wait_first, window=4, runs=runs))
        assert [run_id for run_id, _ in got] == [run_id for run_id, _ in tasks]  # each once
        assert all(out["seed"] == int(run_id.split("-")[1]) for run_id, out in got)
        assert sizes[0] == 1 and max(sizes) == largest == cmp._batch_size([wall])
        assert peak[0] <= 4  # batches in flight
        assert sum(sizes) == len(tasks)
    # told how many runs come, the batches shrink to single runs at the end: each at most
    # an eighth (2 x window) of the runs not yet sent
    left = len(tasks) - np.cumsum([0, *sizes[:-1]])
    assert all(size <= max(1, -(-n // 8)) for size, n in zip(sizes, left, strict=True))
    assert sizes[-3:] == [1, 1, 1]


def test_execute_runs_runs_a_batch_in_order():
    data = load_scenario("thesis-fig-3.9", {"duration": 0.2}).to_dict()
    outs = cmp.execute_runs([({**data, "seed": s}, ["rmse_*"], None) for s in (3, 1, 2)])
    single = [cmp.execute_run({**data, "seed": s}, ["rmse_*"]) for s in (3, 1, 2)]
    assert [o["metrics"] for o in outs] == [o["metrics"] for o in single]
    assert all(o["termination"] == "completed" for o in outs)


@settings(max_examples=150, deadline=None)
@given(
    names=st.lists(st.text("abxyz_01*?[]!", min_size=1, max_size=8), max_size=12, unique=True),
    patterns=st.lists(st.text("abxyz_01*?[]!", max_size=6), max_size=4),
)
def test_metrics_are_selected_as_fnmatch_selects_them(names, patterns):
    import fnmatch

    metrics = {name: i for i, name in enumerate([*names, "termination", "scenario"])}
    got = cmp.select_metrics(metrics, patterns)
    want = [
        n
        for n in names
        if n not in ("termination", "scenario") and any(fnmatch.fnmatch(n, p) for p in patterns)
    ]
    assert list(got) == want and all(got[n] == metrics[n] for n in want)


def test_a_run_sent_as_its_json_text_is_the_run_sent_as_data():
    """A campaign sends each run's JSON text (the worker reads it); the outcome is that of
    the same scenario sent as plain data."""
    campaign = cmp.campaign_from_dict({**TINY, "seeds": [4], "variants": {}})
    (run,) = campaign.runs()
    as_text = cmp.execute_run(run.text, ["*"])
    as_data = cmp.execute_run(run.scenario, ["*"])
    assert as_text["termination"] == as_data["termination"] == "completed"
    timed = ("time", "solve_us", "real_time")  # wall-clock measurements
    deterministic = {k: v for k, v in as_data["metrics"].items() if not any(w in k for w in timed)}
    assert deterministic and {k: as_text["metrics"][k] for k in deterministic} == deterministic


def test_a_record_is_written_as_write_json_writes_it(tmp_path):
    from quadmpc.io.files import jsonable, write_json

    record = {"id": "r-1", "seed": 1, "metrics": {"rmse": np.float64(0.25), "bad": np.inf}}
    cmp._write_record(tmp_path, record)
    data = jsonable(record)
    (tmp_path / "ref").mkdir()
    write_json(tmp_path / "ref", "r-1.json", {**data, "checksum": cmp._checksum(data)})
    assert (tmp_path / "r-1.json").read_bytes() == (tmp_path / "ref" / "r-1.json").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r-1.json", "ref"]
