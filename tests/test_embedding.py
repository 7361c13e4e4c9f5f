"""The embedding contract: controllers built without a scenario, reset from the full state,
called at a compatible period (or refused), bounded logs; the object-level simulator; the
example that embeds a controller in a quaternion plant (examples/embed_quaternion_plant.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import quadmpc
from quadmpc.control import CHANNELS, Controller, ControllerSettings, build_controller
from quadmpc.errors import TimingError
from quadmpc.references import make_reference, state_on_reference
from quadmpc.simulation import Plant, make_disturbance, simulate

THESIS = quadmpc.QuadParams.preset("thesis")


def _circle(**kw):
    return make_reference("circle", center=[0, 0, 1], radius=1.5, period=20.0, **kw)


def test_object_level_simulation_equals_the_scenario_it_mirrors():
    # The thesis preset flies the thesis' formulation: no reference preview.
    settings = ControllerSettings.thesis("siso", estimator="eso", channels=CHANNELS, preview=False)
    controller = build_controller(THESIS, settings)
    assert isinstance(controller, Controller)
    result = simulate(
        Plant(THESIS),
        controller,
        _circle(),
        duration=10.0,
        disturbances=[make_disturbance("random-wind")],
        seed=1,
    )
    scenario = quadmpc.load_scenario(
        "thesis-fig-4.13", {"duration": 10.0, "controller.estimator.channels": list(CHANNELS)}
    )
    again = quadmpc.simulate_scenario(scenario)
    np.testing.assert_array_equal(result.x, again.x)
    assert result.metrics["rmse_position"] == again.metrics["rmse_position"]


def test_the_one_liner_builds_the_thesis_controller_for_any_vehicle():
    for name in quadmpc.QuadParams.presets():
        ctrl = build_controller(quadmpc.QuadParams.preset(name))
        assert set(ctrl.loops) == {"x", "y", "theta", "phi", "psi", "z"}
        assert ctrl.base_period == pytest.approx(0.1)


def test_reset_starts_the_estimators_from_the_full_state():
    """Entering the circle at full speed: the ESOs start at the measured rates, not at rest."""
    ref = _circle(climb_time=0.0, entry_time=0.0)
    s = ref.sample(0.0)
    x0 = np.zeros(12)
    x0[0:3], x0[3:6] = s.pos[0], s.vel[0]
    ctrl = build_controller(
        THESIS, ControllerSettings.thesis("siso", estimator="eso", channels=CHANNELS)
    )
    ctrl.reset(x0, 0.0)
    bank = ctrl.estimator._bank.estimate.reshape(-1, 3)
    np.testing.assert_allclose(bank[:, 1], x0[[3, 4, 5, 9, 10, 11]])  # velocities and rates


def test_an_incompatible_call_period_is_refused():
    ctrl = build_controller(THESIS, ControllerSettings.thesis("siso", estimator="eso"))
    ref = _circle()
    x0 = np.zeros(12)
    x0[0:3] = ref.initial_position
    ctrl.reset(x0, 0.0)
    ctrl.update(0.0, x0, ref)
    ctrl.update(0.005, x0, ref)  # a divisor of the 0.01 s base period is fine
    with pytest.raises(TimingError, match="call update\\(\\) at every multiple"):
        ctrl.update(0.0225, x0, ref)  # the 0.01 s ESO tick at 0.02 s was missed


def _hover_start(ref):
    x0 = np.zeros(12)
    x0[0:3] = ref.initial_position
    return x0


def test_a_missed_loop_tick_is_refused_after_calls_between_ticks():
    # Without an observer the base period is the inner loops' 0.1 s: calls at its
    # divisors solve nothing, a call past the tick at 0.2 s is refused.
    ctrl = build_controller(THESIS, ControllerSettings.thesis("siso", estimator="none"))
    ref = _circle()
    x0 = _hover_start(ref)
    ctrl.reset(x0, 0.0)
    for t in (0.0, 0.05, 0.1, 0.15):
        ctrl.update(t, x0, ref)
    assert ctrl.loops["theta"].log.total == 2  # at 0 and 0.1 s only
    with pytest.raises(TimingError, match=r"loop 'theta' .* was due at t = 0\.2 s"):
        ctrl.update(0.25, x0, ref)


def test_a_reset_controller_solves_at_its_new_start_whatever_it_flew_before():
    ctrl = build_controller(THESIS, ControllerSettings.thesis("siso", estimator="eso"))
    ref = _circle()
    x0 = _hover_start(ref)
    ctrl.reset(x0, 0.0)
    for j in range(30):  # to 0.29 s: no loop is due again before 0.3 s
        ctrl.update(0.01 * j, x0, ref)
    ctrl.reset(x0, 0.0)
    ctrl.update(0.0, x0, ref)
    assert {name: loop.log.total for name, loop in ctrl.loops.items()} == dict.fromkeys(
        ctrl.loops, 1
    )


@pytest.mark.parametrize(("limit", "kept"), [(None, 40), (0, 0), (7, 7)])
def test_log_limit_bounds_the_per_solve_log(limit, kept):
    ctrl = build_controller(THESIS, ControllerSettings.thesis("siso", log_limit=limit))
    ref = _circle()
    x0 = np.zeros(12)
    x0[0:3] = ref.initial_position
    ctrl.reset(x0, 0.0)
    for j in range(40):
        ctrl.update(0.1 * j, x0, ref)
    log = ctrl.logs()["theta"]
    assert len(log["t"]) == kept
    if kept:
        np.testing.assert_allclose(log["t"], 0.1 * np.arange(40 - kept, 40))  # the latest ones
    assert ctrl.loops["theta"].log.total == 40


# -- the embedding example: quadmpc's controller in another simulator's loop ---------------
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "embed_quaternion_plant.py"


@pytest.fixture(scope="module")
def example():
    spec = importlib.util.spec_from_file_location("embed_quaternion_plant", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_the_example_flies_fig_4_13_as_the_builtin_simulator(example):
    """The controller of thesis-fig-4.13-preview, built without a scenario, in the example's
    quaternion plant from its own 100 Hz loop, under the same wind (climb, entry and a
    quarter turn)."""
    duration = 15.0
    flight = example.fly(duration)
    # Logged at every plant step, as the example logs its own 1 ms plant steps.
    scenario = quadmpc.load_scenario(
        "thesis-fig-4.13-preview", {"duration": duration, "log.rate": "plant"}
    )
    builtin = quadmpc.simulate_scenario(scenario)
    assert builtin.termination is quadmpc.Termination.COMPLETED
    np.testing.assert_allclose(flight.t, builtin.t)
    assert flight.rmse == pytest.approx(builtin.metrics["rmse_position"], rel=0.10)


@pytest.mark.slow
def test_starting_on_the_circle_at_speed_gives_no_start_up_transient(example):
    """On the circle at full speed from t = 0, in still air (the wind's error would hide a
    transient): the largest error of the start-up (the first half-turn, 10 s) stays within
    the steady tracking error of the loops on the circle (the next half-turn).

    Started on the circle, the error grows from 0 to the loops' steady lag (1.80 cm) and
    overshoots it by 0.2 % (measured: 1.8008 cm at 5.5 s against 1.7974 cm over 10–20 s)
    before it settles, hence the 1 % tolerance; started level and not turning (position and
    velocity alone on the circle) it peaks at 3.13 cm, 74 % above the steady error."""
    reference = example.fig_4_13_circle(on_circle=True)
    on = state_on_reference(reference, 0.0, THESIS)

    def start_and_steady(x0):
        error = example.fly(20.0, reference=reference, x0=x0, disturbances=()).error
        return error[:10001].max(), error[10001:].max()

    start, steady = start_and_steady(on)
    assert 0.0 < start <= 1.01 * steady
    level = on.copy()
    level[6:] = 0.0  # on the circle at speed, but level and not turning
    start, steady = start_and_steady(level)
    assert start > 1.5 * steady


def test_the_example_loop_refuses_an_incompatible_call_period(example):
    with pytest.raises(TimingError, match="call update\\(\\) at every multiple"):
        example.fly(0.1, call_period=0.025)  # misses the ESOs' 0.01 s ticks


def test_the_example_runs_from_the_command_line(example, capsys):
    flight = example.main(["--duration", "0.2", "--on-circle"])
    assert flight.t[-1] == pytest.approx(0.2)
    assert "quaternion plant, mpc, 0.2 s: RMSE" in capsys.readouterr().out
