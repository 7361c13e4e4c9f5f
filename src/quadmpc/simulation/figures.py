"""Thesis-style figures of a quadrotor run, and overlays of several runs.

Every function builds a :class:`matplotlib.figure.Figure` directly — no pyplot, no global
backend change, nothing displayed — so it works on a headless machine and leaves a user's
matplotlib state alone. Each figure accepts one :class:`~quadmpc.simulation.SimResult`
or a mapping ``label → SimResult`` (an overlay; the reference is drawn from the first run).

* :func:`plot_positions` — x, y, z with their references (Figs. 3.6a, 3.14a, 4.11a);
* :func:`plot_angles` — φ, θ, ψ with the attitude commands of the loops (Figs. 3.6b, 4.11b);
* :func:`plot_inputs` — thrust, torques and rotor commands with their bounds;
* :func:`plot_disturbances` — true vs estimated disturbance accelerations (Figs. 3.15, 4.12);
* :func:`plot_trajectory` — the 3-D path and its reference (Figs. 3.12, 3.16, 4.13).

Each draws at most :data:`~quadmpc.simulation.result.FIGURE_POINTS` samples per line.

:meth:`SimResult.figures <quadmpc.simulation.SimResult.figures>` gives them all, each drawn
when first looked up.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
from matplotlib.figure import Figure

from quadmpc.control import input_limits
from quadmpc.model import DISTURBANCE_NAMES, INPUT_NAMES, ROTOR_NAMES, Quadrotor
from quadmpc.simulation.result import FIGURE_POINTS

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from quadmpc.simulation.result import SimResult

    Runs: TypeAlias = SimResult | Mapping[str, SimResult]

_REF_STYLE: dict[str, Any] = {"color": "k", "ls": "--", "lw": 1.0}
_BOUND_STYLE: dict[str, Any] = {"color": "0.45", "ls": "--", "lw": 0.8}
_LOOP_BOUND_STYLE: dict[str, Any] = {"color": "C3", "ls": ":", "lw": 1.0}
_ANGLES = (("phi", 6, "roll φ (deg)"), ("theta", 7, "pitch θ (deg)"), ("psi", 8, "yaw ψ (deg)"))
_INPUT_LABELS = {
    "F": "thrust F (N)",
    "tau_x": "roll torque τx (N·m)",
    "tau_y": "pitch torque τy (N·m)",
    "tau_z": "yaw torque τz (N·m)",
}
_DISTURBANCE_LABELS = {
    "ax": "x accel. (m/s²)",
    "ay": "y accel. (m/s²)",
    "az": "z accel. (m/s²)",
    "alpha_x": "roll accel. αx (rad/s²)",
    "alpha_y": "pitch accel. αy (rad/s²)",
    "alpha_z": "yaw accel. αz (rad/s²)",
}


def _as_runs(runs: Runs) -> dict[str, SimResult]:
    """A single result becomes ``{"": result}`` (no legend label); a mapping is kept; each
    run thinned to :data:`~quadmpc.simulation.result.FIGURE_POINTS` samples per line."""
    runs = dict(runs) if isinstance(runs, Mapping) else {"": runs}
    return {label: res.thinned(FIGURE_POINTS) for label, res in runs.items()}


def _label(label: str, what: str) -> str:
    return label or what


def _title(fig: Figure, what: str, runs: Mapping[str, SimResult]) -> None:
    first = next(iter(runs.values()))
    thesis = first.meta.get("figure")
    figure = f" (scenario of thesis Fig. {thesis})" if thesis else ""
    fig.suptitle(f"{what} — {first.name}{figure}")


def _finish(axes: Sequence[Axes]) -> None:
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time t (s)")


def plot_positions(runs: Runs) -> Figure:
    """x, y, z of each run against the trajectory reference."""
    runs = _as_runs(runs)
    fig = Figure(figsize=(7.5, 6.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    first = next(iter(runs.values()))
    for i, (ax, name) in enumerate(zip(axes, "xyz", strict=True)):
        ax.plot(first.t, first.ref_pos[:, i], **_REF_STYLE, label="reference")
        for label, res in runs.items():
            ax.plot(res.t, res.x[:, i], lw=1.3, label=_label(label, "actual"))
        ax.set_ylabel(f"{name} (m)")
    _title(fig, "Positions", runs)
    _finish(axes)
    return fig


def attitude_commands(result: SimResult) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The attitude references the loops tracked: ``state → (tick times, values)``.

    Taken from the loop logs (the inner loops' references are the outer loops' tilt
    commands); a yaw not tracked by any loop falls back to the trajectory's yaw.
    """
    out = {}
    for loop, log in result.loops.items():
        # A logged reference is the first previewed one: the target for t + Ts.
        info = result.loop_info[loop]
        t_ref = log["t"] + info.Ts
        for j, name in enumerate(info.outputs):
            if name in ("phi", "theta", "psi") and len(log["t"]):
                out[name] = (t_ref, np.reshape(log["ref"], (len(log["t"]), -1))[:, j])
    out.setdefault("psi", (result.t, result.ref_yaw))
    return out


def plot_angles(runs: Runs) -> Figure:
    """φ, θ, ψ of each run (degrees) with the commanded attitude (held between ticks)."""
    runs = _as_runs(runs)
    fig = Figure(figsize=(7.5, 6.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    commands = {label: attitude_commands(res) for label, res in runs.items()}
    for ax, (name, col, ylabel) in zip(axes, _ANGLES, strict=True):
        for c, (label, res) in enumerate(runs.items()):
            t_ref, ref = commands[label].get(name, ([], []))
            if len(runs) == 1 and len(t_ref):
                ax.step(t_ref, np.degrees(ref), where="post", **_REF_STYLE, label="command")
            elif len(t_ref):
                ax.step(t_ref, np.degrees(ref), where="post", color=f"C{c}", ls="--", lw=0.8)
            ax.plot(
                res.t,
                np.degrees(res.x[:, col]),
                color=f"C{c}",
                lw=1.3,
                label=_label(label, "actual"),
            )
        ax.set_ylabel(ylabel)
    _title(fig, "Attitude", runs)
    _finish(axes)
    return fig


def _loop_input_bounds(result: SimResult) -> dict[str, tuple[float, float]]:
    """Input bounds the run's loops set explicitly (tighter than the vehicle's)."""
    names = set(INPUT_NAMES) | set(ROTOR_NAMES)
    out = {}
    for info in result.loop_info.values():
        out.update({k: v for k, v in info.bounds.items() if k in names})
    return out


def plot_inputs(runs: Runs) -> Figure:
    """Thrust, torques and rotor commands with the vehicle limits and the loops' bounds."""
    runs = _as_runs(runs)
    first = next(iter(runs.values()))
    limits = input_limits(Quadrotor(first.params))
    loop_bounds = _loop_input_bounds(first)
    fig = Figure(figsize=(7.5, 9.0), layout="constrained")
    axes = fig.subplots(5, 1, sharex=True)
    for i, (ax, name) in enumerate(zip(axes, INPUT_NAMES, strict=False)):
        for label, res in runs.items():
            ax.plot(res.t, res.U[:, i], lw=1.2, label=_label(label, "actual"))
        ax.set_ylabel(_INPUT_LABELS[name])
        _draw_bounds(ax, limits[name], loop_bounds.get(name))
    ax_w = axes[-1]
    for label, res in runs.items():
        for j, rotor in enumerate(ROTOR_NAMES):
            ax_w.plot(res.t, res.w[:, j], lw=1.0, label=f"{label} {rotor}".strip())
    ax_w.set_ylabel("rotor commands wᵢ (–)")
    rotor_bounds = [loop_bounds[r] for r in ROTOR_NAMES if r in loop_bounds]
    _draw_bounds(ax_w, limits[ROTOR_NAMES[0]], rotor_bounds[0] if rotor_bounds else None)
    _title(fig, "Inputs", runs)
    _finish(axes)
    return fig


def _draw_bounds(
    ax: Axes, limit: tuple[float, float], loop_bound: tuple[float, float] | None
) -> None:
    for k, value in enumerate(limit):
        ax.axhline(value, **_BOUND_STYLE, label="vehicle limit" if k == 0 else None)
    if loop_bound is not None:
        for k, value in enumerate(loop_bound):
            ax.axhline(value, **_LOOP_BOUND_STYLE, label="MPC bound" if k == 0 else None)


def plot_disturbances(runs: Runs) -> Figure:
    """True disturbance accelerations against each run's estimate (Figs. 3.15 / 4.12).

    Left: translational (m/s²); right: rotational (rad/s²). Channels a run does not
    estimate show only the true value.
    """
    runs = _as_runs(runs)
    first = next(iter(runs.values()))
    fig = Figure(figsize=(10.0, 6.5), layout="constrained")
    grid = fig.subplots(3, 2, sharex=True)
    axes = list(grid.T.flat)
    for i, (ax, name) in enumerate(zip(axes, DISTURBANCE_NAMES, strict=True)):
        ax.plot(first.t, first.d_true[:, i], color="0.3", lw=1.0, label="true")
        for c, (label, res) in enumerate(runs.items()):
            est = res.d_est[:, i]
            if np.any(np.isfinite(est)):
                ax.plot(
                    res.t, est, color=f"C{c}", ls="--", lw=1.3, label=_label(label, "estimated")
                )
        ax.set_ylabel(_DISTURBANCE_LABELS[name])
    _title(fig, "Disturbances", runs)
    _finish(axes)
    grid[-1, 0].set_xlabel("time t (s)")
    return fig


def plot_trajectory(runs: Runs) -> Figure:
    """The flown 3-D path of each run and the reference path (Figs. 3.12 / 3.16 / 4.13)."""
    runs = _as_runs(runs)
    first = next(iter(runs.values()))
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    ax.plot(*first.ref_pos.T, **_REF_STYLE, label="reference")
    for label, res in runs.items():
        ax.plot(*res.x[:, 0:3].T, lw=1.3, label=_label(label, "actual"))
    ax.scatter(*first.x[0, 0:3], color="k", marker="o", s=15, label="start")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(loc="upper left", fontsize="small")
    _title(fig, "3-D trajectory", runs)
    return fig
