"""A geometric path flown at a commanded speed: waypoints, rounded corners, a speed profile.

:class:`PolylinePath` (kind ``path``) is a polyline of 3-D waypoints whose interior corners
are rounded by circular arcs of radius ``corner_radius`` (reduced where the segments are too
short for it: each arc takes at most half of either segment), so the path is C¹ in space.
Its speed along the path, ``v(s)`` as a function of the arc length ``s``, is the fastest
profile that

* never exceeds the cruise ``speed``,
* starts and stops at rest at the first and last waypoint,
* on every arc of radius ``r`` keeps the lateral acceleration ``v²/r`` within
  ``lateral_acceleration`` (a corner rounded with ``corner_radius = 0``, or a reversal,
  is passed at rest),
* changes speed at most at ``max_acceleration`` along the path.

It is computed on a grid of about :data:`PROFILE_STEP` along the path by a forward and a
backward pass (``v_i² ≤ v_{i−1}² + 2·a·Δs`` both ways); between grid points ``v²`` is linear
in ``s``, i.e. the tangential acceleration is constant, so the time parameterisation is exact:
``s(t) = s_i + v_i·τ + a_i·τ²/2``. The reference is then the point at ``s(t)``, its velocity
``v·T`` and its acceleration ``a_t·T + v²·κ·N`` (tangent ``T``, curvature ``κ``, normal
``N``): position and velocity are continuous, the acceleration jumps where the speed profile
changes slope and where an arc meets a line (as a polyline's must). The yaw is constant.

Path following (:class:`~quadmpc.control.path_following.PathFollower`) and the path metrics
(:mod:`quadmpc.simulation.metrics`) use the geometric side of a :class:`PathLike`: the
closest point on the path to a position (:meth:`PathLike.project`), searched in a window of
arc lengths so that the progress along the path is monotone and found in O(1)
(:func:`advance`), and the time at which the schedule reaches an arc length
(:meth:`PathLike.time_at`).
"""

from __future__ import annotations

import bisect
import math
from typing import Protocol, runtime_checkable

import numpy as np

from quadmpc._validate import as_array, positive
from quadmpc.errors import ParameterError
from quadmpc.references.base import Arrays5, Reference, ReferenceLike

PROFILE_STEP = 0.005
"""Largest grid step (m) of the speed profile along the path."""
PROGRESS_WINDOW = 1.0
"""Arc length (m) ahead of the last progress searched for the closest point (:func:`advance`)."""
_BLOCK = 100  # points projected at once by :func:`advance`
_STRAIGHT = 1e-9  # rad: a turn below this is no corner


@runtime_checkable
class PathLike(ReferenceLike, Protocol):
    """A reference that is a geometric path flown on a schedule (what path following and
    the path metrics need).

    Attributes
    ----------
    length : float
        Arc length of the path (m).
    """

    @property
    def length(self) -> float: ...

    def project(
        self, points: np.ndarray, lo: float = 0.0, hi: float = math.inf
    ) -> tuple[np.ndarray, np.ndarray]:
        """Closest points of the path with arc length in ``[lo, hi]`` to ``points`` (n, 3):
        their arc lengths (n,) and distances (n,)."""

    def arc_length(self, t: np.ndarray) -> np.ndarray:
        """The scheduled arc length at times ``t`` (n,)."""

    def time_at(self, s: np.ndarray) -> np.ndarray:
        """The first time the schedule reaches the arc lengths ``s`` (n,)."""


def advance(
    path: PathLike, points: np.ndarray, s0: float, window: float = PROGRESS_WINDOW
) -> np.ndarray:
    """Monotone progress along ``path`` of consecutive ``points`` (n, 3), from ``s0``.

    Each point's closest point is searched in ``[s, s + window]`` of the progress ``s``
    reached before its block of :data:`_BLOCK` points, and the progress is the running
    maximum: it never goes back, and never jumps to a part of the path that passes near
    again (a closed course's start and end, a crossing) more than ``window`` ahead.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Arc lengths (m).
    """
    out = np.empty(len(points))
    s = s0
    for i in range(0, len(points), _BLOCK):
        found, _ = path.project(points[i : i + _BLOCK], s, s + window)
        part = np.maximum.accumulate(np.maximum(found, s))
        out[i : i + _BLOCK] = part
        s = float(part[-1])
    return out


def _arc_terms(kappa: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, ...]:
    """Along a piece of curvature ``κ`` (0: a line) at arc length ``σ`` from its start:
    ``S, C`` (position ``P + S·T + C·N``), ``cos κσ``, ``sin κσ``."""
    arc = kappa > 0
    k = np.where(arc, kappa, 1.0)
    c, s = np.cos(kappa * sigma), np.sin(kappa * sigma)
    return np.where(arc, s / k, sigma), np.where(arc, (1.0 - c) / k, 0.0), c, s


class PolylinePath(Reference):
    """Waypoints joined by lines, corners rounded by arcs, flown at a commanded speed.

    See the module docstring for the geometry and the speed profile. The vehicle starts at
    rest at the first waypoint at ``t = 0`` and ends at rest at the last at :attr:`duration`;
    the reference holds those points before and after.

    Parameters
    ----------
    waypoints : array_like, shape (m, 3), m ≥ 2
        Positions (m); consecutive ones distinct. Default: a 4 m × 2 m rectangle at 1 m.
    speed : float, default 0.5
        Cruise speed (m/s), > 0. (The defaults suit the thesis' vehicle, as the other
        kinds' do: a few degrees of tilt.)
    max_acceleration : float, default 0.25
        Largest change of speed along the path (m/s²), > 0.
    lateral_acceleration : float, default 0.25
        Largest centripetal acceleration ``v²/r`` on a corner's arc (m/s²), > 0.
    corner_radius : float, default 0.25
        Radius of the arcs rounding the corners (m), ≥ 0; 0 keeps sharp corners, passed at
        rest.
    yaw : float, default 0
        Constant yaw (rad).
    """

    kind = "path"

    def __init__(
        self,
        *,
        waypoints: object = (
            (0.0, 0.0, 1.0),
            (4.0, 0.0, 1.0),
            (4.0, 2.0, 1.0),
            (0.0, 2.0, 1.0),
            (0.0, 0.0, 1.0),
        ),
        speed: float = 0.5,
        max_acceleration: float = 0.25,
        lateral_acceleration: float = 0.25,
        corner_radius: float = 0.25,
        yaw: float = 0.0,
    ) -> None:
        points = as_array(waypoints, "waypoints", (None, 3))
        if points.shape[0] < 2:
            raise ParameterError(f"waypoints: need at least 2, got {points.shape[0]}")
        seg = np.diff(points, axis=0)
        seg_len = np.linalg.norm(seg, axis=1)
        if np.any(seg_len < 1e-9):
            i = int(np.argmax(seg_len < 1e-9)) + 1
            raise ParameterError(f"waypoints: waypoints[{i}] repeats waypoints[{i - 1}]")
        self._speed = positive(speed, "speed")
        self._accel = positive(max_acceleration, "max_acceleration")
        self._lateral = positive(lateral_acceleration, "lateral_acceleration")
        self._radius = positive(corner_radius, "corner_radius", allow_zero=True)
        self._yaw = float(as_array(yaw, "yaw", ()))
        self._waypoints = points
        self._build_pieces(points, seg / seg_len[:, None], seg_len)
        self._build_profile()

    # -- geometry ---------------------------------------------------------------------------
    def _build_pieces(self, points: np.ndarray, u: np.ndarray, seg_len: np.ndarray) -> None:
        """Lines and corner arcs: start point, tangent, normal, curvature, length; and the
        speed cap of each piece and of each junction."""
        m = points.shape[0]
        cut = np.zeros(m)  # length each corner's arc takes off both adjacent segments
        arcs: dict[int, tuple[float, float, np.ndarray]] = {}  # corner → radius, angle, normal
        stops = set()  # corners passed at rest
        for j in range(1, m - 1):
            cos_turn = float(np.clip(u[j - 1] @ u[j], -1.0, 1.0))
            turn = math.acos(cos_turn)
            if turn < _STRAIGHT:
                continue
            half = 0.5 * min(seg_len[j - 1], seg_len[j])
            radius = min(self._radius, half / math.tan(0.5 * turn)) if turn < math.pi else 0.0
            if radius <= 0.0:
                stops.add(j)
                continue
            normal = u[j] - cos_turn * u[j - 1]
            arcs[j] = (radius, turn, normal / np.linalg.norm(normal))
            cut[j] = radius * math.tan(0.5 * turn)
        starts, tangents, normals, kappas, lengths, caps, junction_cap = [], [], [], [], [], [], []

        def piece(p0: np.ndarray, t: np.ndarray, n: np.ndarray, k: float, L: float, v: float):
            starts.append(p0)
            tangents.append(t)
            normals.append(n)
            kappas.append(k)
            lengths.append(L)
            caps.append(v)

        zero = np.zeros(3)
        for j in range(m - 1):
            length = seg_len[j] - cut[j] - cut[j + 1]
            if length > 1e-12:
                junction_cap.append(0.0 if j in stops else math.inf)
                piece(points[j] + u[j] * cut[j], u[j], zero, 0.0, length, self._speed)
            if j + 1 in arcs:
                radius, turn, normal = arcs[j + 1]
                junction_cap.append(math.inf)
                v_arc = min(self._speed, math.sqrt(self._lateral * radius))
                piece(
                    points[j + 1] - u[j] * cut[j + 1],
                    u[j],
                    normal,
                    1 / radius,
                    radius * turn,
                    v_arc,
                )
        self._p0, self._t0 = np.array(starts), np.array(tangents)
        self._n0, self._kappa = np.array(normals), np.array(kappas)
        self._len = np.array(lengths)
        self._s0 = np.concatenate([[0.0], np.cumsum(self._len)])
        self._piece_cap, self._junction_cap = np.array(caps), np.array(junction_cap)
        self._s0_list = self._s0.tolist()
        self._arc = self._kappa > 0
        self._r_safe = 1.0 / np.where(self._arc, self._kappa, 1.0)
        self._r = np.where(self._arc, self._r_safe, 0.0)
        self._center = self._p0 + self._r[:, None] * self._n0  # a line's: its start

    def _geometry(
        self, s: np.ndarray, k: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, unit tangent and curvature vector ``κ·N`` (each (n, 3)) at arc lengths
        ``s`` (n,), on pieces ``k`` (default the pieces holding them)."""
        if k is None:
            k = np.clip(np.searchsorted(self._s0, s, side="right") - 1, 0, self._len.size - 1)
        sigma = (s - self._s0[k])[:, None]
        kappa = self._kappa[k][:, None]
        S, C, c, sn = _arc_terms(kappa, sigma)
        T, N = self._t0[k], self._n0[k]
        pos = self._p0[k] + S * T + C * N
        return pos, c * T + sn * N, kappa * (c * N - sn * T)

    @property
    def length(self) -> float:
        """Arc length of the path (m)."""
        return float(self._s0[-1])

    def project(
        self, points: np.ndarray, lo: float = 0.0, hi: float = math.inf
    ) -> tuple[np.ndarray, np.ndarray]:
        """Closest points of the path with arc length in ``[lo, hi]``.

        On a line the closest point is the clipped projection ``(x − P)·T``; on an arc of
        centre ``Q`` the point of the circle at the angle of ``x − Q`` in the arc's plane,
        clipped to the arc (an arc turns by less than π, so clipping picks the nearer end).
        Only the pieces overlapping ``[lo, hi]`` are searched.

        Parameters
        ----------
        points : array_like, shape (n, 3)
        lo, hi : float
            Arc-length window (m), clipped to ``[0, length]``.

        Returns
        -------
        s, distance : numpy.ndarray, shape (n,)
            Arc lengths (m) of the closest points and the distances to them (m).
        """
        x = np.asarray(points, dtype=float).reshape(-1, 3)
        lo, hi = max(0.0, lo), min(self.length, hi)
        k0 = min(max(bisect.bisect_right(self._s0_list, lo) - 1, 0), self._len.size - 1)
        k1 = min(max(bisect.bisect_left(self._s0_list, hi), k0 + 1), self._len.size)
        k = slice(k0, k1)
        T, N, r, s0 = self._t0[k], self._n0[k], self._r[k], self._s0[k]
        rel = x[:, None, :] - self._center[k]  # (n, P, 3)
        along = np.sum(rel * T, axis=2)
        angle = np.arctan2(along, -np.sum(rel * N, axis=2))
        sigma = np.where(self._arc[k], r * angle, along)
        sigma = np.minimum(np.maximum(sigma, lo - s0), np.minimum(hi - s0, self._len[k]))
        sigma = np.maximum(sigma, 0.0)
        angle = sigma / self._r_safe[k]
        on_t = np.where(self._arc[k], r * np.sin(angle), sigma)
        dist = np.linalg.norm(
            rel - on_t[..., None] * T + (r * np.cos(angle))[..., None] * N, axis=2
        )
        best = np.argmin(dist, axis=1)
        rows = np.arange(x.shape[0])
        return s0[best] + sigma[rows, best], dist[rows, best]

    # -- speed profile ----------------------------------------------------------------------
    def _build_profile(self) -> None:
        """The grid ``s_i``, speeds ``v_i``, times ``t_i`` and cell accelerations ``a_i``."""
        grids, caps = [], []
        for k, length in enumerate(self._len):
            n = max(2, math.ceil(length / PROFILE_STEP))
            grids.append(self._s0[k] + np.linspace(0.0, length, n + 1)[:-1])
            cap = np.full(n, self._piece_cap[k])
            cap[0] = min(cap[0], self._junction_cap[k], self._piece_cap[k - 1] if k else 0.0)
            caps.append(cap)
        s = np.append(np.concatenate(grids), self.length)
        v2 = np.append(np.concatenate(caps), 0.0) ** 2
        ds = np.diff(s)
        two_a = 2.0 * self._accel
        for i in range(1, s.size):
            v2[i] = min(v2[i], v2[i - 1] + two_a * ds[i - 1])
        for i in range(s.size - 2, -1, -1):
            v2[i] = min(v2[i], v2[i + 1] + two_a * ds[i])
        v = np.sqrt(v2)
        self._grid_s, self._grid_v = s, v
        self._grid_a = np.diff(v2) / (2.0 * ds)
        self._grid_t = np.concatenate([[0.0], np.cumsum(2.0 * ds / (v[:-1] + v[1:]))])

    @property
    def duration(self) -> float:
        """Time at which the last waypoint is reached (s)."""
        return float(self._grid_t[-1])

    def _cells(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arc length, speed and tangential acceleration (0 outside ``[0, duration]``) at
        times ``t``."""
        inside = (t >= 0.0) & (t <= self.duration)
        tc = np.clip(t, 0.0, self.duration)
        i = np.clip(np.searchsorted(self._grid_t, tc, side="right") - 1, 0, self._grid_a.size - 1)
        tau = tc - self._grid_t[i]
        a = self._grid_a[i]
        v = np.maximum(self._grid_v[i] + a * tau, 0.0)
        s = np.minimum(
            self._grid_s[i] + self._grid_v[i] * tau + 0.5 * a * tau**2, self._grid_s[i + 1]
        )
        return s, v, np.where(inside, a, 0.0)

    def arc_length(self, t: np.ndarray) -> np.ndarray:
        """The scheduled arc length (m) at times ``t`` (s)."""
        return self._cells(np.asarray(t, dtype=float).reshape(-1))[0]

    def time_at(self, s: np.ndarray) -> np.ndarray:
        """The time (s) the schedule reaches arc lengths ``s`` (m; clipped to the path):
        in grid cell ``i``, ``τ = 2Δ/(v_i + √(v_i² + 2·a_i·Δ))`` for ``Δ = s − s_i``."""
        sc = np.clip(np.asarray(s, dtype=float).reshape(-1), 0.0, self.length)
        i = np.clip(np.searchsorted(self._grid_s, sc, side="right") - 1, 0, self._grid_a.size - 1)
        d = sc - self._grid_s[i]
        v = self._grid_v[i]
        root = v + np.sqrt(np.maximum(v**2 + 2.0 * self._grid_a[i] * d, 0.0))
        return self._grid_t[i] + np.where(root > 0, 2.0 * d / np.where(root > 0, root, 1.0), 0.0)

    def evaluate(self, t: np.ndarray) -> Arrays5:
        s, v, a = self._cells(t)
        pos, tangent, curvature = self._geometry(s)
        vel = v[:, None] * tangent
        acc = a[:, None] * tangent + (v**2)[:, None] * curvature
        return pos, vel, acc, np.full(t.size, self._yaw), np.zeros(t.size)

    def describe(self) -> str:
        return (
            f"path: {self._waypoints.shape[0]} waypoints, {self.length:.3g} m in "
            f"{self.duration:.3g} s at up to {self._speed:g} m/s, corners r = {self._radius:g} m"
        )
