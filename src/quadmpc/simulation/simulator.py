"""Multi-rate closed-loop simulation of any plant, controller and reference.

:func:`simulate` runs parts that follow the documented protocols — a
:class:`~quadmpc.simulation.plant.Plant`, a :class:`~quadmpc.control.Controller`, a
:class:`~quadmpc.references.ReferenceLike`, disturbances with ``sample(t, rng)`` and a
:class:`~quadmpc.simulation.sensors.SensorSuite` — and builds nothing itself. The plant is
integrated by fixed-step RK4 (default 1 ms). The controller is called at its base period;
each of its loops ticks at exactly ``k·Ts`` inside it, and the command is held between
calls (zero-order hold). All plant steps between two calls run in one compiled call,
logging into preallocated arrays; the disturbances are sampled on the whole plant grid
before the run.

A run that produces a non-finite state, leaves its :class:`Envelope`, or whose controller
raises, stops with a :class:`~quadmpc.result.Termination` reason and keeps its partial log.
A controller with a ``health`` attribute (:class:`~quadmpc.control.base.Health`) may give up
its reference after a rotor fault: the envelope then measures the error from the position
it holds, the run ends ``landed`` when it reports so, and a run it finished in a degraded
mode ends ``degraded``, never ``completed``; its ``events`` go to the result.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numba
import numpy as np

from quadmpc._threads import one_blas_thread
from quadmpc._validate import as_array, integer_multiple, positive
from quadmpc.control import Controller
from quadmpc.control.base import NOMINAL, Observing
from quadmpc.errors import ParameterError, ShapeError
from quadmpc.model import QuadParams, Quadrotor
from quadmpc.references import PathLike, ReferenceLike
from quadmpc.result import Termination
from quadmpc.simulation.metrics import PlantRateMetrics
from quadmpc.simulation.plant import Plant
from quadmpc.simulation.result import SimResult, series_columns
from quadmpc.simulation.sensors import SensorSuite
from quadmpc.simulation.series import KEPT_ROWS, SeriesWriter


class DisturbanceLike(Protocol):
    """A disturbance: six accelerations on a time grid (:mod:`quadmpc.simulation.disturbances`)."""

    def sample(self, t: object, rng: np.random.Generator) -> np.ndarray:
        """Shape (n, 6) at the times ``t`` (n,); a pure function of ``t`` and ``rng``."""


@dataclass(frozen=True)
class Envelope:
    """Where a run may go: leaving it ends the run as diverged, with the reason.

    Attributes
    ----------
    max_error : float or None
        Largest distance from the reference (m), beyond the reference's own largest jump
        (a step reference starts that far off); ``None``: sized to the vehicle,
        ``max(1 m, 10·arm length)``.
    max_tilt : float
        Largest |roll| or |pitch| (rad).
    max_rate : float
        Largest |p|, |q| or |r| (rad/s).
    max_distance : float
        Largest distance from the origin (m).
    """

    max_error: float | None = None
    max_tilt: float = math.radians(60.0)
    max_rate: float = math.radians(720.0)
    max_distance: float = 1000.0

    def __post_init__(self) -> None:
        if self.max_error is not None:
            positive(self.max_error, "max_error")
        for name in ("max_tilt", "max_rate", "max_distance"):
            positive(getattr(self, name), name)

    def error_limit(self, params: QuadParams) -> float:
        """The tracking-error limit for a vehicle (m)."""
        return self.max_error if self.max_error is not None else max(1.0, 10 * params.arm_length)

    def check(self, x: np.ndarray, t: float, ref: np.ndarray, error_limit: float) -> str | None:
        """Why the state ``x`` (float64, shape (12,)) at time ``t`` (reference position
        ``ref``, float64, shape (3,)) is outside the envelope, or None."""
        if x.shape != (12,) or ref.shape != (3,):  # the compiled check reads them unchecked
            raise ShapeError(f"x: expected shape (12,), ref (3,); got {x.shape}, {ref.shape}")
        return self.reason(_outside(x, ref, *self.limits(error_limit)), x, t, ref, error_limit)

    def limits(self, error_limit: float) -> tuple[float, float, float, float]:
        """The limits :func:`_outside` takes, after ``x`` and ``ref``."""
        return (error_limit, self.max_distance, self.max_tilt, self.max_rate)

    def reason(
        self, found: int, x: np.ndarray, t: float, ref: np.ndarray, error_limit: float
    ) -> str | None:
        """The message of what :func:`_outside` ``found`` for these arguments of
        :meth:`check`, or None inside the envelope."""
        if found == _INSIDE:
            return None
        px, py, pz, _, _, _, roll, pitch, _, p, q, r = x.tolist()
        where = f"at t = {t:.3f} s: position {np.round(x[0:3], 2).tolist()} m"
        if found == _OFF_REFERENCE:
            error = math.dist((px, py, pz), (float(ref[0]), float(ref[1]), float(ref[2])))
            return f"diverged {where}, {error:.3g} m from the reference (limit {error_limit:.3g})"
        if found == _TOO_FAR:
            return f"diverged {where}, beyond {self.max_distance:g} m from the origin"
        if found == _TILTED:
            return (
                f"diverged {where}: roll {math.degrees(roll):.1f}°, pitch "
                f"{math.degrees(pitch):.1f}° beyond {math.degrees(self.max_tilt):.3g}°"
            )
        rate = max(abs(p), abs(q), abs(r))
        return (
            f"diverged {where}: body rate {math.degrees(rate):.0f}°/s beyond "
            f"{math.degrees(self.max_rate):.0f}°/s"
        )


# What :func:`_outside` finds, in the order it checks.
_INSIDE, _OFF_REFERENCE, _TOO_FAR, _TILTED, _SPINNING = range(5)


@numba.njit(cache=True)
def _outside(x, ref, error_limit, max_distance, max_tilt, max_rate):  # pragma: no cover - compiled
    """Which limit of :class:`Envelope` the state ``x`` exceeds first (reference position
    ``ref``): the tracking error, the distance from the origin, the tilt, the body rate; or
    ``_INSIDE``, also for NaN (the plant reports a non-finite state itself)."""
    ex, ey, ez = x[0] - ref[0], x[1] - ref[1], x[2] - ref[2]
    if math.sqrt(ex * ex + ey * ey + ez * ez) > error_limit:
        return _OFF_REFERENCE
    if math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]) > max_distance:
        return _TOO_FAR
    if max(abs(x[6]), abs(x[7])) > max_tilt:
        return _TILTED
    if max(abs(x[9]), abs(x[10]), abs(x[11])) > max_rate:
        return _SPINNING
    return _INSIDE


@numba.njit(cache=True)
def _first_outside(
    x, rows, aims, error_limit, max_distance, max_tilt, max_rate
):  # pragma: no cover - compiled
    """The first ``k`` whose state ``x[rows[k]]`` is outside the envelope (reference
    position ``aims[k]``, :func:`_outside`) and what was found; ``(len(rows), _INSIDE)``."""
    for k in range(rows.shape[0]):
        found = _outside(x[rows[k]], aims[k], error_limit, max_distance, max_tilt, max_rate)
        if found != _INSIDE:
            return k, found
    return rows.shape[0], _INSIDE


@numba.njit(cache=True)
def _ticks_before(
    k: int, per_tick: int, dt: float, until: float, fit: int
) -> int:  # pragma: no cover - compiled
    """How many of the ``fit`` ticks at plant steps ``k, k + per_tick, …`` are at times
    ``(k + per_tick·j)·dt`` (as the simulator computes them) before ``until``."""
    j = 0
    while j < fit and (k + per_tick * j) * dt < until:
        j += 1
    return j


def _steps(period: float, dt: float, name: str) -> int:
    try:
        return integer_multiple(period, dt, name)
    except ParameterError as exc:
        raise ParameterError(f"{exc} (plant step dt = {dt:g} s)") from None


class _Log:
    """The logged rows of a run: every ``every``-th plant step and the last one, as ``dtype``.

    Rows arrive in time order, a stretch of the plant grid at a time (:meth:`add`). Without
    a ``writer`` every logged row is kept, in arrays sized for the whole run up front; with
    one (a :class:`~quadmpc.simulation.series.SeriesWriter`), every logged row goes to it
    and every ``keep``-th of them (and the last) is kept, at most
    :data:`~quadmpc.simulation.series.KEPT_ROWS`.
    """

    _FIELDS = (
        ("x", 12),
        ("U", 4),
        ("U_cmd", 4),
        ("w", 4),
        ("d_true", 6),
        ("d_est", 6),
        ("ref_pos", 3),
    )

    def __init__(
        self, n_steps: int, every: int, dtype: np.dtype, dt: float, writer: SeriesWriter | None
    ) -> None:
        rows = n_steps // every + 2
        self.every, self.dt, self.writer = every, dt, writer
        self.keep = 1 if writer is None else max(1, -(-rows // KEPT_ROWS))
        kept = rows // self.keep + 2
        self.k = np.empty(kept, dtype=np.int64)
        self.arrays = {name: np.empty((kept, cols), dtype) for name, cols in self._FIELDS}
        self.arrays["ref_yaw"] = np.empty(kept, dtype)
        self.arrays["saturated"] = np.empty((kept, 4), dtype=bool)
        self.size = 0
        self.logged = 0  # rows logged so far, kept or not

    def add(self, k0: int, rows: Mapping[str, np.ndarray], *, last: bool) -> None:
        """Plant steps ``k0, k0 + 1, …`` (``rows`` by field); log those on the log grid,
        and the last one if ``last``."""
        n = len(rows["x"])
        pick = np.arange(-k0 % self.every, n, self.every)
        if last and (pick.size == 0 or pick[-1] != n - 1):
            pick = np.append(pick, n - 1)
        if self.writer is not None and pick.size:
            logged = {name: rows[name][pick].astype(arr.dtype) for name, arr in self.arrays.items()}
            logged["t"] = (k0 + pick) * self.dt
            self.writer.write(series_columns(logged))
        kept = pick[(self.logged + np.arange(pick.size)) % self.keep == 0]
        if last and pick.size and (kept.size == 0 or kept[-1] != pick[-1]):
            kept = np.append(kept, pick[-1])
        self.logged += pick.size
        end = self.size + kept.size
        self.k[self.size : end] = k0 + kept
        for name, arr in self.arrays.items():
            arr[self.size : end] = rows[name][kept]
        self.size = end

    def result(self) -> dict[str, np.ndarray]:
        """The kept arrays, trimmed, with their times ``t``."""
        out = {name: arr[: self.size] for name, arr in self.arrays.items()}
        out["t"] = self.k[: self.size] * self.dt
        return out


class _Feed:
    """The disturbances on the plant grid, a stretch at a time, in order: each one's
    :meth:`~quadmpc.simulation.disturbances.Disturbance.chunks` where it has them, else
    sampled on the whole grid up front (any ``DisturbanceLike``)."""

    def __init__(
        self,
        disturbances: Sequence[DisturbanceLike],
        seeds: Sequence[np.random.SeedSequence],
        n: int,
        dt: float,
    ) -> None:
        self._n, self._dt = n, dt
        self._sources: list[Callable[[np.ndarray], np.ndarray] | np.ndarray] = []
        for dist, child in zip(disturbances, seeds, strict=False):
            rng = np.random.default_rng(child)
            chunks = getattr(dist, "chunks", None)
            stream = chunks(rng) if chunks is not None else None
            self._sources.append(dist.sample(np.arange(n) * dt, rng) if stream is None else stream)
        self.next = 0  # the first plant step not sampled yet

    def fill(self, out: np.ndarray, k0: int) -> None:
        """Write the disturbance at plant steps ``k0 = next, next + 1, …`` into ``out``
        (as many rows as fit before the end of the grid)."""
        k1 = min(self._n, k0 + len(out))
        t = np.arange(k0, k1) * self._dt
        rows = out[: k1 - k0]
        rows[:] = 0.0
        for source in self._sources:
            rows += source[k0:k1] if isinstance(source, np.ndarray) else source(t)
        self.next = k1


class _CallPositions:
    """The reference position at each controller call ``j`` (plant step ``j·per_tick``),
    sampled :data:`CALL_CHUNK` calls at a time: memory does not grow with the flight."""

    def __init__(self, reference: ReferenceLike, n_steps: int, per_tick: int, dt: float) -> None:
        self._reference, self._per_tick, self._dt = reference, per_tick, dt
        self._calls = -(-n_steps // per_tick)
        self._start, self._pos = 0, np.empty((0, 3))

    def _sample(self, j0: int, j1: int) -> np.ndarray:
        steps = np.arange(
            j0 * self._per_tick, min(j1, self._calls) * self._per_tick, self._per_tick
        )
        pos: np.ndarray = np.ascontiguousarray(
            self._reference.sample(steps * self._dt).pos, dtype=np.float64
        )
        if pos.shape != (steps.size, 3):  # the envelope's compiled check reads rows of 3
            raise ShapeError(
                f"reference.sample(t).pos: expected shape ({steps.size}, 3), got {pos.shape}"
            )
        return pos

    def _cover(self, j: int, count: int) -> int:
        """Sample calls ``j … j + count − 1`` if they are not; the row of call ``j``."""
        if not self._start <= j <= j + count <= self._start + len(self._pos):
            self._start, self._pos = j, self._sample(j, j + max(CALL_CHUNK, count))
        return j - self._start

    def __getitem__(self, j: int) -> np.ndarray:
        row = self._cover(j, 1)  # before self._pos is read: it may sample anew
        return self._pos[row]

    def block(self, j: int, count: int) -> np.ndarray:
        """The positions at calls ``j … j + count − 1``, shape (count, 3)."""
        row = self._cover(j, count)
        return self._pos[row : row + count]

    def largest_jump(self) -> float:
        """The largest distance between the positions at two consecutive calls (m)."""
        jump, last = 0.0, None
        for j0 in range(0, self._calls, CALL_CHUNK):
            pos = self._sample(j0, j0 + CALL_CHUNK)
            if last is not None:
                pos = np.vstack([last, pos])
            jump = max(
                jump, float(np.max(np.linalg.norm(np.diff(pos, axis=0), axis=1), initial=0.0))
            )
            last = pos[-1:]
        return jump


#: Controller calls whose reference positions are sampled at once (envelope checks).
CALL_CHUNK = 10_000

#: Plant steps simulated between two flushes of the full-rate buffers into the log and the
#: metrics (about 10 s at 1 kHz): the buffers' memory does not grow with the flight.
CHUNK_STEPS = 10_000


def simulate(
    plant: Plant | QuadParams | Quadrotor,
    controller: Controller,
    reference: ReferenceLike,
    *,
    duration: float,
    dt: float = 0.001,
    disturbances: Sequence[DisturbanceLike] = (),
    sensors: SensorSuite | None = None,
    x0: object | None = None,
    seed: int | None = 0,
    envelope: Envelope | None = None,
    name: str = "run",
    meta: Mapping[str, Any] | None = None,
    progress: Callable[[float], None] | None = None,
    log_period: float | None = None,
    log_dtype: Any = np.float64,
    series_file: str | Path | None = None,
) -> SimResult:
    """Fly ``controller`` on ``plant`` along ``reference`` in closed loop; return the log.

    The run uses one BLAS thread (:func:`quadmpc._threads.one_blas_thread`); the plant is
    simulated at ``dt`` in buffers of :data:`CHUNK_STEPS` steps, each folded into the
    metrics (every plant step counts, whatever the log rate) and decimated into the log.

    Parameters
    ----------
    plant
        The simulated vehicle (a :class:`Plant`, or parameters / a model without faults).
    controller
        Any :class:`~quadmpc.control.Controller`; it is reset at ``x0`` and ``t = 0`` and
        called at every multiple of its ``base_period``. Where it is also
        :class:`~quadmpc.control.base.Observing` and the plant's steps merge
        (:attr:`Plant.merges_steps`), the calls before its :meth:`quiet_until
        <quadmpc.control.base.Observing.quiet_until>` run at once: the plant over them in
        one call, then the sensors and its :meth:`observe
        <quadmpc.control.base.Observing.observe>` (the same flight, bit for bit).
    reference
        Any :class:`~quadmpc.references.ReferenceLike`.
    duration
        Simulated time (s), a multiple of ``dt``.
    dt
        Plant RK4 step (s); the controller's base period must be a multiple of it.
    disturbances
        Added plant accelerations; disturbance ``i`` draws from child ``i`` of ``seed``.
    sensors
        What the controller measures; ``None`` gives it the true state.
    x0
        Initial 12-state; default at rest at the reference's start point and heading.
    seed
        Seed of the disturbances and the sensor noise.
    envelope
        Where the run may go (:class:`Envelope` defaults).
    name
        The run's name in its result.
    meta
        Plain data carried to the result (e.g. ``{"figure": "4.13"}``).
    progress
        Called with the completed fraction (0–1) about a hundred times during the run.
    log_period
        Time between logged plant steps (s), a multiple of ``dt``; default the controller's
        base period, ``dt`` logs every plant step. The last step is always logged.
    log_dtype
        Floating type of the logged signals (``numpy.float32`` halves the log).
    series_file
        Write the logged time series to this Parquet file as the flight goes (its columns
        those of :meth:`SimResult.to_pandas`), and keep in memory only every k-th logged
        row, at most :data:`~quadmpc.simulation.series.KEPT_ROWS`: memory then does not
        grow with the flight. The file is complete and valid however the run ends.

    Returns
    -------
    SimResult

    Raises
    ------
    ParameterError
        A period that is not a multiple of ``dt``, or a wrong ``x0``.
    """
    writer = None if series_file is None else SeriesWriter(series_file)
    try:
        with one_blas_thread():
            return _simulate(
                plant if isinstance(plant, Plant) else Plant(plant),
                controller,
                reference,
                duration=duration,
                dt=positive(dt, "dt"),
                disturbances=disturbances,
                sensors=sensors,
                x0=x0,
                seed=seed,
                envelope=envelope or Envelope(),
                name=name,
                meta=meta,
                progress=progress,
                log_period=controller.base_period if log_period is None else log_period,
                log_dtype=np.dtype(log_dtype),
                writer=writer,
            )
    finally:  # a valid file however the run ends, even by an error
        if writer is not None:
            writer.close()


def _simulate(
    plant: Plant,
    controller: Controller,
    reference: ReferenceLike,
    *,
    duration: float,
    dt: float,
    disturbances: Sequence[DisturbanceLike],
    sensors: SensorSuite | None,
    x0: object | None,
    seed: int | None,
    envelope: Envelope,
    name: str,
    meta: Mapping[str, Any] | None,
    progress: Callable[[float], None] | None,
    log_period: float,
    log_dtype: np.dtype,
    writer: SeriesWriter | None,
) -> SimResult:
    wall0 = time.perf_counter()
    per_tick = _steps(controller.base_period, dt, "controller base period")
    for p in getattr(controller, "periods", ()):
        _steps(p, dt, "controller period")
    n_steps = _steps(duration, dt, "duration")
    if log_dtype.kind != "f":
        raise ParameterError(f"log_dtype: expected a floating type, got {log_dtype}")
    log = _Log(n_steps, _steps(log_period, dt, "log period"), log_dtype, dt, writer)
    # The reference at the controller calls, for the envelope's tracking-error check.
    ref_calls = _CallPositions(reference, n_steps, per_tick, dt)
    error_limit = envelope.error_limit(plant.params) + ref_calls.largest_jump()
    seeds = np.random.SeedSequence(seed).spawn(len(disturbances) + 1)
    feed = _Feed(disturbances, seeds, n_steps + 1, dt)
    sampler = (
        None
        if sensors is None or sensors.ideal
        else sensors.sampler(dt, np.random.default_rng(seeds[len(disturbances)]))
    )
    stats = PlantRateMetrics(
        plant.params,
        controller.loop_info(),
        step=getattr(reference, "kind", "") == "step",
        path=reference if isinstance(reference, PathLike) else None,
    )

    # Full-rate buffers over a window of the plant grid: row i is plant step base + i. The
    # window keeps `history` steps before the current tick for the sensors' latency.
    history = 1 if sampler is None else max(1, sampler.history)
    rows = history + max(1, CHUNK_STEPS // per_tick) * per_tick + 1
    x = np.empty((rows, 12))
    if x0 is None:
        x[0] = 0.0
        x[0, 0:3] = reference.initial_position
        x[0, 8] = reference.initial_yaw
    else:
        x[0] = as_array(x0, "x0", (12,))
    U = np.zeros((rows, 4))
    U_cmd = np.zeros((rows, 4))  # the body inputs the loops asked for
    w = np.zeros((rows, 4))
    rotors = np.empty((rows, 4))  # what each rotor delivers (its state), before any fault
    rotors[0] = plant.start(dt)
    sat = np.zeros((rows, 4), dtype=bool)
    d_est = np.empty((rows, 6))
    d_true = np.empty((rows, 6))
    feed.fill(d_true, 0)
    window = (x, U, U_cmd, w, rotors, sat, d_est)
    base = flushed = 0  # first plant step in the window; first step not yet flushed

    def flush(stop: int, *, last: bool = False) -> None:
        """Fold plant steps [flushed, stop) into the metrics and the log."""
        nonlocal flushed
        if stop <= flushed:
            return
        part = slice(flushed - base, stop - base)
        t = np.arange(flushed, stop) * dt
        s = reference.sample(t)
        full = {
            "x": x[part],
            "U": U[part],
            "U_cmd": U_cmd[part],
            "w": w[part],
            "saturated": sat[part],
            "d_true": d_true[part],
            "d_est": d_est[part],
            "ref_pos": s.pos,
            "ref_yaw": s.yaw,
        }
        stats.add(t, *(full[f] for f in PlantRateMetrics.FIELDS))
        log.add(flushed, full, last=last)
        flushed = stop

    controller.reset(x[0].copy(), 0.0)
    limits = envelope.limits(error_limit)
    setup = time.perf_counter() - wall0

    termination, message = Termination.COMPLETED, ""
    degraded = ""  # why the controller last left nominal flight
    t_plant = t_ctrl = first = 0.0
    steady0 = math.nan  # when the ticks after the first began
    report_every = max(1, n_steps // per_tick // 100)
    last = filled = 0  # plant step of the last valid state; steps with a command logged
    # Ticks at which the controller would only advance its observers run together: the
    # plant over all of them in one call, the observers in one (the same flight, bit for
    # bit; see Observing).
    together = controller if plant.merges_steps and isinstance(controller, Observing) else None
    j = k = 0  # the controller call and its plant step
    try:
        while k < n_steps:
            if k - base + per_tick >= rows:  # the window is full: flush it, keep the history
                flush(k)
                keep = min(history, k - base)
                for arr in window:
                    arr[0 : keep + 1] = arr[k - base - keep : k - base + 1]
                d_true[0 : feed.next - k + keep] = d_true[k - base - keep : feed.next - base]
                base = k - keep
                feed.fill(d_true[feed.next - base :], feed.next)
            i = k - base
            c0 = time.perf_counter()
            try:
                measured = x[i] if sampler is None else sampler.measure(k, x, base)
                cmd = controller.update(k * dt, measured, reference)
                health = getattr(controller, "health", NOMINAL)
            except Exception as exc:  # any controller failure ends the run cleanly
                termination = Termination.CONTROLLER_ERROR
                message = f"controller raised at t = {k * dt:.3f} s: {type(exc).__name__}: {exc}"
                break
            c1 = time.perf_counter()
            if health.mode != "nominal":
                degraded = health.reason or health.mode
                if health.mode == "landed":
                    termination, message = Termination.LANDED, degraded
                    break
            steps = min(per_tick, n_steps - k)
            filled = k + steps  # steps [k, filled) carry this command
            w[i : i + steps] = cmd.w
            U_cmd[i : i + steps] = cmd.U if cmd.demand is None else cmd.demand
            sat[i : i + steps] = cmd.saturated
            d_est[i : i + steps] = controller.disturbance_estimate
            p0 = time.perf_counter()
            done = plant.advance(
                k * dt,
                x[i],
                rotors[i],
                cmd.w,
                d_true[i : i + steps],
                dt,
                x[i + 1 : i + steps + 1],
                rotors[i + 1 : i + steps + 1],
                U[i : i + steps],
            )
            p1 = time.perf_counter()
            if j == 0:  # the first call loads or compiles the controller's and plant's code
                first, steady0 = p1 - c0, p1
            else:
                t_ctrl += c1 - c0
                t_plant += p1 - p0
            last = k + done
            if done < steps:
                termination = Termination.NON_FINITE
                message = f"non-finite plant state at t = {(last + 1) * dt:.3f} s"
                break
            x_last = x[last - base]
            if health.target is None:  # the usual tick: the compiled check alone
                aim = ref_calls[j]  # (3,) as x_last is (12,): the shapes check() ensures
                found = _outside(x_last, aim, *limits)
                reason = (
                    None
                    if found == _INSIDE
                    else envelope.reason(found, x_last, last * dt, aim, error_limit)
                )
            else:
                aim = np.ascontiguousarray(health.target, dtype=np.float64)
                reason = envelope.check(x_last, last * dt, aim, error_limit)
            if reason is not None:
                termination, message = Termination.DIVERGED, reason
                break
            if progress is not None and j % report_every == 0:
                progress(k / n_steps)
            j, k = j + 1, k + per_tick
            if together is None or health.target is not None:
                continue
            until = together.quiet_until()
            if not k * dt < until:  # the next tick is not quiet
                continue
            # the quiet ticks from the next one that fit the run and the window (see above)
            i = k - base
            fit = min((n_steps - k) // per_tick, (rows - per_tick - i - 1) // per_tick + 1)
            quiet = _ticks_before(k, per_tick, dt, until, fit)
            if quiet > 1:
                times = (k + per_tick * np.arange(quiet)) * dt  # as k * dt, tick by tick
                n = quiet * per_tick
                c0 = time.perf_counter()
                w[i : i + n] = cmd.w
                U_cmd[i : i + n] = cmd.U if cmd.demand is None else cmd.demand
                sat[i : i + n] = cmd.saturated
                done = plant.advance(
                    k * dt, x[i], rotors[i], cmd.w, d_true[i : i + n], dt,
                    x[i + 1 : i + n + 1], rotors[i + 1 : i + n + 1], U[i : i + n],
                )  # fmt: skip
                # the ticks the plant completed, then the first whose end leaves the envelope
                full = done // per_tick
                ends = i + per_tick * np.arange(1, full + 1)
                q, found = _first_outside(x, ends, ref_calls.block(j, full), *limits)
                ran = q + 1 if q < full else full + 1 if done < n else quiet  # tick by tick
                accel = np.empty((ran, 6))
                p1 = time.perf_counter()
                try:  # the measurements after the plant's steps: they read none later
                    states = (
                        np.ascontiguousarray(x[i : i + ran * per_tick : per_tick])
                        if sampler is None
                        else np.array(
                            [sampler.measure(k + per_tick * r, x, base) for r in range(ran)]
                        )
                    )
                    together.observe(times[:ran], states, accel)
                except Exception as exc:  # as a controller failure tick by tick
                    termination = Termination.CONTROLLER_ERROR
                    message = (
                        f"controller raised at t = {k * dt:.3f} s: {type(exc).__name__}: {exc}"
                    )
                    break
                d_est[i : i + ran * per_tick] = np.repeat(accel, per_tick, axis=0)
                t_plant += p1 - c0
                t_ctrl += time.perf_counter() - p1
                filled = k + ran * per_tick
                if progress is not None:  # the q ticks that passed every check
                    for jj in range(j, j + q):
                        if jj % report_every == 0:
                            progress(jj * per_tick / n_steps)
                if q < full:
                    last = k + (q + 1) * per_tick
                    x_last = x[last - base]
                    aim = ref_calls[j + q]
                    termination = Termination.DIVERGED
                    message = envelope.reason(found, x_last, last * dt, aim, error_limit) or ""
                    break
                if done < n:
                    last = k + done
                    termination = Termination.NON_FINITE
                    message = f"non-finite plant state at t = {(last + 1) * dt:.3f} s"
                    break
                last = k + n
                j, k = j + quiet, k + n
    except KeyboardInterrupt:  # Ctrl-C: stop cleanly and return what was simulated
        termination = Termination.INTERRUPTED
        message = f"interrupted at t = {last * dt:.3f} s"
    steady = time.perf_counter() - steady0
    # The last state (no command acted on it, or the step that failed from it) repeats the
    # row before it; with no command at all the inputs stay zero.
    if termination is Termination.COMPLETED and degraded:
        termination, message = Termination.DEGRADED, degraded
    end = last - base
    if last > 0:
        for arr in (U, U_cmd, w, sat, d_est):
            arr[end] = arr[end - 1]
    elif filled == 0:
        d_est[0] = np.nan
    flush(last)
    flush(last + 1, last=True)
    if writer is not None:
        writer.close()  # complete before the result names it
    if progress is not None:
        progress(1.0)
    wall = time.perf_counter() - wall0
    logged = log.result()
    return SimResult(
        name=name,
        series_file=None if writer is None else writer.path,
        loops=controller.logs(),
        loop_info=controller.loop_info(),
        params=plant.params,
        reference_kind=str(getattr(reference, "kind", "custom")),
        meta=dict(meta or {}),
        termination=termination,
        message=message or "completed",
        events=[e.to_dict() for e in getattr(controller, "events", ())],
        faults=[dataclasses.asdict(f) for f in plant.faults],
        timing={
            "wall": wall,
            "setup": setup,
            "first_tick": first,
            "plant": t_plant,
            "controller": t_ctrl,
            "logging": max(0.0, wall - setup - first - t_plant - t_ctrl),
            "steady": steady if steady > 0 else math.nan,
            "steady_simulated": max(0.0, (last - per_tick) * dt),
        },
        plant_metrics=stats.metrics(),
        **logged,
    )
