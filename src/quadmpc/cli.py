"""The ``quadmpc`` command line: list, run, compare, campaign, show, conformance and info.

Every command validates its whole input before it writes anything: a bad scenario file, an
unknown or mistyped field, an out-of-range value, an override to a path the schema does not
have, or an unusable output folder exits with status 2 and one message naming the field,
the value and what is allowed. ``--set`` values are parsed as YAML with the safe loader
(``5``, ``[x, y]``, ``eso``, ``"10 deg"``), never evaluated.

A run is written into a hidden folder beside its output folder and put in place as a whole
once its data are saved (``--overwrite`` replaces a previous run that way, never mixing old
and new files); its figures are drawn after that, so an interruption while drawing keeps
the run (``quadmpc show`` redraws them). A run that stops early (divergence, controller
error, Ctrl-C or SIGTERM) is saved like a complete one, its ``metrics.json`` saying why. An
error that prevents saving — a full disk — exits with status 1 and one message; a new
folder then holds the failure record, a replaced run is left as it was. Interrupted
commands exit with status 130 (Ctrl-C) or 143 (SIGTERM), without a traceback.
"""

from __future__ import annotations

import functools
import json
import math
import os
import platform
import re
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from datetime import datetime
from fnmatch import fnmatch
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn, TypeVar

import typer
from pydantic import BaseModel, Field, TypeAdapter, ValidationError
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from quadmpc import _forkserver, _interrupt
from quadmpc.control.baselines.settings import BASELINE_KINDS
from quadmpc.errors import ConfigError, QuadmpcError
from quadmpc.io.campaign import (
    EXECUTORS,
    TLSFiles,
    campaign_from_dict,
    load_campaign,
    outcomes,
    run_campaign,
    summarize,
)
from quadmpc.io.campaign import RUNS_DIR as RUNS_SUBDIR
from quadmpc.io.conformance import build_report, render
from quadmpc.io.files import (
    MANIFEST_FILE,
    METRICS_FILE,
    TIMESERIES_CSV,
    TIMESERIES_FILE,
    StagedFolder,
    draw_figures,
    inside,
    load_result,
    read_json,
    save_result,
    verify_manifest,
    write_failure,
    write_json,
    write_manifest,
    write_table,
    write_text,
)
from quadmpc.io.readers import MalformedError, load_yaml
from quadmpc.io.scenario import (
    NAME_PATTERN,
    Scenario,
    format_validation_error,
    list_scenarios,
    load_scenario,
    short_repr,
)
from quadmpc.result import RunResult
from quadmpc.simulation.result import FIGURE_POINTS

if TYPE_CHECKING:
    import pandas as pd

RUNS_DIR = Path("runs")
COMPARE_FILE = "compare.json"
#: Metrics tabulated unless ``--metric`` says otherwise (glob patterns): a single run's
#: table lists them one per line; a table of several runs has one column each.
RUN_METRICS = (
    "termination",
    "rmse_*",
    "overshoot_pct*",
    "settling_time*",
    "disturbance_rmse_*",
    "fallbacks_total",
    "saturation_fraction",
    "real_time_factor_steady",
    "iae",
    "disturbance_peak",
    "disturbance_recovery_time",
    "estimate_error_rms",
)
TABLE_METRICS = (
    "rmse_position",
    "rmse_[xyz]",
    "rmse_psi",
    "fallbacks_total",
    "settling_time",
    "overshoot_pct",
    "iae",
    "disturbance_peak",
    "estimate_error_rms",
)
PACKAGES = ("quadmpc", "numpy", "scipy", "numba", "daqp", "osqp", "pydantic", "matplotlib")
_PROGRESS_DELAY = 1.0  # s: shorter runs show no progress bar

app = typer.Typer(
    name="quadmpc",
    help="Quadrotor MPC / ADRC: reproduce the thesis' figures, compare controllers, "
    "fly your own scenario files.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_show_locals=False,
)
_out = Console()
_err = Console(stderr=True)

NameOrFile = Annotated[
    str,
    typer.Argument(
        metavar="NAME_OR_FILE", help="A preset name (quadmpc list) or a .yaml/.toml file."
    ),
]
OverrideOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        "-s",
        metavar="PATH=VALUE",
        help="Override a field by its dotted path (value parsed as YAML); repeatable.",
    ),
]
OutOpt = Annotated[
    Path | None,
    typer.Option("--out", "-o", help="Output folder \\[default: runs/<name>-<timestamp>]."),
]
NoPlotOpt = Annotated[bool, typer.Option("--no-plot", help="Do not draw figures.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the metrics as JSON, no table.")]
CsvOpt = Annotated[bool, typer.Option("--csv", help="Also write the time series as CSV.")]
OverwriteOpt = Annotated[
    bool,
    typer.Option("--overwrite", help="Replace the saved run in the output folder as a whole."),
]
MetricOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--metric",
        "-m",
        metavar="GLOB",
        help="Metrics to tabulate (glob, e.g. 'rmse_*'; '*' for all); repeatable.",
    ),
]


# -- input -----------------------------------------------------------------------------------
def parse_overrides(items: Sequence[str], *, what: str = "--set") -> dict[str, Any]:
    """Parse ``path.to.field=value`` items; values as YAML (safe loader, ``1e9`` a float)."""
    out: dict[str, Any] = {}
    for item in items:
        path, sep, text = item.partition("=")
        path = path.strip()
        if not sep or not path:
            raise ConfigError(f"{what} {item!r}: expected path.to.field=value")
        try:
            out[path] = load_yaml(text)
        except MalformedError as exc:
            raise ConfigError(
                f"{what} {path}: cannot parse the value {short_repr(text)} ({exc})"
            ) from None
    return out


# A comma starts a new override only when a dotted path and '=' follow it, so list values
# such as ``channels=[x, y, z]`` stay whole.
_VARIANT_SPLIT = re.compile(r",(?=\s*[A-Za-z_][\w.]*\s*=)")


def parse_variants(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Parse ``label:path=value,path=value`` items into ``label → overrides``."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        label, _, spec = item.partition(":")
        label = label.strip()
        if not re.fullmatch(NAME_PATTERN, label) or ".." in label:
            raise ConfigError(
                f"--variant {item!r}: the label {label!r} must be letters, digits, '.', '_', '-' "
                "(it names the variant's folder)"
            )
        if label in out:
            raise ConfigError(f"--variant: the label {label!r} is used twice")
        if re.search(r"\.(json|png|pdf|parquet|csv|yaml)$", label):
            raise ConfigError(
                f"--variant {item!r}: the label {label!r} looks like a file name; the compare "
                "folder's own files use such names"
            )
        parts = [p for p in _VARIANT_SPLIT.split(spec) if p.strip()]
        out[label] = parse_overrides(parts, what=f"--variant {label}")
    return out


#: Files that mark a folder as quadmpc's own (a run, a comparison, what an interrupted one
#: saved): only such a folder is replaced by ``--overwrite``.
_OWN_FILES = (MANIFEST_FILE, METRICS_FILE, COMPARE_FILE)


def out_folder(out: Path | None, name: str, *, overwrite: bool) -> Path:
    """The output folder to use (not created): checked, or ``runs/<name>-<timestamp>``.

    An existing non-empty folder is refused, unless ``overwrite`` and it holds a saved run
    or comparison (which the new one then replaces as a whole).
    """
    if out is None:
        stem = f"{name}-{datetime.now():%Y%m%d-%H%M%S}"
        out = inside(RUNS_DIR, stem)
        n = 1
        while out.exists():
            n += 1
            out = inside(RUNS_DIR, f"{stem}-{n}")
        return out
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise ConfigError(
                f"--out {out}: the folder is not empty (use --overwrite to replace the run)"
            )
        if not any((out / name).is_file() for name in _OWN_FILES):
            raise ConfigError(
                f"--out {out}: --overwrite replaces a saved run as a whole, and this folder "
                "holds no run"
            )
    _check_writable(out)
    return out


def _check_writable(out: Path) -> None:
    """Refuse, before anything runs, an output folder that could not be written."""
    probe = out.absolute()
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"--out {out}: {probe} is not a writable folder")


# -- running ---------------------------------------------------------------------------------
@contextmanager
def _progress(label: str) -> Iterator[Callable[[float], None]]:
    """A progress callback that shows a bar on stderr once a run takes over a second."""
    start = time.perf_counter()
    bar = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TaskProgressColumn(),
        TimeElapsedColumn(),
        console=_err,
        transient=True,
    )
    task: list[Any] = []

    def update(fraction: float) -> None:
        if not task and time.perf_counter() - start > _PROGRESS_DELAY:
            bar.start()
            task.append(bar.add_task(label, total=1.0))
        if task:
            bar.update(task[0], completed=fraction)

    try:
        yield update
    finally:
        if task:
            bar.stop()


def _has_run(folder: Path) -> bool:
    """Whether ``folder`` holds files (a previous run that a new one would replace)."""
    return folder.is_dir() and any(folder.iterdir())


def _reason(exc: BaseException) -> str:
    """An error in words: a system error's description and file, else its message."""
    if isinstance(exc, OSError) and exc.strerror:
        return f"{exc.strerror}: {exc.filename}" if exc.filename else exc.strerror
    return str(exc) or type(exc).__name__


def _stop(
    staged: StagedFolder,
    exc: BaseException,
    stage: str,
    *,
    replacing: bool,
    record: Callable[[Path], Any] | None = None,
) -> NoReturn:
    """End a command that failed or was interrupted during ``stage`` of writing ``staged``.

    A new folder keeps what was written, plus what ``record`` writes into it (a failure
    record), if the disk takes it; a run being replaced is left as it was. One message,
    then exit status 1, or 130/143 when interrupted; a bug (an error not of quadmpc or the
    system) keeps its traceback.
    """
    where = None
    if not replacing:
        try:
            if record is not None:
                record(staged.path)
            where = staged.publish()
        except (OSError, KeyboardInterrupt):
            where = None
    if where is None:
        staged.discard()
    if where is not None:
        kept = f"what was done is saved in {where}"
    elif replacing:
        kept = f"the previous run in {staged.final} is unchanged"
    else:
        kept = "nothing was saved"
    if isinstance(exc, KeyboardInterrupt):
        typer.echo(f"interrupted during {stage}; {kept}", err=True)
        raise typer.Exit(_interrupt.status())
    if isinstance(exc, QuadmpcError | OSError):
        typer.echo(f"error: {stage} failed: {_reason(exc)} ({kept})", err=True)
        raise typer.Exit(1)
    raise exc


def _failure(scenario: Scenario, exc: BaseException, stage: str) -> Callable[[Path], Any]:
    """What records ``exc`` in a run's folder (:func:`quadmpc.io.files.write_failure`)."""
    return functools.partial(write_failure, scenario=scenario, error=exc, stage=stage)


def _fly(scenario: Scenario, staged: StagedFolder, *, replacing: bool) -> RunResult:
    """Run ``scenario`` with a progress bar; a failure ends the command (:func:`_stop`)."""
    for line in scenario.warnings():
        typer.echo(f"warning: {line}", err=True)
    try:
        with _progress(scenario.name) as progress:
            # the time series goes to its file as the flight goes: memory stays flat
            return scenario.run(progress, series_file=staged.path / TIMESERIES_FILE)
    except ConfigError:
        staged.discard()
        raise
    except BaseException as exc:
        _stop(
            staged,
            exc,
            "simulation",
            replacing=replacing,
            record=_failure(scenario, exc, "simulation"),
        )


def _keep(
    result: RunResult, scenario: Scenario, staged: StagedFolder, *, csv: bool, replacing: bool
) -> Path:
    """Save a run into its staged folder and put that in place; return the run's folder."""
    try:
        save_result(result, staged.path, scenario=scenario, csv=csv)
        return staged.publish()
    except BaseException as exc:
        _stop(staged, exc, "saving", replacing=replacing, record=_failure(scenario, exc, "saving"))


def _draw(figures: Callable[[], Mapping[str, Any]], folder: Path) -> None:
    """Draw figures into a saved run's folder, dealt out to one worker process per core
    (:func:`~quadmpc.io.files.draw_figures`), then update its manifest. An interruption
    or a write error ends the command, the saved data kept."""
    try:
        draw_figures(figures(), folder, workers=_forkserver.worker_count())
        write_manifest(folder)
    except KeyboardInterrupt:
        typer.echo(
            f"interrupted while drawing the figures; the run is saved in {folder} "
            f"(quadmpc show {folder} draws them)",
            err=True,
        )
        raise typer.Exit(_interrupt.status()) from None
    except OSError as exc:
        typer.echo(f"error: writing the figures failed: {_reason(exc)}", err=True)
        raise typer.Exit(1) from None


_Command = TypeVar("_Command", bound=Callable[..., Any])


def _interruptible(command: _Command) -> _Command:
    """A command that an interruption anywhere ends with one line and status 130/143."""

    @functools.wraps(command)
    def wrapped(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except KeyboardInterrupt:
            typer.echo("interrupted", err=True)
            raise typer.Exit(_interrupt.status()) from None

    return wrapped  # type: ignore[return-value]


@contextmanager
def _user_errors() -> Iterator[None]:
    """Turn a :class:`ConfigError` into one message on stderr and exit status 2."""
    try:
        yield
    except ConfigError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None


# -- output ----------------------------------------------------------------------------------
def _flatten(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        if isinstance(value, Mapping):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[prefix + str(key)] = value
    return out


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return "—" if value is None else str(value)


def metric_rows(label: str, result: RunResult) -> dict[str, dict[str, Any]]:
    """Table rows of a result: one, or one per run when its metrics are per run (a family)."""
    metrics = result.metrics
    if metrics and all(isinstance(v, Mapping) for v in metrics.values()):
        return {f"{label}: {name}" if label else name: m for name, m in metrics.items()}
    return {label: metrics}


def metrics_table(
    rows: Mapping[str, Mapping[str, Any]], patterns: Sequence[str], *, header: str = "variant"
) -> Table:
    """Metric/value for one row; otherwise one row per label and one column per metric.

    Metrics are selected by glob ``patterns`` on their full or their last dotted name.
    """
    flat = {label: _flatten(m) for label, m in rows.items()}
    keys = [
        k
        for k in dict.fromkeys(k for m in flat.values() for k in m)
        if any(fnmatch(k, p) or fnmatch(k.rsplit(".", 1)[-1], p) for p in patterns)
    ]
    if len(rows) == 1:
        table = Table("metric", "value")
        (values,) = flat.values()
        for key in keys:
            table.add_row(key, _format(values.get(key)))
        return table
    table = Table(header)
    for key in keys:
        table.add_column(key, overflow="fold")
    for label, values in flat.items():
        table.add_row(label, *(_format(values.get(k)) for k in keys))
    return table


def _present(
    results: Mapping[str, RunResult],
    records: Mapping[str, Path],
    *,
    as_json: bool,
    patterns: Sequence[str] | None,
) -> None:
    """Print the metrics table (or the saved ``metrics.json`` records as JSON) of results
    keyed by variant label (``""`` for a single run), then why any run stopped early."""
    single = list(results) == [""]
    if as_json:
        data = {label: read_json(path) for label, path in records.items()}
        typer.echo(json.dumps(data[""] if single else data, indent=2, ensure_ascii=False))
    else:
        rows = {k: v for label, res in results.items() for k, v in metric_rows(label, res).items()}
        default = RUN_METRICS if len(rows) == 1 else TABLE_METRICS
        header = "run" if single else "variant"
        _out.print(metrics_table(rows, patterns or default, header=header))
    for label, res in results.items():
        if res.termination.value != "completed":
            typer.echo(f"{label or res.name}: {res.message}", err=True)


def timing_line(result: RunResult, *, saving: float, figures: float) -> str:
    """Where a run's wall-clock time went, each part on its own: building the parts, the
    simulator's setup, its first controller tick (loading or compiling the compiled code),
    the steady-state real-time factor of the ticks after it, saving and figures."""
    timing = getattr(result, "timing", {})
    parts = []
    if "steady" in timing:
        steady = result.metrics.get("real_time_factor_steady", math.nan)
        parts += [
            f"build {timing.get('build', math.nan):.2f} s",
            f"setup {timing['setup']:.2f} s",
            f"first tick (code load/compile) {timing['first_tick']:.2f} s",
            f"simulation {timing['steady']:.2f} s = {steady:.0f}x real time (steady state)",
        ]
    parts += [f"saving {saving:.2f} s", f"figures {figures:.2f} s"]
    return "timing: " + ", ".join(parts)


# -- commands --------------------------------------------------------------------------------
@app.command("list")
def list_command() -> None:
    """List the preset scenarios: name, thesis figure, what it shows.

    Example: quadmpc list
    """
    with _user_errors():
        presets = list_scenarios()
    width = max((len(s["name"]) for s in presets), default=0)
    for s in presets:
        figure = f"Fig. {s['figure']}" if s["figure"] else "-"
        typer.echo(f"{s['name']:<{width}} {figure:<14} {s['description']}")


@app.command()
@_interruptible
def run(
    scenario: NameOrFile,
    out: OutOpt = None,
    overrides: OverrideOpt = None,
    no_plot: NoPlotOpt = False,
    as_json: JsonOpt = False,
    csv: CsvOpt = False,
    overwrite: OverwriteOpt = False,
    metric: MetricOpt = None,
) -> None:
    """Run a scenario, print its metrics and save scenario, time series, metrics, figures.

    Example: quadmpc run thesis-fig-4.13 --set duration=10 --set controller.estimator.kind=none
    """
    with _user_errors():
        sc = load_scenario(scenario, parse_overrides(overrides or []))
        target = out_folder(out, sc.name, overwrite=overwrite)
        replacing = _has_run(target)
        staged = StagedFolder(target)
        result = _fly(sc, staged, replacing=replacing)
    saving = time.perf_counter()
    folder = _keep(result, sc, staged, csv=csv, replacing=replacing)
    drawing = time.perf_counter()
    interrupted = result.termination.value == "interrupted"
    if not (no_plot or interrupted):  # an interrupted command ends now: show draws them
        _draw(result.figures, folder)
    done = time.perf_counter()
    _present({"": result}, {"": folder / METRICS_FILE}, as_json=as_json, patterns=metric)
    typer.echo(timing_line(result, saving=drawing - saving, figures=done - drawing), err=True)
    typer.echo(f"saved to {folder}", err=True)
    if interrupted:
        raise typer.Exit(_interrupt.status())


#: ``--controllers`` names: each is the variant that sets the scenario's architecture.
CONTROLLERS = {
    "mpc-siso": "siso",
    "mpc-cascade": "cascade",
    **{kind: kind for kind in BASELINE_KINDS},
}
#: The columns of a controller comparison (``--controllers``).
CONTROLLER_METRICS = (
    "termination",
    "rmse_position",
    "max_error_[xyz]",
    "tilt_max",
    "saturation_fraction",
    "effort_w_rms",
    "solve_us_median",
    "solve_us_p95",
)


def controller_variants(names: str) -> dict[str, dict[str, Any]]:
    """``--controllers a,b,…`` as variants that set ``controller.architecture``."""
    out: dict[str, dict[str, Any]] = {}
    for name in (n.strip() for n in names.split(",")):
        if name not in CONTROLLERS:
            raise ConfigError(
                f"--controllers: unknown controller {name!r}; known: {', '.join(CONTROLLERS)}"
            )
        if name in out:
            raise ConfigError(f"--controllers: {name!r} is named twice")
        out[name] = {"controller.architecture": CONTROLLERS[name]}
    return out


@app.command()
@_interruptible
def compare(
    scenario: NameOrFile,
    variants: Annotated[
        list[str] | None,
        typer.Option(
            "--variant",
            "-v",
            metavar="LABEL:PATH=VALUE,...",
            help="A labelled set of overrides; repeat for each variant.",
        ),
    ] = None,
    controllers: Annotated[
        str | None,
        typer.Option(
            "--controllers",
            "-c",
            metavar="NAME,...",
            help=f"Controllers to fly, each a variant: {', '.join(CONTROLLERS)}.",
        ),
    ] = None,
    overrides: OverrideOpt = None,
    out: OutOpt = None,
    no_plot: NoPlotOpt = False,
    as_json: JsonOpt = False,
    csv: CsvOpt = False,
    overwrite: OverwriteOpt = False,
    metric: MetricOpt = None,
) -> None:
    """Run variants of one scenario on the same seed; one metrics table, overlay figures.

    A comparison is a campaign with one seed and one variant per --variant, run serially:
    each variant is saved in its own folder under runs/ (quadmpc show can redraw it); the
    overlay figures, compare.json and the campaign's tables go into the output folder.

    --controllers adds one variant per controller (its architecture; a baseline uses the
    scenario's estimator and design rules) and tabulates position RMSE, max error, largest
    tilt (rad; the constraint every controller is told), rotor saturation, effort, solve
    time p50/p95 (per control tick, all loops) and how each run ended.

    Example: quadmpc compare thesis-fig-4.13 --set duration=20
    --variant none:controller.estimator.kind=none
    --variant luenberger:controller.estimator.kind=luenberger
    --variant eso:controller.estimator.kind=eso

    Example: quadmpc compare crazyflie-circle --controllers mpc-siso,pid,se3,lqr,ladrc,nmpc
    """
    with _user_errors():
        base = parse_overrides(overrides or [])
        specs = parse_variants(variants or [])
        for label, spec in (controller_variants(controllers) if controllers else {}).items():
            if label in specs:
                raise ConfigError(f"--controllers: {label!r} is also a --variant label")
            specs[label] = spec
        if not specs:
            raise ConfigError("give at least one --variant or --controllers")
        first = load_scenario(scenario, {**base, **next(iter(specs.values()), {})})
        target = out_folder(out, f"{first.name}-compare", overwrite=overwrite)
        camp = campaign_from_dict(
            {
                "name": f"{first.name}-compare",
                "scenario": scenario,
                "set": base,
                "variants": specs,
                "metrics": ["*"],
                "save_runs": True,
            }
        )
        replacing = _has_run(target)
        staged = StagedFolder(target)
        try:
            results = _compare(camp, specs, staged.path, csv=csv)
            folder = staged.publish()
        except ConfigError:
            staged.discard()
            raise
        except BaseException as exc:
            _stop(staged, exc, "the comparison", replacing=replacing, record=write_manifest)
    if not no_plot:
        _draw(functools.partial(type(next(iter(results.values()))).overlay, results), folder)
    records = {label: folder / path / METRICS_FILE for label, path in _variant_dirs(camp).items()}
    default = CONTROLLER_METRICS if controllers and not metric else metric
    _present(results, records, as_json=as_json, patterns=default)
    typer.echo(f"saved to {folder}", err=True)


def _variant_dirs(camp: Any) -> dict[str, str]:
    """Each variant's run folder, relative to the comparison's folder."""
    return {run.variant: f"{RUNS_SUBDIR}/{run.id}" for run in camp.runs()}


def _compare(
    camp: Any, specs: Mapping[str, Mapping[str, Any]], folder: Path, *, csv: bool
) -> dict[str, RunResult]:
    """Run a comparison's campaign into ``folder``; write compare.json and the manifest."""
    run_campaign(camp, folder, executor="serial")
    dirs = _variant_dirs(camp)
    results = {label: load_result(folder / path) for label, path in dirs.items()}
    summary = {
        "scenario": next(iter(results.values())).name,
        "variants": [
            {
                "label": label,
                "folder": dirs[label],
                "overrides": specs[label],
                "termination": res.termination.value,
                "message": res.message,
            }
            for label, res in results.items()
        ],
        "metrics": {label: res.metrics for label, res in results.items()},
    }
    write_json(folder, COMPARE_FILE, summary)
    if csv:
        for label, res in results.items():
            write_table(folder / dirs[label], TIMESERIES_CSV, res.to_pandas())
            write_manifest(folder / dirs[label])
    write_manifest(folder)
    return results


@contextmanager
def _campaign_progress(label: str) -> Iterator[Callable[[int, int], None]]:
    """A callback that shows runs done / total as a bar on stderr from its first call."""
    bar = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=_err,
    )

    def update(done: int, total: int) -> None:
        if not bar.task_ids:
            if done:
                typer.echo(f"resuming: {done} of {total} runs already done", err=True)
            bar.start()
            bar.add_task(label, total=total)
        bar.update(bar.task_ids[0], completed=done)

    try:
        yield update
    finally:
        if bar.live.is_started:  # stopping a bar that never started prints an empty line
            bar.stop()


def _tls_files(ca_file: Path | None, cert: Path | None, key: Path | None) -> TLSFiles | None:
    """The TLS options as :class:`~quadmpc.io.campaign.TLSFiles` (None if none is given)."""
    if ca_file is None and cert is None and key is None:
        return None
    if ca_file is None or cert is None:
        raise ConfigError("--tls-ca-file and --tls-cert: give both (and --tls-key if needed)")
    return TLSFiles(ca_file, cert, key)


def summary_tables(summary: pd.DataFrame) -> list[Table]:
    """One rich table per group of :func:`quadmpc.campaign.summarize`, titled by the group."""
    tables = []
    for group, rows in summary[summary["count"] > 0].groupby("group", sort=False):
        table = Table(title=str(group), title_justify="left", title_style="bold")
        table.add_column("metric", no_wrap=True)
        for name in ("n", "mean", "std", "min", "max"):
            table.add_column(name, justify="right", no_wrap=True)
        for row in rows.itertuples(index=False):
            stats = (_format(float(v)) for v in (row.mean, row.std, row.min, row.max))
            table.add_row(row.metric, str(int(row.count)), *stats)
        tables.append(table)
    return tables


def outcome_table(counts: pd.DataFrame) -> Table:
    """The success table of :func:`quadmpc.io.campaign.outcomes`: runs per group and how
    they ended."""
    table = Table(title="outcomes", title_justify="left", title_style="bold")
    table.add_column("group")
    for name in counts.columns[1:]:
        table.add_column(name, justify="right", no_wrap=True)
    for row in counts.itertuples(index=False):
        table.add_row(str(row[0]), *(str(int(v)) for v in row[1:]))
    return table


@app.command()
@_interruptible
def campaign(
    file: Annotated[Path, typer.Argument(metavar="FILE", help="A campaign file (.yaml/.toml).")],
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            help="The campaign's folder; rerunning into it resumes "
            "\\[default: runs/<name>-campaign].",
        ),
    ] = None,
    executor: Annotated[
        str,
        typer.Option(
            "--executor",
            "-e",
            metavar="|".join(EXECUTORS),
            help="local: processes on this machine; dask: a Dask cluster; serial: one by one.",
        ),
    ] = "local",
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers", "-w", min=1, help="Local processes \\[default: the number of CPUs]."
        ),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            metavar="ADDRESS",
            help="A running Dask scheduler (tcp://host:8786) \\[default: a local cluster].",
        ),
    ] = None,
    retry_errors: Annotated[
        bool, typer.Option("--retry-errors", help="Run again the runs recorded as errors.")
    ] = False,
    overrides: OverrideOpt = None,
    tls_ca_file: Annotated[
        Path | None,
        typer.Option(
            "--tls-ca-file",
            metavar="PEM",
            help="The CA of a tls:// scheduler's cluster (with --tls-cert).",
        ),
    ] = None,
    tls_cert: Annotated[
        Path | None,
        typer.Option(
            "--tls-cert", metavar="PEM", help="This client's certificate for a tls:// scheduler."
        ),
    ] = None,
    tls_key: Annotated[
        Path | None,
        typer.Option("--tls-key", metavar="PEM", help="Its private key, unless in --tls-cert."),
    ] = None,
    dashboard: Annotated[
        str | None,
        typer.Option(
            "--dashboard",
            metavar="HOST:PORT",
            help="Serve the local Dask cluster's dashboard there (e.g. 127.0.0.1:8787) "
            "\\[default: none].",
        ),
    ] = None,
) -> None:
    """Run a campaign (seeds × grid × variants of one scenario) and summarize it over seeds.

    Every run is validated first. Each finished run is saved at once in OUT/results/;
    rerunning the same command skips those (resume), and runs whose saved record is damaged
    again. OUT gets results.parquet, results.csv, summary.csv (per group: mean/std/min/max
    over seeds), outcomes.csv (per group: how many runs completed, degraded, landed,
    diverged...; printed last) and campaign.yaml. --set applies to every run (a grid point
    or variant setting the same path wins). Ctrl-C or SIGTERM stops the workers and keeps
    what is done.

    Example: quadmpc campaign examples/campaign-estimators.yaml --workers 2
    """
    with _user_errors():
        tls = _tls_files(tls_ca_file, tls_cert, tls_key)
        with _progress("validating") as validated:
            camp = load_campaign(
                file,
                parse_overrides(overrides or []),
                progress=lambda done, total: validated(done / total),
            )
        folder = out if out is not None else inside(RUNS_DIR, f"{camp.name}-campaign")
        try:
            with _campaign_progress(camp.name) as progress:
                table = run_campaign(
                    camp,
                    folder,
                    executor=executor,
                    workers=workers,
                    scheduler=scheduler,
                    retry_errors=retry_errors,
                    progress=progress,
                    tls=tls,
                    dashboard=dashboard,
                    report=lambda line: typer.echo(f"warning: {line}", err=True),
                )
        except KeyboardInterrupt:
            typer.echo(
                f"interrupted: the finished runs are saved in {folder}; "
                "run the same command again to resume",
                err=True,
            )
            raise typer.Exit(_interrupt.status()) from None
    for summary in summary_tables(summarize(table)):
        _out.print(summary)
    _out.print(outcome_table(outcomes(table)))
    failed = table[table["termination"] != "completed"]
    for row in failed.itertuples(index=False):
        typer.echo(f"{row.id}: {row.termination}: {row.message}", err=True)
    typer.echo(f"saved to {folder}", err=True)


@app.command()
@_interruptible
def show(
    folder: Annotated[Path, typer.Argument(help="A folder written by quadmpc run or compare.")],
    no_plot: NoPlotOpt = False,
    as_json: JsonOpt = False,
    metric: MetricOpt = None,
) -> None:
    """Redraw the figures and the metrics table of a saved run, without simulating.

    Example: quadmpc show runs/thesis-fig-4.13-20250101-120000
    """
    with _user_errors():
        if (folder / COMPARE_FILE).is_file():
            verify_manifest(folder)
            paths = {label: folder / path for label, path in _compared(folder).items()}
            results = {label: _load_drawn(path) for label, path in paths.items()}
            records = {label: path / METRICS_FILE for label, path in paths.items()}
        else:
            results = {"": _load_drawn(folder)}
            records = {"": folder / METRICS_FILE}
    for path in {folder, *(record.parent for record in records.values())}:
        if not (path / MANIFEST_FILE).is_file():  # a folder of an older version
            typer.echo(
                f"warning: {path} has no {MANIFEST_FILE}: its files are not checked", err=True
            )
    if not no_plot:
        first = next(iter(results.values()))
        _draw(first.figures if "" in results else functools.partial(first.overlay, results), folder)
    _present(results, records, as_json=as_json, patterns=metric)


def _load_drawn(folder: Path) -> RunResult:
    """A saved run with the rows its figures draw (a long flight's memory stays flat)."""
    return load_result(folder, max_rows=FIGURE_POINTS)


class _Compared(BaseModel):
    """What ``show`` reads of ``compare.json``: each variant's label and run folder."""

    label: Annotated[str, Field(pattern=NAME_PATTERN)]
    folder: Annotated[str, Field(pattern=rf"^{RUNS_SUBDIR}/[A-Za-z0-9][A-Za-z0-9._-]*$")]


def _compared(folder: Path) -> dict[str, str]:
    """The variants of a saved comparison: label → run folder relative to ``folder``."""
    path = folder / COMPARE_FILE
    try:
        variants = TypeAdapter(list[_Compared]).validate_python(read_json(path).get("variants"))
    except ValidationError as exc:
        first = format_validation_error(exc).splitlines()[0]
        raise ConfigError(f"{path}: not a comparison ({first})") from None
    if not variants:
        raise ConfigError(f"{path}: not a comparison (no variants)")
    return {v.label: v.folder for v in variants}


@app.command()
def conformance(
    out: Annotated[Path, typer.Option("--out", "-o", help="The Markdown page to write.")] = Path(
        "docs/conformance.md"
    ),
    duration_scale: Annotated[
        float,
        typer.Option(
            "--duration-scale",
            help="Factor (> 0) on every flight's duration (short flights for a quick check).",
        ),
    ] = 1.0,
    seed: Annotated[
        int | None,
        typer.Option("--seed", min=0, help="Seed of every run \\[default: each preset's own]."),
    ] = None,
) -> None:
    """Check every simulated thesis figure against what the thesis states; write the page.

    Flies the thesis presets, the variants their statements need and the companion presets,
    computes each statement's verdict by the page's rules and writes the Markdown page
    (byte for byte the same for the same seed). Prints each figure's verdict.

    Example: quadmpc conformance --out docs/conformance.md
    """
    with _user_errors():
        if out.is_dir():
            raise ConfigError(f"--out {out}: is a folder; give the page's file name")
        _check_writable(out.parent)
        report = build_report(
            seed=seed,
            duration_scale=duration_scale,
            progress=lambda label: typer.echo(f"flying {label}", err=True),
        )
        text = render(report)
        out.parent.mkdir(parents=True, exist_ok=True)
        path = write_text(out.parent, out.name, text)
    for finding in report.figures:
        typer.echo(f"Fig. {finding.spec.figure:<5} {finding.verdict:<25} {finding.thesis.preset}")
    typer.echo(f"wrote {path}", err=True)


@app.command()
def info() -> None:
    """Print the versions of quadmpc, Python, numpy, scipy, the solvers and plotting libraries.

    Example: quadmpc info
    """
    typer.echo(f"{'python':<12} {platform.python_version()}")
    for name in PACKAGES:
        try:
            version = metadata.version(name)
        except metadata.PackageNotFoundError:
            version = "not installed"
        typer.echo(f"{name:<12} {version}")


if __name__ == "__main__":
    _interrupt.install()
    app()
