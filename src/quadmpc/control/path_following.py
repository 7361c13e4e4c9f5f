"""Path following around any controller: the progress along the path is part of the loop.

A time-parameterised reference runs on whatever the vehicle does: a vehicle held back by
wind falls behind the reference point, and at a corner flies straight at it — it cuts the
corner. :class:`PathFollower` wraps any :class:`~quadmpc.control.Controller` (the MPC
architectures, the baselines) and, at every control tick, hands it the same path re-anchored
at the vehicle's progress instead of the clock:

1. the measured position is projected onto the path, searched in ``[s, s + window]`` of
   the progress ``s`` reached so far (:func:`~quadmpc.references.advance`): monotone and
   O(1) per tick;
2. the schedule time of that progress plus ``lookahead`` metres,
   ``τ_max = time_at(s + lookahead)``, caps the reference's own time ``τ``, which otherwise
   runs with the clock: ``τ_k = max(τ_{k−1}, min(τ_{k−1} + Δt, τ_max))``;
3. the wrapped controller gets the path's reference shifted in time,
   ``r̃(t') = r(t' + τ_k − t_k)``, so its preview, feed-forward velocity and acceleration are
   the path's from ``τ_k`` on.

A vehicle on schedule (within ``lookahead`` of its reference point) is given exactly the
time-parameterised reference. One that falls behind is led at most ``lookahead`` ahead of
its closest point, at the commanded speed of the profile there: it catches up along the path
rather than across a corner, and the schedule waits for it (the path metrics' progress lag,
:mod:`quadmpc.simulation.metrics`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from quadmpc._validate import positive
from quadmpc.control.base import NOMINAL, Command, Controller, ControllerEvent, Health, LoopInfo
from quadmpc.errors import ParameterError
from quadmpc.references import PathLike, ReferenceLike, ReferenceSample, advance
from quadmpc.references.base import sample_times
from quadmpc.references.path import PROGRESS_WINDOW


class _Shifted:
    """A reference delayed or advanced in time: ``sample(t) = base.sample(t + offset)``."""

    def __init__(self, base: ReferenceLike, offset: float) -> None:
        self.base, self.offset = base, offset

    @property
    def initial_position(self) -> np.ndarray:
        return self.base.initial_position

    @property
    def initial_yaw(self) -> float:
        return self.base.initial_yaw

    def sample(self, t: float | np.ndarray) -> ReferenceSample:
        tt = sample_times(t)
        return replace(self.base.sample(tt + self.offset), t=tt)


class PathFollower:
    """Path following (module docstring) around ``controller``; the same controller contract.

    Parameters
    ----------
    controller : Controller
        Any controller; it is reset, updated and asked for its logs through this one.
    lookahead : float, default 0.1
        Largest lead (m) of the reference point over the vehicle's closest point, > 0.
    window : float, default :data:`~quadmpc.references.path.PROGRESS_WINDOW`
        Arc length (m) ahead of the progress searched for the closest point, > 0: more
        than the vehicle travels in a tick, less than the arc length between two parts of
        the path that pass near each other.

    Notes
    -----
    ``update`` must be given a :class:`~quadmpc.references.PathLike` reference (a ``path``).
    """

    def __init__(
        self, controller: Controller, *, lookahead: float = 0.1, window: float = PROGRESS_WINDOW
    ) -> None:
        self.controller = controller
        self.lookahead = positive(lookahead, "lookahead")
        self.window = positive(window, "window")
        self.base_period = controller.base_period
        self.periods = list(getattr(controller, "periods", ()))
        self.reset(np.zeros(12))

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        """Restart the wrapped controller; the progress restarts from the schedule at the
        first ``update``."""
        self.controller.reset(x0, t0)
        self._path: PathLike | None = None
        self._view: _Shifted | None = None
        self._s = self._tau = self._t = 0.0

    @property
    def progress(self) -> float:
        """Arc length (m) the vehicle has reached along the path."""
        return self._s

    def _start(self, t: float, reference: ReferenceLike) -> None:
        if not isinstance(reference, PathLike):
            kind = getattr(reference, "kind", type(reference).__name__)
            raise ParameterError(
                f"reference: path following needs a path reference (kind 'path'), got {kind}"
            )
        self._path = reference
        self._view = _Shifted(reference, 0.0)
        self._s = float(reference.arc_length(np.array([t]))[0])
        self._tau = self._t = t

    def update(self, t: float, x: np.ndarray, reference: ReferenceLike) -> Command:
        """Project ``x`` onto the path, re-anchor the reference, update the controller."""
        if reference is not self._path:
            self._start(t, reference)
        path, view = self._path, self._view
        assert path is not None and view is not None
        self._s = float(advance(path, x[None, 0:3], self._s, self.window)[0])
        cap = float(path.time_at(np.array([self._s + self.lookahead]))[0])
        tau = self._tau + (t - self._t)
        if tau > cap:  # behind: the schedule waits for the vehicle
            tau = max(self._tau, cap)
            self._view = view = _Shifted(path, tau - t)  # a new object: previews resample
        self._tau, self._t = tau, t
        return self.controller.update(t, x, view)

    @property
    def disturbance_estimate(self) -> np.ndarray:
        """The wrapped controller's estimate."""
        return self.controller.disturbance_estimate

    @property
    def health(self) -> Health:
        """The wrapped controller's health (nominal if it reports none)."""
        return getattr(self.controller, "health", NOMINAL)

    @property
    def events(self) -> list[ControllerEvent]:
        """The wrapped controller's events."""
        return list(getattr(self.controller, "events", ()))

    def logs(self) -> dict[str, dict[str, np.ndarray]]:
        """The wrapped controller's loop logs."""
        return self.controller.logs()

    def loop_info(self) -> dict[str, LoopInfo]:
        """The wrapped controller's loops."""
        return self.controller.loop_info()
