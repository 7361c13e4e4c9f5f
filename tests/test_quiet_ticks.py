"""Quiet ticks run together: where the controller would only advance its observers, the
simulator advances the plant over those ticks in one call and the observers in one
(:class:`~quadmpc.control.base.Observing`). The flight must be the one ticked one at a time,
bit for bit, whatever ends it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quadmpc
from quadmpc.control import ControllerSettings, build_controller
from quadmpc.control.base import Health, Observing
from quadmpc.model import MotorFault
from quadmpc.result import Termination
from quadmpc.simulation import Plant, simulate
from quadmpc.simulation import simulator as simulator_module

THESIS = quadmpc.QuadParams.preset("thesis")


def _tick_by_tick(monkeypatch):
    """Make every plant refuse to merge steps: the simulator then ticks one at a time."""
    monkeypatch.setattr(Plant, "merges_steps", property(lambda self: False))


def _flight(scenario, *, disturbances=None, progress=None):
    """A scenario's flight, or the same with other disturbances (ideal sensors)."""
    if disturbances is None:
        return scenario.run(progress)
    ref = scenario.make_reference()
    return simulate(
        scenario.make_plant(),
        scenario.make_controller(),
        ref,
        duration=scenario.duration,
        dt=scenario.plant.dt,
        disturbances=disturbances,
        x0=scenario.initial_state(ref),
        seed=scenario.seed,
    )


def _same(a, b):
    """Every logged column, every loop log but its timings, termination and message."""
    assert (a.termination, a.message) == (b.termination, b.message)
    ca, cb = a.columns(), b.columns()
    assert ca.keys() == cb.keys()
    for key in ca:
        np.testing.assert_array_equal(ca[key], cb[key], err_msg=key, strict=True)
    assert a.loops.keys() == b.loops.keys()
    for name in a.loops:
        for key, values in a.loops[name].items():
            if key != "solve_time":
                np.testing.assert_array_equal(values, b.loops[name][key], err_msg=key)


@pytest.fixture(scope="module")
def circle():
    # 12 s: past the first window of the full-rate buffers (10 s at 1 kHz)
    return quadmpc.load_scenario("thesis-fig-4.13", {"duration": 12.0})


def test_the_thesis_eso_controller_runs_its_quiet_ticks_together(circle, monkeypatch):
    controller = circle.make_controller()
    assert isinstance(controller, Observing) and circle.make_plant().merges_steps
    calls = []
    real = type(controller).observe

    def observe(self, times, states, accel_out):
        calls.append(len(times))
        return real(self, times, states, accel_out)

    monkeypatch.setattr(type(controller), "observe", observe)
    _flight(circle)
    # the observers tick at 100 Hz, the loops at 10 Hz: nine quiet ticks after each solve
    assert calls == [9] * 120


@pytest.mark.parametrize("name", ["thesis-fig-4.13", "noisy-circle", "dryden-circle"])
def test_quiet_ticks_together_are_the_flight_ticked_one_at_a_time(name, monkeypatch):
    # ideal sensors; sensors with their own rates, delays and noise; turbulence
    scenario = quadmpc.load_scenario(name, {"duration": 12.0})
    seen: dict[str, list[float]] = {"together": [], "one": []}
    together = _flight(scenario, progress=seen["together"].append)
    _tick_by_tick(monkeypatch)
    one = _flight(scenario, progress=seen["one"].append)
    _same(together, one)
    assert seen["together"] == seen["one"] and len(seen["one"]) > 100
    assert together.metrics["rmse_position"] == one.metrics["rmse_position"]


def test_a_flight_that_leaves_the_envelope_between_two_solves_ends_the_same(monkeypatch):
    # a tilt limit the circle's entry exceeds; the first excess falls on a quiet tick
    scenario = quadmpc.load_scenario(
        "thesis-fig-4.13", {"duration": 12.0, "plant.max_tilt": "2 deg"}
    )
    together = _flight(scenario)
    assert together.termination is Termination.DIVERGED
    assert round(together.t[-1] * 100) % 10 != 0  # between two loop ticks (10 Hz)
    _tick_by_tick(monkeypatch)
    _same(together, _flight(scenario))


class _NaNFrom:
    """No disturbance, then NaN from ``t0`` on: the plant's state stops being finite."""

    def __init__(self, t0: float) -> None:
        self.t0 = t0

    def sample(self, t, rng):
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, 6))
        out[t >= self.t0] = np.nan
        return out


@pytest.mark.parametrize("t0", [2.0345, 2.02999, 1.99999])
def test_a_plant_state_that_stops_being_finite_between_two_solves_ends_the_same(monkeypatch, t0):
    # mid-tick and at the first step of a quiet tick, at the first step of a loop tick
    scenario = quadmpc.load_scenario("thesis-fig-4.13", {"duration": 4.0})
    together = _flight(scenario, disturbances=[_NaNFrom(t0)])
    assert together.termination is Termination.NON_FINITE
    _tick_by_tick(monkeypatch)
    _same(together, _flight(scenario, disturbances=[_NaNFrom(t0)]))


def test_an_observer_that_raises_on_a_quiet_tick_ends_the_run_as_a_controller_error(circle):
    controller = circle.make_controller()

    def observe(times, states, accel_out):
        raise RuntimeError("a bug")

    controller.observe = observe  # type: ignore[method-assign]
    result = simulate(
        circle.make_plant(), controller, circle.make_reference(), duration=2.0, seed=1
    )
    assert result.termination is Termination.CONTROLLER_ERROR
    assert result.message == "controller raised at t = 0.010 s: RuntimeError: a bug"


def test_until_when_a_controller_is_quiet():
    settings = ControllerSettings.thesis("siso", estimator="eso")
    controller = build_controller(THESIS, settings)
    ref = quadmpc.load_scenario("thesis-fig-4.13").make_reference()
    x0 = np.zeros(12)
    x0[0:3] = ref.initial_position
    controller.reset(x0, 0.0)
    assert controller.quiet_until() == -np.inf  # before the first update: not known
    controller.update(0.0, x0, ref)  # every loop solves at 0: the next at 0.1 s
    assert 0.09 < controller.quiet_until() < 0.1
    for t in np.arange(1, 10) * 0.01:  # quiet: observers only
        controller.update(t, x0, ref)
        assert 0.09 < controller.quiet_until() < 0.1
    controller.update(0.1, x0, ref)  # the inner loops' tick; the outer loops' at 0.3 s
    assert 0.19 < controller.quiet_until() < 0.2
    lagged = build_controller(THESIS.replace(motor_time_constant=0.02), settings)
    lagged.reset(x0, 0.0)
    lagged.update(0.0, x0, ref)
    assert lagged.quiet_until() == -np.inf  # its rotor model's input changes at every tick
    busy = build_controller(THESIS, ControllerSettings.thesis("siso", estimator="none"))
    busy.reset(x0, 0.0)
    busy.update(0.0, x0, ref)
    assert busy.quiet_until() == -np.inf  # its inner loops tick at every base tick (0.1 s)


def test_which_plants_merge_steps_and_that_merging_is_exact():
    assert Plant(THESIS).merges_steps
    assert not Plant(THESIS, [MotorFault(rotor=1, efficiency=0.5, t0=1.0)]).merges_steps
    assert not Plant(THESIS.replace(motor_time_constant=0.02)).merges_steps
    assert not Plant(THESIS.replace(motor_delay=0.002)).merges_steps
    plant = Plant(THESIS)
    w0 = plant.start(0.001)
    x0 = np.zeros(12)
    x0[6:9] = 0.1, -0.05, 0.3
    rng = np.random.default_rng(3)
    d = rng.normal(size=(30, 6))
    w_cmd = np.clip(w0 + rng.normal(scale=0.05, size=4), 0.0, 1.0)
    x_one, w_one, U_one = np.empty((30, 12)), np.empty((30, 4)), np.empty((30, 4))
    assert plant.advance(0.0, x0, w0, w_cmd, d, 0.001, x_one, w_one, U_one) == 30
    x_two, w_two, U_two = np.empty((30, 12)), np.empty((30, 4)), np.empty((30, 4))
    plant.advance(0.0, x0, w0, w_cmd, d[:13], 0.001, x_two[:13], w_two[:13], U_two[:13])
    plant.advance(
        0.013, x_two[12], w_two[12], w_cmd, d[13:], 0.001, x_two[13:], w_two[13:], U_two[13:]
    )
    for a, b in ((x_one, x_two), (w_one, w_two), (U_one, U_two)):
        np.testing.assert_array_equal(a, b)


def test_a_controller_that_is_not_observing_is_ticked_one_at_a_time(monkeypatch):
    # a baseline on the thesis circle: a plant whose steps merge, but no quiet ticks to ask for
    calls = []
    monkeypatch.setattr(simulator_module, "_first_outside", lambda *a: calls.append(a))
    scenario = quadmpc.load_scenario(
        "thesis-fig-4.13", {"duration": 1.0, "controller.architecture": "pid"}
    )
    assert not isinstance(scenario.make_controller(), Observing)
    assert scenario.make_plant().merges_steps
    assert _flight(scenario).termination is Termination.COMPLETED
    assert calls == []


def test_a_controller_quiet_far_ahead_runs_only_the_ticks_that_fit_the_run(monkeypatch):
    # a quiet time beyond the run (a controller whose loops never tick) ends at the run's end
    scenario = quadmpc.load_scenario("thesis-fig-4.13", {"duration": 0.5})
    seen = []
    real = type(scenario.make_controller()).observe

    def observe(self, times, states, accel_out):
        seen.append(times.copy())
        return real(self, times, states, accel_out)

    monkeypatch.setattr(type(scenario.make_controller()), "quiet_until", lambda self: np.inf)
    monkeypatch.setattr(type(scenario.make_controller()), "observe", observe)
    result = _flight(scenario)
    assert result.termination is Termination.COMPLETED and result.t[-1] == pytest.approx(0.5)
    np.testing.assert_array_equal(np.concatenate(seen), np.arange(10, 500, 10) * 0.001)


def test_ticks_are_not_run_together_while_the_controller_flies_to_a_target(circle, monkeypatch):
    # the envelope then measures the distance to the controller's target, tick by tick
    calls = []
    monkeypatch.setattr(simulator_module, "_first_outside", lambda *a: calls.append(a))
    target = Health("degraded", "a test", np.array([0.0, 0.0, 1.0]))
    monkeypatch.setattr(type(circle.make_controller()), "health", property(lambda self: target))
    scenario = quadmpc.load_scenario("thesis-fig-4.13", {"duration": 1.0})
    result = _flight(scenario)
    assert result.termination is Termination.DEGRADED and calls == []


@settings(max_examples=300, deadline=None)
@given(
    k=st.integers(0, 10**7),
    per_tick=st.integers(1, 100),
    dt=st.sampled_from([1e-3, 5e-4, 1e-4, 2e-3, 0.01, 1 / 3000]),
    ahead=st.floats(-1.0, 1e4, allow_nan=False),
    fit=st.integers(0, 300),
)
def test_the_quiet_ticks_counted_are_the_tick_times_before_the_quiet_time(
    k, per_tick, dt, ahead, fit
):
    """The count of ticks run together is that of the tick times, computed as the simulator
    computes them, before the controller's quiet time (numpy's sorted search of them all)."""
    until = (k + per_tick * ahead) * dt
    times = (k + per_tick * np.arange(fit)) * dt
    want = int(np.searchsorted(times, until))
    assert simulator_module._ticks_before(k, per_tick, dt, until, fit) == want
    # at a quiet time that is a tick time itself, that tick is not before it
    if fit:
        j = fit // 2
        assert simulator_module._ticks_before(k, per_tick, dt, times[j], fit) == int(
            np.searchsorted(times, times[j])
        )
