"""Figures drawn by worker processes: lazy figure sets, the same files as drawing them
here, and a worker that dies leaves nothing behind (Ctrl-C while they draw:
``test_hardening``)."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from functools import partial

import pytest

from quadmpc.adrc import LadrcResult
from quadmpc.io import simulate_scenario
from quadmpc.io.files import draw_figures
from quadmpc.io.scenario import load_scenario
from quadmpc.result import Figures
from quadmpc.simulation.result import FIGURE_STEMS

ENV = {**os.environ, "MPLBACKEND": "Agg"}


@pytest.fixture(scope="module")
def flight():
    return simulate_scenario(load_scenario("thesis-fig-4.13", duration=1))


def test_a_figure_set_draws_each_figure_when_first_looked_up():
    calls = []

    def draw(stem):
        calls.append(stem)
        return object()

    figs = Figures({stem: partial(draw, stem) for stem in ("a", "b")})
    assert list(figs) == ["a", "b"] and len(figs) == 2 and calls == []
    first = figs["b"]
    assert figs["b"] is first and calls == ["b"]
    with pytest.raises(KeyError):
        figs["c"]


def test_listing_a_flights_figures_imports_no_matplotlib():
    code = (
        "import sys, quadmpc\n"
        "sc = quadmpc.load_scenario('thesis-fig-3.9', {'duration': 0.2})\n"
        "r = quadmpc.simulate_scenario(sc)\n"
        "print(list(r.figures()), 'matplotlib' in sys.modules)\n"
        "r.figures()['positions']\n"
        "print('matplotlib' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=ENV, check=True
    ).stdout.split("\n")
    assert out[0] == f"{list(FIGURE_STEMS)} False"
    assert out[1] == "True"


def test_figure_sets_pickle_as_their_recipes_from_the_thinned_run(flight):
    figs = flight.figures()
    drawn = figs["positions"]
    again = pickle.loads(pickle.dumps(figs))  # the figure drawn here stays here
    assert list(again) == list(FIGURE_STEMS) and again._drawn == {}
    assert again["positions"] is not drawn
    assert again["positions"].axes[0].get_ylabel() == "x (m)"
    overlay = pickle.loads(pickle.dumps(type(flight).overlay({"a": flight})))
    assert [line.get_label() for line in overlay["positions"].axes[0].lines][1] == "a"


def test_a_long_flights_figures_carry_only_the_samples_drawn(monkeypatch):
    result = simulate_scenario(load_scenario("thesis-fig-3.9", duration=3, log={"rate": "plant"}))
    assert len(result.t) == 3001
    (x, *_) = [line.get_xdata() for line in result.figures()["positions"].axes[0].lines[1:]]
    assert len(x) == 3001  # under FIGURE_POINTS: every sample
    few = 1000
    monkeypatch.setattr("quadmpc.simulation.result.FIGURE_POINTS", few)
    figs = result.figures()
    overlay = type(result).overlay({"a": result, "b": result})
    size = len(pickle.dumps(figs))
    assert size < len(pickle.dumps(result)) / 2
    for fig in (figs["positions"], overlay["positions"]):
        lines = fig.axes[0].lines[1:]
        assert all(len(line.get_xdata()) <= few for line in lines)


def test_the_workers_write_the_figures_drawing_them_here_writes(flight, tmp_path):
    here = draw_figures(flight.figures(), tmp_path / "here", workers=1)
    apart = draw_figures(flight.figures(), tmp_path / "apart", workers=2)
    assert [p.name for p in apart] == [p.name for p in here]
    assert [p.name for p in here] == [f"{s}.{f}" for s in FIGURE_STEMS for f in ("png", "pdf")]
    for a, b in zip(here, apart, strict=True):
        if a.suffix == ".png":  # the PDFs carry their creation time
            assert a.read_bytes() == b.read_bytes(), a.name


def test_a_ladrc_experiments_figures_are_drawn_by_workers_too(tmp_path):
    result = simulate_scenario(load_scenario("thesis-fig-4.3"))
    assert isinstance(result, LadrcResult)
    written = draw_figures(result.figures(), tmp_path, workers=2)
    assert sorted(p.name for p in written) == sorted(
        f"{s}.{f}" for s in result.figures() for f in ("png", "pdf")
    )
    title = "Variants of " + result.name
    overlay = draw_figures(LadrcResult.overlay({"a": result}), tmp_path / "o", workers=2)
    assert [p.name for p in overlay] == ["outputs.png", "outputs.pdf"]
    assert LadrcResult.overlay({"a": result})["outputs"].axes[0].get_title() == title


def test_a_worker_that_dies_is_an_error_and_leaves_nothing_half_written(tmp_path):
    dying = Figures({"a": partial(os._exit, 3), "b": partial(os._exit, 3)})
    with pytest.raises(ChildProcessError, match="ended unexpectedly"):
        draw_figures(dying, tmp_path, workers=2)
    assert list(tmp_path.iterdir()) == []
