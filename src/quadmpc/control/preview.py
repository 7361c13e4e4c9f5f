"""Reference previews on a loop's tick grid, sampled a chunk ahead.

At its tick ``k`` (time ``t0 + k·Ts``) an MPC loop needs the reference at
``t0 + (k + 1)·Ts … t0 + (k + N)·Ts`` (its prediction of ``y_1 … y_N``, thesis 3.6). Two
consecutive previews share ``N − 1`` of those times, so :class:`PreviewCache` samples the
reference once for a chunk of the grid ahead and hands out views of it: one vectorised
sample every ``chunk`` ticks instead of one per tick. A loop without preview holds the
reference at its tick time over the horizon (:meth:`PreviewCache.held`), from the same cache.
A controller's loops ask for the one field they track (:meth:`PreviewCache.window_field`).
"""

from __future__ import annotations

import numpy as np

from quadmpc.references import ReferenceLike, ReferenceSample


class PreviewCache:
    """The reference on the grid ``t0 + j·Ts``, sampled ``chunk`` points at a time.

    Parameters
    ----------
    Ts : float
        The loop's sample time (s).
    N : int
        Its horizon (preview length).
    chunk : int
        Grid points sampled beyond the horizon at each refill.
    """

    def __init__(self, Ts: float, N: int, chunk: int = 200) -> None:
        self.Ts, self.N, self.chunk = Ts, N, chunk
        self.reset(0.0)

    def reset(self, t0: float) -> None:
        """Forget the samples; the grid starts at ``t0``."""
        self.t0 = t0
        self._ref: ReferenceLike | None = None
        self._first = 0  # grid index of the first cached sample
        self._sample: ReferenceSample | None = None
        self._held: dict[str, np.ndarray] = {}  # a field's samples, each repeated N times
        # a column of a field's samples (and of their repetitions), contiguous: (n, 1)
        self._columns: dict[tuple[str, int, bool], np.ndarray] = {}

    def _cached(
        self, reference: ReferenceLike, first: int, last: int
    ) -> tuple[ReferenceSample, int]:
        """The cache, refilled from ``first`` unless it holds grid indices ``first … last``,
        and the position of ``first`` in it."""
        s = self._sample
        if (
            s is None
            or reference is not self._ref
            or first < self._first
            or last >= self._first + s.t.size
        ):
            self._ref, self._first = reference, first
            index = np.arange(first, last + 1 + self.chunk)
            s = self._sample = reference.sample(self.t0 + index * self.Ts)
            self._held, self._columns = {}, {}
        return s, first - self._first

    def window(self, reference: ReferenceLike, k: int) -> ReferenceSample:
        """The reference at grid indices ``k + 1 … k + N`` (views into the cache)."""
        s, i = self._cached(reference, k + 1, k + self.N)
        part = slice(i, i + self.N)
        return ReferenceSample(
            s.t[part], s.pos[part], s.vel[part], s.acc[part], s.yaw[part], s.yaw_rate[part]
        )

    def window_field(
        self, reference: ReferenceLike, k: int, field: str, col: int | None = None
    ) -> np.ndarray:
        """One field of :meth:`window` (a view into the cache): ``t``, ``pos``, ``vel``,
        ``acc``, ``yaw`` or ``yaw_rate``; with ``col``, that column of it, a contiguous
        ``(N, 1)`` view (what a single-output loop solves for)."""
        s, i = self._cached(reference, k + 1, k + self.N)
        if col is None:
            return getattr(s, field)[i : i + self.N]
        return self._column(field, col, False)[i : i + self.N]

    def held(
        self, reference: ReferenceLike, k: int, field: str, col: int | None = None
    ) -> np.ndarray:
        """One field of the reference at grid index ``k`` repeated ``N`` times (no preview):
        a view into the cache's samples of it repeated once per refill; with ``col``, that
        column of it, contiguous ``(N, 1)``."""
        s, i = self._cached(reference, k, k)
        if col is not None:
            return self._column(field, col, True)[i]
        repeated = self._held.get(field)
        if repeated is None:
            values = getattr(s, field)
            repeated = self._held[field] = np.repeat(values[:, None], self.N, axis=1)
        return repeated[i]

    def _column(self, field: str, col: int, held: bool) -> np.ndarray:
        """Column ``col`` of a field's cached samples as contiguous ``(n, 1)`` rows, or
        (``held``) each repeated ``N`` times, ``(n, N, 1)``; made once per refill."""
        key = (field, col, held)
        column = self._columns.get(key)
        if column is None:
            values = getattr(self._sample, field)[:, col, None]
            if held:
                values = np.repeat(values[:, None], self.N, axis=1)
            column = self._columns[key] = np.ascontiguousarray(values)
        return column
