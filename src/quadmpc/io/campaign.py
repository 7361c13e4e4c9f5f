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

:func:`load_campaign` validates the campaign and every run's scenario before anything runs:
each variant at each grid point once (its seeds change only the seed), at most
:data:`MAX_GROUPS` of them and :data:`MAX_RUNS` runs; two runs of the same scenario are
refused. The :class:`Run` objects are made one at a time as they are needed, so a campaign
of a million seeds is never held in memory. :func:`run_campaign` runs them on an executor —
``serial``, ``local`` (processes on this machine) or ``dask`` (a ``dask.distributed``
cluster) — which receives each run's resolved scenario as plain data and returns a small
plain dict (termination, message, wall time, the chosen metrics); short runs go in batches
of about :data:`BATCH_SECONDS`, smaller towards the end (:func:`_bounded`). Each finished
run is written as soon as it is back, atomically, with a checksum of its content, to
``<out>/results/<id>.json``; a rerun into the same folder skips the runs already there (a
run recorded as ``error`` only with ``retry_errors``), so a campaign can be interrupted and
resumed without losing or duplicating runs; a damaged record (or, with ``save_runs``, a
damaged run folder) is reported and its run done again. At the end, and on an interruption
with the runs done so far, ``results.parquet``, ``results.csv`` (one row per run),
``summary.csv`` (per group, mean/std/min/max of each numeric metric over the seeds) and
``outcomes.csv`` (per group, how many runs ended how: the success table) are rebuilt from
the result files, next to ``campaign.yaml`` (the resolved campaign).

A run's id is its readable label, its seed and a hash of its fully resolved scenario
(``eso-N-20-s3-1f2e3d4c5b``): the same run gets the same id in every session, and a changed
scenario a new one (result files of runs no longer in the campaign are ignored).
"""

from __future__ import annotations

import asyncio
import copy
import fnmatch
import functools
import hashlib
import importlib.util
import itertools
import json
import math
import os
import re
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, wait
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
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

from quadmpc import _forkserver
from quadmpc.errors import ConfigError
from quadmpc.io.files import (
    StagedFolder,
    inside,
    json_text,
    jsonable,
    read_json,
    remove_leftovers,
    restore_floats,
    save_result,
    verify_manifest,
    write_failure,
    write_table,
    write_text,
)
from quadmpc.io.scenario import (
    NAME_PATTERN,
    QuadrotorScenario,
    Scenario,
    config_errors,
    format_validation_error,
    read_data_file,
    read_scenario,
    scenario_from_dict,
    scenario_with,
    short_repr,
)
from quadmpc.result import Termination

if TYPE_CHECKING:  # pandas is imported by the tables: not by a worker, nor a flight
    import pandas as pd

    from quadmpc.adrc.experiments import LadrcResult
    from quadmpc.simulation.result import SimResult

CAMPAIGN_FILE = "campaign.yaml"
RESULTS_DIR = "results"
RUNS_DIR = "runs"
TABLE_FILE = "results.parquet"
TABLE_CSV = "results.csv"
SUMMARY_FILE = "summary.csv"
OUTCOMES_FILE = "outcomes.csv"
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

MAX_RUNS = 1_000_000
"""Most runs of a campaign (seeds × grid points × variants)."""
MAX_GROUPS = 10_000
"""Most grid points × variants: each is validated on its own (about 5 ms each)."""

Seed = Annotated[int, Field(ge=0, strict=True)]
Label = Annotated[str, Field(pattern=NAME_PATTERN, max_length=60)]
ProgressCallback = Callable[[int, int], None]


class SeedRange(BaseModel):
    """``count`` consecutive seeds from ``start``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    start: Seed = 0
    count: Annotated[int, Field(ge=1, le=MAX_RUNS, strict=True)]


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
    description: Annotated[str, Field(max_length=1000)] = ""
    scenario: Annotated[str, Field(min_length=1, max_length=1000)]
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
            raise ValueError(f"expected distinct seeds, got {short_repr(seeds)}")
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
                raise ValueError(f"{path}: values repeat: {short_repr(values)}")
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

    def seed_list(self) -> Sequence[int | None]:
        """The seeds to run (a ``range`` for a seed range); ``[None]`` for the scenario's
        own seed."""
        if self.seeds is None:
            return [None]
        if isinstance(self.seeds, SeedRange):
            return range(self.seeds.start, self.seeds.start + self.seeds.count)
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
    text : str
        The fully resolved scenario as canonical JSON (sorted keys); its SHA-256 gives the id.
    """

    id: str
    group: str
    variant: str | None
    grid: dict[str, Any]
    seed: int
    overrides: dict[str, Any]
    text: str

    @property
    def scenario(self) -> dict[str, Any]:
        """The fully resolved scenario as plain data (what an executor receives)."""
        return json.loads(self.text)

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
class _Group:
    """The runs of one variant at one grid point, which differ in their seed only.

    ``head`` and ``tail`` are the canonical JSON of the group's validated scenario before
    and after the value of its top-level ``seed`` (a run's JSON is ``head + seed + tail``).
    """

    label: str
    slug: str
    variant: str | None
    grid: dict[str, Any]
    overrides: dict[str, Any]
    head: str
    tail: str
    own_seed: int

    def run(self, seed: int | None) -> Run:
        """The group's run on ``seed`` (``None``: the scenario's own)."""
        overrides = self.overrides if seed is None else {**self.overrides, "seed": seed}
        seed = self.own_seed if seed is None else seed
        text = f"{self.head}{seed}{self.tail}"
        digest = hashlib.sha256(text.encode()).hexdigest()[:_HASH_CHARS]
        run_id = f"{self.slug}-s{seed}-{digest}"
        return Run(run_id, self.label, self.variant, self.grid, seed, overrides, text)


@dataclass(frozen=True, eq=False)
class Campaign:
    """A validated campaign: its resolved spec and its runs (made on demand).

    Attributes
    ----------
    spec : CampaignSpec
        The resolved spec: ``scenario`` a preset name or an absolute path, ``set`` including
        the caller's overrides (what ``campaign.yaml`` holds).
    """

    spec: CampaignSpec
    _groups: tuple[_Group, ...]

    @property
    def name(self) -> str:
        """The campaign's name."""
        return self.spec.name

    def __len__(self) -> int:
        return len(self._groups) * len(self.spec.seed_list())

    def iter_runs(self) -> Iterator[Run]:
        """The runs, variants × grid points × seeds in this nesting order, one at a time
        (a campaign of a million seeds is never held in memory)."""
        seeds = self.spec.seed_list()
        for group in self._groups:
            for seed in seeds:
                yield group.run(seed)

    def runs(self) -> list[Run]:
        """:meth:`iter_runs` as a list."""
        return list(self.iter_runs())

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
    progress: ProgressCallback | None = None,
) -> Campaign:
    """Validate a campaign's plain data and every run it makes.

    Each variant at each grid point is validated once; its seeds only change the seed, an
    integer already checked, so a campaign of many seeds costs one validation per group.

    Parameters
    ----------
    data
        The fields of a campaign file.
    base
        The folder a relative ``scenario`` path is relative to (default: the current one).
    overrides
        Dotted path → value, applied to every run after the campaign's ``set`` (a grid
        point or variant that sets the same path wins).
    progress
        Called with (groups validated, groups in total) as the validation goes.

    Raises
    ------
    ConfigError
        If the campaign is invalid or any run's scenario is, or it has more than
        :data:`MAX_RUNS` runs or :data:`MAX_GROUPS` variants × grid points; the message
        names the field (and the run). Nothing has run then.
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
    groups = max(1, len(spec.variants)) * math.prod(len(v) for v in spec.grid.values())
    runs = groups * len(spec.seed_list())
    if groups > MAX_GROUPS or runs > MAX_RUNS:
        raise ConfigError(
            f"campaign: {groups} variants × grid points and {runs} runs; at most "
            f"{MAX_GROUPS} and {MAX_RUNS}"
        )
    spec = spec.model_copy(
        update={
            "scenario": _scenario_ref(spec.scenario, Path(base or ".")),
            "set": {**spec.set, **extra},
        }
    )
    return Campaign(spec, tuple(_expand(spec, groups, progress)))


def load_campaign(
    path: str | Path,
    overrides: Mapping[str, Any] | None = None,
    progress: ProgressCallback | None = None,
) -> Campaign:
    """Load a campaign file (YAML or TOML) and validate its runs.

    Parameters
    ----------
    path
        The campaign file; a relative ``scenario`` path in it is relative to its folder.
    overrides
        Dotted path → value applied to every run's scenario (like ``--set``).
    progress
        See :func:`campaign_from_dict`.

    Raises
    ------
    ConfigError
        See :func:`campaign_from_dict`.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such campaign file")
    data = read_data_file(path, "campaign")
    return campaign_from_dict(data, base=path.parent, overrides=overrides, progress=progress)


def _split_at_seed(resolved: Mapping[str, Any]) -> tuple[str, str]:
    """``json.dumps(resolved, sort_keys=True)`` cut around the value of its ``seed``."""
    items = [
        f"{json.dumps(k)}: {json.dumps(v, sort_keys=True)}"
        for k, v in sorted(resolved.items())
        if k != "seed"
    ]
    before = sum(1 for k in resolved if k < "seed")
    head = ", ".join([*items[:before], '"seed": '])
    tail = "".join(f", {item}" for item in items[before:])
    return "{" + head, tail + "}"


def _expand(spec: CampaignSpec, total: int, progress: ProgressCallback | None) -> Iterator[_Group]:
    """Every group of ``spec`` (variant × grid point), its scenario validated once (errors
    name the run); two groups of the same scenario are refused."""
    common = {"duration": spec.duration} if spec.duration is not None else {}
    common.update(spec.set)
    variants: dict[str | None, dict[str, Any]] = (
        dict(spec.variants.items()) if spec.variants else {None: {}}
    )
    points = (
        dict(zip(spec.grid, values, strict=True))
        for values in itertools.product(*spec.grid.values())
    )
    first_seed = spec.seed_list()[0]
    template = read_scenario(spec.scenario)
    seen: dict[str, str] = {}
    for done, ((variant, changes), point) in enumerate(
        itertools.product(variants.items(), points), start=1
    ):
        parts = [] if variant is None else [variant]
        label = ", ".join(parts + [f"{p}={_text(v)}" for p, v in point.items()]) or spec.name
        slug = _slug(
            " ".join(parts + [f"{p.rsplit('.', 1)[-1]}={_text(v)}" for p, v in point.items()])
        )
        overrides = {**common, **point, **changes}
        trial = overrides if first_seed is None else {**overrides, "seed": first_seed}
        where = label if first_seed is None else f"{label}, seed {first_seed}"
        try:
            # a copy: a deeper path would otherwise write into a value of ``spec``
            scenario = scenario_with(template, copy.deepcopy(trial))
        except ConfigError as exc:
            raise ConfigError(f"run {where!r}: {exc}") from None
        head, tail = _split_at_seed(scenario.to_dict())
        key = hashlib.sha256(f"{head}{tail}".encode()).hexdigest()
        if key in seen:
            raise ConfigError(f"runs {seen[key]!r} and {label!r} are the same scenario")
        seen[key] = label
        if progress is not None:
            progress(done, total)
        slug = slug or _slug(spec.name)
        yield _Group(label, slug, variant, point, overrides, head, tail, scenario.seed)


# -- executing one run (in a worker) ---------------------------------------------------------
def select_metrics(metrics: Mapping[str, Any], patterns: Sequence[str]) -> dict[str, Any]:
    """The metrics whose name matches one of the glob ``patterns``, in their order.

    The outcome fields (termination, message, wall time) and the scenario name are left
    out: a run's record holds them separately.
    """
    skip = {*_OUTCOME, "scenario"}
    match = _globs(tuple(patterns))
    return {k: v for k, v in metrics.items() if k not in skip and match(k)}


@functools.lru_cache(maxsize=64)
def _globs(patterns: tuple[str, ...]) -> Callable[[str], bool]:
    """Whether a name matches one of the glob ``patterns`` (as :func:`fnmatch.fnmatch`
    on POSIX, case-sensitive): one regular expression for them all, made once per campaign,
    not a pattern match per metric and pattern (a fifth of a millisecond per run)."""
    if not patterns:
        return lambda name: False
    expression = re.compile("|".join(fnmatch.translate(p) for p in patterns))
    return lambda name: expression.match(name) is not None


#: This thread's last run: its validated scenario and the JSON of its data but the seed
#: (``scenario``, ``rest``); its controller and the ``rest`` it was built for (``design``).
_BUILT = threading.local()


def _validated(data: Mapping[str, Any]) -> tuple[Scenario, str]:
    """``data`` as a scenario (:func:`~quadmpc.io.scenario.scenario_from_dict`): this
    thread's last quadrotor scenario on the seed of ``data`` when the rest of ``data`` is
    the same (a campaign's seeds; validating is a fifth of a short run), else validated
    anew; and that rest as canonical JSON (two scenarios with the same build the same
    controller: it does not read the seed)."""
    seed = data.get("seed")
    rest = json.dumps({k: v for k, v in data.items() if k != "seed"}, sort_keys=True)
    last = getattr(_BUILT, "scenario", None)
    valid_seed = type(seed) is int and seed >= 0  # the scenario's own rule for a seed
    if valid_seed and isinstance(last, QuadrotorScenario) and _BUILT.rest == rest:
        return last.model_copy(update={"seed": seed}), rest
    _BUILT.scenario = None  # not kept if this fails
    sc = scenario_from_dict(data)
    _BUILT.scenario, _BUILT.rest = sc, rest
    return sc, rest


def _controller(sc: QuadrotorScenario, design: str) -> Any:
    """The controller of this thread's last run if it was built for the same ``design``
    (:func:`_validated`; the runs of a campaign's seeds: building it is most of a short
    run), else a new one, kept for the next run."""
    if getattr(_BUILT, "design", None) != design:
        _BUILT.design, _BUILT.controller = None, None  # the old one is gone even if this fails
        with config_errors():
            _BUILT.controller = sc.make_controller()
        _BUILT.design = design
    return _BUILT.controller


def execute_run(
    scenario: Mapping[str, Any] | str, metrics: Sequence[str], save_dir: str | None = None
) -> dict[str, Any]:
    """Run one resolved scenario; what every executor calls, in its own process or thread.

    Parameters
    ----------
    scenario
        The resolved scenario as plain data (:attr:`Run.scenario`), or as its JSON text
        (:attr:`Run.text`: what a campaign sends, read by the worker, not by the campaign's
        own process).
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
        sc, design = _validated(json.loads(scenario) if isinstance(scenario, str) else scenario)
        result: SimResult | LadrcResult
        if isinstance(sc, QuadrotorScenario):
            try:
                result = sc.run(controller=_controller(sc, design))
            except BaseException:
                _BUILT.design = None  # a run cut short in the controller: the next builds anew
                raise
        else:  # an LADRC experiment: no controller to keep
            result = sc.run()
        if result.termination is Termination.INTERRUPTED:
            raise KeyboardInterrupt  # a cut-short run is not a result: never saved as done
        outcome: dict[str, Any] = {
            "termination": result.termination.value,
            "message": result.message,
            "metrics": select_metrics(result.metrics, metrics),
        }
        if save_dir is not None:
            staged = StagedFolder(Path(save_dir))
            try:
                save_result(result, staged.path, scenario=sc)
                staged.publish()
            finally:
                staged.discard()
    except Exception as exc:
        if save_dir is not None and sc is not None:
            staged = StagedFolder(Path(save_dir))
            try:
                write_failure(staged.path, sc, exc, stage="campaign run")
                staged.publish()
            finally:
                staged.discard()
        reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        outcome = {"termination": "error", "message": reason, "metrics": {}}
    outcome["wall_time"] = time.perf_counter() - start
    return outcome


# -- executors -------------------------------------------------------------------------------
Task = tuple[Mapping[str, Any] | str, Sequence[str], str | None]
#: Runs the tasks as they come, a bounded number at a time, and yields (run id, outcome)
#: pairs as the runs finish.
Execute = Callable[[Iterable[tuple[str, Task]]], Iterator[tuple[str, dict[str, Any]]]]


def _serial(tasks: Iterable[tuple[str, Task]]) -> Iterator[tuple[str, dict[str, Any]]]:
    return ((run_id, execute_run(*args)) for run_id, args in tasks)


#: Seconds of runs a worker is sent at once: short runs go in batches of about this long
#: (at most :data:`MAX_BATCH`), so that the campaign process's own work per batch (sending
#: it, receiving and recording its results) is shared by several runs.
BATCH_SECONDS = 0.25
MAX_BATCH = 16


def execute_runs(batch: Sequence[Task]) -> list[dict[str, Any]]:
    """:func:`execute_run` of each task of ``batch``, in order (one call of an executor)."""
    return [execute_run(*args) for args in batch]


def _batch_size(walls: Sequence[float], share: int | None = None) -> int:
    """Runs per batch for runs that took ``walls`` seconds (the latest ones): about
    :data:`BATCH_SECONDS` of them, one until a run has finished, and at most ``share``."""
    if not walls:
        return 1
    typical = sorted(walls)[len(walls) // 2]
    size = max(1, min(MAX_BATCH, int(BATCH_SECONDS / max(typical, 1e-6))))
    return size if share is None else max(1, min(size, share))


def _bounded(
    tasks: Iterable[tuple[str, Task]],
    submit: Callable[[list[Task]], Any],
    wait_first: Callable[[list[Any]], Iterable[Any]],
    window: int,
    runs: int | None = None,
) -> Iterator[tuple[str, dict[str, Any]]]:
    """Submit ``tasks`` in batches (:func:`_batch_size` of the latest runs' wall times),
    keeping at most ``window`` batches in flight; yield each run as its batch finishes.

    ``submit`` returns a future of the batch's outcomes (:func:`execute_runs`);
    ``wait_first`` blocks until one of the given futures is done and returns the done ones.
    Given the number of ``runs`` the tasks hold, a batch is also at most a ``2·window``-th
    of the runs not yet sent: the batches shrink towards the end, so that the last ones
    are single runs and a worker waits at most about one run for another to finish.
    """
    pending: dict[Any, list[str]] = {}
    walls: list[float] = []  # of the latest runs
    tasks = iter(tasks)
    left = runs

    def finished() -> Iterator[tuple[str, dict[str, Any]]]:
        for future in wait_first(list(pending)):
            for run_id, outcome in zip(pending.pop(future), future.result(), strict=True):
                walls.append(outcome["wall_time"])
                yield run_id, outcome
        del walls[:-20]

    def size() -> int:
        return _batch_size(walls, None if left is None else -(-left // (2 * window)))

    while batch := list(itertools.islice(tasks, size())):
        if left is not None:
            left -= len(batch)
        pending[submit([args for _, args in batch])] = [run_id for run_id, _ in batch]
        if len(pending) >= window:
            yield from finished()
    while pending:
        yield from finished()


@contextmanager
def _local(workers: int, runs: int) -> Iterator[Execute]:
    # the fork server runs already if the command line started it; interrupted or failed,
    # the pool stops its workers at once
    with _forkserver.worker_pool(workers) as submit:

        def execute(tasks: Iterable[tuple[str, Task]]) -> Iterator[tuple[str, dict[str, Any]]]:
            return _bounded(
                tasks,
                lambda batch: submit(execute_runs, batch),
                lambda fs: wait(fs, return_when=FIRST_COMPLETED).done,
                2 * workers,
                runs,
            )

        yield execute


_ADDRESS = re.compile(
    r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(\d{1,5})$"
    r"|^(inproc)://[A-Za-z0-9._/-]+$"  # a cluster of threads in this process (Python API)
)
_DASHBOARD = re.compile(r"^([A-Za-z0-9._-]*|\[[0-9A-Fa-f:.]+\]):(\d{1,5})$")
#: Dask configuration of a local cluster without a dashboard: its HTTP servers, which
#: Dask always starts, listen on a free loopback port and serve nothing.
_NO_HTTP: dict[str, list[str]] = {
    "distributed.scheduler.http.routes": [],
    "distributed.worker.http.routes": [],
}
CONNECT_TIMEOUT = 10.0
"""Seconds to reach a Dask scheduler (connection and handshake)."""


@dataclass(frozen=True)
class TLSFiles:
    """The files to reach a Dask scheduler over TLS, authenticated both ways.

    Attributes
    ----------
    ca_file : Path
        The certificate authority that signed the scheduler's and this client's certificates.
    cert : Path
        This client's certificate (PEM), which the scheduler checks.
    key : Path or None
        Its private key (PEM), unless ``cert`` holds it.
    """

    ca_file: Path
    cert: Path
    key: Path | None = None

    def check(self) -> None:
        """Refuse files that are missing or unreadable (before anything runs)."""
        for option, path in (
            ("--tls-ca-file", self.ca_file),
            ("--tls-cert", self.cert),
            ("--tls-key", self.key),
        ):
            if path is not None and not (Path(path).is_file() and os.access(path, os.R_OK)):
                raise ConfigError(f"{option} {path}: not a readable file")

    def security(self) -> Any:
        """The :class:`distributed.Security` of a client using these files."""
        from distributed import Security

        return Security(
            tls_ca_file=str(self.ca_file),
            tls_client_cert=str(self.cert),
            tls_client_key=None if self.key is None else str(self.key),
            require_encryption=True,
        )


def _probe(address: str, security: Any, timeout: float) -> None:
    """Connect to a scheduler and complete Dask's handshake within ``timeout`` seconds.

    ``distributed.Client`` bounds the connection but waits for the handshake without a
    limit: a listener that accepts and never answers would hang it.
    """
    from distributed.comm import connect

    async def attempt() -> None:
        args = security.get_connection_args("client")
        comm = await asyncio.wait_for(connect(address, timeout=timeout, **args), timeout)
        await comm.close()

    try:
        asyncio.run(attempt())
    except Exception as exc:  # refused, timed out, TLS refused, closed: all say "unreachable"
        reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        raise ConfigError(
            f"--scheduler {address}: no Dask scheduler answered within {timeout:g} s ({reason})"
        ) from None


@contextmanager
def _dask(
    workers: int | None,
    scheduler: str | None,
    tls: TLSFiles | None,
    dashboard: str | None,
    runs: int,
) -> Iterator[Execute]:
    import dask
    from distributed import Client, LocalCluster, Security
    from distributed import wait as dask_wait

    with ExitStack() as stack:
        if scheduler is None:
            stack.enter_context(dask.config.set(_NO_HTTP if dashboard is None else {}))
            try:
                with _forkserver.starting_children():
                    cluster = LocalCluster(
                        n_workers=workers or os.cpu_count() or 1,
                        threads_per_worker=1,
                        processes=True,
                        host="127.0.0.1",
                        dashboard_address=dashboard,
                        # no dashboard: the HTTP server Dask starts anyway serves nothing,
                        # on a free loopback port
                        scheduler_kwargs={} if dashboard else {"dashboard_address": "127.0.0.1:0"},
                        security=Security.temporary(),  # TLS: only this process may connect
                    )
            except OSError as exc:
                raise ConfigError(
                    f"--executor dask: cannot start a local cluster ({exc})"
                ) from None
            stack.enter_context(cluster)
            client = stack.enter_context(Client(cluster))
        else:
            security = Security() if tls is None else tls.security()
            _probe(scheduler, security, CONNECT_TIMEOUT)
            client = stack.enter_context(
                Client(scheduler, timeout=CONNECT_TIMEOUT, security=security)
            )
        threads = sum(client.nthreads().values())
        submitted: list[Any] = []

        def submit(batch: list[Task]) -> Any:
            future = client.submit(execute_runs, batch, pure=False)
            submitted.append(future)
            return future

        def execute(tasks: Iterable[tuple[str, Task]]) -> Iterator[tuple[str, dict[str, Any]]]:
            wait_first = lambda fs: dask_wait(fs, return_when="FIRST_COMPLETED").done  # noqa: E731
            return _bounded(tasks, submit, wait_first, max(2, 2 * threads), runs)

        try:
            yield execute
        finally:
            client.cancel(submitted)


@contextmanager
def _executor(
    kind: str,
    workers: int | None,
    scheduler: str | None,
    n_runs: int,
    tls: TLSFiles | None = None,
    dashboard: str | None = None,
) -> Iterator[Execute]:
    """The chosen executor, started (serial when nothing is left to run)."""
    if kind == "serial" or n_runs == 0:
        try:
            yield _serial
        finally:  # this thread lets go of its last run's scenario and controller
            _BUILT.__dict__.clear()
    elif kind == "local":
        with _local(min(workers or os.cpu_count() or 1, n_runs), n_runs) as execute:
            yield execute
    else:
        with _dask(workers, scheduler, tls, dashboard, n_runs) as execute:
            yield execute


def _check_executor(
    kind: str,
    workers: int | None,
    scheduler: str | None,
    tls: TLSFiles | None = None,
    dashboard: str | None = None,
) -> None:
    if kind not in EXECUTORS:
        raise ConfigError(f"--executor {kind!r}: allowed: {', '.join(EXECUTORS)}")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers {workers}: must be at least 1")
    if kind == "serial" and workers is not None:
        raise ConfigError("--workers: the serial executor runs one run at a time")
    if kind != "dask":
        for option, value in (
            ("--scheduler", scheduler),
            ("--tls-cert", tls),
            ("--dashboard", dashboard),
        ):
            if value is not None:
                raise ConfigError(f"{option}: only for --executor dask, not {kind}")
        return
    missing = [m for m in ("distributed", "cryptography") if importlib.util.find_spec(m) is None]
    if missing:
        raise ConfigError(
            f"--executor dask: {' and '.join(missing)} not installed; install them with "
            "pip install 'quadmpc[distributed]' (or use --executor local)"
        )
    if scheduler is None:
        if tls is not None:
            raise ConfigError("--tls-cert: for --scheduler (a local cluster makes its own)")
        if dashboard is not None:
            match = _DASHBOARD.match(dashboard)
            if match is None or int(match.group(2)) > 65535:
                raise ConfigError(
                    f"--dashboard {dashboard!r}: expected host:port, e.g. 127.0.0.1:8787"
                )
        return
    match = _ADDRESS.match(scheduler)
    if match is None or int(match.group(3) or 0) > 65535:
        raise ConfigError(f"--scheduler {scheduler!r}: expected tcp://host:port or tls://host:port")
    if workers is not None:
        raise ConfigError("--workers: a running scheduler's cluster has its own workers")
    if dashboard is not None:
        raise ConfigError("--dashboard: a running scheduler has its own dashboard")
    if (match.group(1) == "tls") != (tls is not None):
        raise ConfigError(
            f"--scheduler {scheduler}: a tls:// scheduler needs --tls-ca-file and --tls-cert, "
            "and they need a tls:// scheduler"
        )
    if tls is not None:
        tls.check()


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
    try:
        found = read_data_file(spec, "campaign")
    except ConfigError as exc:
        raise ConfigError(
            f"--out {out}: {exc} (it names the campaign of this folder: repair or delete it)"
        ) from None
    if found.get("name") != name:
        raise ConfigError(f"--out {out}: holds the campaign {found.get('name')!r}, not {name!r}")


class _Record(BaseModel):
    """A finished run's record in ``results/`` (:meth:`Run.describe` and the outcome)."""

    model_config = ConfigDict(extra="forbid")

    id: str
    group: str
    variant: str | None
    grid: dict[str, Any]
    seed: int
    overrides: dict[str, Any]
    termination: Literal[
        "completed",
        "degraded",
        "landed",
        "non-finite state",
        "diverged",
        "controller error",
        "error",
    ]
    message: str
    wall_time: float
    metrics: dict[str, Any]


def _checksum(data: Mapping[str, Any]) -> str:
    """The SHA-256 of plain JSON data in canonical form (sorted keys)."""
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def _write_record(folder: Path, record: Mapping[str, Any]) -> None:
    """Write a run's record with a checksum of its content. Not synced to disk: a record a
    power cut damaged fails its checksum on resume, and its run is done again."""
    data = jsonable(record)
    text = json_text({**data, "checksum": _checksum(data)})
    write_text(folder, f"{record['id']}.json", text, durable=False)


def _read_record(path: Path, run: Run) -> tuple[dict[str, Any] | None, str | None]:
    """The saved record of ``run``; else ``None`` and why the file there is not one
    (``None`` if there is no file)."""
    if not path.is_file():
        return None, None
    try:
        data = read_json(path)
    except ConfigError as exc:
        return None, str(exc).removeprefix(f"{path}: ")
    checksum = data.pop("checksum", None)  # records of quadmpc 0.2 have none
    if checksum is not None and checksum != _checksum(data):
        return None, "its checksum does not match its content"
    try:
        record = _Record.model_validate(restore_floats(data)).model_dump()
    except ValidationError as exc:
        return None, f"not a run's record ({format_validation_error(exc).splitlines()[0]})"
    if record["id"] != run.id:
        return None, f"the record of another run ({record['id']!r})"
    return record, None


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
    import pandas as pd

    done = [records[run.id] for run in campaign.iter_runs() if run.id in records]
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
    import pandas as pd

    after = list(table.columns[table.columns.get_loc("wall_time") + 1 :])  # the metrics
    numeric = [
        c
        for c in after
        if pd.api.types.is_numeric_dtype(table[c]) and not pd.api.types.is_bool_dtype(table[c])
    ]
    numeric.append("wall_time")
    parts = []
    for group, rows in table.groupby("group", sort=False):
        with np.errstate(invalid="ignore"):  # inf values (a fault never detected): std NaN
            stats = rows[numeric].astype(float).agg(list(_STATS)).T
        stats.insert(0, "metric", stats.index)
        stats.insert(0, "group", group)
        parts.append(stats)
    if not parts:
        return pd.DataFrame(columns=["group", "metric", *_STATS])
    return pd.concat(parts, ignore_index=True)


def outcomes(table: pd.DataFrame) -> pd.DataFrame:
    """The success table: per group, the number of runs and how many ended in each way.

    ``table`` is laid out as by :func:`results_table`. Columns: ``group``, ``runs``, then
    one per outcome that occurred, in the order of :class:`~quadmpc.result.Termination`
    (``completed`` first), then ``error``; a run is a success only if ``completed``.
    """
    import pandas as pd

    order = [t.value for t in Termination] + ["error"]
    seen = [name for name in order if (table["termination"] == name).any()]
    rows = []
    for group, runs in table.groupby("group", sort=False):
        counts = runs["termination"].value_counts()
        rows.append({"group": group, "runs": len(runs), **{n: int(counts.get(n, 0)) for n in seen}})
    return pd.DataFrame(rows, columns=["group", "runs", *seen])


def _write_tables(
    out: Path, campaign: Campaign, records: Mapping[str, Mapping[str, Any]]
) -> pd.DataFrame:
    table = results_table(campaign, records)
    write_table(out, TABLE_FILE, table)
    write_table(out, TABLE_CSV, table)
    write_table(out, SUMMARY_FILE, summarize(table))
    write_table(out, OUTCOMES_FILE, outcomes(table))
    return table


def run_campaign(
    campaign: Campaign,
    out_dir: str | Path,
    executor: str = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    retry_errors: bool = False,
    progress: ProgressCallback | None = None,
    *,
    tls: TLSFiles | None = None,
    dashboard: str | None = None,
    report: Callable[[str], None] | None = None,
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
        Address of a running Dask scheduler (``tcp://host:8786`` or ``tls://host:8786``),
        which must answer within :data:`CONNECT_TIMEOUT`; without it, ``dask`` starts a
        local cluster on the loopback interface, over TLS with throw-away certificates, so
        that no other process can use it. With ``save_runs``, its workers must see
        ``out_dir``.
    retry_errors
        Run again the runs recorded as ``error`` (by default they count as done).
    progress
        Called with (runs done, runs in total) before the first run and after each.
    tls
        The certificates to reach a ``tls://`` scheduler.
    dashboard
        Where the local Dask cluster serves its dashboard (``127.0.0.1:8787``); none if
        None.
    report
        Called with a one-line message for each saved record (or saved run folder) that is
        damaged; the run is then run again.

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
    _check_executor(executor, workers, scheduler, tls, dashboard)
    out = Path(out_dir)
    _check_out(out, campaign.name)
    results = out / RESULTS_DIR
    for folder in (out, results, out / RUNS_DIR):  # a killed campaign's half-written files
        remove_leftovers(folder)
    save = campaign.spec.save_runs
    records: dict[str, dict[str, Any]] = {}
    present = {p.name for p in results.iterdir()} if results.is_dir() else set()
    for run in campaign.iter_runs():
        if f"{run.id}.json" not in present:
            continue  # never run (one listing, not a path check per run)
        path = inside(results, f"{run.id}.json")
        record, problem = _read_record(path, run)
        if record is not None and save:
            record, problem = _check_saved_run(out / RUNS_DIR / run.id, record)
        if problem is not None and report is not None:
            report(f"{path}: {problem}; the run is run again")
        if record is not None and not (retry_errors and record["termination"] == "error"):
            records[run.id] = record
    done = frozenset(records)
    flying: dict[str, Run] = {}

    def tasks() -> Iterator[tuple[str, Task]]:
        for run in campaign.iter_runs():
            if run.id not in done:
                flying[run.id] = run
                save_dir = str(inside(out / RUNS_DIR, run.id)) if save else None
                yield run.id, (run.text, campaign.spec.metrics, save_dir)

    total = len(campaign)
    with _executor(executor, workers, scheduler, total - len(done), tls, dashboard) as execute:
        results.mkdir(parents=True, exist_ok=True)
        text = yaml.safe_dump(campaign.to_dict(), sort_keys=False, allow_unicode=True)
        write_text(out, CAMPAIGN_FILE, text)
        finished = execute(tasks())
        if progress is not None:
            progress(len(records), total)
        try:
            for run_id, outcome in finished:
                record = {**flying.pop(run_id).describe(), **outcome}
                _write_record(results, record)
                records[run_id] = record
                if progress is not None:
                    progress(len(records), total)
        finally:
            table = _write_tables(out, campaign, records)
    return table


def _check_saved_run(
    folder: Path, record: dict[str, Any]
) -> tuple[dict[str, Any] | None, str | None]:
    """``record`` if the run's saved folder is whole, else ``None`` and what is wrong."""
    try:
        if verify_manifest(folder):
            return record, None
        return None, f"its saved folder {folder} is missing or incomplete"
    except ConfigError as exc:
        return None, f"its saved folder is damaged ({exc})"
