"""What a closed-loop quadrotor run returns: :class:`SimResult`, a
:class:`~quadmpc.result.RunResult`."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from quadmpc.control import LoopInfo
from quadmpc.model import DISTURBANCE_NAMES, INPUT_NAMES, ROTOR_NAMES, STATE_NAMES, QuadParams
from quadmpc.result import Figures, Termination, drawn_by
from quadmpc.simulation.series import arrow_categories, as_table

_STATE_UNITS = ("m",) * 3 + ("m/s",) * 3 + ("rad",) * 3 + ("rad/s",) * 3
_INPUT_UNITS = ("N", "N·m", "N·m", "N·m")
_DIST_UNITS = ("m/s²",) * 3 + ("rad/s²",) * 3
_SERIES = ("t", "x", "U", "w", "saturated", "d_true", "d_est", "ref_pos", "ref_yaw")
_LOOP_SCALARS = ("t", "status", "fallback", "solve_time", "iterations", "slack")
_Group = tuple[tuple[str, ...], np.ndarray, str, tuple[str, ...]]
_FIGURES = "quadmpc.simulation.figures"

#: The file stems of a flight's figures; ``plot_<stem>`` of
#: :mod:`quadmpc.simulation.figures` draws each.
FIGURE_STEMS = ("positions", "angles", "inputs", "disturbances", "trajectory")

#: Most samples drawn per line: a longer log is drawn every k-th sample (a figure is at most
#: a few thousand pixels wide); the metrics use the whole run.
FIGURE_POINTS = 20_000

#: Most rows of a part of :meth:`SimResult.table_parts`.
TABLE_PART_ROWS = 1 << 16


def _groups(arrays: Mapping[str, Any]) -> tuple[_Group, ...]:
    """Column names, array, column prefix and units of each logged signal in ``arrays``
    (keyed like the :class:`SimResult` fields; ``U_cmd`` may be absent or None)."""
    U_cmd = arrays.get("U_cmd")
    cmd = () if U_cmd is None else ((INPUT_NAMES, U_cmd, "cmd_", _INPUT_UNITS),)
    return (
        (STATE_NAMES, arrays["x"], "", _STATE_UNITS),
        (INPUT_NAMES, arrays["U"], "", _INPUT_UNITS),
        *cmd,
        (ROTOR_NAMES, arrays["w"], "", ("",) * 4),
        (ROTOR_NAMES, arrays["saturated"], "sat_", ("",) * 4),
        (DISTURBANCE_NAMES, arrays["d_true"], "d_", _DIST_UNITS),
        (DISTURBANCE_NAMES, arrays["d_est"], "dhat_", _DIST_UNITS),
        (("x", "y", "z"), arrays["ref_pos"], "ref_", ("m",) * 3),
    )


def series_columns(arrays: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """The time series' named columns (``t``, ``x`` … ``r``, ``F`` …, ``cmd_F`` …, ``w1`` …,
    ``sat_w1`` …, ``d_ax`` …, ``dhat_ax`` …, ``ref_x`` …, ``ref_psi``) of logged rows given
    as arrays keyed like the :class:`SimResult` fields."""
    cols: dict[str, np.ndarray] = {"t": arrays["t"]}
    for names, arr, prefix, _ in _groups(arrays):
        for i, name in enumerate(names):
            cols[prefix + name] = arr[:, i]
    cols["ref_psi"] = arrays["ref_yaw"]
    return cols


@dataclass(eq=False)
class SimResult:
    """Everything a run logged, on the plant grid unless said otherwise.

    Attributes
    ----------
    name : str
        The run's name.
    t : numpy.ndarray (n,)
        Plant time grid (s).
    x : numpy.ndarray (n, 12)
        True plant state, order :data:`quadmpc.model.STATE_NAMES`.
    U : numpy.ndarray (n, 4)
        Body inputs the plant received from ``t[k]`` on (``M·w``, less any motor fault).
    w : numpy.ndarray (n, 4)
        Rotor commands the controller sent from ``t[k]`` on.
    saturated : numpy.ndarray (n, 4) of bool
        Rotors the mixer clipped.
    d_true : numpy.ndarray (n, 6)
        Disturbance accelerations applied to the plant.
    d_est : numpy.ndarray (n, 6)
        The controller's acceleration estimates, held between its calls (NaN where a
        channel is not estimated).
    ref_pos : numpy.ndarray (n, 3), ref_yaw : numpy.ndarray (n,)
        The trajectory reference.
    loops : dict
        Per control loop: arrays ``t``, ``ref``, ``u``, ``status``, ``fallback``,
        ``solve_time``, ``iterations``, ``slack`` at that loop's ticks (``status`` and
        ``fallback`` hold ``str`` objects, ``""`` where no fallback was applied).
    loop_info : dict of LoopInfo
        Sample time, reference and input names and bounds of each loop.
    params : QuadParams
        The simulated vehicle.
    reference_kind : str
        The reference's ``kind`` (``"step"``, ``"circle"``, …; ``"custom"`` if it has none).
    meta : dict
        Free plain data carried to files and figures (``figure``, ``description``).
    termination : Termination
    message : str
    timing : dict
        Wall-clock seconds: ``wall`` (all of :func:`~quadmpc.simulate`), ``setup``
        (sampling the disturbances, resetting the controller), ``plant``, ``controller``,
        ``logging`` (the rest).
    U_cmd : numpy.ndarray (n, 4) or None
        Body inputs the controller's loops asked for from ``t[k]`` on (columns ``cmd_F``…;
        None: not logged). ``U_cmd − U`` is what the rotors did not deliver.
    events : list of dict
        What the controller decided or learned (:class:`~quadmpc.control.base.ControllerEvent`).
    faults : list of dict
        The plant's rotor faults (:class:`~quadmpc.model.MotorFault` fields).
    series_file : Path or None
        Where :func:`~quadmpc.simulate` wrote the whole logged time series as the flight
        went (its ``series_file``), or None. Then ``t`` … ``ref_yaw`` hold every k-th
        logged row, at most :data:`~quadmpc.simulation.series.KEPT_ROWS` (all of them for
        a shorter flight), which figures draw; :meth:`to_pandas` reads the whole file.
    """

    kind: ClassVar[str] = "quadrotor"
    #: The further tables whose rows stride by group when a saved run is read for drawing
    #: (:func:`~quadmpc.io.load_result` with ``max_rows``): each loop's solves, as
    #: :meth:`thinned` strides them.
    strided_by: ClassVar[dict[str, str]] = {"loops": "loop"}

    name: str
    t: np.ndarray
    x: np.ndarray
    U: np.ndarray
    w: np.ndarray
    saturated: np.ndarray
    d_true: np.ndarray
    d_est: np.ndarray
    ref_pos: np.ndarray
    ref_yaw: np.ndarray
    loops: dict[str, dict[str, np.ndarray]]
    loop_info: dict[str, LoopInfo]
    params: QuadParams
    reference_kind: str = "custom"
    meta: dict[str, Any] = field(default_factory=dict)
    termination: Termination = Termination.COMPLETED
    message: str = ""
    timing: dict[str, float] = field(default_factory=dict)
    U_cmd: np.ndarray | None = None
    events: list[dict[str, Any]] = field(default_factory=list)
    faults: list[dict[str, Any]] = field(default_factory=list)
    plant_metrics: dict[str, Any] | None = field(default=None, repr=False)
    series_file: Path | None = None

    @cached_property
    def metrics(self) -> dict[str, Any]:
        """Figures of merit (see :func:`quadmpc.simulation.metrics.compute_metrics`)."""
        from quadmpc.simulation.metrics import compute_metrics

        return compute_metrics(self)

    def columns(self) -> dict[str, np.ndarray]:
        """The logged time series held in memory as named columns (:func:`series_columns`)."""
        return series_columns(self.__dict__)

    def units(self) -> dict[str, str]:
        """Unit of each column (SI, radians; ``""`` for rotor commands and flags)."""
        out = {"t": "s"}
        for names, _, prefix, units in _groups(self.__dict__):
            out.update({prefix + n: u for n, u in zip(names, units, strict=True)})
        out["ref_psi"] = "rad"
        return out

    def to_pandas(self) -> Any:
        """The logged time series as a :class:`pandas.DataFrame`: all of it, read from
        :attr:`series_file` when the flight wrote it there."""
        import pandas as pd

        if self.series_file is not None:
            return pd.read_parquet(self.series_file)
        return pd.DataFrame(self.columns())

    def tables(self) -> dict[str, Any]:
        """``{"loops": …}``: one row per solve of every loop (reference, input, solver
        status, fallback, solve time, iterations, slack), columns named by the loop, as a
        :class:`pandas.DataFrame` (the text columns categorical)."""
        import pyarrow as pa

        return {
            stem: pa.concat_tables(list(parts)).to_pandas()
            for stem, parts in self.table_parts().items()
        }

    def table_parts(self) -> dict[str, Iterator[Any]]:
        """:meth:`tables` a loop at a time: :class:`pyarrow.Table` parts of the same
        columns (each the whole table's, NaN where a column is another loop's) of at most
        ``TABLE_PART_ROWS`` rows, made as they are read, so that saving a long flight's solve
        table holds a part of it at a time, whatever the flight's duration."""
        # the text columns dictionary-encoded, the same dictionary in every part: a small
        # code per row, not a string per row (a long flight has hundreds of thousands)
        loop_names = list(self.loops)
        texts = {
            key: sorted({str(v) for log in self.loops.values() for v in np.unique(log[key])})
            for key in ("status", "fallback")
        }

        def codes(values: list[str], text: np.ndarray) -> np.ndarray:
            found, inverse = np.unique(text, return_inverse=True)
            return np.searchsorted(values, [str(v) for v in found])[inverse]

        named = {
            loop: [(p, names) for p, names in (("ref_", info.outputs), ("u_", info.inputs))]
            for loop, info in self.loop_info.items()
            if loop in self.loops
        }
        columns = ["loop", *_LOOP_SCALARS]
        columns += [p + n for groups in named.values() for p, names in groups for n in names]
        columns = list(dict.fromkeys(columns))

        def parts() -> Iterator[Any]:
            if not self.loops:
                yield as_table({})
            for loop, log in self.loops.items():
                total = len(log["t"])
                for a in range(0, total or 1, TABLE_PART_ROWS):  # an empty log: one empty part
                    rows = slice(a, min(a + TABLE_PART_ROWS, total))
                    n = rows.stop - a
                    cols = {
                        "loop": arrow_categories(np.full(n, loop_names.index(loop)), loop_names)
                    }
                    cols.update({key: log[key][rows] for key in _LOOP_SCALARS})
                    for key, values in texts.items():
                        cols[key] = arrow_categories(codes(values, log[key][rows]), values)
                    for prefix, names in named[loop]:
                        arr = np.reshape(log[prefix.rstrip("_")][rows], (n, len(names)))
                        cols.update({prefix + name: arr[:, i] for i, name in enumerate(names)})
                    yield as_table({c: cols.get(c, np.full(n, np.nan)) for c in columns})

        return {"loops": parts()}

    def info(self) -> dict[str, Any]:
        """Plain data for :meth:`from_saved`: the vehicle, the loops, the reference kind."""
        return {
            "name": self.name,
            "params": self.params.to_dict(),
            "reference_kind": self.reference_kind,
            "loops": {name: info.to_dict() for name, info in self.loop_info.items()},
            "meta": dict(self.meta),
            "events": list(self.events),
            "faults": list(self.faults),
        }

    def thinned(self, max_rows: int) -> SimResult:
        """This run with every ``k``-th logged row and every ``k``-th row of each loop's log,
        ``k`` the smallest stride leaving at most ``max_rows`` rows of each: views, not
        copies, for drawing (the metrics stay those of the whole run)."""

        def stride(n: int) -> int:
            return max(1, -(-n // max_rows))

        every = stride(len(self.t))
        thin = {name: getattr(self, name)[::every] for name in _SERIES}
        loops = {
            loop: {key: value[:: stride(len(log["t"]))] for key, value in log.items()}
            for loop, log in self.loops.items()
        }
        out = replace(self, **thin, loops=loops)
        out.__dict__["metrics"] = self.metrics
        return out

    def figures(self) -> Figures:
        """Thesis-style figures by file stem: ``<stem>`` is drawn by ``plot_<stem>`` of
        :mod:`quadmpc.simulation.figures` (:data:`FIGURE_STEMS`), from the run
        :meth:`thinned` to :data:`FIGURE_POINTS` rows."""
        run = self.thinned(FIGURE_POINTS)
        return Figures({stem: drawn_by(_FIGURES, f"plot_{stem}", run) for stem in FIGURE_STEMS})

    @classmethod
    def overlay(cls, results: Mapping[str, SimResult]) -> Figures:
        """The same figures with every run overlaid, labelled by the mapping's keys."""
        runs = {label: res.thinned(FIGURE_POINTS) for label, res in results.items()}
        return Figures({stem: drawn_by(_FIGURES, f"plot_{stem}", runs) for stem in FIGURE_STEMS})

    @classmethod
    def from_saved(
        cls,
        info: Mapping[str, Any],
        series: Any,
        tables: Mapping[str, Any],
        status: Mapping[str, Any],
    ) -> SimResult:
        """Rebuild a saved run (see :class:`~quadmpc.result.RunResult`)."""
        loop_info = {name: LoopInfo.from_dict(d) for name, d in dict(info["loops"]).items()}
        frame = tables.get("loops")
        loops = {}
        if frame is not None and len(frame):
            for loop in dict.fromkeys(frame["loop"]):
                part = frame[frame["loop"] == loop]
                log = {key: part[key].to_numpy() for key in _LOOP_SCALARS}
                for key in ("status", "fallback"):  # str objects, as a flight's logs hold them
                    log[key] = np.asarray(log[key], dtype=object)
                li = loop_info[str(loop)]
                log["ref"] = _stack(part, li.outputs, "ref_")
                log["u"] = _stack(part, li.inputs, "u_")
                loops[str(loop)] = log
        params = dict(info["params"])
        params["drag"] = tuple(params["drag"])
        result = cls(
            name=str(info["name"]),
            t=series["t"].to_numpy(),
            x=_stack(series, STATE_NAMES),
            U=_stack(series, INPUT_NAMES),
            w=_stack(series, ROTOR_NAMES),
            saturated=_stack(series, ROTOR_NAMES, "sat_").astype(bool),
            d_true=_stack(series, DISTURBANCE_NAMES, "d_"),
            d_est=_stack(series, DISTURBANCE_NAMES, "dhat_"),
            ref_pos=_stack(series, ("x", "y", "z"), "ref_"),
            ref_yaw=series["ref_psi"].to_numpy(),
            loops=loops,
            loop_info=loop_info,
            params=QuadParams(**params),
            reference_kind=str(info.get("reference_kind", "custom")),
            meta=dict(info.get("meta", {})),
            termination=Termination(status["termination"]),
            message=str(status["message"]),
            timing=dict(status.get("timing", {})),
            U_cmd=_stack(series, INPUT_NAMES, "cmd_") if "cmd_F" in series else None,
            events=list(info.get("events", [])),
            faults=list(info.get("faults", [])),
        )
        result.__dict__["metrics"] = dict(status["metrics"])  # no recomputation
        return result


def _stack(frame: Any, names: tuple[str, ...], prefix: str = "") -> np.ndarray:
    return np.column_stack([frame[prefix + n].to_numpy() for n in names])
