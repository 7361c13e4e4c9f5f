"""Thesis-style figures of the Chapter 4 LADRC experiments (Figs. 4.3/4.4, 4.6/4.7).

The functions build :class:`matplotlib.figure.Figure` objects directly (no pyplot, no
display), so they work headless.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from matplotlib.figure import Figure

if TYPE_CHECKING:
    from quadmpc.adrc.experiments import LadrcRun


def plot_outputs(result: LadrcRun) -> Figure:
    """Thesis-style Fig. 4.3/4.6: reference, output and estimated output; applied input."""
    fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    ax_y, ax_u = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    ax_y.plot(result.t, result.r, "k--", lw=1.0, label="reference r")
    ax_y.plot(result.t, result.y, lw=1.5, label="output y")
    ax_y.plot(result.t, result.y_hat, ":", lw=1.5, label="estimate ŷ = x̂₁")
    ax_y.set_ylabel("output (process units)")
    ax_y.set_title(result.name)
    ax_y.legend(loc="lower right")
    ax_y.grid(True, alpha=0.3)
    ax_u.plot(result.t, result.u, lw=1.0, color="C2")
    ax_u.set_ylabel("input u")
    ax_u.set_xlabel("time t (s)")
    ax_u.grid(True, alpha=0.3)
    return fig


def plot_disturbances(result: LadrcRun) -> Figure:
    """Thesis-style Fig. 4.4/4.7: actual and estimated disturbance (units of ÿ)."""
    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = fig.subplots()
    ax.plot(result.t, result.d / result.process.T**2, "k--", lw=1.0, label="input disturbance d/T²")
    ax.plot(result.t, result.f, lw=1.5, label="total disturbance f")
    ax.plot(result.t, result.f_hat, ":", lw=1.5, label="estimate f̂ = x̂₃")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("disturbance (process units/s²)")
    ax.set_title(result.name)
    ax.legend(loc="lower right")
    ax.grid(True, alpha=0.3)
    return fig


def plot_robustness(
    results: Sequence[LadrcRun], title: str = "Fixed LADRC, varied process parameters"
) -> Figure:
    """Step and disturbance responses of a :func:`robustness_family`, overlaid."""
    fig = Figure(figsize=(7.0, 4.5), layout="constrained")
    ax = fig.subplots()
    if results:
        ax.plot(results[0].t, results[0].r, "k--", lw=1.0, label="reference r")
    for res in results:
        ax.plot(res.t, res.y, lw=1.3, label=res.name)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("output y (process units)")
    ax.set_title(title)
    ax.legend(loc="lower right")
    ax.grid(True, alpha=0.3)
    return fig
