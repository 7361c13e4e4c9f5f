"""Thesis-style figures: the data drawn, the bounds, the labels, headless saving."""

import subprocess
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure

from quadmpc.control import input_limits
from quadmpc.io import simulate_scenario
from quadmpc.io.files import save_figures
from quadmpc.io.scenario import load_scenario
from quadmpc.model import Quadrotor
from quadmpc.simulation import SimResult
from quadmpc.simulation.figures import (
    attitude_commands,
    plot_disturbances,
    plot_inputs,
    plot_positions,
    plot_trajectory,
)

simulate = simulate_scenario


@pytest.fixture(scope="module")
def runs():
    eso = simulate(load_scenario("thesis-fig-4.13", duration=2))
    none = simulate(
        load_scenario("thesis-fig-4.13", duration=2, controller__estimator__kind="none")
    )
    return {"eso": eso, "none": none}


def _axis(fig, ylabel):
    (ax,) = [ax for ax in fig.axes if ax.get_ylabel() == ylabel]
    return ax


def _line(ax, label):
    (line,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
    return line


def test_positions_draw_the_run_and_its_reference(runs):
    res = runs["eso"]
    fig = plot_positions(res)
    axes = fig.axes
    assert [ax.get_ylabel() for ax in axes] == ["x (m)", "y (m)", "z (m)"]
    assert axes[-1].get_xlabel() == "time t (s)"
    for i, ax in enumerate(axes):
        np.testing.assert_array_equal(_line(ax, "actual").get_ydata(), res.x[:, i])
        np.testing.assert_array_equal(_line(ax, "reference").get_ydata(), res.ref_pos[:, i])
    assert "Fig. 4.13" in fig.get_suptitle()


def test_attitude_commands_come_from_the_loops(runs):
    res = runs["eso"]
    cmd = attitude_commands(res)
    # A logged reference is the target of the first predicted step, t + Ts.
    Ts = res.loop_info["theta"].Ts
    np.testing.assert_array_equal(cmd["theta"][0], res.loops["theta"]["t"] + Ts)
    np.testing.assert_array_equal(cmd["theta"][1], res.loops["theta"]["ref"][:, 0])
    assert set(cmd) == {"phi", "theta", "psi"}


def test_inputs_show_the_vehicle_limits(runs):
    res = runs["eso"]
    fig = plot_inputs(res)
    limits = input_limits(Quadrotor(res.params))
    ax_f = fig.axes[0]
    assert ax_f.get_ylabel() == "thrust F (N)"
    hlines = sorted(ln.get_ydata()[0] for ln in ax_f.get_lines() if ln.get_linestyle() == "--")
    np.testing.assert_allclose(hlines, limits["F"])
    np.testing.assert_array_equal(_line(ax_f, "actual").get_ydata(), res.U[:, 0])
    assert fig.axes[-1].get_ylabel().startswith("rotor commands")
    assert len([ln for ln in fig.axes[-1].get_lines() if ln.get_label() in ("w1", "w4")]) == 2


def test_disturbances_true_against_estimated(runs):
    res = runs["eso"]
    fig = plot_disturbances(res)
    ax_z = _axis(fig, "z accel. (m/s²)")
    np.testing.assert_array_equal(_line(ax_z, "estimated").get_ydata(), res.d_est[:, 2])
    np.testing.assert_array_equal(_line(ax_z, "true").get_ydata(), res.d_true[:, 2])
    for ylabel in ("roll accel. αx (rad/s²)", "pitch accel. αy (rad/s²)", "yaw accel. αz (rad/s²)"):
        assert len(_axis(fig, ylabel).get_lines()) == 2
    # x and y are not estimated by the thesis' four ESOs: only the true value is drawn.
    for ylabel in ("x accel. (m/s²)", "y accel. (m/s²)"):
        assert [ln.get_label() for ln in _axis(fig, ylabel).get_lines()] == ["true"]


def test_trajectory_is_3d(runs):
    fig = plot_trajectory(runs["eso"])
    (ax,) = fig.axes
    assert ax.name == "3d"
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("x (m)", "y (m)", "z (m)")


def test_overlay_has_one_line_per_variant(runs):
    figs = SimResult.overlay(runs)
    assert set(figs) == {"positions", "angles", "inputs", "disturbances", "trajectory"}
    ax_x = figs["positions"].axes[0]
    assert [ln.get_label() for ln in ax_x.get_lines()] == ["reference", "eso", "none"]
    # Only the ESO variant has estimates to draw.
    ax_z = _axis(figs["disturbances"], "z accel. (m/s²)")
    assert [ln.get_label() for ln in ax_z.get_lines()] == ["true", "eso"]


def test_ladrc_figures(tmp_path):
    single = simulate(load_scenario("thesis-fig-4.6", overrides={"params.t_end": 12.0}))
    assert set(single.figures()) == {"outputs", "disturbances"}
    family = simulate(load_scenario("ladrc-robustness", overrides={"params.discrete": True}))
    (fig,) = family.figures().values()
    assert len(fig.axes[0].get_lines()) == 1 + len(family.runs)
    overlay = type(single).overlay({"a": single, "b": single})["outputs"]
    assert [ln.get_label() for ln in overlay.axes[0].get_lines()][1:] == ["a", "b"]


def test_save_figures_writes_png_and_pdf(runs, tmp_path):
    fig = plot_positions(runs["eso"])
    assert isinstance(fig, Figure)
    paths = save_figures({"positions": fig}, tmp_path)
    assert [p.name for p in paths] == ["positions.png", "positions.pdf"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert paths[1].read_bytes()[:5] == b"%PDF-"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["positions.pdf", "positions.png"]


def test_figures_are_compressed_at_their_own_level_leaving_the_users_settings(
    runs, tmp_path, monkeypatch
):
    import matplotlib
    from PIL import Image

    from quadmpc.io import files

    fig = plot_positions(runs["eso"])
    sizes = {}
    with matplotlib.rc_context({"pdf.compression": 9}):
        for level in (0, 3):
            monkeypatch.setattr(files, "FIGURE_COMPRESSION", level)
            png, pdf = save_figures({"positions": fig}, tmp_path / str(level))
            sizes[level] = (png.stat().st_size, pdf.stat().st_size)
            with Image.open(png) as image:
                assert image.size == (1125, 975)  # 7.5 x 6.5 in at 150 dpi
        assert matplotlib.rcParams["pdf.compression"] == 9
    assert sizes[0][0] > 2 * sizes[3][0] and sizes[0][1] > 2 * sizes[3][1]


def test_importing_plots_leaves_pyplot_and_the_backend_alone():
    # Read the raw rcParams entry: matplotlib.get_backend() itself imports pyplot.
    code = (
        "import matplotlib, sys; raw = lambda: dict.__getitem__(matplotlib.rcParams, 'backend'); "
        "before = raw(); import quadmpc.simulation.figures; "
        "print('matplotlib.pyplot' in sys.modules, raw() == before)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True"]
