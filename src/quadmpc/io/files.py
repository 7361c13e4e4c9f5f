"""Result files: one folder per run, every file written atomically, checked when read.

A saved run is a folder holding

* ``scenario.yaml`` — the fully resolved scenario (loads back with
  :func:`quadmpc.io.load_scenario`);
* ``timeseries.parquet`` (and ``timeseries.csv`` on request) — the result's
  :meth:`~quadmpc.result.RunResult.columns`;
* one Parquet file per further table of the result (``loops.parquet`` for a flight: one row
  per solve of every loop);
* ``metrics.json`` — the kind of result, why the run stopped (``termination``, ``message``),
  what the run could not do as written (``warnings``), wall-clock timing, the figures of
  merit and the ``info`` that rebuilds the result;
* the figures as PNG and PDF (:func:`save_figures`);
* ``manifest.json``, written last — the size and SHA-256 of every other file, and a checksum
  of itself (:func:`write_manifest`). :func:`load_result` checks every file against it
  (:func:`verify_manifest`) and names any file that is missing or damaged.

Every file is first written to a hidden temporary file in the same folder and then renamed
over its final name (:func:`atomic_path`), so a file under a final name is always complete.
A whole run is written the same way (:class:`StagedFolder`): into a hidden sibling folder
that then replaces the final folder at once, so replacing a run never mixes old and new
files, and a failed replacement leaves the old run as it was. A run that stops early
(divergence, controller error) is saved like any other — its ``metrics.json`` says why it
stopped; :func:`write_failure` records an error that prevented saving the rest. File names
are fixed by this module and checked to stay inside the folder.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import secrets
import shutil
from collections.abc import Iterable, Iterator, Mapping
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from quadmpc import _forkserver
from quadmpc.adrc import LadrcResult
from quadmpc.errors import ConfigError, ParameterError
from quadmpc.io.readers import MalformedError, load_json, read_text
from quadmpc.io.scenario import (
    Scenario,
    format_validation_error,
    read_data_file,
    scenario_from_dict,
)
from quadmpc.result import Figures, RunResult, Termination
from quadmpc.simulation import SimResult
from quadmpc.simulation.series import SeriesWriter, parquet_options

if TYPE_CHECKING:  # pandas is imported where a table is made or read: not by a flight
    import pandas as pd

SCENARIO_FILE = "scenario.yaml"
TIMESERIES_FILE = "timeseries.parquet"
TIMESERIES_CSV = "timeseries.csv"
METRICS_FILE = "metrics.json"
MANIFEST_FILE = "manifest.json"
FIGURE_FORMATS = ("png", "pdf")
#: zlib level of the figure files: a third less time than matplotlib's default (6) for
#: the PDF, a tenth for the PNG, for files 4–6 % larger (the five figures of a run).
FIGURE_COMPRESSION = 3
_FIGURE_SUFFIXES = tuple(f".{fmt}" for fmt in FIGURE_FORMATS)
_CHUNK = 1 << 20  # bytes hashed at a time

#: The result classes a saved folder can hold, by their ``kind``.
RESULT_KINDS: dict[str, Any] = {cls.kind: cls for cls in (SimResult, LadrcResult)}


# -- writing ---------------------------------------------------------------------------------
def inside(folder: Path, name: str) -> Path:
    """``folder / name``, refusing a name that would leave ``folder`` (``..``, ``/``, links).

    ``folder`` is resolved; a plain name that is not a link is taken as it is (one ``lstat``),
    any other is resolved too (a link is followed, and refused unless it stays inside).
    """
    base = Path(os.path.realpath(folder))
    target = base / name
    if name in ("", ".", "..") or "/" in name or os.path.islink(target):
        target = target.resolve()
    if target.parent != base:
        raise ConfigError(f"output file {name!r}: must be a plain file name inside {folder}")
    return target


@contextmanager
def atomic_path(final: Path, *, durable: bool = True) -> Iterator[Path]:
    """Yield a temporary path next to ``final``; rename it to ``final`` if the block succeeds.

    On any exception the temporary file is removed and ``final`` is left untouched, so a
    file under a final name is never partially written. ``durable``: the content is on disk
    (``fsync``) before the rename, so that it survives a power cut; without it, for a file
    whose reader checks it (a campaign's checksummed records), a cut may leave it damaged.
    """
    with _replacing(final, durable) as (tmp, _):
        yield tmp


@contextmanager
def _replacing(final: Path, durable: bool) -> Iterator[tuple[Path, int]]:
    """:func:`atomic_path`'s temporary file, and a descriptor open on it for writing (closed
    when the block ends; a file is created once, the slow part of a small write here)."""
    tmp = final.with_name(f".{final.name}.{secrets.token_hex(6)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # honours the umask
    try:
        try:
            yield tmp, fd
            if durable:
                os.fsync(fd)  # the file's data, however the block wrote them
        finally:
            os.close(fd)
        os.replace(tmp, final)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(folder: Path, name: str, text: str, *, durable: bool = True) -> Path:
    """Write ``text`` atomically to ``folder/name`` (``durable``: :func:`atomic_path`)."""
    final = inside(folder, name)
    with _replacing(final, durable) as (_, fd), open(fd, "wb", closefd=False) as fh:
        fh.write(text.encode("utf-8"))
    return final


def jsonable(value: Any) -> Any:
    """Plain JSON data: numpy scalars and arrays unwrapped, non-finite floats as strings."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)  # "inf", "-inf", "nan": strict JSON has no such numbers
    if isinstance(value, Enum):
        return value.value
    return value


def write_json(folder: Path, name: str, data: Mapping[str, Any], *, durable: bool = True) -> Path:
    """Write ``data`` atomically as strict JSON (non-finite numbers as strings;
    ``durable``: :func:`atomic_path`)."""
    return write_text(folder, name, json_text(jsonable(data)), durable=durable)


def json_text(plain: Mapping[str, Any]) -> str:
    """The text :func:`write_json` writes for data already :func:`jsonable`."""
    return json.dumps(plain, indent=2, ensure_ascii=False, allow_nan=False) + "\n"


def write_scenario(folder: Path, scenario: Scenario) -> Path:
    """Write the fully resolved scenario as ``scenario.yaml``."""
    text = yaml.safe_dump(scenario.to_dict(), sort_keys=False, allow_unicode=True)
    return write_text(folder, SCENARIO_FILE, text)


def write_table(folder: Path, name: str, frame: pd.DataFrame) -> Path:
    """Write ``frame`` as CSV or Parquet (by the name's suffix, Parquet encoded by
    :func:`~quadmpc.simulation.series.parquet_options`), atomically."""
    final = inside(folder, name)
    with atomic_path(final) as tmp:
        if name.endswith(".csv"):
            frame.to_csv(tmp, index=False)
        else:
            import pyarrow as pa

            options = parquet_options(pa.Schema.from_pandas(frame, preserve_index=False))
            frame.to_parquet(tmp, index=False, engine="pyarrow", **options)
    return final


def write_parts(folder: Path, name: str, parts: Iterable[Any]) -> Path:
    """Write parts of the same columns (pyarrow tables, named columns or data frames) as
    one Parquet file, atomically, a part at a time
    (:class:`~quadmpc.simulation.series.SeriesWriter`)."""
    final = inside(folder, name)
    with atomic_path(final) as tmp:
        writer = SeriesWriter(tmp)
        try:
            for part in parts:
                writer.write(part)
        finally:
            writer.close()
    return final


def status_record(result: RunResult) -> dict[str, Any]:
    """What ``metrics.json`` holds: kind, name, termination, message, timing, metrics, info."""
    return {
        "scenario": result.name,
        "kind": result.kind,
        "termination": result.termination.value,
        "message": result.message,
        "timing": dict(getattr(result, "timing", {})),
        "metrics": result.metrics,
        "info": result.info(),
    }


def save_result(
    result: RunResult, out_dir: Path, *, scenario: Scenario | None = None, csv: bool = False
) -> list[Path]:
    """Write a run's scenario, time series, tables and metrics into ``out_dir``.

    Parameters
    ----------
    result
        Any :class:`~quadmpc.result.RunResult`.
    out_dir
        The run's folder (created if missing).
    scenario
        The scenario that was run, written as ``scenario.yaml`` (omitted if None).
    csv
        Also write the time series as ``timeseries.csv``.

    Returns
    -------
    list of Path
        The files written, in order: the metrics file, then the manifest come last, so a
        manifest means the rest is complete.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [] if scenario is None else [write_scenario(out_dir, scenario)]
    streamed = getattr(result, "series_file", None)  # written during the flight
    if streamed is None:
        written.append(write_table(out_dir, TIMESERIES_FILE, result.to_pandas()))
    else:
        final = inside(out_dir, TIMESERIES_FILE)
        if Path(streamed).resolve() != final.resolve():
            with atomic_path(final) as tmp:
                shutil.copyfile(streamed, tmp)
        written.append(final)
    if csv:
        written.append(write_table(out_dir, TIMESERIES_CSV, result.to_pandas()))
    for stem, parts in result.table_parts().items():
        written.append(write_parts(out_dir, f"{stem}.parquet", parts))
    record = status_record(result)
    if scenario is not None:
        record["warnings"] = scenario.warnings()
    written.append(write_json(out_dir, METRICS_FILE, record))
    written.append(write_manifest(out_dir))
    return written


def write_failure(
    out_dir: Path,
    scenario: Scenario,
    error: BaseException,
    *,
    stage: str,
) -> Path:
    """Record in ``metrics.json`` that a run stopped on ``error`` during ``stage``.

    Files already saved stay; the scenario is (re)written so the folder says what was run,
    and the manifest covers what is there.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_scenario(out_dir, scenario)
    reason = f"{type(error).__name__}: {error}" if str(error) else type(error).__name__
    record = {
        "scenario": scenario.name,
        "kind": scenario.kind,
        "termination": "error",
        "message": f"stopped during {stage}: {reason}",
        "metrics": {},
    }
    written = write_json(out_dir, METRICS_FILE, record)
    write_manifest(out_dir)
    return written


def save_figures(figures: Mapping[str, Any], out_dir: Path) -> list[Path]:
    """Save each :class:`matplotlib.figure.Figure` as ``<stem>.png`` and ``<stem>.pdf``.

    The figure's layout (its layout engine's work, which a save would redo for each
    format) is computed once and kept for every format. Both formats are compressed at
    zlib level :data:`FIGURE_COMPRESSION` (the user's matplotlib settings untouched).
    """
    import matplotlib

    Path(out_dir).mkdir(parents=True, exist_ok=True)
    written = []
    for stem, fig in figures.items():
        engine = fig.get_layout_engine()
        try:
            if engine is not None:
                engine.execute(fig)  # lays the axes out
                fig.set_layout_engine(None)  # they keep those positions
            for fmt in FIGURE_FORMATS:
                final = inside(Path(out_dir), f"{stem}.{fmt}")
                with (
                    atomic_path(final) as tmp,
                    matplotlib.rc_context({"pdf.compression": FIGURE_COMPRESSION}),
                ):
                    pil = {"pil_kwargs": {"compress_level": FIGURE_COMPRESSION}}
                    fig.savefig(tmp, format=fmt, dpi=150, **(pil if fmt == "png" else {}))
                written.append(final)
        finally:
            if engine is not None:
                fig.set_layout_engine(engine)
    return written


def _save_some(figures: Figures, stems: list[str], out_dir: Path) -> list[Path]:
    """Draw and save some of the figures (in a worker process of :func:`draw_figures`)."""
    return save_figures({stem: figures[stem] for stem in stems}, out_dir)


def draw_figures(figures: Mapping[str, Any], out_dir: Path, *, workers: int = 1) -> list[Path]:
    """Draw the figures and save them (:func:`save_figures`).

    With ``workers > 1`` and a :class:`~quadmpc.result.Figures` set (which draws a figure
    only when it is looked up, and pickles as its recipes), the figures are dealt out to
    ``workers`` processes (:func:`quadmpc._forkserver.worker_pool`) like cards; the set is
    sent once to each. The paths come in the figures' order. An interruption or a failure
    stops the workers and removes what they left half-written; a worker that dies raises
    :class:`ChildProcessError`.
    """
    stems = list(figures)
    n = min(workers, len(stems)) if isinstance(figures, Figures) else 1
    if n <= 1:
        return save_figures(figures, out_dir)
    try:
        with _forkserver.worker_pool(n, _forkserver.FIGURES) as submit:
            futures = [submit(_save_some, figures, stems[i::n], out_dir) for i in range(n)]
            written = [path for future in futures for path in future.result()]
            return sorted(written, key=lambda path: stems.index(path.stem))  # stable
    except BrokenProcessPool:
        remove_leftovers(out_dir)
        raise ChildProcessError("a process drawing the figures ended unexpectedly") from None
    except BaseException:
        remove_leftovers(out_dir)
        raise


def remove_leftovers(folder: Path) -> None:
    """Remove what a killed process left in ``folder``: the hidden temporary files of
    :func:`atomic_path` and folders of :class:`StagedFolder` (``.<name>.<random>.tmp``).

    Only for a folder no other process is writing into.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return
    for path in folder.glob(".*.tmp"):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)


# -- manifests -------------------------------------------------------------------------------
class _Entry(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    bytes: Annotated[int, Field(ge=0)]
    sha256: Annotated[str, Field(pattern=r"^[0-9a-f]{64}$")]


class _Manifest(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    format: int
    files: dict[str, _Entry]
    checksum: Annotated[str, Field(pattern=r"^[0-9a-f]{64}$")]


_MANIFEST_FORMAT = 1
_PLAIN_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def _manifest_checksum(files: Mapping[str, Any]) -> str:
    """The SHA-256 of the file list, as canonical JSON (what protects the manifest)."""
    text = json.dumps({"format": _MANIFEST_FORMAT, "files": files}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def write_manifest(folder: Path) -> Path:
    """Write ``manifest.json``: the size and SHA-256 of every file of ``folder``.

    Every regular file directly in the folder is listed except hidden ones (temporaries)
    and the manifest itself; the manifest carries a checksum of its list. Write it after
    the files it covers, and again after adding or replacing any.
    """
    folder = Path(folder)
    files = {
        path.name: {"bytes": path.stat().st_size, "sha256": _sha256(path)}
        for path in sorted(folder.iterdir())
        if path.is_file() and _PLAIN_NAME.match(path.name) and path.name != MANIFEST_FILE
    }
    record = {"format": _MANIFEST_FORMAT, "files": files, "checksum": _manifest_checksum(files)}
    return write_json(folder, MANIFEST_FILE, record)


def verify_manifest(folder: Path) -> bool:
    """Check every file ``manifest.json`` lists: present, of its size and SHA-256.

    A missing figure is not an error (:func:`save_figures` draws it again); a figure that is
    there must match.

    Returns
    -------
    bool
        True if the folder has a manifest and every file matches; False if it has none (a
        folder of an older version, or a run that stopped before saving).

    Raises
    ------
    ConfigError
        Naming each file that is missing or damaged (the manifest itself included).
    """
    folder = Path(folder)
    path = folder / MANIFEST_FILE
    if not path.is_file():
        return False
    try:
        manifest = _Manifest.model_validate(load_json(read_text(path)))
    except (OSError, MalformedError, ValidationError) as exc:
        reason = format_validation_error(exc) if isinstance(exc, ValidationError) else exc
        raise ConfigError(f"{path}: damaged ({' '.join(str(reason).split())})") from None
    listed = {name: entry.model_dump() for name, entry in manifest.files.items()}
    if manifest.checksum != _manifest_checksum(listed) or not all(map(_PLAIN_NAME.match, listed)):
        raise ConfigError(f"{path}: damaged (its checksum does not match its content)")
    damaged = []
    for name, entry in manifest.files.items():
        file = folder / name
        if not file.is_file():
            if not name.endswith(_FIGURE_SUFFIXES):  # a figure can be drawn again
                damaged.append(f"{name} (missing)")
        elif file.stat().st_size != entry.bytes:
            damaged.append(f"{name} ({file.stat().st_size} bytes, the manifest says {entry.bytes})")
        elif _sha256(file) != entry.sha256:
            damaged.append(f"{name} (its SHA-256 differs from the manifest's)")
    if damaged:
        raise ConfigError(f"{folder}: damaged files: {', '.join(damaged)}")
    return True


# -- whole folders -------------------------------------------------------------------------
class StagedFolder:
    """A folder written in a hidden sibling, then put in place as a whole.

    ``StagedFolder(final).path`` is a new, empty hidden folder next to ``final``
    (``.<name>.<random>.tmp``). :meth:`publish` renames it to ``final``; if ``final``
    exists, it is first moved aside and removed only once the new folder is in place (and
    put back if that fails). :meth:`discard` removes the staged folder. Nothing under
    ``final`` is ever a mixture of two runs.

    Raises
    ------
    ConfigError
        If the staged folder cannot be created (the message names ``final``).
    """

    def __init__(self, final: Path) -> None:
        self.final = Path(final).absolute()
        self.path = self.final.with_name(f".{self.final.name}.{secrets.token_hex(6)}.tmp")
        self._made = [p for p in self.final.parents if not p.exists()]  # innermost first
        try:
            self.final.parent.mkdir(parents=True, exist_ok=True)
            self.path.mkdir()
        except OSError as exc:
            raise ConfigError(
                f"--out {final}: cannot create a folder there ({exc.strerror or exc})"
            ) from None

    def publish(self) -> Path:
        """Put the staged folder in place of ``final``; return ``final``."""
        if not self.final.exists():
            os.rename(self.path, self.final)
            return self.final
        old = self.final.with_name(f".{self.final.name}.{secrets.token_hex(6)}.old")
        os.rename(self.final, old)
        try:
            os.rename(self.path, self.final)
        except BaseException:
            os.rename(old, self.final)
            raise
        shutil.rmtree(old, ignore_errors=True)
        return self.final

    def discard(self) -> None:
        """Remove the staged folder and everything in it, and the parent folders made for
        it that are still empty."""
        shutil.rmtree(self.path, ignore_errors=True)
        for parent in self._made:
            try:
                parent.rmdir()
            except OSError:  # not empty: something else is there now
                break


# -- reading ---------------------------------------------------------------------------------
def read_json(path: Path) -> dict[str, Any]:
    """A JSON object from a file, read strictly (:mod:`quadmpc.io.readers`).

    Raises
    ------
    ConfigError
        Naming the file: unreadable, not UTF-8, malformed or too large, or not an object.
    """
    try:
        data = load_json(read_text(path))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except MalformedError as exc:
        raise ConfigError(f"{path}: malformed JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a JSON object")
    return data


class _Status(BaseModel):
    """What :func:`load_result` needs of a finished run's ``metrics.json``."""

    model_config = ConfigDict(extra="allow")

    kind: str
    termination: Termination
    message: str
    metrics: dict[str, Any]
    info: dict[str, Any]
    timing: dict[str, float] = Field(default_factory=dict)


#: Rows read at a time when a table is read every k-th row.
READ_BATCH = 65_536


def _read_table(path: Path, max_rows: int | None = None, by: str | None = None) -> pd.DataFrame:
    """A saved table; with ``max_rows``, every k-th row, k the smallest stride leaving at
    most ``max_rows`` (of each value of the column ``by``, if given, with its own k), read
    a batch at a time so that the whole table is never in memory."""
    if not path.is_file():
        raise ConfigError(f"{path}: missing (the run stopped before saving its time series)")
    if max_rows is None:
        import pandas as pd

        return pd.read_parquet(path, engine="pyarrow")
    import pyarrow as pa
    import pyarrow.parquet as pq

    with pq.ParquetFile(path) as file:
        codes: np.ndarray | None = None  # each row's group (None: all rows one group)
        sizes = np.array([file.metadata.num_rows])
        if by is not None and by in file.schema_arrow.names:  # (a table of no loops has none)
            column = file.read(columns=[by]).column(by).to_numpy(zero_copy_only=False)
            _, codes, sizes = np.unique(column.astype(str), return_inverse=True, return_counts=True)
        every = np.maximum(1, -(-sizes // max_rows))
        seen = np.zeros(len(sizes), dtype=np.int64)  # rows of each group read so far
        kept, start = [], 0
        for batch in file.iter_batches(batch_size=READ_BATCH):
            n = batch.num_rows
            group = np.zeros(n, dtype=np.int64) if codes is None else codes[start : start + n]
            take = np.zeros(n, dtype=bool)
            for g in np.unique(group):
                rows = np.flatnonzero(group == g)
                take[rows] = (seen[g] + np.arange(rows.size)) % every[g] == 0
                seen[g] += rows.size
            kept.append(batch.take(np.flatnonzero(take)))
            start += n
        return pa.Table.from_batches(kept, schema=file.schema_arrow).to_pandas()


def load_result(folder: Path, *, max_rows: int | None = None) -> RunResult:
    """Rebuild a saved run from its folder, without simulating.

    The files are first checked against the folder's manifest (:func:`verify_manifest`).
    The returned result carries the saved metrics, termination and message. With
    ``max_rows``, a flight's time series is every k-th saved row, at most ``max_rows`` of
    them (all its figures draw: :data:`~quadmpc.simulation.result.FIGURE_POINTS`), read
    without holding the whole file in memory; the metrics stay those of the whole run.

    Raises
    ------
    ConfigError
        If the folder is not a saved run (missing, damaged or malformed files; the message
        names them).
    ParameterError
        If ``max_rows`` is not a positive integer.
    """
    if max_rows is not None and (
        isinstance(max_rows, bool) or not isinstance(max_rows, int) or max_rows < 1
    ):
        raise ParameterError(f"max_rows: expected a positive integer, got {max_rows!r}")
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"{folder}: no such folder")
    if not (folder / METRICS_FILE).is_file():
        raise ConfigError(f"{folder}: not a saved run (no {METRICS_FILE})")
    verify_manifest(folder)
    try:
        return _load_result(folder, max_rows)
    except ConfigError:
        raise
    except Exception as exc:  # whatever rebuilding a result from foreign files raises
        raise ConfigError(
            f"{folder}: not a readable saved run ({type(exc).__name__}: {exc})"
        ) from None


def _load_result(folder: Path, max_rows: int | None) -> RunResult:
    """:func:`load_result` once the folder is known to hold a metrics file."""
    data = restore_floats(read_json(folder / METRICS_FILE))
    if data.get("termination") == "error":
        raise ConfigError(f"{folder}: the run did not finish ({data.get('message')})")
    kind = data.get("kind")
    if kind not in RESULT_KINDS:
        raise ConfigError(f"{folder}: unknown result kind {kind!r}")
    try:
        status = _Status.model_validate(data).model_dump()
    except ValidationError as exc:
        first = format_validation_error(exc).splitlines()[0]
        raise ConfigError(f"{folder / METRICS_FILE}: not a run's record ({first})") from None
    # a flight's rows stride evenly, its loop table loop by loop (an LADRC experiment's
    # runs are read whole)
    strided = max_rows if kind == SimResult.kind else None
    by = getattr(RESULT_KINDS[kind], "strided_by", {})
    tables = {
        path.stem: _read_table(path, strided if path.stem in by else None, by.get(path.stem))
        for path in sorted(folder.glob("*.parquet"))
        if path.name != TIMESERIES_FILE
    }
    series = _read_table(folder / TIMESERIES_FILE, strided)
    if series.empty:
        raise ConfigError(f"{folder / TIMESERIES_FILE}: holds no samples")
    return RESULT_KINDS[kind].from_saved(status["info"], series, tables, status)


def load_scenario_of(folder: Path) -> Scenario:
    """The scenario a saved run was made from (its ``scenario.yaml``)."""
    return scenario_from_dict(read_data_file(Path(folder) / SCENARIO_FILE))


def restore_floats(value: Any) -> Any:
    """Undo :func:`jsonable`'s strings for non-finite floats."""
    if isinstance(value, dict):
        return {k: restore_floats(v) for k, v in value.items()}
    if isinstance(value, list):
        return [restore_floats(v) for v in value]
    if isinstance(value, str) and value in ("inf", "-inf", "nan"):
        return float(value)
    return value
