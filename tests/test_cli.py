"""The ``quadmpc`` command line, end to end: files written, tables printed, bad input refused."""

import io
import json
import os
import re
import subprocess
import sys
from importlib import metadata, resources
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rich.console import Console
from typer.testing import CliRunner

from quadmpc import cli
from quadmpc.errors import SimulationError
from quadmpc.io import simulate_scenario as simulate
from quadmpc.io.files import load_result, load_scenario_of
from quadmpc.io.scenario import QuadrotorScenario, load_scenario

ENV = {**os.environ, "MPLBACKEND": "Agg", "COLUMNS": "200"}
SIX = "[x, y, z, phi, theta, psi]"
FIGURES = ("positions", "angles", "inputs", "disturbances", "trajectory")
DATA_FILES = (
    "scenario.yaml",
    "timeseries.parquet",
    "timeseries.csv",
    "loops.parquet",
    "metrics.json",
    "manifest.json",
)


def quadmpc(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "quadmpc.cli", *args],
        cwd=cwd,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )


def _table_rows(stdout: str) -> dict[str, list[str]]:
    """The body rows of a rich table: first cell → the other cells."""
    rows = {}
    for line in stdout.splitlines():
        cells = [c.strip() for c in line.strip().strip("│").split("│")]
        if line.startswith("│") and cells[0]:
            rows[cells[0]] = cells[1:]
    return rows


@pytest.fixture(scope="module")
def main_job(tmp_path_factory) -> Path:
    """The README's main-job command, shortened: ``quadmpc run thesis-fig-4.13``."""
    cwd = tmp_path_factory.mktemp("main-job")
    proc = quadmpc("run", "thesis-fig-4.13", "--set", "duration=2", "--csv", cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    (folder,) = (cwd / "runs").iterdir()
    assert re.fullmatch(r"thesis-fig-4\.13-\d{8}-\d{6}", folder.name)
    assert "Traceback" not in proc.stderr
    (folder / "stdout.txt").write_text(proc.stdout)  # for the table test; not a run file
    (folder / "stderr.txt").write_text(proc.stderr)
    return folder


def test_run_writes_every_file(main_job):
    expected = set(DATA_FILES) | {f"{s}.{ext}" for s in FIGURES for ext in ("png", "pdf")}
    expected |= {"stdout.txt", "stderr.txt"}
    assert {p.name for p in main_job.iterdir()} == expected


def test_run_time_series_reloads_to_the_same_arrays(main_job):
    saved = load_result(main_job)
    again = simulate(load_scenario(main_job / "scenario.yaml"))
    # Logged at the controller's base rate (10 ms): 200 ticks and the last state.
    assert load_scenario_of(main_job).duration == 2.0 and len(saved.t) == 201
    for name in ("t", "x", "U", "w", "d_true", "d_est", "ref_pos"):
        np.testing.assert_array_equal(getattr(saved, name), getattr(again, name), err_msg=name)
    csv = pd.read_csv(main_job / "timeseries.csv")
    np.testing.assert_allclose(csv[["x", "y", "z"]].to_numpy(), saved.x[:, :3], rtol=1e-12)


def test_run_prints_the_metrics_table(main_job):
    record = json.loads((main_job / "metrics.json").read_text())
    assert record["termination"] == "completed"
    rows = _table_rows((main_job / "stdout.txt").read_text())
    assert rows["termination"] == ["completed"]
    for key in ("rmse_x", "rmse_z", "disturbance_rmse_az", "fallbacks_total"):
        assert rows[key] == [f"{record['metrics'][key]:.4g}"], key
    assert rows["fallbacks_total"] == ["0"]


def test_run_prints_where_the_time_went(main_job):
    (line,) = [s for s in (main_job / "stderr.txt").read_text().splitlines() if "timing:" in s]
    record = json.loads((main_job / "metrics.json").read_text())
    steady = record["metrics"]["real_time_factor_steady"]
    assert f"= {steady:.0f}x real time (steady state)" in line
    for part in ("build", "setup", "first tick", "saving", "figures"):
        assert re.search(rf"{part}[^,]* \d+\.\d\d s", line), part


def test_a_flight_is_run_and_saved_without_pandas(tmp_path):
    # pandas takes half a second to import: a flight and its files do without it (the
    # loop table is written from pyarrow), and still read back as the same frames
    code = (
        "import sys; from quadmpc.cli import app\n"
        "try: app(['run', 'thesis-fig-4.13', '--set', 'duration=0.5', '--no-plot', '-o', "
        f"{str(tmp_path / 'run')!r}])\n"
        "except SystemExit as e: assert e.code in (0, None), e.code\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'pandas'))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[]"
    saved = load_result(tmp_path / "run")
    loops = pd.read_parquet(tmp_path / "run" / "loops.parquet")
    assert isinstance(loops["loop"].dtype, pd.CategoricalDtype)
    assert list(loops["loop"].cat.categories) == list(saved.loops)
    assert set(loops["status"]) == {"optimal"}


def test_show_redraws_from_the_saved_folder(main_job, tmp_path):
    for png in main_job.glob("*.png"):
        png.unlink()
    proc = quadmpc("show", str(main_job), "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == json.loads((main_job / "metrics.json").read_text())
    assert {p.stem for p in main_job.glob("*.png")} == set(FIGURES)


def test_compare_prints_one_row_per_variant(tmp_path):
    out = tmp_path / "cmp"
    proc = quadmpc(
        "compare", "thesis-fig-4.13", "--set", "duration=2", "--no-plot", "--out", str(out),
        "--variant", "none:controller.estimator.kind=none",
        "--variant", f"eso6:controller.estimator.kind=eso,controller.estimator.channels={SIX}",
        cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    rows = _table_rows(proc.stdout)
    assert list(rows) == ["none", "eso6"]
    header = next(ln for ln in proc.stdout.splitlines() if "variant" in ln)
    column = [c.strip() for c in header.strip("┃").split("┃")].index("rmse_x") - 1
    summary = json.loads((out / "compare.json").read_text())
    assert [v["label"] for v in summary["variants"]] == ["none", "eso6"]
    folders = {v["label"]: out / v["folder"] for v in summary["variants"]}
    for label in rows:
        saved = load_result(folders[label])
        assert load_scenario_of(folders[label]).seed == 1
        assert rows[label][column] == f"{saved.metrics['rmse_x']:.4g}"
    assert load_scenario_of(folders["eso6"]).controller.estimator.channels == (
        "x", "y", "z", "phi", "theta", "psi",
    )  # fmt: skip
    # A comparison is a one-seed campaign: its table is there too.
    table = pd.read_parquet(out / "results.parquet")
    assert list(table["variant"]) == ["none", "eso6"] and set(table["seed"]) == {1}
    # Estimating x and y as well removes most of the wind's tracking error.
    assert (
        load_result(folders["eso6"]).metrics["rmse_x"]
        < 0.7 * load_result(folders["none"]).metrics["rmse_x"]
    )


def test_compare_flies_each_named_controller(tmp_path):
    """``--controllers`` adds one variant per controller (its architecture) and prints the
    controller table: how each run ended, RMSE, solve time per control tick."""
    out = tmp_path / "ctl"
    proc = quadmpc(
        "compare", "crazyflie-circle", "--set", "duration=2", "--no-plot", "--json",
        "--out", str(out), "--controllers", "mpc-siso,pid",
        cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "compare.json").read_text())
    assert [v["label"] for v in summary["variants"]] == ["mpc-siso", "pid"]
    folders = {v["label"]: out / v["folder"] for v in summary["variants"]}
    assert load_scenario_of(folders["pid"]).controller.architecture == "pid"
    assert load_scenario_of(folders["mpc-siso"]).controller.architecture == "siso"
    shown = json.loads(proc.stdout)
    for label in ("mpc-siso", "pid"):
        metrics = load_result(folders[label]).metrics
        assert metrics["termination"] == "completed"
        assert metrics["solve_us_median"] > 0
        assert shown[label]["metrics"]["rmse_position"] == metrics["rmse_position"]
        assert "solve_us_p95" in shown[label]["metrics"]


@pytest.mark.parametrize(
    ("names", "message"),
    [
        ("mpc-siso,nmpc2", "--controllers: unknown controller 'nmpc2'"),
        ("pid,pid", "--controllers: 'pid' is named twice"),
    ],
)
def test_compare_refuses_bad_controller_lists(tmp_path, names, message):
    proc = quadmpc("compare", "crazyflie-circle", "--controllers", names, cwd=tmp_path)
    assert proc.returncode == 2
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())


def test_list_lists_every_preset_file(tmp_path):
    proc = quadmpc("list", cwd=tmp_path)
    assert proc.returncode == 0
    listed = [line.split()[0] for line in proc.stdout.splitlines()]
    files = sorted(
        Path(e.name).stem
        for e in (resources.files("quadmpc") / "scenarios").iterdir()
        if e.name.endswith((".yaml", ".toml"))
    )
    assert sorted(listed) == files and len(files) >= 1
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("thesis-fig-4.13 "))
    assert "Fig. 4.13" in line


def test_info_prints_versions():
    result = CliRunner().invoke(cli.app, ["info"])
    assert result.exit_code == 0
    versions = dict(line.split() for line in result.output.splitlines() if line.strip())
    assert versions["numpy"] == metadata.version("numpy")
    assert set(cli.PACKAGES) <= set(versions)


def test_every_command_has_help_with_an_example():
    for command in ("list", "run", "compare", "show", "info", "campaign"):
        result = CliRunner().invoke(cli.app, [command, "--help"], env={"COLUMNS": "200"})
        assert result.exit_code == 0
        assert f"Example: quadmpc {command}" in result.output


# -- bad input -------------------------------------------------------------------------------
BAD_FILES = {
    "unknown.yaml": "name: x\nduration: 2\nreference: {kind: step}\nbogus: 1\n",
    "malformed.yaml": "name: x\nduration: [2,\n",
    "tag.yaml": "!!python/object/apply:os.system ['echo pwned']\n",
    "wrong-type.toml": 'name = "x"\nduration = "long"\n[reference]\nkind = "step"\n',
}
BAD_CASES = [
    (["run", "unknown.yaml"], "bogus: Extra inputs are not permitted"),
    (["run", "malformed.yaml"], "malformed.yaml: malformed file"),
    (["run", "tag.yaml"], "could not determine a constructor for the tag"),
    (["run", "wrong-type.toml"], "duration: Input should be a valid number"),
    (
        ["run", "thesis-fig-4.13", "--set", "duration=-1"],
        "duration: Input should be greater than 0",
    ),
    (["run", "thesis-fig-4.13", "--set", "controller.loops.x.N=0"], "controller.loops.x.N"),
    (
        ["run", "thesis-fig-4.13", "--set", "controller.estimator.kind=particle"],
        "'none', 'luenberger'",
    ),
    (["run", "thesis-fig-4.13", "--set", "controller.nope=1"], "controller.nope: Extra inputs"),
    (["run", "thesis-fig-4.13", "--set", "seed=[1"], "--set seed: cannot parse the value '[1'"),
    (["run", "thesis-fig-4.13", "--set", "seed=!!python/object/apply:os.getpid []"], "--set seed"),
    (["run", "thesis-fig-4.13", "--set", "noequals"], "expected path.to.field=value"),
    (["run", "thesis-fig-4.13", "--set", "duration=2.0005"], "not an integer multiple"),
    (["run", "../scenarios/thesis-fig-4.13"], "neither a scenario file"),
    (["run", "no-such-preset"], "unknown scenario 'no-such-preset'; presets: "),
    (["run", "thesis-fig-4.3", "--set", "params.K=-1"], "params: K: must be finite and positive"),
    (["run", "thesis-fig-4.13", "--out", "taken"], "not empty"),
    (["compare", "thesis-fig-4.13", "--variant", "../up:seed=2"], "label '../up'"),
    (["compare", "thesis-fig-4.13", "--variant", "a:seed=x"], "seed: Input should be a valid"),
    (["show", "taken"], "not a saved run"),
    (["show", "no-such-folder"], "no such folder"),
    (["run", "thesis-fig-4.13", "--set", "duration=1e9"], "plant steps; at most 1e+07"),
    (["run", "thesis-fig-4.13", "--set", "plant.dt=1e-9"], "plant steps; at most 1e+07"),
    (["compare", "thesis-fig-4.13", "--variant", "compare.json:seed=1"], "looks like a file"),
]


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    for name, text in BAD_FILES.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "notes.txt").write_text("mine")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _tree(folder: Path) -> dict[str, float]:
    return {str(p.relative_to(folder)): p.stat().st_mtime for p in folder.rglob("*")}


@pytest.mark.parametrize(("args", "message"), BAD_CASES, ids=[" ".join(a) for a, _ in BAD_CASES])
def test_bad_input_exits_2_and_writes_nothing(workdir, args, message):
    before = _tree(workdir)
    result = CliRunner().invoke(cli.app, args, env={"COLUMNS": "200"})
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert result.output.startswith("error: ")
    assert "Traceback" not in result.output
    assert _tree(workdir) == before


def test_bad_input_through_the_console_script(workdir):
    for args, message in (BAD_CASES[2], BAD_CASES[12]):
        proc = quadmpc(*args, cwd=workdir)
        assert proc.returncode == 2
        assert message in proc.stderr and "Traceback" not in proc.stderr
        assert proc.stdout == ""
    assert not (workdir / "runs").exists()


# -- errors during a run ---------------------------------------------------------------------
def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_an_error_while_saving_leaves_no_partial_file(tmp_path, monkeypatch, failing_saves):
    out = tmp_path / "run"
    with monkeypatch.context() as patch:
        failing_saves(OSError(28, "No space left on device"), patch)
        result = CliRunner().invoke(cli.app, ["run", "thesis-fig-4.13", "--set", "duration=1",
                                              "--no-plot", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 1
    assert "error: saving failed: No space left on device" in result.output
    assert "Traceback" not in result.output
    # Nothing half-written under a final name, no temporary left over; the series, written
    # whole as the flight went, is kept.
    assert _listing(out) == ["manifest.json", "metrics.json", "scenario.yaml", "timeseries.parquet"]
    assert _listing(tmp_path) == ["run"]
    record = json.loads((out / "metrics.json").read_text())
    assert record["termination"] == "error"
    assert "saving" in record["message"] and "No space left on device" in record["message"]
    assert load_scenario(out / "scenario.yaml").duration == 1.0


@pytest.mark.parametrize(
    ("error", "code"), [(SimulationError("solver exploded"), 1), (KeyboardInterrupt(), 130)]
)
def test_an_error_during_the_simulation_is_recorded(tmp_path, monkeypatch, error, code):
    def failing(self, progress=None, series_file=None):
        progress(0.5)
        raise error

    monkeypatch.setattr(QuadrotorScenario, "run", failing)
    out = tmp_path / "run"
    result = CliRunner().invoke(cli.app, ["run", "thesis-fig-4.13", "--out", str(out)])
    assert result.exit_code == code
    assert _listing(out) == ["manifest.json", "metrics.json", "scenario.yaml"]
    record = json.loads((out / "metrics.json").read_text())
    assert record["termination"] == "error"
    assert record["message"].startswith("stopped during simulation: " + type(error).__name__)
    assert f"what was done is saved in {out}" in result.output


def test_progress_bar_only_for_runs_longer_than_the_delay(monkeypatch):
    def shown(delay: float) -> str:
        buffer = io.StringIO()
        monkeypatch.setattr(cli, "_err", Console(file=buffer, force_terminal=True, width=80))
        monkeypatch.setattr(cli, "_PROGRESS_DELAY", delay)
        with cli._progress("demo") as update:
            for k in range(11):
                update(k / 10)
        return buffer.getvalue()

    assert "100%" in shown(0.0) and "demo" in shown(0.0)
    assert shown(60.0) == ""


def test_ctrl_c_inside_the_simulation_saves_the_partial_run(tmp_path, monkeypatch):
    from quadmpc.control import QuadController

    real_update = QuadController.update
    calls = {"n": 0}

    def interrupt_after_ten(self, t, x, reference):
        calls["n"] += 1
        if calls["n"] > 10:
            raise KeyboardInterrupt
        return real_update(self, t, x, reference)

    monkeypatch.setattr(QuadController, "update", interrupt_after_ten)
    out = tmp_path / "run"
    args = ["run", "thesis-fig-3.9", "--out", str(out), "--no-plot", "--set", "duration=5"]
    result = CliRunner().invoke(cli.app, args)
    assert result.exit_code == 130
    record = json.loads((out / "metrics.json").read_text())
    assert record["termination"] == "interrupted"
    saved = pd.read_parquet(out / "timeseries.parquet")
    assert saved["t"].iloc[-1] == pytest.approx(1.0)


def test_unwritable_output_folder_refused_before_running(workdir, monkeypatch):
    monkeypatch.setattr(cli.os, "access", lambda path, mode: False)
    before = _tree(workdir)
    result = CliRunner().invoke(cli.app, ["run", "thesis-fig-3.9", "--out", "ro/sub"])
    assert result.exit_code == 2
    assert "is not a writable folder" in result.output
    assert _tree(workdir) == before


def test_show_on_a_corrupted_run_is_a_clear_error(tmp_path):
    out = tmp_path / "run"
    args = ["run", "thesis-fig-3.9", "--out", str(out), "--no-plot", "--set", "duration=1"]
    assert CliRunner().invoke(cli.app, args).exit_code == 0
    (out / "timeseries.parquet").write_bytes(b"not parquet")
    result = CliRunner().invoke(cli.app, ["show", str(out), "--no-plot"])
    assert result.exit_code == 2
    assert "damaged files: timeseries.parquet (11 bytes" in result.output
    assert "Traceback" not in result.output
    (out / "manifest.json").unlink()  # a folder of an older version: no manifest to check
    result = CliRunner().invoke(cli.app, ["show", str(out), "--no-plot"])
    assert result.exit_code == 2
    assert "not a readable saved run" in result.output and "Traceback" not in result.output


def test_the_manifest_is_written_last_and_covers_the_figures(tmp_path):
    out = tmp_path / "run"
    args = ["run", "thesis-fig-3.9", "--out", str(out), "--set", "duration=1"]
    assert CliRunner().invoke(cli.app, args).exit_code == 0
    manifest = json.loads((out / "manifest.json").read_text())
    written = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert set(manifest["files"]) == set(written) - {"manifest.json"}
    assert max(written.values()) == written["manifest.json"]
    # the data are saved before the figures are drawn
    figures = [t for name, t in written.items() if name.endswith((".png", ".pdf"))]
    assert figures and written["metrics.json"] <= min(figures)
