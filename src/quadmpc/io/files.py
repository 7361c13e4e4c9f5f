"""Result files: one folder per run, every file written atomically.

A saved run is a folder holding

* ``scenario.yaml`` — the fully resolved scenario (loads back with
  :func:`quadmpc.scenario.load_scenario`);
* ``timeseries.parquet`` (and ``timeseries.csv`` on request) — the plant-rate columns of
  :meth:`quadmpc.sim.SimResult.columns`, or for an LADRC experiment one row per sample and run;
* ``loops.parquet`` — per MPC loop, one row per solve (reference, input, solver status,
  fallback, solve time, iterations, slack);
* ``metrics.json`` — why the run stopped (``termination``, ``message``), wall-clock timing
  and the figures of merit;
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
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from quadmpc.adrc.controller import SecondOrderProcess
from quadmpc.adrc.experiments import LoopResult
from quadmpc.errors import ConfigError
from quadmpc.io.scenario import (
    LOOP_OUTPUTS,
    LOOP_SUBSYSTEM,
    LadrcScenario,
    QuadrotorScenario,
    read_scenario_file,
    scenario_from_dict,
)
from quadmpc.model.dynamics import DISTURBANCE_NAMES, INPUT_NAMES, ROTOR_NAMES, STATE_NAMES
from quadmpc.model.linearize import SUBSYSTEMS
from quadmpc.simulation.simulator import SimResult, Termination

SCENARIO_FILE = "scenario.yaml"
TIMESERIES_FILE = "timeseries.parquet"
TIMESERIES_CSV = "timeseries.csv"
LOOPS_FILE = "loops.parquet"
METRICS_FILE = "metrics.json"
FIGURE_FORMATS = ("png", "pdf")

#: Columns of an LADRC experiment's time series (see :class:`~quadmpc.adrc_examples.LoopResult`).
LADRC_COLUMNS = ("t", "r", "y", "y_hat", "u", "d", "f", "f_hat")
_LOOP_SCALARS = ("t", "status", "fallback", "solve_time", "iterations", "slack")


@dataclass(eq=False)
class LadrcResult:
    """The runs of one LADRC scenario (one run, or a robustness family).

    Attributes
    ----------
    scenario : LadrcScenario
    runs : list of LoopResult
    """

    scenario: LadrcScenario
    runs: list[LoopResult]

    @property
    def termination(self) -> Termination:
        """``DIVERGED`` if any run diverged, else ``COMPLETED``."""
        diverged = any(run.metrics.get("diverged", 0.0) for run in self.runs)
        return Termination.DIVERGED if diverged else Termination.COMPLETED

    @property
    def message(self) -> str:
        """Which runs diverged, or ``"completed"``."""
        bad = [run.name for run in self.runs if run.metrics.get("diverged", 0.0)]
        return f"diverged: {', '.join(bad)}" if bad else "completed"

    @property
    def metrics(self) -> dict[str, Any]:
        """The run's metrics; by run name if there are several."""
        if len(self.runs) == 1:
            return dict(self.runs[0].metrics)
        return {run.name: dict(run.metrics) for run in self.runs}


Result = SimResult | LadrcResult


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


def write_scenario(folder: Path, scenario: QuadrotorScenario | LadrcScenario) -> Path:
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


def _loop_frame(loops: Mapping[str, Mapping[str, np.ndarray]]) -> pd.DataFrame:
    """One row per solve of every loop; reference and input columns named by the schema."""
    frames = []
    for loop, log in loops.items():
        cols: dict[str, Any] = {"loop": np.full(len(log["t"]), loop)}
        cols.update({key: log[key] for key in _LOOP_SCALARS})
        inputs = SUBSYSTEMS[LOOP_SUBSYSTEM[loop]][1]
        for prefix, names in (("ref_", LOOP_OUTPUTS[loop]), ("u_", inputs)):
            arr = np.reshape(log[prefix.rstrip("_")], (len(log["t"]), len(names)))
            cols.update({prefix + n: arr[:, i] for i, n in enumerate(names)})
        frames.append(pd.DataFrame(cols))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def _ladrc_frame(runs: Sequence[LoopResult]) -> pd.DataFrame:
    frames = [
        pd.DataFrame({"run": run.name} | {c: getattr(run, c) for c in LADRC_COLUMNS})
        for run in runs
    ]
    return pd.concat(frames, ignore_index=True)


def status_record(result: Result) -> dict[str, Any]:
    """What ``metrics.json`` holds: scenario name, termination, message, timing, metrics."""
    record: dict[str, Any] = {
        "scenario": result.scenario.name,
        "kind": result.scenario.kind,
        "termination": result.termination.value,
        "message": result.message,
    }
    if isinstance(result, SimResult):
        record["timing"] = result.timing
    else:
        record["runs"] = [
            {
                "name": run.name,
                "process": {"K": run.process.K, "D": run.process.D, "T": run.process.T},
                "settings": run.settings,
            }
            for run in result.runs
        ]
    record["metrics"] = result.metrics
    return record


def save_result(result: Result, out_dir: Path, *, csv: bool = False) -> list[Path]:
    """Write a run's scenario, time series, loop logs and metrics into ``out_dir``.

    Parameters
    ----------
    result
        A :class:`~quadmpc.sim.SimResult` or an :class:`LadrcResult`.
    out_dir
        The run's folder (created if missing).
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
    written = [write_scenario(out_dir, result.scenario)]
    if isinstance(result, SimResult):
        series = result.to_pandas()
        loops: pd.DataFrame | None = _loop_frame(result.loops)
    else:
        series, loops = _ladrc_frame(result.runs), None
    written.append(write_table(out_dir, TIMESERIES_FILE, series))
    if csv:
        written.append(write_table(out_dir, TIMESERIES_CSV, series))
    if loops is not None:
        written.append(write_table(out_dir, LOOPS_FILE, loops))
    written.append(write_json(out_dir, METRICS_FILE, status_record(result)))
    return written


def write_failure(
    out_dir: Path,
    scenario: QuadrotorScenario | LadrcScenario,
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


def _stack(frame: pd.DataFrame, names: Sequence[str], prefix: str = "") -> np.ndarray:
    return np.column_stack([frame[prefix + n].to_numpy() for n in names])


def _loops_from_frame(frame: pd.DataFrame) -> dict[str, dict[str, np.ndarray]]:
    loops = {}
    for loop in dict.fromkeys(frame["loop"]):
        part = frame[frame["loop"] == loop]
        log = {key: part[key].to_numpy() for key in _LOOP_SCALARS}
        log["status"] = log["status"].astype(str)
        log["fallback"] = log["fallback"].astype(str)
        log["ref"] = _stack(part, LOOP_OUTPUTS[loop], "ref_")
        log["u"] = _stack(part, SUBSYSTEMS[LOOP_SUBSYSTEM[loop]][1], "u_")
        loops[str(loop)] = log
    return loops


def load_result(folder: Path) -> Result:
    """Rebuild a saved run from its folder, without simulating.

    The returned :class:`~quadmpc.sim.SimResult` (or :class:`LadrcResult`) carries the
    saved metrics, termination and message.

    Raises
    ------
    ConfigError
        If the folder is not a saved run (missing or malformed files).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"{folder}: no such folder")
    if not (folder / SCENARIO_FILE).is_file():
        raise ConfigError(f"{folder}: not a saved run (no {SCENARIO_FILE})")
    try:
        return _load_result(folder)
    except ConfigError:
        raise
    except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
        raise ConfigError(
            f"{folder}: not a readable saved run ({type(exc).__name__}: {exc})"
        ) from None


def _load_result(folder: Path) -> Result:
    """:func:`load_result` once the folder is known to hold a scenario file."""
    scenario = scenario_from_dict(read_scenario_file(folder / SCENARIO_FILE))
    status = restore_floats(read_json(folder / METRICS_FILE))
    if status.get("termination") == "error":
        raise ConfigError(f"{folder}: the run did not finish ({status.get('message')})")
    series = _read_table(folder / TIMESERIES_FILE)
    metrics = status["metrics"]
    if isinstance(scenario, LadrcScenario):
        infos = status["runs"]
        per_run = [metrics] if len(infos) == 1 else [metrics[info["name"]] for info in infos]
        runs = [
            LoopResult(
                info["name"],
                *(series.loc[series["run"] == info["name"], c].to_numpy() for c in LADRC_COLUMNS),
                process=SecondOrderProcess(**info["process"]),
                settings=info["settings"],
                metrics=run_metrics,
            )
            for info, run_metrics in zip(infos, per_run, strict=True)
        ]
        return LadrcResult(scenario, runs)
    result = SimResult(
        scenario=scenario,
        t=series["t"].to_numpy(),
        x=_stack(series, STATE_NAMES),
        U=_stack(series, INPUT_NAMES),
        w=_stack(series, ROTOR_NAMES),
        saturated=_stack(series, ROTOR_NAMES, "sat_"),
        d_true=_stack(series, DISTURBANCE_NAMES, "d_"),
        d_est=_stack(series, DISTURBANCE_NAMES, "dhat_"),
        ref_pos=_stack(series, ("x", "y", "z"), "ref_"),
        ref_yaw=series["ref_psi"].to_numpy(),
        loops=_loops_from_frame(_read_table(folder / LOOPS_FILE)),
        termination=Termination(status["termination"]),
        message=status["message"],
        timing=status.get("timing", {}),
    )
    result.__dict__["metrics"] = metrics  # fills the cached property: no recomputation
    return result


def restore_floats(value: Any) -> Any:
    """Undo :func:`_jsonable`'s strings for non-finite floats."""
    if isinstance(value, dict):
        return {k: restore_floats(v) for k, v in value.items()}
    if isinstance(value, list):
        return [restore_floats(v) for v in value]
    if isinstance(value, str) and value in ("inf", "-inf", "nan"):
        return float(value)
    return value
