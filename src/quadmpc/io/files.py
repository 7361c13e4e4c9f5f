"""Result files: one folder per run, every file written atomically.

A saved run is a folder holding

* ``scenario.yaml`` — the fully resolved scenario (loads back with
  :func:`quadmpc.io.load_scenario`);
* ``timeseries.parquet`` (and ``timeseries.csv`` on request) — the result's
  :meth:`~quadmpc.result.RunResult.columns`;
* one Parquet file per further table of the result (``loops.parquet`` for a flight: one row
  per solve of every loop);
* ``metrics.json`` — the kind of result, why the run stopped (``termination``, ``message``),
  wall-clock timing, the figures of merit and the ``info`` that rebuilds the result;
* the figures as PNG and PDF (:func:`save_figures`).

Every file is first written to a hidden temporary file in the same folder and then renamed
over its final name (:func:`atomic_path`), so a file under a final name is always complete.
A run that stops early (divergence, controller error) is saved like any other — its
``metrics.json`` says why it stopped; :func:`write_failure` records an error that prevented
saving the rest. File names are fixed by this module and checked to stay inside the folder.
"""

from __future__ import annotations

import json
import math
import os
import secrets
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from quadmpc.adrc import LadrcResult
from quadmpc.errors import ConfigError
from quadmpc.io.scenario import Scenario, read_scenario_file, scenario_from_dict
from quadmpc.result import RunResult
from quadmpc.simulation import SimResult

SCENARIO_FILE = "scenario.yaml"
TIMESERIES_FILE = "timeseries.parquet"
TIMESERIES_CSV = "timeseries.csv"
METRICS_FILE = "metrics.json"
FIGURE_FORMATS = ("png", "pdf")

#: The result classes a saved folder can hold, by their ``kind``.
RESULT_KINDS: dict[str, Any] = {cls.kind: cls for cls in (SimResult, LadrcResult)}


# -- writing ---------------------------------------------------------------------------------
def inside(folder: Path, name: str) -> Path:
    """``folder / name``, refusing a name that would leave ``folder`` (``..``, ``/``, links)."""
    base = Path(folder).resolve()
    target = (base / name).resolve()
    if target.parent != base:
        raise ConfigError(f"output file {name!r}: must be a plain file name inside {folder}")
    return target


@contextmanager
def atomic_path(final: Path) -> Iterator[Path]:
    """Yield a temporary path next to ``final``; rename it to ``final`` if the block succeeds.

    On any exception the temporary file is removed and ``final`` is left untouched, so a
    file under a final name is never partially written.
    """
    tmp = final.with_name(f".{final.name}.{secrets.token_hex(6)}.tmp")
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))  # honours the umask
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, final)
    finally:
        tmp.unlink(missing_ok=True)


def write_text(folder: Path, name: str, text: str) -> Path:
    """Write ``text`` atomically to ``folder/name``."""
    final = inside(folder, name)
    with atomic_path(final) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return final


def _jsonable(value: Any) -> Any:
    """Plain JSON data: numpy scalars and arrays unwrapped, non-finite floats as strings."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)  # "inf", "-inf", "nan": strict JSON has no such numbers
    if isinstance(value, Enum):
        return value.value
    return value


def write_json(folder: Path, name: str, data: Mapping[str, Any]) -> Path:
    """Write ``data`` atomically as strict JSON (non-finite numbers as strings)."""
    text = json.dumps(_jsonable(data), indent=2, ensure_ascii=False, allow_nan=False)
    return write_text(folder, name, text + "\n")


def write_scenario(folder: Path, scenario: Scenario) -> Path:
    """Write the fully resolved scenario as ``scenario.yaml``."""
    text = yaml.safe_dump(scenario.to_dict(), sort_keys=False, allow_unicode=True)
    return write_text(folder, SCENARIO_FILE, text)


def write_table(folder: Path, name: str, frame: pd.DataFrame) -> Path:
    final = inside(folder, name)
    with atomic_path(final) as tmp:
        if name.endswith(".csv"):
            frame.to_csv(tmp, index=False)
        else:
            frame.to_parquet(tmp, index=False, engine="pyarrow")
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
        The files written, in order. The metrics file comes last, so a complete
        ``metrics.json`` means the rest is complete too.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [] if scenario is None else [write_scenario(out_dir, scenario)]
    series = result.to_pandas()
    written.append(write_table(out_dir, TIMESERIES_FILE, series))
    if csv:
        written.append(write_table(out_dir, TIMESERIES_CSV, series))
    for stem, table in result.tables().items():
        written.append(write_table(out_dir, f"{stem}.parquet", table))
    written.append(write_json(out_dir, METRICS_FILE, status_record(result)))
    return written


def write_failure(
    out_dir: Path,
    scenario: Scenario,
    error: BaseException,
    *,
    stage: str,
) -> Path:
    """Record in ``metrics.json`` that a run stopped on ``error`` during ``stage``.

    Files already saved stay; the scenario is (re)written so the folder says what was run.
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
    return write_json(out_dir, METRICS_FILE, record)


def save_figures(figures: Mapping[str, Any], out_dir: Path) -> list[Path]:
    """Save each :class:`matplotlib.figure.Figure` as ``<stem>.png`` and ``<stem>.pdf``."""
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    written = []
    for stem, fig in figures.items():
        for fmt in FIGURE_FORMATS:
            final = inside(Path(out_dir), f"{stem}.{fmt}")
            with atomic_path(final) as tmp:
                fig.savefig(tmp, format=fmt, dpi=150)
            written.append(final)
    return written


# -- reading ---------------------------------------------------------------------------------
def read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: malformed JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a JSON object")
    return data


def _read_table(path: Path) -> pd.DataFrame:
    if not path.is_file():
        raise ConfigError(f"{path}: missing (the run stopped before saving its time series)")
    return pd.read_parquet(path, engine="pyarrow")


def load_result(folder: Path) -> RunResult:
    """Rebuild a saved run from its folder, without simulating.

    The returned result carries the saved metrics, termination and message.

    Raises
    ------
    ConfigError
        If the folder is not a saved run (missing or malformed files).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"{folder}: no such folder")
    if not (folder / METRICS_FILE).is_file():
        raise ConfigError(f"{folder}: not a saved run (no {METRICS_FILE})")
    try:
        return _load_result(folder)
    except ConfigError:
        raise
    except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
        raise ConfigError(
            f"{folder}: not a readable saved run ({type(exc).__name__}: {exc})"
        ) from None


def _load_result(folder: Path) -> RunResult:
    """:func:`load_result` once the folder is known to hold a metrics file."""
    status = restore_floats(read_json(folder / METRICS_FILE))
    if status.get("termination") == "error":
        raise ConfigError(f"{folder}: the run did not finish ({status.get('message')})")
    kind = status.get("kind")
    if kind not in RESULT_KINDS:
        raise ConfigError(f"{folder}: unknown result kind {kind!r}")
    tables = {
        path.stem: _read_table(path)
        for path in sorted(folder.glob("*.parquet"))
        if path.name != TIMESERIES_FILE
    }
    series = _read_table(folder / TIMESERIES_FILE)
    return RESULT_KINDS[kind].from_saved(status["info"], series, tables, status)


def load_scenario_of(folder: Path) -> Scenario:
    """The scenario a saved run was made from (its ``scenario.yaml``)."""
    return scenario_from_dict(read_scenario_file(Path(folder) / SCENARIO_FILE))


def restore_floats(value: Any) -> Any:
    """Undo :func:`_jsonable`'s strings for non-finite floats."""
    if isinstance(value, dict):
        return {k: restore_floats(v) for k, v in value.items()}
    if isinstance(value, list):
        return [restore_floats(v) for v in value]
    if isinstance(value, str) and value in ("inf", "-inf", "nan"):
        return float(value)
    return value
