"""The one result protocol every run follows: quadrotor flights and LADRC experiments.

Files (:mod:`quadmpc.io.files`), figures and the command line handle any result through
this protocol, never by its type:

* identity and outcome: ``kind``, ``name``, ``termination``, ``message``;
* data: :meth:`RunResult.columns` (the time series, named), :meth:`RunResult.units`,
  :meth:`RunResult.to_pandas`, :meth:`RunResult.tables` (further tables, e.g. per-solve logs);
* figures of merit: :attr:`RunResult.metrics`;
* figures: :meth:`RunResult.figures`, and :meth:`RunResult.overlay` for several runs, each
  a :class:`Figures` mapping (a figure is drawn when first looked up);
* persistence: :meth:`RunResult.info` (plain data that, with the tables, rebuilds the result
  through :meth:`RunResult.from_saved`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator, Mapping
from enum import StrEnum
from functools import partial
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np


class Termination(StrEnum):
    """Why a run ended."""

    COMPLETED = "completed"
    """The run reached its end inside its envelope."""
    NON_FINITE = "non-finite state"
    """The plant state became NaN or infinite."""
    DIVERGED = "diverged"
    """The run left its envelope (position, tilt, body rates, tracking error)."""
    CONTROLLER_ERROR = "controller error"
    """The controller raised."""
    INTERRUPTED = "interrupted"
    """Stopped by the user (Ctrl-C, SIGTERM); the partial result is kept."""
    DEGRADED = "degraded"
    """The run reached its end inside its envelope, but the controller gave up part of its
    task (a rotor fault made full-attitude flight impossible: yaw given up, position held)."""
    LANDED = "landed"
    """The controller gave up the reference and landed (after a rotor fault)."""


class Figures(Mapping[str, Any]):
    """Figures by file stem, each drawn when first looked up and kept.

    Listing the stems draws nothing, so that each figure of a run can be drawn apart (in
    another process: :func:`quadmpc.io.files.draw_figures`); a figure set pickles as its
    recipes (the figures drawn so far stay behind).

    Parameters
    ----------
    draws : mapping of str to callable
        ``stem → draw()``, each returning a :class:`matplotlib.figure.Figure`.
    """

    def __init__(self, draws: Mapping[str, Callable[[], Any]]) -> None:
        self._draws = dict(draws)
        self._drawn: dict[str, Any] = {}

    def __getitem__(self, stem: str) -> Any:
        if stem not in self._drawn:
            self._drawn[stem] = self._draws[stem]()
        return self._drawn[stem]

    def __iter__(self) -> Iterator[str]:
        return iter(self._draws)

    def __len__(self) -> int:
        return len(self._draws)

    def __reduce__(self) -> tuple[type[Figures], tuple[dict[str, Callable[[], Any]]]]:
        return (Figures, (self._draws,))


def _call(module: str, function: str, *args: Any) -> Any:
    return getattr(importlib.import_module(module), function)(*args)


def drawn_by(module: str, function: str, *args: Any) -> Callable[[], Any]:
    """``module.function(*args)`` as a callable that imports ``module`` only when called,
    and pickles: a figure module imports matplotlib (about a second), which listing the
    figures of a run, or drawing them in other processes, does not need."""
    return partial(_call, module, function, *args)


@runtime_checkable
class RunResult(Protocol):
    """What every run returns (see the module docstring).

    Attributes
    ----------
    kind : str
        ``"quadrotor"`` or ``"ladrc"``: which class rebuilds a saved result.
    name : str
        The run's name (its scenario's).
    termination : Termination
    message : str
        Why it ended, in words.
    """

    kind: ClassVar[str]

    # read-only: results are frozen
    @property
    def name(self) -> str: ...
    @property
    def termination(self) -> Termination: ...
    @property
    def message(self) -> str: ...

    @property
    def metrics(self) -> dict[str, Any]: ...

    def columns(self) -> dict[str, np.ndarray]:
        """The time series as named columns of equal length."""

    def units(self) -> dict[str, str]:
        """Unit of each column of :meth:`columns` (``""`` for dimensionless)."""

    def to_pandas(self) -> Any:
        """:meth:`columns` as a :class:`pandas.DataFrame`."""

    def tables(self) -> dict[str, Any]:
        """Further tables by file stem (e.g. ``{"loops": DataFrame}``), possibly empty."""

    def table_parts(self) -> dict[str, Iterator[Any]]:
        """:meth:`tables` as iterators of parts of the same columns — pyarrow tables,
        mappings of named columns or data frames — saved one row group after another,
        never whole in memory."""

    def info(self) -> dict[str, Any]:
        """Plain data describing the run (parameters, loop layout) for :meth:`from_saved`."""

    def figures(self) -> Figures:
        """The run's figures by file stem (:class:`matplotlib.figure.Figure`)."""

    @classmethod
    def overlay(cls, results: Mapping[str, Any]) -> Figures:
        """Figures overlaying several runs of this kind, by file stem."""

    @classmethod
    def from_saved(
        cls,
        info: Mapping[str, Any],
        series: Any,
        tables: Mapping[str, Any],
        status: Mapping[str, Any],
    ) -> Any:
        """Rebuild a result from :meth:`info`, the time series, the tables and the saved
        status (``termination``, ``message``, ``metrics``, ``timing``)."""
