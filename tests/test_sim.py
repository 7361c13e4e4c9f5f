"""Closed-loop simulation of the quadrotor presets and the architectures (issue 5)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quadmpc
from quadmpc.control import input_limits
from quadmpc.errors import TimingError
from quadmpc.model.dynamics import Quadrotor
from quadmpc.result import Termination

QUAD_PRESETS = [s["name"] for s in quadmpc.list_scenarios() if s["name"] != "ladrc-robustness"]
QUAD_PRESETS = [n for n in QUAD_PRESETS if quadmpc.load_scenario(n).kind == "quadrotor"]
ALL_AXES = ["x", "y", "z", "phi", "theta", "psi"]


@pytest.fixture(scope="module")
def preset_runs(preset_results):
    return preset_results  # flown once per session (tests/conftest.py)


def test_every_thesis_figure_has_a_preset():
    figures = {"3.6", "3.7", "3.9", "3.10", "3.11", "3.12", "3.14", "3.15", "3.16"}
    figures |= {"4.11", "4.12", "4.13"}
    assert {f"thesis-fig-{f}" for f in figures} <= set(QUAD_PRESETS)
    assert "crazyflie-circle" in QUAD_PRESETS


@pytest.mark.parametrize("name", QUAD_PRESETS)
def test_preset_runs_within_bounds(preset_scenarios, preset_runs, name):
    r, sc = preset_runs[name], preset_scenarios[name]
    m = r.metrics
    assert r.termination is Termination.COMPLETED, r.message
    assert r.t[-1] == pytest.approx(sc.duration)
    # Rotor commands never leave their limits; body inputs stay inside the vehicle authority.
    p = r.params
    assert np.all(r.w >= p.w_min - 1e-12) and np.all(r.w <= p.w_max + 1e-12)
    assert m["violation_rotor"] == 0.0
    limits = input_limits(Quadrotor(p))
    for i, name_u in enumerate(("F", "tau_x", "tau_y", "tau_z")):
        lo, hi = limits[name_u]
        assert np.all(r.U[:, i] >= lo - 1e-9) and np.all(r.U[:, i] <= hi + 1e-9)
    violations = {k: v for k, v in m.items() if k.startswith("violation_")}
    assert violations  # state-bound violations are reported
    if not sc.disturbances:
        assert max(violations.values()) == 0.0
        assert m["fallbacks_total"] == 0


@pytest.mark.parametrize("name", ["thesis-fig-3.6", "thesis-fig-3.9"])
def test_step_presets_reach_setpoint(preset_scenarios, preset_runs, name):
    r = preset_runs[name]
    target = np.asarray(preset_scenarios[name].reference["target"])
    err = np.abs(r.x[-1, 0:3] - target)
    assert np.all(err < 0.01 * np.abs(target)), err
    m = r.metrics
    for ax in "xyz":
        assert np.isfinite(m[f"settling_time_{ax}"])
        assert m[f"overshoot_pct_{ax}"] < 20.0


def _hold_with_constant_disturbance(arch, estimator, channels=ALL_AXES):
    over = {
        # The thesis' cascade yaw weight (0.01) makes yaw settle over minutes; a firmer one
        # lets the 90 s run show the steady state (the offset-free property is weight-free).
        **({"controller.loops.inner.Q": [50, 150, 150, 10]} if arch == "cascade" else {}),
        "reference": {"kind": "step", "start": [0, 0, 1], "target": [0, 0, 1], "time": 1.0},
        "duration": 90.0,
        "disturbances": [{"kind": "constant", "value": [0.3, -0.2, -0.4, 0.05, -0.05, 0.1]}],
        "controller.architecture": arch,
        "controller.estimator.kind": estimator,
        "controller.estimator.channels": channels,
    }
    r = quadmpc.simulate_scenario(quadmpc.load_scenario("thesis-fig-3.9", over))
    assert r.termination is Termination.COMPLETED
    tail = r.t > r.t[-1] - 2.0
    pos_err = np.max(np.abs(r.x[tail, 0:3] - [0, 0, 1]), axis=0)
    yaw_err = np.degrees(np.max(np.abs(r.x[tail, 8])))
    return pos_err, yaw_err


@pytest.mark.parametrize("arch", ["siso", "cascade"])
@pytest.mark.parametrize("estimator", ["eso", "luenberger"])
def test_offset_free_under_constant_disturbance(arch, estimator):
    pos_err, yaw_err = _hold_with_constant_disturbance(arch, estimator)
    assert np.all(pos_err < 1e-3), pos_err
    assert yaw_err < 0.05


@pytest.mark.parametrize("arch", ["siso", "cascade"])
def test_offset_without_estimator(arch):
    pos_err, yaw_err = _hold_with_constant_disturbance(arch, "none")
    assert np.all(pos_err[:2] > 0.05) and pos_err[2] > 5e-3, pos_err
    assert yaw_err > 0.2  # ten times the offset-free bound at least


def test_thesis_channels_only_leave_xy_offset():
    pos_err, yaw_err = _hold_with_constant_disturbance("siso", "eso", ["z", "phi", "theta", "psi"])
    assert pos_err[2] < 1e-3 and yaw_err < 0.05
    assert np.all(pos_err[:2] > 0.05)


def test_circle_in_wind_all_axes_eso_halves_rmse(preset_runs):
    # With preview: without it the loops' lag dominates the RMSE (docs/conformance.md
    # measures the wind's share against the calm flight instead).
    base = preset_runs["thesis-fig-4.13-preview"]
    none = quadmpc.simulate_scenario(
        quadmpc.load_scenario("thesis-fig-4.13-preview", {"controller.estimator.kind": "none"})
    )
    all_axes = quadmpc.simulate_scenario(
        quadmpc.load_scenario(
            "thesis-fig-4.13-preview", {"controller.estimator.channels": ALL_AXES}
        )
    )
    rmse = {
        "none": none.metrics["rmse_position"],
        "eso4": base.metrics["rmse_position"],
        "eso6": all_axes.metrics["rmse_position"],
    }
    assert rmse["eso6"] <= 0.5 * rmse["none"], rmse
    # The same wind was applied to every variant (each logged at its controller's base
    # rate: compare at the times both logged).
    at = np.searchsorted(all_axes.t, none.t)
    np.testing.assert_array_equal(all_axes.t[at], none.t)
    np.testing.assert_array_equal(none.d_true, all_axes.d_true[at])


def test_loop_timing_exact_over_100_s():
    sc = quadmpc.load_scenario(
        "thesis-fig-4.13",
        {"duration": 100.0, "disturbances": [], "controller.estimator.kind": "none"},
    )
    ctrl = sc.make_controller()
    ref = sc.make_reference()
    x = np.zeros(12)
    x[0:3] = ref.initial_position
    ctrl.reset(x, 0.0)
    n = round(100.0 / ctrl.base_period)
    for j in range(n):
        ctrl.update(j * ctrl.base_period, x, ref)  # the measured state is irrelevant here
    for name, loop in ctrl.loops.items():
        ticks = loop.log.arrays()["t"]
        Ts = loop.settings.Ts
        # Ticks at k·Ts for every k·Ts in [0, 100): round(100/Ts) when Ts divides 100.
        assert len(ticks) == math.ceil(100.0 / Ts - 1e-9), name
        np.testing.assert_allclose(ticks, Ts * np.arange(len(ticks)), atol=1e-9)


def test_hand_written_loop_equals_simulate():
    sc = quadmpc.load_scenario("thesis-fig-4.13", {"duration": 3.0, "log.rate": "plant"})
    r = quadmpc.simulate_scenario(sc)
    quad = Quadrotor(sc.vehicle.params())
    ctrl = sc.make_controller()
    ref = sc.make_reference()
    x = r.x[0].copy()
    ctrl.reset(x, 0.0)
    dt = sc.plant.dt
    per_tick = round(ctrl.base_period / dt)
    for k in range(len(r.t) - 1):
        if k % per_tick == 0:
            cmd = ctrl.update(k * dt, x, ref)
        x = quad.step(x, cmd.w, dt, r.d_true[k])
    np.testing.assert_allclose(x, r.x[-1], rtol=0, atol=1e-9)


def test_divergence_stops_with_reason_and_partial_log():
    # A vehicle far heavier than its model cannot hold altitude and falls away.
    sc = quadmpc.load_scenario(
        "thesis-fig-3.9",
        {
            "plant.max_distance": 3.0,
            "disturbances": [{"kind": "constant", "value": [0, 0, -30, 0, 0, 0]}],
        },
    )
    r = quadmpc.simulate_scenario(sc)
    assert r.termination is Termination.DIVERGED
    assert "diverged at t" in r.message
    assert r.t[-1] < sc.duration
    assert len(r.t) == len(r.x) == len(r.U)
    assert np.linalg.norm(r.x[-1, 0:3]) > 3.0
    assert r.metrics["termination"] == "diverged"


def test_timing_errors_are_config_errors():
    with pytest.raises(quadmpc.errors.ConfigError, match="integer multiple"):
        quadmpc.simulate_scenario(quadmpc.load_scenario("thesis-fig-3.9", {"plant.dt": 0.0007}))


def test_to_pandas_columns():
    r = quadmpc.simulate_scenario(quadmpc.load_scenario("thesis-fig-4.13", {"duration": 0.5}))
    df = r.to_pandas()
    assert len(df) == len(r.t)
    np.testing.assert_array_equal(df["z"].to_numpy(), r.x[:, 2])
    assert {"F", "w1", "d_az", "dhat_az", "ref_x", "ref_psi"} <= set(df.columns)


def test_controller_called_too_rarely_is_refused_or_counts_skipped_ticks():
    sc = quadmpc.load_scenario("thesis-fig-4.13")
    ctrl = sc.make_controller()
    ref = sc.make_reference()
    x = np.zeros(12)
    x[0:3] = ref.initial_position
    ctrl.reset(x, 0.0)
    ctrl.update(0.0, x, ref)
    with pytest.raises(TimingError, match=r"eso estimator \(period 0.01 s\) was due at t = 0.01"):
        ctrl.update(0.1, x, ref)  # every 0.1 s, while the ESOs want 0.01 s
    lenient = quadmpc.build_controller(
        sc.vehicle.params(), sc.controller.settings().replace(timing="lenient")
    )
    lenient.reset(x, 0.0)
    for j in range(10):
        lenient.update(0.1 * j, x, ref)
    assert lenient.skipped_ticks == 9 * 9
    ctrl.reset(x, 0.0)
    for j in range(100):
        ctrl.update(0.01 * j, x, ref)
    assert ctrl.skipped_ticks == 0


def test_luenberger_channels_select_disturbance_directions():
    sc = quadmpc.load_scenario(
        "thesis-fig-3.16",
        {
            "duration": 3.0,
            "controller.architecture": "cascade",
            "controller.estimator.channels": ["z"],
        },
    )
    r = quadmpc.simulate_scenario(sc)
    finite = np.isfinite(r.d_est[-1])
    np.testing.assert_array_equal(finite, [False, False, True, False, False, False])


@pytest.mark.parametrize("estimator", ["none", "eso", "luenberger"])
def test_nonfinite_measurement_gives_safe_command(estimator):
    sc = quadmpc.load_scenario("thesis-fig-4.13", {"controller.estimator.kind": estimator})
    ctrl = sc.make_controller()
    ref = sc.make_reference()
    x = np.zeros(12)
    x[0:3] = ref.initial_position
    ctrl.reset(x, 0.0)
    bad = x.copy()
    bad[7] = np.nan
    cmd = ctrl.update(0.0, bad, ref)
    p = sc.vehicle.params()
    assert np.all(np.isfinite(cmd.w)) and np.all((cmd.w >= p.w_min) & (cmd.w <= p.w_max))
    cmd = ctrl.update(0.01, x, ref)  # and it recovers with good data
    assert np.all(np.isfinite(cmd.U))


def test_step_at_time_zero_starts_from_start():
    sc = quadmpc.load_scenario(
        "thesis-fig-3.9",
        {"duration": 1.0, "reference": {"kind": "step", "target": [1, 0, 1], "time": 0.0}},
    )
    r = quadmpc.simulate_scenario(sc)
    np.testing.assert_array_equal(r.x[0, 0:3], [0, 0, 0])


def test_without_preview_the_loops_hold_the_current_reference():
    with_preview = quadmpc.simulate_scenario(
        quadmpc.load_scenario("thesis-fig-3.9", {"duration": 1.0, "controller.preview": True})
    )
    held = quadmpc.simulate_scenario(
        quadmpc.load_scenario("thesis-fig-3.9", {"duration": 1.0, "controller.preview": False})
    )
    # Before the step at t = 1 s a held reference leaves the vehicle at rest; preview does not.
    assert np.max(np.abs(held.x[:, 0:3])) < 1e-9
    assert np.max(np.abs(with_preview.x[:, 0])) > 1e-3


def test_a_held_reference_is_the_reference_at_the_tick_time_from_the_cache():
    # without preview a loop's reference is the trajectory at its tick time, over the whole
    # horizon: from the loop's grid cache on its grid, sampled directly off it
    from quadmpc.control.preview import PreviewCache

    reference = quadmpc.load_scenario("thesis-fig-4.13").make_reference()
    cache = PreviewCache(0.1, 30, chunk=7)
    for k in (0, 1, 6, 7, 8, 250, 3):  # across refills, and back
        direct = reference.sample(np.full(30, k * 0.1))
        window = reference.sample((k + np.arange(1, 31)) * 0.1)
        for field in ("t", "pos", "vel", "acc", "yaw", "yaw_rate"):
            np.testing.assert_array_equal(cache.held(reference, k, field), getattr(direct, field))
            np.testing.assert_allclose(
                cache.window_field(reference, k, field), getattr(window, field), atol=1e-12
            )
            np.testing.assert_array_equal(
                cache.window_field(reference, k, field), getattr(cache.window(reference, k), field)
            )
    ctrl = quadmpc.load_scenario("thesis-fig-4.13").make_controller()
    loop = ctrl.loops["z"]
    ctrl.reset(np.zeros(12), 0.0)
    assert loop.schedule.due(0.0)
    on_grid = ctrl._preview(reference, 0.0, loop, "pos")
    off_grid = ctrl._preview(reference, 0.05, loop, "pos")  # not the loop's last tick
    np.testing.assert_array_equal(on_grid, reference.sample(np.zeros(loop.horizon)).pos)
    np.testing.assert_array_equal(off_grid, reference.sample(np.full(loop.horizon, 0.05)).pos)


def test_a_preview_column_is_that_column_of_the_field_contiguous():
    # what a single-output loop solves for: (N, 1), C-contiguous (the solve's kernel reads
    # it without a copy), equal to the field's column, across refills, held or previewed
    from quadmpc.control.preview import PreviewCache

    reference = quadmpc.load_scenario("thesis-fig-4.13").make_reference()
    cache = PreviewCache(0.1, 30, chunk=7)
    for k in (0, 1, 6, 7, 8, 250, 3):
        for col in (0, 1, 2):
            for way in (cache.window_field, cache.held):
                got, whole = way(reference, k, "pos", col), way(reference, k, "pos")
                assert got.shape == (30, 1) and got.flags.c_contiguous
                np.testing.assert_array_equal(got, whole[:, col, None])
    for preset in ("thesis-fig-4.13", "thesis-fig-4.13-preview"):
        ctrl = quadmpc.load_scenario(preset).make_controller()
        loop = ctrl.loops["z"]
        ctrl.reset(np.zeros(12), 0.0)
        assert loop.schedule.due(0.0)
        for t in (0.0, 0.05):  # on the loop's grid, and off it (sampled directly)
            got = ctrl._preview(reference, t, loop, "pos", 2)
            assert got.shape == (loop.horizon, 1) and got.flags.c_contiguous
            np.testing.assert_array_equal(got, ctrl._preview(reference, t, loop, "pos")[:, 2, None])


def test_a_plan_is_held_at_the_times_asked_from_its_last_tick():
    # plan_at: row floor((t − last tick)/Ts + 1e-9) of the plan, clamped to its rows
    ctrl = quadmpc.load_scenario("thesis-fig-4.13").make_controller()
    ctrl.reset(np.zeros(12), 0.0)
    reference = quadmpc.load_scenario("thesis-fig-4.13").make_reference()
    for j in range(701):  # 7 s at the base period: the x loop ticks at 0.3 s
        ctrl.update(j * ctrl.base_period, np.zeros(12), reference)
    loop = ctrl.loops["x"]
    Ts, start, plan = loop.settings.Ts, loop.schedule.last_tick, loop.mpc.plan
    times = start + Ts * np.array([-1.0, -1e-12, 0.0, 0.5, 1.0 - 1e-12, 1.0, 7.3, 29.0, 40.0])
    times = np.concatenate([times, start + np.random.default_rng(0).uniform(-1, 35, 200) * Ts])
    k = np.clip(np.floor((times - start) / Ts + 1e-9).astype(int), 0, plan.shape[0] - 1)
    got = loop.plan_at(times)
    np.testing.assert_array_equal(got, plan[k])
    assert got.shape == (times.size, plan.shape[1]) and got.flags.c_contiguous


@pytest.mark.parametrize("compensate", [True, False])
def test_the_siso_tilt_references_are_the_outer_plans_held_and_turned_to_the_heading(compensate):
    # θ_ref = cψ·θx − sψ·φy, φ_ref = sψ·θx + cψ·φy of the x and y plans held at the times
    sc = quadmpc.load_scenario("thesis-fig-4.13", {"controller.yaw_compensation": compensate})
    ctrl, reference = sc.make_controller(), sc.make_reference()
    ctrl.reset(np.zeros(12), 0.0)
    for j in range(301):  # 3 s: the x and y loops have planned
        ctrl.update(j * ctrl.base_period, np.zeros(12), reference)
    times = 3.0 + np.linspace(-0.2, 4.0, 37)
    for psi in (0.0, 0.7, -2.5):
        theta, phi = ctrl._tilt_preview(times, psi)
        tx, ty = ctrl.loops["x"].plan_at(times)[:, 0], ctrl.loops["y"].plan_at(times)[:, 0]
        c, s = (np.cos(psi), np.sin(psi)) if compensate else (1.0, 0.0)
        assert theta.shape == phi.shape == (times.size, 1)
        np.testing.assert_allclose(theta[:, 0], c * tx - s * ty, rtol=0, atol=1e-15)
        np.testing.assert_allclose(phi[:, 0], s * tx + c * ty, rtol=0, atol=1e-15)
    assert np.ptp(ctrl.loops["x"].plan_at(times)) > 0  # the plans are not trivial


def test_a_lagged_loop_starts_from_the_plant_states_and_the_delivered_inputs():
    # the lean closed-loop solve of a loop with the rotor lag as a state gives the input
    # the checked solve() gives from [x[state_index], delivered[lagged]] and [d, 0]
    # (the x loop has no lag states: its start is x[state_index] alone)
    ctrl = quadmpc.load_scenario("crazyflie-circle").make_controller()
    rng = np.random.default_rng(3)
    for name in ("theta", "z", "x"):
        loop = ctrl.loops[name]
        assert bool(loop._lagged) == (name != "x"), name
        n = len(loop.model.states)
        x = rng.normal(0.0, 0.05, 12)
        delivered = loop.model.u_trim * (1.0 + rng.normal(0.0, 0.1, loop.model.u_trim.size))
        d = loop.model.cd + rng.normal(0.0, 1e-4, n)
        ref = np.full((loop.horizon, 1), 0.02)
        loop.reset(0.0)
        got = loop.solve(0.0, x, ref, d, delivered).copy()
        start = np.concatenate([x[loop.state_index], delivered[loop._lagged]])
        loop.mpc.reset()
        want = loop.mpc.solve(start, ref, np.concatenate([d, np.zeros(len(loop._lagged))]))
        np.testing.assert_allclose(got, want.u0, rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(loop._d_full[n:], 0.0)


def test_held_rotor_commands_are_clipped_to_the_limits_and_never_non_finite():
    from quadmpc.errors import NonFiniteError

    ctrl = quadmpc.load_scenario("thesis-fig-3.6").make_controller()  # cascade: holds w
    p = ctrl.quad.params
    ctrl._hold(np.array([p.w_max + 1.0, 0.5 * p.w_max, p.w_min - 1.0, p.w_max]), 1.0)
    cmd = ctrl.command
    np.testing.assert_array_equal(cmd.w, [p.w_max, 0.5 * p.w_max, p.w_min, p.w_max])
    np.testing.assert_array_equal(cmd.saturated, [True, False, True, False])
    np.testing.assert_allclose(cmd.U, ctrl.allocation.M @ cmd.w, rtol=1e-15)
    for bad in (np.nan, np.inf):
        with pytest.raises(NonFiniteError, match="rotor commands"):
            ctrl._hold(np.array([0.5, bad, 0.5, 0.5]), 2.0)
    assert ctrl.command is cmd  # nothing issued


@settings(max_examples=100, deadline=None)
@given(psi=st.floats(-10.0, 10.0), seed=st.integers(0, 1000))
def test_the_cascade_inner_reference_gives_the_outer_tilts_at_any_heading(psi, seed):
    from quadmpc.control.architectures import _cascade_inner_reference

    rng = np.random.default_rng(seed)
    plan, yaw = rng.normal(0.0, 0.2, (10, 3)), rng.normal(0.0, 1.0, 10)  # θ, φ, ż held
    held = (plan, 0.0, 1.0)  # applied from t = 0, one row per second: row k at t = k
    times = np.arange(10.0)
    r = _cascade_inner_reference(held, times, psi, True, yaw)  # ż, φ, θ, ψ
    theta, phi = r[:, 2], r[:, 1]
    # at heading ψ the body tilts give the world accelerations the outer loop planned:
    # ẍ = g(θ cψ + φ sψ) = g·θ_x and ÿ = g(θ sψ − φ cψ) = −g·φ_y
    np.testing.assert_allclose(theta * math.cos(psi) + phi * math.sin(psi), plan[:, 0], atol=1e-12)
    np.testing.assert_allclose(theta * math.sin(psi) - phi * math.cos(psi), -plan[:, 1], atol=1e-12)
    np.testing.assert_array_equal(r[:, 0], plan[:, 2])
    np.testing.assert_array_equal(r[:, 3], yaw)
    plain = _cascade_inner_reference(held, times, psi, False, yaw)
    np.testing.assert_array_equal(plain[:, [2, 1]], plan[:, [0, 1]])
    np.testing.assert_array_equal(plain[:, [0, 3]], r[:, [0, 3]])


def test_a_schedule_is_on_its_tick_to_the_rounding_it_ticks_with():
    from quadmpc.control.loops import Schedule

    schedule = Schedule(0.3, "loop 'x'")
    steps = [k for k in range(0, 40_000, 300) if k * 0.001 != (k // 300) * 0.3]
    assert steps  # k·dt and j·Ts differ in their last bits at some ticks
    for k in range(0, 40_000, 10):
        t = k * 0.001
        if schedule.due(t):
            assert schedule.on_tick(t) and not schedule.on_tick(t + 0.01)
    assert schedule.count == len(range(0, 40_000, 300))


@settings(max_examples=200, deadline=None)
@given(
    period=st.sampled_from([0.001, 0.01, 0.05, 0.1, 0.3, 1.0 / 3.0]),
    t0=st.floats(-50.0, 50.0),
    per_call=st.integers(1, 7),
    dt=st.sampled_from([0.001, 0.002, 0.005]),
    start=st.integers(0, 2_000_000),
)
def test_a_schedules_quick_rejection_never_changes_its_answer(period, t0, per_call, dt, start):
    # due() first rejects times well before the next tick; the same calls with that
    # shortcut disabled (the exact test only) give the same answers, counts and errors
    from quadmpc.control.loops import Schedule

    quick, exact = Schedule(period, "q", strict=False), Schedule(period, "e", strict=False)
    for s in (quick, exact):
        s.reset(t0)
    for j in range(400):
        t = t0 + (start + j * per_call) * dt
        exact._quiet_until = -math.inf
        assert quick.due(t) == exact.due(t)
        assert (quick.count, quick.skipped, quick.last_tick) == (
            exact.count,
            exact.skipped,
            exact.last_tick,
        )


def test_priority_mixer_runs_within_limits():
    sc = quadmpc.load_scenario(
        "thesis-fig-4.13",
        {
            "duration": 10.0,
            "controller.mixer": "priority",
            "controller.estimator.channels": ALL_AXES,
        },
    )
    r = quadmpc.simulate_scenario(sc)
    assert r.termination is Termination.COMPLETED
    assert np.all((r.w >= 0) & (r.w <= 1))
    np.testing.assert_allclose(r.U, r.w @ Quadrotor(r.params).M.T, atol=1e-12)


@pytest.mark.parametrize(("estimator", "offset_free"), [("none", False), ("eso", True)])
def test_model_mismatch_in_the_plant_only(estimator, offset_free):
    over = {
        "duration": 15.0,
        "plant.mismatch": {"mass": 8.8},  # 10 % heavier than the controllers' model
        "controller.estimator.kind": estimator,
    }
    sc = quadmpc.load_scenario("thesis-fig-3.9", over)
    assert sc.plant_params().mass == 8.8 and sc.vehicle.params().mass == 8.0
    r = quadmpc.simulate_scenario(sc)
    assert r.params.mass == 8.8
    z_err = abs(r.x[-1, 2] - 1.0)
    assert (z_err < 1e-3) if offset_free else (z_err > 0.02), z_err


def _hover_with_fault(efficiency, estimator, mixer="clip"):
    over = {
        "reference": {"kind": "step", "start": [0, 0, 1], "target": [0, 0, 1], "time": 1.0},
        "duration": 30.0,
        "disturbances": [],
        "faults": [{"rotor": 1, "efficiency": efficiency, "t0": 5.0}],
        "controller.mixer": mixer,
        "controller.estimator.kind": estimator,
        "controller.estimator.channels": ALL_AXES,
    }
    return quadmpc.simulate_scenario(quadmpc.load_scenario("thesis-fig-3.9", over))


def test_motor_fault_reaches_the_plant_only():
    r = _hover_with_fault(0.85, "none")
    M = Quadrotor(r.params).M
    after = r.t >= 5.0
    eff = np.array([0.85, 1, 1, 1])
    np.testing.assert_allclose(r.U[after], (r.w[after] * eff) @ M.T, atol=1e-12)
    np.testing.assert_allclose(r.U[~after], r.w[~after] @ M.T, atol=1e-12)
    assert np.max(np.abs(r.x[-1, 0:3] - [0, 0, 1])) > 0.01  # an unestimated fault leaves an offset


def test_partial_motor_fault_rejected_by_the_eso():
    r = _hover_with_fault(0.85, "eso")
    assert r.termination is Termination.COMPLETED
    assert np.max(np.abs(r.x[-1, 0:3] - [0, 0, 1])) < 1e-3


def test_severe_motor_fault_priority_mixer_gives_up_yaw_keeps_position():
    r = _hover_with_fault(0.7, "eso", mixer="priority")
    assert r.termination is Termination.COMPLETED
    assert np.max(np.abs(r.x[-1, 0:3] - [0, 0, 1])) < 0.01
    assert abs(np.degrees(r.x[-1, 8])) > 30  # heading was sacrificed


@pytest.mark.parametrize(
    ("fault", "fragment"),
    [
        ({"rotor": 5, "efficiency": 0.5}, "faults.0.rotor"),
        ({"rotor": 1, "efficiency": 1.5}, "faults.0.efficiency"),
        ({"rotor": 1, "efficiency": 0.5, "t0": 3, "t1": 2}, "must be after"),
    ],
)
def test_bad_faults_rejected(fault, fragment):
    with pytest.raises(quadmpc.errors.ConfigError, match=fragment):
        quadmpc.load_scenario("thesis-fig-3.9", {"faults": [fault]})


def test_lqr_law_is_the_dare_gain():
    import scipy.linalg

    sc = quadmpc.load_scenario("thesis-fig-3.9", {"controller.loops.theta.law": "lqr"})
    loop = sc.make_controller().loops["theta"]
    A, B = loop.model.Ad, loop.model.Bd
    C = np.array([[1.0, 0.0]])
    Q, R = 1000.0 * C.T @ C, np.array([[0.01]])
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    x = np.zeros(12)
    x[7], x[10] = 0.01, -0.02  # small: the torque stays inside ±5.6 N·m
    u0 = loop.solve(0.0, x, np.array([[0.0]]), np.zeros(2))
    np.testing.assert_allclose(u0, -K @ x[[7, 10]], rtol=1e-9)
    assert loop.horizon == 1


def test_lqr_baseline_flies_the_step_with_more_overshoot(preset_runs):
    # With preview (the LQR loops then see the reference one step ahead); without it the
    # LQR loops overshoot less but leave the climb-rate bound the MPC respects.
    lqr = {f"controller.loops.{n}.law": "lqr" for n in ["x", "y", "theta", "phi", "psi", "z"]}
    r = quadmpc.simulate_scenario(quadmpc.load_scenario("thesis-fig-3.9-preview", lqr))
    assert r.termination is Termination.COMPLETED
    assert np.all(np.abs(r.x[-1, 0:3] - 1.0) < 0.01)
    mpc = preset_runs["thesis-fig-3.9-preview"].metrics
    assert r.metrics["overshoot_pct_x"] > mpc["overshoot_pct_x"]
    held = quadmpc.simulate_scenario(quadmpc.load_scenario("thesis-fig-3.9", lqr))
    assert np.max(np.abs(held.x[:, 5])) > 1.0
    assert preset_runs["thesis-fig-3.9"].metrics["violation_z_vz"] == 0.0


def test_dare_terminal_weight_damps_the_thesis_yaw_loop():
    base = {
        "reference": {"kind": "step", "start": [0, 0, 1], "target": [0, 0, 1], "time": 1.0},
        "duration": 30.0,
        "disturbances": [{"kind": "constant", "value": [0, 0, 0, 0, 0, 0.1]}],
        "controller.estimator.kind": "eso",
    }
    peaks = {}
    for terminal in ("none", "dare"):
        over = {**base, "controller.loops.psi.terminal": terminal}
        r = quadmpc.simulate_scenario(quadmpc.load_scenario("thesis-fig-3.9", over))
        tail = r.t > 20.0
        peaks[terminal] = (
            np.degrees(np.abs(r.x[:, 8]).max()),
            np.degrees(np.abs(r.x[tail, 8]).max()),
        )
    assert peaks["dare"][1] < 1e-3 < peaks["none"][1]  # settled vs still ringing at 20 s
    assert peaks["dare"][0] < 0.5 * peaks["none"][0]


def test_sensor_noise_reaches_the_controller_only_and_is_seeded():
    noise = {
        "position": {"rate": 100, "noise": 0.01},
        "attitude": {"rate": 100, "noise": "0.2 deg"},
    }
    over = {
        "duration": 5.0,
        "sensors": noise,
        "controller.estimator.kind": "none",
        "log.rate": "plant",
    }
    a = quadmpc.simulate_scenario(quadmpc.load_scenario("thesis-fig-4.13", over))
    b = quadmpc.simulate_scenario(quadmpc.load_scenario("thesis-fig-4.13", over))
    clean = quadmpc.simulate_scenario(
        quadmpc.load_scenario("thesis-fig-4.13", {k: v for k, v in over.items() if k != "sensors"})
    )
    np.testing.assert_array_equal(a.x, b.x)  # same seed, same noise
    np.testing.assert_array_equal(a.d_true, clean.d_true)  # the wind is not reseeded
    assert not np.array_equal(a.w, clean.w)  # the controller saw the noise
    # The logged state is the true one: it is smooth, not 1 cm noisy from sample to sample.
    assert np.max(np.abs(np.diff(a.x[:, 0]))) < 1e-3


def test_high_gain_eso_on_position_amplifies_sensor_noise():
    """The thesis' ESO gains on the x/y channels do not tolerate 1 cm position noise."""
    six = {"controller.estimator.channels": ALL_AXES, "duration": 20.0}
    clean = quadmpc.simulate_scenario(quadmpc.load_scenario("thesis-fig-4.13-preview", six))
    noisy = quadmpc.simulate_scenario(
        quadmpc.load_scenario("thesis-fig-4.13-preview", {**six, "sensors.preset": "noisy"})
    )
    assert noisy.metrics["rmse_position"] > 5 * clean.metrics["rmse_position"]


def test_ctrl_c_returns_the_partial_run(monkeypatch):
    sc = quadmpc.load_scenario("thesis-fig-3.9", {"duration": 5.0})
    calls = {"n": 0}
    real_update = quadmpc.control.QuadController.update

    def interrupt_after_ten(self, t, x, reference):
        calls["n"] += 1
        if calls["n"] > 10:
            raise KeyboardInterrupt
        return real_update(self, t, x, reference)

    monkeypatch.setattr(quadmpc.control.QuadController, "update", interrupt_after_ten)
    r = quadmpc.simulate_scenario(sc)
    assert r.termination is Termination.INTERRUPTED
    assert "interrupted at t = 1.000 s" in r.message
    assert r.t[-1] == pytest.approx(1.0) and len(r.x) == len(r.U) == len(r.t)
    assert np.all(np.isfinite(r.x))


@settings(max_examples=200, deadline=None)
@given(
    period=st.sampled_from([0.01, 0.1, 0.3, 1 / 30, 0.05]),
    t0=st.sampled_from([0.0, 0.2, 7.5, -1.0]),
    sub=st.integers(1, 10),
    gaps=st.lists(st.integers(0, 25), min_size=1, max_size=40),
    strict=st.booleans(),
)
def test_a_schedule_ticks_at_its_grid_and_refuses_or_counts_what_it_misses(
    period, t0, sub, gaps, strict
):
    """Calls at ``t0 + (n/sub)·period`` for increasing ``n``: a call is due when it reaches
    a tick not yet served (index ``n // sub``); one that passed a tick unserved, or serves
    its tick off the tick time, raises when strict and counts the ticks passed otherwise."""
    from quadmpc.control.loops import Schedule

    s = Schedule(period, "loop 'q'", strict=strict)
    s.reset(t0)
    served, skipped, n = 0, 0, -1
    for gap in gaps:
        n += gap + 1
        t = t0 + n * (period / sub)
        k = n // sub
        if k < served:
            assert not s.due(t)
            continue
        if strict and (k > served or n % sub):
            with pytest.raises(TimingError, match=r"loop 'q' \(period .*\) was due at t = "):
                s.due(t)
            return
        assert s.due(t)
        skipped += k - served
        served = k + 1
        assert (s.count, s.skipped) == (served, skipped)
        assert s.last_tick == pytest.approx(t0 + k * period, abs=1e-12)
        assert s.quiet_until < t0 + served * period and not s.due(t)
