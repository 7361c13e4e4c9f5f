"""Campaigns: many runs of one scenario (seeds × grid points × variants), on any executor.

A campaign file (YAML or TOML, same safe loaders and error style as scenario files) names a
scenario and how to vary it::

    name: estimators-circle
    scenario: thesis-fig-4.13        # a preset, or a file path relative to this file
    duration: 20.0                   # shortcut for set: {duration: …}
    set: {plant.dt: 0.001}           # overrides applied to every run
    seeds: {start: 0, count: 5}      # or a list: [0, 1, 2]; omitted: the scenario's seed
    grid:                            # cartesian product of dotted path → values
      controller.loops.x.N: [20, 30]
    variants:                        # label → overrides
      none: {controller.estimator.kind: none}
      eso: {controller.estimator.kind: eso}
    metrics: [rmse_position, "rmse_[xyz]"]   # names or globs kept in the table

Overrides are applied in this order, later ones winning: the scenario file, ``duration``,
``set``, the caller's overrides (``--set``), the grid point, the variant, the seed.

:func:`load_campaign` expands the campaign into :class:`Run` objects and validates every
run's scenario before anything runs. :func:`run_campaign` runs them on an executor —
``serial``, ``local`` (processes on this machine) or ``dask`` (a ``dask.distributed``
cluster) — which receives each run's resolved scenario as plain data and returns a small
plain dict (termination, message, wall time, the chosen metrics). Each finished run is
written at once, atomically, to ``<out>/results/<id>.json``; a rerun into the same folder
skips the runs already there (a run recorded as ``error`` only with ``retry_errors``), so a
campaign can be interrupted and resumed without losing or duplicating runs. At the end, and
on an interruption with the runs done so far, ``results.parquet``, ``results.csv`` (one row
per run) and ``summary.csv`` (per group, mean/std/min/max of each numeric metric over the
seeds) are rebuilt from the result files, next to ``campaign.yaml`` (the resolved campaign).

A run's id is its readable label, its seed and a hash of its fully resolved scenario
(``eso-N-20-s3-1f2e3d4c5b``): the same run gets the same id in every session, and a changed
scenario a new one (result files of runs no longer in the campaign are ignored).
"""

from __future__ import annotations

import copy
import hashlib
import importlib.util
import itertools
import json
import multiprocessing
import os
import re
import signal
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from fnmatch import fnmatch
from pathlib import Path
from typing import Annotated, Any

import pandas as pd
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    ValidationInfo,
    field_validator,
)

from quadmpc.errors import ConfigError
from quadmpc.io.files import (
    inside,
    read_json,
    restore_floats,
    save_result,
    write_failure,
    write_json,
    write_table,
    write_text,
)
from quadmpc.io.scenario import (
    NAME_PATTERN,
    format_validation_error,
    load_scenario,
    read_scenario_file,
    safe_load_yaml,
    scenario_from_dict,
)
from quadmpc.result import Termination

CAMPAIGN_FILE = "campaign.yaml"
RESULTS_DIR = "results"
RUNS_DIR = "runs"
TABLE_FILE = "results.parquet"
TABLE_CSV = "results.csv"
SUMMARY_FILE = "summary.csv"
EXECUTORS = ("local", "dask", "serial")
#: Metrics kept in the table unless the campaign's ``metrics`` says otherwise (globs).
DEFAULT_METRICS = (
    "rmse_position",
    "rmse_[xyz]",
    "rmse_psi",
    "disturbance_rmse_*",
    "effort_w_rms",
    "saturation_fraction",
    "fallbacks_total",
    "real_time_factor",
)
#: A run's outcome besides its metrics: own columns of the table, never taken as metrics
#: (``termination``, ``message`` and ``wall_time`` are also in :mod:`quadmpc.simulation.metrics`).
_OUTCOME = ("termination", "message", "wall_time")
_STATS = ("count", "mean", "std", "min", "max")
_HASH_CHARS = 10
_SLUG_CHARS = 40

Seed = Annotated[int, Field(ge=0)]
Label = Annotated[str, Field(pattern=NAME_PATTERN, max_length=60)]
ProgressCallback = Callable[[int, int], None]


class SeedRange(BaseModel):
    """``count`` consecutive seeds from ``start``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    start: Seed = 0
    count: Annotated[int, Field(ge=1, le=1_000_000)]


def _seeds_form(value: Any) -> str:
    return "range" if isinstance(value, Mapping | SeedRange) else "list"


#: ``[0, 1, 2]`` or ``{start: 0, count: 3}``; errors say ``seeds.list…`` or ``seeds.range…``.
Seeds = Annotated[
    Annotated[list[Seed], Tag("list")] | Annotated[SeedRange, Tag("range")],
    Discriminator(_seeds_form),
]


class CampaignSpec(BaseModel):
    """A campaign file's fields (see the module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: Annotated[str, Field(pattern=NAME_PATTERN, max_length=100)]
    description: str = ""
    scenario: Annotated[str, Field(min_length=1)]
    """A preset name, or a ``.yaml`` / ``.toml`` path relative to the campaign file."""
    duration: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    """Shortcut for ``set: {duration: …}`` (``set`` wins if it has both)."""
    set: dict[str, Any] = Field(default_factory=dict)
    """Dotted path → value, applied to every run."""
    seeds: Seeds | None = None
    """Seeds of every grid point and variant; ``None``: the scenario's own seed."""
    grid: dict[str, Annotated[list[Any], Field(min_length=1)]] = Field(default_factory=dict)
    """Dotted path → values; every combination is run."""
    variants: dict[Label, dict[str, Any]] = Field(default_factory=dict)
    """Label → overrides; every variant is run at every grid point."""
    metrics: Annotated[list[Annotated[str, Field(min_length=1)]], Field(min_length=1)] = Field(
        default_factory=lambda: list(DEFAULT_METRICS)
    )
    """Metric names or globs (on the full name) kept in the results table."""
    save_runs: bool = False
    """Also save every run's full result folder in ``<out>/runs/<id>/``."""

    @field_validator("seeds")
    @classmethod
    def _distinct(cls, seeds: Any) -> Any:
        if isinstance(seeds, list) and (not seeds or len(set(seeds)) < len(seeds)):
            raise ValueError(f"expected distinct seeds, got {seeds}")
        return seeds

    @field_validator("set", "grid")
    @classmethod
    def _no_seed(cls, paths: dict[str, Any]) -> dict[str, Any]:
        if "seed" in paths:
            raise ValueError("seed: the seeds are set by 'seeds'")
        return paths

    @field_validator("grid")
    @classmethod
    def _distinct_values(cls, grid: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for path, values in grid.items():
            if len({_text(v) for v in values}) < len(values):
                raise ValueError(f"{path}: values repeat: {values}")
        return grid

    @field_validator("variants")
    @classmethod
    def _own_paths(cls, variants: dict[str, dict[str, Any]], info: ValidationInfo) -> Any:
        grid = info.data.get("grid", {})
        for label, changes in variants.items():
            if "seed" in changes:
                raise ValueError(f"{label}.seed: the seeds are set by 'seeds'")
            if clash := [path for path in changes if path in grid]:
                raise ValueError(f"{label}.{clash[0]}: also a grid axis (vary it in one place)")
        return variants

    def seed_list(self) -> list[int | None]:
        """The seeds to run; ``[None]`` for the scenario's own seed."""
        if self.seeds is None:
            return [None]
        if isinstance(self.seeds, SeedRange):
            return list(range(self.seeds.start, self.seeds.start + self.seeds.count))
        return list(self.seeds)


@dataclass(frozen=True, eq=False)
class Run:
    """One run of a campaign: a resolved, validated scenario and where it comes from.

    Attributes
    ----------
    id : str
        ``<label slug>-s<seed>-<hash of the resolved scenario>``; names its result file.
    group : str
        The variant and grid point (the seeds of one group are summarized together).
    variant : str or None
        The variant's label (``None`` in a campaign without variants).
    grid : dict
        The grid point: dotted path → value.
    seed : int
        The seed the scenario runs on.
    overrides : dict
        Every override applied to the scenario file, in order (``quadmpc run`` with these
        ``--set`` items reproduces the run).
    scenario : dict
        The fully resolved scenario as plain data (what an executor receives).
    """

    id: str
    group: str
    variant: str | None
    grid: dict[str, Any]
    seed: int
    overrides: dict[str, Any]
    scenario: dict[str, Any]

    def describe(self) -> dict[str, Any]:
        """The run's identity as plain data (the first fields of its result file)."""
        return {
            "id": self.id,
            "group": self.group,
            "variant": self.variant,
            "grid": self.grid,
            "seed": self.seed,
            "overrides": self.overrides,
        }


@dataclass(frozen=True, eq=False)
class Campaign:
    """A validated campaign: its resolved spec and its expanded runs.

    Attributes
    ----------
    spec : CampaignSpec
        The resolved spec: ``scenario`` a preset name or an absolute path, ``set`` including
        the caller's overrides (what ``campaign.yaml`` holds).
    """

    spec: CampaignSpec
    _runs: tuple[Run, ...]

    @property
    def name(self) -> str:
        """The campaign's name."""
        return self.spec.name

    def runs(self) -> list[Run]:
        """The expanded runs: variants × grid points × seeds, in this nesting order."""
        return list(self._runs)

    def to_dict(self) -> dict[str, Any]:
        """The resolved spec as plain data."""
        return self.spec.model_dump(mode="json")


# -- loading and expansion -------------------------------------------------------------------
def _text(value: Any) -> str:
    """A value as written in a label: strings as they are, the rest as JSON."""
    return value if isinstance(value, str) else json.dumps(value)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-.")[:_SLUG_CHARS].strip("-.")


def _scenario_ref(ref: str, base: Path) -> str:
    """A preset name as it is; a file path made absolute relative to ``base``."""
    path = Path(ref)
    if path.suffix.lower() not in (".yaml", ".yml", ".toml"):
        return ref
    path = (base / path).resolve()
    if not path.is_file():
        raise ConfigError(f"scenario: {path}: no such scenario file")
    return str(path)


def campaign_from_dict(
    data: Mapping[str, Any],
    *,
    base: Path | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> Campaign:
    """Validate a campaign's plain data, expand its runs and validate every one.

    Parameters
    ----------
    data
        The fields of a campaign file.
    base
        The folder a relative ``scenario`` path is relative to (default: the current one).
    overrides
        Dotted path → value, applied to every run after the campaign's ``set`` (a grid
        point or variant that sets the same path wins).

    Raises
    ------
    ConfigError
        If the campaign is invalid or any run's scenario is; the message names the field
        (and the run). Nothing has run then.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"campaign: expected a mapping at the top level, got {type(data).__name__}"
        )
    try:
        spec = CampaignSpec.model_validate(dict(data))
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc)) from None
    extra = dict(overrides or {})
    if "seed" in extra:
        raise ConfigError("override seed: the seed is set by the campaign's 'seeds'")
    spec = spec.model_copy(
        update={
            "scenario": _scenario_ref(spec.scenario, Path(base or ".")),
            "set": {**spec.set, **extra},
            "seeds": None if spec.seeds is None else spec.seed_list(),
        }
    )
    return Campaign(spec, tuple(_expand(spec)))


def load_campaign(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Campaign:
    """Load a campaign file (YAML or TOML), expand and validate its runs.

    Parameters
    ----------
    path
        The campaign file; a relative ``scenario`` path in it is relative to its folder.
    overrides
        Dotted path → value applied to every run's scenario (like ``--set``).

    Raises
    ------
    ConfigError
        See :func:`campaign_from_dict`.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such campaign file")
    return campaign_from_dict(read_scenario_file(path), base=path.parent, overrides=overrides)


def _expand(spec: CampaignSpec) -> Iterator[Run]:
    """Every run of ``spec``, each scenario validated (errors name the run)."""
    common = {"duration": spec.duration} if spec.duration is not None else {}
    common.update(spec.set)
    variants: Mapping[str | None, dict[str, Any]] = spec.variants or {None: {}}
    points = [
        dict(zip(spec.grid, values, strict=True))
        for values in itertools.product(*spec.grid.values())
    ]
    seen: dict[str, str] = {}
    for (variant, changes), point in itertools.product(variants.items(), points):
        parts = [] if variant is None else [variant]
        group = ", ".join(parts + [f"{p}={_text(v)}" for p, v in point.items()]) or spec.name
        slug = _slug(
            " ".join(parts + [f"{p.rsplit('.', 1)[-1]}={_text(v)}" for p, v in point.items()])
        )
        for seed in spec.seed_list():
            overrides = {**common, **point, **changes}
            if seed is not None:
                overrides["seed"] = seed
            where = group if seed is None else f"{group}, seed {seed}"
            try:
                # a copy: a deeper path would otherwise write into a value of ``spec``
                scenario = load_scenario(spec.scenario, copy.deepcopy(overrides))
            except ConfigError as exc:
                raise ConfigError(f"run {where!r}: {exc}") from None
            resolved = scenario.to_dict()
            digest = hashlib.sha256(json.dumps(resolved, sort_keys=True).encode()).hexdigest()
            run_id = f"{slug or _slug(spec.name)}-s{scenario.seed}-{digest[:_HASH_CHARS]}"
            if run_id in seen:
                raise ConfigError(f"runs {seen[run_id]!r} and {where!r} are the same run")
            seen[run_id] = where
            yield Run(run_id, group, variant, point, scenario.seed, overrides, resolved)


# -- executing one run (in a worker) ---------------------------------------------------------
def select_metrics(metrics: Mapping[str, Any], patterns: Sequence[str]) -> dict[str, Any]:
    """The metrics whose name matches one of the glob ``patterns``, in their order.

    The outcome fields (termination, message, wall time) and the scenario name are left
    out: a run's record holds them separately.
    """
    skip = {*_OUTCOME, "scenario"}
    return {
        k: v for k, v in metrics.items() if k not in skip and any(fnmatch(k, p) for p in patterns)
    }


def execute_run(
    scenario: Mapping[str, Any], metrics: Sequence[str], save_dir: str | None = None
) -> dict[str, Any]:
    """Run one resolved scenario; what every executor calls, in its own process or thread.

    Parameters
    ----------
    scenario
        The resolved scenario as plain data (:attr:`Run.scenario`).
    metrics
        Glob patterns of the metrics to return (:func:`select_metrics`).
    save_dir
        If given, save the run's full result folder there (:func:`quadmpc.io.save_result`).

    Returns
    -------
    dict
        ``termination``, ``message``, ``wall_time`` (s, the whole call) and ``metrics``. An
        exception is returned as termination ``"error"`` with its message, not raised.
    """
    start = time.perf_counter()
    sc = None
    try:
        sc = scenario_from_dict(scenario)
        result = sc.run()
        if result.termination is Termination.INTERRUPTED:
            raise KeyboardInterrupt  # a cut-short run is not a result: never saved as done
        outcome = {
            "termination": result.termination.value,
            "message": result.message,
            "metrics": select_metrics(result.metrics, metrics),
        }
        if save_dir is not None:
            save_result(result, Path(save_dir), scenario=sc)
    except Exception as exc:
        if save_dir is not None and sc is not None:
            write_failure(Path(save_dir), sc, exc, stage="campaign run")
        reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        outcome = {"termination": "error", "message": reason, "metrics": {}}
    outcome["wall_time"] = time.perf_counter() - start
    return outcome


# -- executors -------------------------------------------------------------------------------
Task = tuple[Mapping[str, Any], Sequence[str], str | None]
#: Submits every task at once, returns (run id, outcome) pairs as the runs finish.
Execute = Callable[[Mapping[str, Task]], Iterator[tuple[str, dict[str, Any]]]]


def _serial(tasks: Mapping[str, Task]) -> Iterator[tuple[str, dict[str, Any]]]:
    return ((run_id, execute_run(*args)) for run_id, args in tasks.items())


#: Environment variables that limit numerical libraries to one thread. A worker is one
#: process per core; BLAS threads of its own only compete with the other workers (measured
#: on 2 cores: 100 runs of the example campaign, 2 workers, 15.8 s with them, 11.4 s without).
_ONE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def _single_threaded_children() -> Iterator[None]:
    """Start processes in this block with :data:`_ONE_THREAD` set (unless set already)."""
    saved = {key: os.environ.get(key) for key in _ONE_THREAD}
    os.environ.update({key: value or "1" for key, value in saved.items()})
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                del os.environ[key]
            else:
                os.environ[key] = value


def _process_context() -> multiprocessing.context.BaseContext:
    """``forkserver`` (or ``spawn`` where there is none) with quadmpc preloaded.

    A fork server starts once, imports quadmpc (about 2.5 s), and forks each worker from
    itself: workers start fast, from a clean single-threaded process, whatever threads
    the caller runs (a progress bar, a Dask client).
    """
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([__name__])
    return context


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C is the parent's to handle (it cancels the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def _local(workers: int) -> Iterator[Execute]:
    pool = ProcessPoolExecutor(workers, mp_context=_process_context(), initializer=_ignore_sigint)

    def execute(tasks: Mapping[str, Task]) -> Iterator[tuple[str, dict[str, Any]]]:
        with _single_threaded_children():  # the workers start on the first submissions
            futures = {pool.submit(execute_run, *args): run_id for run_id, args in tasks.items()}
        return ((futures[future], future.result()) for future in as_completed(futures))

    try:
        yield execute
    except BaseException:
        # Interrupted or failed: do not wait for running simulations whose results would
        # be thrown away; stop the workers now.
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    else:
        pool.shutdown(wait=True)


@contextmanager
def _dask(workers: int | None, scheduler: str | None) -> Iterator[Execute]:
    from dask.distributed import Client, LocalCluster
    from dask.distributed import as_completed as dask_completed

    with ExitStack() as stack:
        try:
            if scheduler is None:
                cluster = LocalCluster(
                    n_workers=workers or os.cpu_count() or 1,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                )
                stack.enter_context(cluster)
                client = stack.enter_context(Client(cluster))
            else:
                client = stack.enter_context(Client(scheduler, timeout=10))
        except OSError as exc:
            where = "a local cluster" if scheduler is None else f"the scheduler {scheduler}"
            raise ConfigError(f"--executor dask: cannot start or reach {where} ({exc})") from None
        submitted: list[Any] = []

        def execute(tasks: Mapping[str, Task]) -> Iterator[tuple[str, dict[str, Any]]]:
            futures = {
                client.submit(execute_run, *args, pure=False): run_id
                for run_id, args in tasks.items()
            }
            submitted.extend(futures)
            return ((futures[future], future.result()) for future in dask_completed(futures))

        try:
            yield execute
        finally:
            client.cancel(submitted)


@contextmanager
def _executor(
    kind: str, workers: int | None, scheduler: str | None, n_runs: int
) -> Iterator[Execute]:
    """The chosen executor, started (serial when nothing is left to run)."""
    if kind == "serial" or n_runs == 0:
        yield _serial
    elif kind == "local":
        with _local(min(workers or os.cpu_count() or 1, n_runs)) as execute:
            yield execute
    else:
        with _dask(workers, scheduler) as execute:
            yield execute


def _check_executor(kind: str, workers: int | None, scheduler: str | None) -> None:
    if kind not in EXECUTORS:
        raise ConfigError(f"--executor {kind!r}: allowed: {', '.join(EXECUTORS)}")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers {workers}: must be at least 1")
    if kind == "serial" and workers is not None:
        raise ConfigError("--workers: the serial executor runs one run at a time")
    if kind == "dask" and importlib.util.find_spec("distributed") is None:
        raise ConfigError(
            "--executor dask: Dask is not installed; install it with "
            "pip install 'quadmpc[distributed]' (or use --executor local)"
        )
    if scheduler is not None and kind != "dask":
        raise ConfigError(f"--scheduler: only for --executor dask, not {kind}")
    if scheduler is not None and workers is not None:
        raise ConfigError("--workers: a running scheduler's cluster has its own workers")


# -- results ---------------------------------------------------------------------------------
def _check_out(out: Path, name: str) -> None:
    """``out`` must be new, empty, or a folder of the campaign called ``name``."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder")
    if not out.is_dir() or not any(out.iterdir()):
        return
    spec = out / CAMPAIGN_FILE
    if not spec.is_file():
        raise ConfigError(
            f"--out {out}: the folder is not empty and holds no {CAMPAIGN_FILE} "
            "(a campaign resumes only in its own folder)"
        )
    found = safe_load_yaml(spec.read_text(encoding="utf-8"))
    if not isinstance(found, dict) or found.get("name") != name:
        other = found.get("name") if isinstance(found, dict) else None
        raise ConfigError(f"--out {out}: holds the campaign {other!r}, not {name!r}")


def _read_record(path: Path, run: Run) -> dict[str, Any] | None:
    """The saved record of ``run``, or ``None`` if missing or not a record of this run."""
    if not path.is_file():
        return None
    try:
        record = restore_floats(read_json(path))
    except ConfigError:
        return None
    done = record.get("id") == run.id and record.get("termination") not in (None, "interrupted")
    return record if done else None


def _grid_column(values: list[Any]) -> list[Any]:
    """Grid values as a column Parquet can hold: numbers or strings of one kind, else text."""
    kinds = {type(v) for v in values}
    if kinds <= {int, float} or (len(kinds) == 1 and kinds <= {bool, str}):
        return values
    return [_text(v) for v in values]


def results_table(campaign: Campaign, records: Mapping[str, Mapping[str, Any]]) -> pd.DataFrame:
    """One row per run with a record, in the campaign's order.

    Columns: ``id``, ``group``, ``variant``, one per grid axis (its dotted path), ``seed``,
    ``termination``, ``message``, ``wall_time``, then the metrics.
    """
    done = [records[run.id] for run in campaign.runs() if run.id in records]
    grid = list(campaign.spec.grid)
    columns: dict[str, list[Any]] = {
        "id": [r["id"] for r in done],
        "group": [r["group"] for r in done],
        "variant": [r["variant"] for r in done],
    }
    columns.update({path: _grid_column([r["grid"][path] for r in done]) for path in grid})
    columns["seed"] = [r["seed"] for r in done]
    columns.update({key: [r[key] for r in done] for key in _OUTCOME})
    metric_names = dict.fromkeys(k for r in done for k in r["metrics"])
    columns.update(
        {name: [r["metrics"].get(name, float("nan")) for r in done] for name in metric_names}
    )
    return pd.DataFrame(columns)


def summarize(table: pd.DataFrame) -> pd.DataFrame:
    """Per group and numeric metric (and wall time): count, mean, std, min, max over seeds.

    ``table`` is laid out as by :func:`results_table` (the metrics after ``wall_time``).

    ``count`` is the number of runs with a value (an ``error`` run has none); ``std`` is
    the sample standard deviation (NaN for a single run).
    """
    after = list(table.columns[table.columns.get_loc("wall_time") + 1 :])  # the metrics
    numeric = [
        c
        for c in after
        if pd.api.types.is_numeric_dtype(table[c]) and not pd.api.types.is_bool_dtype(table[c])
    ]
    numeric.append("wall_time")
    parts = []
    for group, rows in table.groupby("group", sort=False):
        stats = rows[numeric].astype(float).agg(list(_STATS)).T
        stats.insert(0, "metric", stats.index)
        stats.insert(0, "group", group)
        parts.append(stats)
    if not parts:
        return pd.DataFrame(columns=["group", "metric", *_STATS])
    return pd.concat(parts, ignore_index=True)


def _write_tables(
    out: Path, campaign: Campaign, records: Mapping[str, Mapping[str, Any]]
) -> pd.DataFrame:
    table = results_table(campaign, records)
    write_table(out, TABLE_FILE, table)
    write_table(out, TABLE_CSV, table)
    write_table(out, SUMMARY_FILE, summarize(table))
    return table


def run_campaign(
    campaign: Campaign,
    out_dir: str | Path,
    executor: str = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    retry_errors: bool = False,
    progress: ProgressCallback | None = None,
) -> pd.DataFrame:
    """Run a campaign's missing runs, record each as it finishes, rebuild the tables.

    Parameters
    ----------
    campaign
        From :func:`load_campaign` (every run already validated).
    out_dir
        The campaign's folder: new, empty, or one this campaign ran in before (resume).
    executor
        One of :data:`EXECUTORS`. ``local``: a process pool on this machine; ``dask``: a
        ``dask.distributed`` cluster; ``serial``: one run after the other in this process
        (debugging).
    workers
        Processes of the local pool or of the local Dask cluster (default: the CPU count).
    scheduler
        Address of a running Dask scheduler (``tcp://host:8786``); without it, ``dask``
        starts a local cluster on the loopback interface. With ``save_runs``, its workers
        must see ``out_dir``.
    retry_errors
        Run again the runs recorded as ``error`` (by default they count as done).
    progress
        Called with (runs done, runs in total) before the first run and after each.

    Returns
    -------
    pandas.DataFrame
        The results table (:func:`results_table`), also written to ``results.parquet`` and
        ``results.csv``; ``summary.csv`` holds :func:`summarize` of it.

    Raises
    ------
    ConfigError
        For an unusable executor setting or output folder, before anything is written.
    KeyboardInterrupt
        Passed on after the tables are rebuilt from the runs finished so far.
    """
    _check_executor(executor, workers, scheduler)
    out = Path(out_dir)
    _check_out(out, campaign.name)
    results = out / RESULTS_DIR
    runs = {run.id: run for run in campaign.runs()}
    records: dict[str, dict[str, Any]] = {}
    for run in runs.values():
        record = _read_record(inside(results, f"{run.id}.json"), run)
        if record is not None and not (retry_errors and record["termination"] == "error"):
            records[run.id] = record
    save = campaign.spec.save_runs
    tasks: dict[str, Task] = {
        run.id: (
            run.scenario,
            campaign.spec.metrics,
            str(inside(out / RUNS_DIR, run.id)) if save else None,
        )
        for run in runs.values()
        if run.id not in records
    }
    with _executor(executor, workers, scheduler, len(tasks)) as execute:
        results.mkdir(parents=True, exist_ok=True)
        text = yaml.safe_dump(campaign.to_dict(), sort_keys=False, allow_unicode=True)
        write_text(out, CAMPAIGN_FILE, text)
        finished = execute(tasks)
        if progress is not None:
            progress(len(records), len(runs))
        try:
            for run_id, outcome in finished:
                record = {**runs[run_id].describe(), **outcome}
                write_json(results, f"{run_id}.json", record)
                records[run_id] = record
                if progress is not None:
                    progress(len(records), len(runs))
        finally:
            table = _write_tables(out, campaign, records)
    return table
