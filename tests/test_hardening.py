"""Hostile and careless input, corrupt files, interruptions: the reproductions of issue 14.

Each test is named after the issue's numbered reproduction it pins (``test_14_1_…``):
one-line errors that name the user's field path and exit with status 2 (nothing written),
or a successful run; within seconds; result folders checked against their manifest.
"""

from __future__ import annotations

import gc
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from quadmpc import cli
from quadmpc.errors import ConfigError
from quadmpc.io import campaign as cmp
from quadmpc.io.files import load_result
from quadmpc.io.readers import MAX_DEPTH, MalformedError, load_json, load_toml, load_yaml
from quadmpc.io.scenario import MAX_LADRC_STEPS, load_scenario

ENV = {**os.environ, "MPLBACKEND": "Agg", "COLUMNS": "200"}
TINY = {
    "name": "tiny",
    "scenario": "thesis-fig-3.9",
    "duration": 0.5,
    "set": {"controller.estimator.kind": "none"},
    "seeds": [0, 1],
}


def _billion_laughs(levels: int = 9) -> str:
    """A YAML alias bomb: ``levels`` levels of nine aliases each (9**levels strings)."""
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels):
        lines.append(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]")
    return "\n".join(lines) + "\n"


def _tree(folder: Path) -> dict[str, float]:
    return {str(p.relative_to(folder)): p.stat().st_mtime for p in folder.rglob("*")}


def invoke(args: list[str], *, timeout: float = 10.0):
    """Run the command line in this process; the result, after checking it took < timeout."""
    start = time.perf_counter()
    result = CliRunner().invoke(cli.app, args, env={"COLUMNS": "200"})
    assert time.perf_counter() - start < timeout, f"{args} took too long"
    assert "Traceback" not in result.output
    return result


def refused(args: list[str], fragment: str, folder: Path) -> str:
    """Check that ``args`` exit with status 2, one ``error:`` line holding ``fragment``,
    and write nothing into ``folder``; return the message."""
    before = _tree(folder)
    result = invoke(args)
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1 and fragment in lines[0], result.output
    assert _tree(folder) == before
    return lines[0]


@pytest.fixture
def here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory) -> Path:
    """A saved 1 s flight with its figures."""
    out = tmp_path_factory.mktemp("saved") / "run"
    result = CliRunner().invoke(cli.app, ["run", "thesis-fig-3.9", "--set", "duration=1",
                                          "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    return out


# -- 1. encodings ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("raw", "fragment"),
    [
        (bytes(range(128, 256)) * 2, "not UTF-8 text (byte 0x80 at offset 0)"),
        ("name: x\n".encode("utf-16"), "UTF-16 text; save it as UTF-8"),
        ("name: x\n".encode("utf-16-le"), "binary data or UTF-16 text (a NUL byte at offset 1)"),
        (b"name: caf\xe9\n", "not UTF-8 text (byte 0xe9 at offset 9)"),
    ],
)
def test_14_1_files_must_be_utf8(here, raw, fragment):
    for name in ("x.yaml", "x.toml"):
        (here / name).write_bytes(raw)
        refused(["run", name], f"{name}: {fragment}", here)
        refused(["campaign", name], f"{name}: {fragment}", here)
    (here / "bom.yaml").write_bytes(
        b"\xef\xbb\xbfname: bom\nduration: 1\nreference: {kind: step}\n"
    )
    assert load_scenario(here / "bom.yaml").name == "bom"  # a UTF-8 byte-order mark is fine


# -- 2. nesting ----------------------------------------------------------------------------------
def test_14_2_deep_nesting_is_refused_in_every_format(here):
    deep = 600
    (here / "deep.yaml").write_text("name: x\nreference: " + "[" * deep + "]" * deep + "\n")
    (here / "deep.toml").write_text("name = 'x'\nreference = " + "[" * deep + "]" * deep + "\n")
    for name in ("deep.yaml", "deep.toml"):
        refused(["run", name], f"nested deeper than {MAX_DEPTH} levels", here)
    for parse, text in ((load_json, "[" * 100_000 + "]" * 100_000), (load_yaml, "{a: " * 40)):
        with pytest.raises(MalformedError, match="nested deeper"):
            parse(text)
    assert load_toml("a = [[1]]") == {"a": [[1]]}


# -- 3. alias bombs ------------------------------------------------------------------------------
@pytest.mark.parametrize("where", ["vehicle.overrides.source", "plant.mismatch.mass"])
def test_14_3_alias_bombs_are_refused_at_once(here, where):
    section, block, field = where.split(".")
    text = _billion_laughs() + (
        f"name: bomb\nduration: 1\nreference: {{kind: step}}\n{section}: {{{block}: "
        f"{{{field}: *l8}}}}\n"
    )
    (here / "bomb.yaml").write_text(text)
    start = time.perf_counter()
    refused(["run", "bomb.yaml"], "more than 200000 values (aliases expanded)", here)
    assert time.perf_counter() - start < 3
    refused(["run", "thesis-fig-3.9", "--set", f"{where}={_billion_laughs(7)}"], where, here)


def test_14_3_free_form_blocks_are_typed_or_bounded():
    with pytest.raises(ConfigError, match=r"^vehicle\.overrides\.source: String should have at"):
        load_scenario("thesis-fig-3.9", {"vehicle.overrides.source": "x" * 2000})
    with pytest.raises(ConfigError, match=r"^reference: more than 200000 values"):
        load_scenario("thesis-fig-3.9", {"reference.points": [[0, 0, 0]] * 70_000})
    sc = load_scenario("thesis-fig-3.9", {"vehicle.overrides": {"mass": 8.8, "drag": [0, 0, 1]}})
    assert sc.to_dict()["vehicle"]["overrides"] == {"mass": 8.8, "drag": [0.0, 0.0, 1.0]}
    assert sc.vehicle.params().drag == (0.0, 0.0, 1.0)


# -- 4. mistyped overrides -----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("controller.architecture=[a]", "controller.architecture: Input should be 'siso', 'cas"),
        ("vehicle.overrides.drag=5", "vehicle.overrides.drag: Input should be a valid tuple"),
        ("vehicle.overrides.source=!!binary /w==", "could not determine a constructor"),
        ("vehicle.overrides.mass=[1, 2]", "vehicle.overrides.mass: Input should be a valid number"),
        ("controller.loops.x.bounds=7", "controller.loops.x.bounds: Input should be a valid dict"),
        ("reference.kind={a: 1}", "reference"),
    ],
)
def test_14_4_mistyped_overrides_name_the_field(here, item, message):
    refused(["run", "thesis-fig-3.9", "--set", item], message, here)


# -- 5, 6. LADRC limits --------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("preset", "item", "message"),
    [
        ("thesis-fig-4.3", "params.t_end=1e12", "params.t_end: expected 0 or a magnitude"),
        ("thesis-fig-4.3", "params.t_end=1e6", f"samples; at most {MAX_LADRC_STEPS}"),
        ("thesis-fig-4.6", "params.Ts=1e-9", "params.Ts: expected 0 or a magnitude"),
        ("thesis-fig-4.3", "params.d_amp=1e300", "params.d_amp: expected 0 or a magnitude"),
        ("thesis-fig-4.3", "params.r_amp=.nan", "params.r_amp: Input should be a finite number"),
        ("ladrc-robustness", "params.values=[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, "
         "15, 16, 17, 18, 19, 20, 21]", "params.values: List should have at most 20 items"),
        ("thesis-fig-4.3", "params.K=x", "params.K: Input should be a valid number"),
    ],
)  # fmt: skip
def test_14_5_6_ladrc_experiments_are_bounded(here, preset, item, message):
    refused(["run", preset, "--set", item], message, here)


def test_14_6_an_unstable_ladrc_loop_ends_as_diverged(here):
    args = ["run", "thesis-fig-4.6", "--no-plot", "--out", "o", "--set", "params.K=1000"]
    result = invoke(args, timeout=60)
    assert result.exit_code == 0, result.output
    record = json.loads((here / "o" / "metrics.json").read_text())
    assert record["termination"] == "diverged" and record["metrics"]["diverged"] == 1.0


# -- 7. physically impossible plants -------------------------------------------------------------
def test_14_7_a_plant_that_cannot_hover_is_refused_before_flying(here):
    message = refused(
        ["run", "thesis-fig-3.9", "--set", "duration=10", "--set", "plant.mismatch.mass=80"],
        "plant.mismatch.mass: the plant cannot hover: its weight 784 N is more than",
        here,
    )
    assert "QuadParams" not in message
    refused(["run", "thesis-fig-3.9", "--set", "vehicle.overrides.kf=1"],
            "vehicle.overrides.kf: the vehicle cannot hover", here)  # fmt: skip
    refused(["run", "thesis-fig-3.9", "--set", "plant.mismatch.mass=-1"],
            "plant.mismatch.mass: must be finite and positive", here)  # fmt: skip


# -- 8, 9. save errors and --overwrite -----------------------------------------------------------
def test_14_8_an_output_folder_that_cannot_be_made_is_refused_before_flying(here):
    (here / "file").write_text("")
    refused(["run", "thesis-fig-3.9", "--out", "file/sub"], "file is not a writable folder", here)
    result = invoke(["run", "thesis-fig-3.9", "--out", "/proc/quadmpc-test"])
    assert result.exit_code == 2 and result.output.startswith("error: --out /proc/quadmpc-test")


def test_14_9_overwrite_replaces_a_run_as_a_whole(here, monkeypatch, failing_saves):
    first = ["run", "thesis-fig-3.9", "--set", "duration=1", "--out", "o", "--csv"]
    assert invoke(first, timeout=60).exit_code == 0
    before = {p.name: p.read_bytes() for p in (here / "o").iterdir()}
    assert "timeseries.csv" in before and "positions.png" in before
    # a failed overwrite (full disk) leaves the previous run as it was
    with monkeypatch.context() as patch:
        failing_saves(OSError(28, "No space left on device"), patch)
        result = invoke(["run", "thesis-fig-3.9", "--set", "duration=0.5", "--out", "o",
                         "--overwrite", "--no-plot"], timeout=60)  # fmt: skip
    assert result.exit_code == 1
    assert "the previous run in" in result.output and "is unchanged" in result.output
    assert {p.name: p.read_bytes() for p in (here / "o").iterdir()} == before
    assert sorted(p.name for p in here.iterdir()) == ["o"]  # no staged folder left behind
    # a successful one leaves no stale file of the old run
    again = ["run", "thesis-fig-3.9", "--set", "duration=0.5", "--out", "o", "--overwrite",
             "--no-plot"]  # fmt: skip
    assert invoke(again, timeout=60).exit_code == 0
    names = {p.name for p in (here / "o").iterdir()}
    assert names == {"scenario.yaml", "timeseries.parquet", "loops.parquet", "metrics.json",
                     "manifest.json"}  # fmt: skip
    assert load_result(here / "o").t[-1] == pytest.approx(0.5)
    # --overwrite replaces only a saved run
    (here / "mine").mkdir()
    (here / "mine" / "notes.txt").write_text("mine")
    refused(["run", "thesis-fig-3.9", "--out", "mine", "--overwrite"], "holds no run", here)


# -- 11. interruptions while saving or drawing ---------------------------------------------------
def test_14_11_an_interruption_while_saving_leaves_no_temporary_file(here, failing_saves):
    failing_saves(KeyboardInterrupt())
    result = invoke(["run", "thesis-fig-3.9", "--set", "duration=0.5", "--out", "o"], timeout=60)
    assert result.exit_code == 130
    assert "interrupted during saving" in result.output
    files = [p.name for p in here.rglob("*")]
    assert not [name for name in files if name.endswith(".tmp")], files
    # the series, written as the flight went, is whole; what saving wrote is not kept
    expected = ["manifest.json", "metrics.json", "o", "scenario.yaml", "timeseries.parquet"]
    assert sorted(files) == expected
    assert len(pd.read_parquet(here / "o" / "timeseries.parquet")) == 6  # 0.5 s at 10 Hz, t = 0


def test_14_11_an_interruption_while_drawing_keeps_the_run(here, monkeypatch):
    from quadmpc.simulation import SimResult

    def interrupted(self):
        raise KeyboardInterrupt

    real = SimResult.figures
    monkeypatch.setattr(SimResult, "figures", interrupted)
    result = invoke(["run", "thesis-fig-3.9", "--set", "duration=0.5", "--out", "o"], timeout=60)
    assert result.exit_code == 130
    assert "interrupted while drawing the figures; the run is saved in" in result.output
    assert load_result(here / "o").termination.value == "completed"
    monkeypatch.setattr(SimResult, "figures", real)
    assert invoke(["show", "o"], timeout=60).exit_code == 0
    assert (here / "o" / "positions.png").is_file()


def _quadmpc(*args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "quadmpc", *args],
        cwd=cwd,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def test_14_11_ctrl_c_while_the_workers_draw_keeps_the_run_and_leaves_no_process(here):
    """Ctrl-C from a terminal reaches the whole process group: the fork server and the
    figure workers ignore it; the command stops them, removes their half-written files and
    exits 130, the run saved."""
    proc = _quadmpc("run", "thesis-fig-4.13", "--out", "o", cwd=here)
    folder = here / "o"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if folder.is_dir() and any(folder.glob("*.png")):  # the workers are drawing
            break
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted while drawing the figures; the run is saved in" in err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert not [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]
    assert len(list(folder.glob("*.png"))) < 5  # stopped while drawing
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:  # the fork server and its workers end with it
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail("a process of the command outlived it")
    shown = subprocess.run(
        [sys.executable, "-m", "quadmpc", "show", "o", "--no-plot"],
        cwd=here,
        env=ENV,
        capture_output=True,
        text=True,
    )
    assert shown.returncode == 0, shown.stderr


def test_14_11_sigterm_saves_the_partial_flight_and_exits_143(here):
    proc = _quadmpc("run", "thesis-fig-3.9", "--set", "duration=3600", "--out", "o", cwd=here)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and proc.poll() is None:
        # the 1-hour flight (about 15 s of computing) is under way once the staged
        # folder exists and the controllers are built
        if any(p.name.startswith(".o.") for p in here.iterdir()):
            time.sleep(4.0)
            break
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "Traceback" not in err
    record = json.loads((here / "o" / "metrics.json").read_text())
    assert record["termination"] == "interrupted"
    assert 0 < load_result(here / "o").t[-1] < 3600
    assert [p.name for p in here.iterdir()] == ["o"]
    assert not list((here / "o").glob("*.png"))  # an interrupted run ends without figures


def test_14_10_ctrl_c_while_loading_prints_no_traceback(here):
    for delay in (0.3, 1.5):
        proc = _quadmpc("list", cwd=here)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        assert "Traceback" not in err and "KeyboardInterrupt" not in err
        # 0 if it finished first; killed by the signal (-2) if it came while Python itself
        # was starting, before any handler could be installed
        assert proc.returncode in (0, 130, -signal.SIGINT)


def test_14_10_a_signal_after_the_command_returned_leaves_its_exit_status(monkeypatch):
    # a SIGTERM while the interpreter tears down (joining a campaign's finished workers, after
    # Python restored the default handlers) must not turn a complete command into -15
    from quadmpc.__main__ import main

    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    monkeypatch.setattr(sys, "argv", ["quadmpc", "info"])
    try:
        with pytest.raises(SystemExit) as exit_:
            main()
        assert exit_.value.code in (0, None)
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        # what is alive is out of the collector's reach: the teardown does not walk it
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()
        for sig, handler in saved.items():
            signal.signal(sig, handler)


def test_14_10_ctrl_c_while_the_command_line_is_built_prints_no_traceback(monkeypatch, capsys):
    # after the imports and before a command's own handling (typer turning the functions
    # into commands), Ctrl-C ends the command with status 130, one line and no traceback
    import typer.main

    from quadmpc import _interrupt
    from quadmpc.__main__ import main

    def interrupted(*args, **kwargs):
        _interrupt._stop(signal.SIGINT, None)  # what the handler does on a Ctrl-C

    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    monkeypatch.setattr(_interrupt, "_received", [])
    monkeypatch.setattr(typer.main, "get_command", interrupted)
    monkeypatch.setattr(sys, "argv", ["quadmpc", "list"])
    try:
        try:
            main()
        except KeyboardInterrupt:  # would end the whole test session: fail this test instead
            pytest.fail("the interruption escaped the command line")
        except SystemExit as exit_:
            assert exit_.code == 130
        else:
            pytest.fail("the command line ended without an exit status")
        assert capsys.readouterr().err == "interrupted\n"
    finally:
        gc.unfreeze()
        for sig, handler in saved.items():
            signal.signal(sig, handler)


def test_the_fork_server_keeps_its_workers_start_failures_off_the_terminal():
    # the fork server imports the lifeline with QUADMPC_FOLLOW_PID set; its excepthook,
    # inherited by the workers it forks, prints nothing (a worker forked while its campaign
    # stops cannot rebuild the pool's semaphores); any other importer keeps Python's
    code = (
        "import sys; from quadmpc import _lifeline; "
        "print(sys.excepthook is _lifeline._quiet_start_failure); raise FileNotFoundError(2)"
    )
    for follow, quiet in ((str(os.getpid()), True), (None, False)):
        env = {k: v for k, v in ENV.items() if k != "QUADMPC_FOLLOW_PID"}
        env.update({} if follow is None else {"QUADMPC_FOLLOW_PID": follow})
        proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
        assert proc.stdout.strip() == str(quiet)
        assert ("Traceback" in proc.stderr) is not quiet


@pytest.mark.parametrize(
    ("args", "early"),
    [
        (["campaign", "c.yaml"], "campaign"),
        (["campaign", "c.yaml", "--workers", "2"], "campaign"),
        (["campaign", "c.yaml", "--executor", "serial"], None),
        (["campaign", "c.yaml", "--executor=dask"], None),
        (["campaign", "--help"], None),
        (["run", "thesis-fig-3.9"], "figures"),
        (["run", "thesis-fig-3.9", "--no-plot"], None),
        (["run", "--help"], None),
        (["compare", "thesis-fig-3.9", "--variant", "a:duration=1"], "figures"),
        (["show", "runs/x"], "figures"),
        (["show", "runs/x", "--no-plot"], None),
        (["list"], None),
        ([], None),
    ],
)
@pytest.mark.parametrize("cores", [1, 2])
def test_the_fork_server_starts_early_for_the_commands_that_fork(args, early, cores, monkeypatch):
    from quadmpc import _forkserver
    from quadmpc.__main__ import early_fork_server

    monkeypatch.setattr(_forkserver, "worker_count", lambda: cores)
    expected = {"campaign": _forkserver.PRELOAD, "figures": _forkserver.FIGURES, None: None}
    if early == "figures" and cores == 1:  # figures are drawn in this process then
        early = None
    assert early_fork_server(args) == expected[early]


# -- 12. show on corrupt runs --------------------------------------------------------------------
def _copy(saved: Path, to: Path) -> Path:
    shutil.copytree(saved, to)
    return to


def test_14_12_show_names_the_damaged_file(saved_run, tmp_path):
    files = sorted(json.loads((saved_run / "manifest.json").read_text())["files"])
    assert {"timeseries.parquet", "metrics.json", "positions.png", "scenario.yaml"} <= set(files)
    cases = 0
    for name in [*files, "manifest.json"]:
        size = (saved_run / name).stat().st_size
        for start, length in ((0, 1), (size // 2, 200), (max(0, size - 3), 3)):
            folder = _copy(saved_run, tmp_path / f"case{cases}")
            data = bytearray((folder / name).read_bytes())
            for i in range(start, min(size, start + length)):
                data[i] ^= 0x5A
            (folder / name).write_bytes(bytes(data))
            result = invoke(["show", str(folder), "--no-plot"])
            assert result.exit_code == 2, (name, start, result.output)
            assert name in result.output.splitlines()[0], (name, start, result.output)
            cases += 1
            shutil.rmtree(folder)
    truncated = _copy(saved_run, tmp_path / "truncated")
    (truncated / "loops.parquet").write_bytes((truncated / "loops.parquet").read_bytes()[:100])
    assert "loops.parquet (100 bytes" in invoke(["show", str(truncated), "--no-plot"]).output
    assert cases >= 3 * len(files)


@pytest.mark.parametrize(
    ("damage", "fragment"),
    [
        (lambda f: pd.DataFrame({"t": []}).to_parquet(f / "timeseries.parquet"), "no samples"),
        (lambda f: pd.DataFrame({"t": ["a"], "x": ["b"]}).to_parquet(f / "timeseries.parquet"),
         "not a readable saved run"),
        (lambda f: (f / "metrics.json").write_text(json.dumps(
            {**json.loads((f / "metrics.json").read_text()), "metrics": None})),
         "metrics: Input should be a valid dictionary"),
        (lambda f: (f / "metrics.json").write_text("[" * 5000 + "]" * 5000), "nested deeper"),
        (lambda f: (f / "compare.json").write_text('{"variants": [{"label": "../x"}]}'),
         "compare.json: not a comparison"),
        (lambda f: (f / "compare.json").write_text('{"variants": 3}'), "not a comparison"),
    ],
)  # fmt: skip
def test_14_12_show_refuses_foreign_content(saved_run, tmp_path, damage, fragment):
    folder = _copy(saved_run, tmp_path / "run")
    (folder / "manifest.json").unlink()  # as a folder of an older version, or hand-made
    damage(folder)
    result = invoke(["show", str(folder), "--no-plot"])
    assert result.exit_code == 2, result.output
    assert fragment in result.output


# -- 13. campaign resume over damaged files ------------------------------------------------------
def test_14_13_damaged_records_are_reported_and_run_again(here):
    campaign = cmp.campaign_from_dict(TINY)
    runs = campaign.runs()
    cmp.run_campaign(campaign, here / "c", executor="serial")
    results = here / "c" / "results"
    (results / f"{runs[0].id}.json").write_bytes(os.urandom(64))
    record = json.loads((results / f"{runs[1].id}.json").read_text())
    del record["metrics"]
    (results / f"{runs[1].id}.json").write_text(json.dumps(record))
    reports: list[str] = []
    table = cmp.run_campaign(campaign, here / "c", executor="serial", report=reports.append)
    assert len(reports) == 2 and all("the run is run again" in r for r in reports)
    assert "not UTF-8 text" in reports[0] or "malformed" in reports[0]
    assert "metrics: Field required" in reports[1] or "checksum" in reports[1]
    assert list(table["id"]) == [r.id for r in runs]
    flipped = json.loads((results / f"{runs[1].id}.json").read_text())
    flipped["metrics"]["rmse_x"] = 1.0  # valid JSON, valid fields: only the checksum tells
    (results / f"{runs[1].id}.json").write_text(json.dumps(flipped))
    reports.clear()
    cmp.run_campaign(campaign, here / "c", executor="serial", report=reports.append)
    assert reports == [
        f"{results / runs[1].id}.json: its checksum does not match its content; the run is "
        "run again"
    ]


def test_14_13_a_garbled_campaign_yaml_is_a_clear_error(here):
    (here / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    assert invoke(["campaign", "tiny.yaml", "--out", "c", "--executor", "serial"],
                  timeout=60).exit_code == 0  # fmt: skip
    (here / "c" / "campaign.yaml").write_bytes(b"name: [\xff")
    refused(["campaign", "tiny.yaml", "--out", "c", "--executor", "serial"],
            "campaign.yaml: not UTF-8 text", here)  # fmt: skip


# -- 14. Dask ------------------------------------------------------------------------------------
def test_14_14_a_scheduler_address_must_be_an_address(here):
    (here / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    for address in ("not a url", "tcp://host", "http://x:80", "tcp://h:99999"):
        refused(["campaign", "tiny.yaml", "--executor", "dask", "--scheduler", address],
                f"--scheduler {address!r}: expected tcp://host:port", here)  # fmt: skip
    refused(["campaign", "tiny.yaml", "--executor", "dask", "--scheduler", "tls://h:1"],
            "needs --tls-ca-file and --tls-cert", here)  # fmt: skip
    refused(["campaign", "tiny.yaml", "--dashboard", ":8787"], "only for --executor dask", here)


def test_14_14_a_silent_scheduler_times_out(here, monkeypatch):
    listener = socket.create_server(("127.0.0.1", 0))
    accepted: list[socket.socket] = []
    threading.Thread(target=lambda: accepted.append(listener.accept()[0]), daemon=True).start()
    monkeypatch.setattr(cmp, "CONNECT_TIMEOUT", 2.0)
    address = f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    start = time.perf_counter()
    with pytest.raises(ConfigError, match=r"no Dask scheduler answered within 2 s"):
        cmp.run_campaign(cmp.campaign_from_dict(TINY), here / "c", executor="dask",
                         scheduler=address)  # fmt: skip
    assert time.perf_counter() - start < 10 and accepted
    assert not (here / "c").exists()
    listener.close()


def test_14_14_the_local_cluster_speaks_tls_and_serves_no_dashboard():
    import urllib.error
    import urllib.request

    from distributed import Client

    with cmp._dask(1, None, None, None, 1) as _:
        from distributed import get_client

        client = get_client()
        address = client.scheduler.address
        assert address.startswith("tls://127.0.0.1:")
        with pytest.raises(OSError):  # no certificate, no cluster
            Client(address.replace("tls://", "tcp://"), timeout=2)
        port = client.scheduler_info()["services"]["dashboard"]
        with pytest.raises(urllib.error.HTTPError) as page:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=5)
        assert page.value.code == 404


# -- 15. big campaigns ---------------------------------------------------------------------------
def test_14_15_a_million_seeds_validate_at_once_and_a_huge_grid_is_refused():
    start = time.perf_counter()
    seen: list[tuple[int, int]] = []
    big = cmp.campaign_from_dict(
        {**TINY, "seeds": {"count": 1_000_000}}, progress=lambda *a: seen.append(a)
    )
    assert len(big) == 1_000_000 and seen == [(1, 1)]
    first = next(big.iter_runs())
    assert first.seed == 0 and first.scenario["seed"] == 0
    assert time.perf_counter() - start < 10
    grid = {"duration": list(range(1, 1001)), "plant.max_distance": list(range(1, 1001))}
    with pytest.raises(ConfigError, match=r"campaign: 1000000 variants × grid points"):
        cmp.campaign_from_dict({**TINY, "grid": grid})
    with pytest.raises(ConfigError, match="at most 10000 and 1000000"):
        cmp.campaign_from_dict(
            {**TINY, "seeds": {"count": 1_000_000}, "grid": {"duration": [1, 2]}}
        )


# -- 16. smaller items ---------------------------------------------------------------------------
def test_14_16_duplicate_keys_are_refused(here):
    (here / "dup.yaml").write_text("name: d\nduration: 1\nduration: 2\nreference: {kind: step}\n")
    refused(["run", "dup.yaml"], "dup.yaml: malformed file: line 3, column 1: found the key "
            "'duration' twice", here)  # fmt: skip


def test_14_16_a_reference_beyond_the_bounds_is_warned_about(here):
    target = "reference.target=[1000, 0, 1]"
    args = ["run", "thesis-fig-3.9", "--set", "duration=2", "--set", target, "--no-plot",
            "--out", "o"]  # fmt: skip
    result = invoke(args, timeout=60)
    assert result.exit_code == 0
    warning = "warning: reference: x = 1000 m at t = 1 s is outside controller.loops.x.bounds.x"
    assert warning in result.output
    record = json.loads((here / "o" / "metrics.json").read_text())
    assert record["warnings"][0].startswith("reference: x = 1000 m")
    assert load_scenario("thesis-fig-3.9").warnings() == []


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"seeds": [True, 2]}, "seeds.list.0: Input should be a valid integer"),
        ({"seeds": [1.0]}, "seeds.list.0: Input should be a valid integer"),
        ({"seeds": {"count": True}}, "seeds.range.count: Input should be a valid integer"),
        ({"grid": {"duration": [20, 20.0]}}, "are the same scenario"),
        ({"variants": {"a": {}, "b": {"controller.estimator.kind": "none"}}},
         "runs 'a' and 'b' are the same scenario"),
    ],
)  # fmt: skip
def test_14_16_seeds_are_integers_and_runs_distinct(change, message):
    with pytest.raises(ConfigError) as info:
        cmp.campaign_from_dict({**TINY, **change})
    assert message in str(info.value)


def test_14_16_errors_name_the_users_path_not_the_code():
    cases = {
        "plant.mismatch.mass": -1.0,
        "plant.mismatch.w_max": math.inf,
        "vehicle.overrides.Iz": "heavy",
        "vehicle.overrides.layout": "h",
    }
    for path, value in cases.items():
        with pytest.raises(ConfigError) as info:
            load_scenario("thesis-fig-3.9", {path: value})
        message = str(info.value)
        assert message.startswith(f"{path}: "), message
        assert "QuadParams" not in message and "<root>" not in message and "\n" not in message


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl command")
def test_14_14_tls_settings_reach_a_secured_scheduler(here):
    """The README's recipe: a CA and certificates made with openssl, a scheduler that
    requires them; the campaign reaches it with --tls-*, and is refused without them."""
    from distributed import LocalCluster, Security

    def openssl(*args: str) -> None:
        subprocess.run(["openssl", *args], cwd=here, check=True, capture_output=True)

    openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", "/CN=ca",
            "-keyout", "ca.key", "-out", "ca.pem")  # fmt: skip
    for who in ("cluster", "client"):
        openssl("req", "-newkey", "rsa:2048", "-nodes", "-subj", f"/CN={who}", "-keyout",
                f"{who}.key", "-out", f"{who}.csr")  # fmt: skip
        openssl("x509", "-req", "-in", f"{who}.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
                "-CAcreateserial", "-days", "2", "-out", f"{who}.pem")  # fmt: skip
    files = {f"tls_{part}": str(here / f"cluster.{ext}") for part, ext in
             (("scheduler_cert", "pem"), ("scheduler_key", "key"), ("worker_cert", "pem"),
              ("worker_key", "key"), ("client_cert", "pem"), ("client_key", "key"))}  # fmt: skip
    security = Security(tls_ca_file=str(here / "ca.pem"), require_encryption=True, **files)
    (here / "tiny.yaml").write_text(yaml.safe_dump({**TINY, "seeds": [0]}))
    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        host="127.0.0.1",
        protocol="tls://",
        security=security,
        dashboard_address=None,
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tls://")
        tls = ["--tls-ca-file", "ca.pem", "--tls-cert", "client.pem", "--tls-key", "client.key"]
        args = ["campaign", "tiny.yaml", "--executor", "dask", "--scheduler", address, "--out"]
        result = invoke([*args, "ok", *tls], timeout=120)
        assert result.exit_code == 0, result.output
        assert len(pd.read_parquet(here / "ok" / "results.parquet")) == 1
        # a certificate the cluster's CA did not sign is refused
        openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj",
                "/CN=stranger", "-keyout", "stranger.key", "-out", "stranger.pem")  # fmt: skip
        stranger = ["--tls-ca-file", "ca.pem", "--tls-cert", "stranger.pem", "--tls-key",
                    "stranger.key"]  # fmt: skip
        result = invoke([*args, "no", *stranger], timeout=60)
        assert result.exit_code == 2 and "no Dask scheduler answered" in result.output
        plain = address.replace("tls://", "tcp://")
        result = invoke(["campaign", "tiny.yaml", "--executor", "dask", "--scheduler", plain,
                         "--out", "no"], timeout=60)  # fmt: skip
        assert result.exit_code == 2 and "no Dask scheduler answered" in result.output


def test_14_10_ctrl_c_during_a_campaigns_start_reaches_no_child(here):
    """Ctrl-C from a terminal goes to the whole process group: the fork server and the
    workers ignore it, the campaign process stops them; no traceback, nothing left."""
    (here / "c.yaml").write_text(yaml.safe_dump({**TINY, "seeds": {"count": 40}}))
    proc = _quadmpc("campaign", "c.yaml", "--out", "c", "--workers", "2", cwd=here)
    deadline = time.monotonic() + 90
    while not (here / "c").exists() and time.monotonic() < deadline:  # the pool is starting
        time.sleep(0.05)
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err


def test_14_10_a_resumed_campaign_removes_what_a_killed_one_left(here):
    campaign = cmp.campaign_from_dict({**TINY, "save_runs": True})
    cmp.run_campaign(campaign, here / "c", executor="serial")
    left = [here / "c" / "results" / ".x.json.0123456789ab.tmp", here / "c" / ".results.csv.ab.tmp"]
    for path in left:
        path.write_text("half")
    (here / "c" / "runs" / ".run.0123456789ab.tmp").mkdir()
    cmp.run_campaign(campaign, here / "c", executor="serial")
    assert not [p for p in (here / "c").rglob("*") if p.name.endswith(".tmp")]
