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
            self._held = {}
        return s, first - self._first

    def window(self, reference: ReferenceLike, k: int) -> ReferenceSample:
        """The reference at grid indices ``k + 1 … k + N`` (views into the cache)."""
        s, i = self._cached(reference, k + 1, k + self.N)
        part = slice(i, i + self.N)
        return ReferenceSample(
            s.t[part], s.pos[part], s.vel[part], s.acc[part], s.yaw[part], s.yaw_rate[part]
        )

    def window_field(self, reference: ReferenceLike, k: int, field: str) -> np.ndarray:
        """One field of :meth:`window` (a view into the cache): ``t``, ``pos``, ``vel``,
        ``acc``, ``yaw`` or ``yaw_rate``."""
        s, i = self._cached(reference, k + 1, k + self.N)
        return getattr(s, field)[i : i + self.N]

    def held(self, reference: ReferenceLike, k: int, field: str) -> np.ndarray:
        """One field of the reference at grid index ``k`` repeated ``N`` times (no preview):
        a view into the cache's samples of it repeated once per refill."""
        s, i = self._cached(reference, k, k)
        repeated = self._held.get(field)
        if repeated is None:
            values = getattr(s, field)
            repeated = self._held[field] = np.repeat(values[:, None], self.N, axis=1)
        return repeated[i]
