"""The reference protocol: what a controller asks of a trajectory, and its samples.

Any object with a vectorised :meth:`ReferenceLike.sample` (plus a start point and heading)
is a reference: the built-in kinds (:mod:`quadmpc.references.analytic`), references from
functions or sampled arrays (:mod:`quadmpc.references.sampled`), or a user's own class.
Controllers ask for the reference over their whole preview grid ``t + Ts·arange(1, N+1)`` in
one call. Frame and units: the world frame of docs/conventions.md (z up, SI units,
radians); yaw is unwrapped (continuous), so its rate is its derivative.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from quadmpc._validate import as_array
from quadmpc.errors import ShapeError

Arrays5 = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""``pos, vel, acc`` (n, 3) and ``yaw, yaw_rate`` (n,)."""


@dataclass(frozen=True)
class ReferenceSample:
    """A reference evaluated at ``n`` times.

    Attributes
    ----------
    t : numpy.ndarray, shape (n,)
        Sample times (s).
    pos, vel, acc : numpy.ndarray, shape (n, 3)
        World position (m), velocity (m/s) and acceleration (m/s²).
    yaw, yaw_rate : numpy.ndarray, shape (n,)
        Unwrapped yaw angle (rad) and its time derivative (rad/s).
    """

    t: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray


@runtime_checkable
class ReferenceLike(Protocol):
    """What controllers and the simulator need of a reference.

    Attributes
    ----------
    initial_position : numpy.ndarray, shape (3,)
        Where a simulation starts the vehicle by default.
    initial_yaw : float
        Its heading there (rad).
    """

    @property
    def initial_position(self) -> np.ndarray: ...

    @property
    def initial_yaw(self) -> float: ...

    def sample(self, t: float | np.ndarray) -> ReferenceSample:
        """The reference at one time or a 1-D array of times (vectorised)."""


def sample_times(t: float | np.ndarray) -> np.ndarray:
    """Validated sample times: a finite scalar or 1-D array, returned as shape (n,)."""
    tt = np.atleast_1d(as_array(t, "t"))
    if tt.ndim != 1:
        raise ShapeError(f"t: expected a scalar or shape (n,), got {tt.shape}")
    return tt


class Reference(ABC):
    """Base class of the built-in references: implement :meth:`evaluate` and :meth:`describe`.

    :meth:`sample` validates the times, calls :meth:`evaluate` and packs the result.
    """

    kind: ClassVar[str] = "custom"

    def sample(self, t: float | np.ndarray) -> ReferenceSample:
        """Evaluate the reference at one time or a 1-D array of times.

        Parameters
        ----------
        t : float or array_like, shape (n,)
            Time(s) in seconds; a scalar gives ``n = 1``.

        Returns
        -------
        ReferenceSample
            Arrays with leading length ``n``.
        """
        tt = sample_times(t)
        pos, vel, acc, yaw, yaw_rate = self.evaluate(tt)
        return ReferenceSample(tt, pos, vel, acc, yaw, yaw_rate)

    @property
    def initial_position(self) -> np.ndarray:
        """Position at ``t = 0``, shape (3,): where a simulation starts the vehicle."""
        return self.sample(0.0).pos[0]

    @property
    def initial_yaw(self) -> float:
        """Yaw at ``t = 0`` (rad)."""
        return float(self.sample(0.0).yaw[0])

    @abstractmethod
    def evaluate(self, t: np.ndarray) -> Arrays5:
        """Return ``pos, vel, acc`` (n, 3) and ``yaw, yaw_rate`` (n,) at validated times (n,)."""

    @abstractmethod
    def describe(self) -> str:
        """One-line human-readable summary for listings."""

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.describe()}>"
