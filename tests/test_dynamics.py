"""Nonlinear model: trim, free fall, sign conventions, mixing, RK4 conservation, motor
dynamics, limits, faults and the command delay."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.integrate import solve_ivp

from quadmpc import QuadParams, Quadrotor
from quadmpc.errors import NonFiniteError, ParameterError, ShapeError
from quadmpc.model import CommandDelay

THESIS = Quadrotor(QuadParams.preset("thesis"))
QUADS = [THESIS, Quadrotor(QuadParams.preset("crazyflie"))]


def test_hover_thesis_w0_is_0_7_and_derivative_zero():
    x0, w0 = THESIS.hover()
    np.testing.assert_allclose(w0, 0.7, rtol=0, atol=1e-12)
    assert np.max(np.abs(THESIS.derivative(x0, w0))) < 1e-12


@pytest.mark.parametrize("quad", QUADS, ids=lambda q: q.params.name)
def test_hover_any_position_and_yaw(quad):
    x0, w0 = quad.hover(position=(1.0, -2.0, 3.0), yaw=0.7)
    assert np.max(np.abs(quad.derivative(x0, w0))) < 1e-12
    np.testing.assert_allclose(
        quad.unmix(w0), [quad.params.mass * quad.params.g, 0, 0, 0], atol=1e-12
    )


def test_hover_impossible_is_an_error():
    heavy = Quadrotor(QuadParams.preset("thesis").replace(mass=100.0))
    with pytest.raises(ParameterError, match="cannot hover"):
        heavy.hover()


def test_free_fall():
    x = np.zeros(12)
    x[3:6] = [0.3, -0.2, 0.1]
    dx = THESIS.derivative(x, np.zeros(4))
    expected = np.zeros(12)
    expected[0:3] = x[3:6]
    expected[5] = -THESIS.params.g
    np.testing.assert_allclose(dx, expected, atol=1e-15)


def _hover_with(angle_index, angle):
    x0, w0 = THESIS.hover()
    x0[angle_index] = angle
    return THESIS.derivative(x0, w0)


def test_positive_pitch_accelerates_plus_x():
    dx = _hover_with(7, 0.05)
    assert dx[3] > 0
    np.testing.assert_allclose(dx[3], THESIS.params.g * np.sin(0.05), rtol=1e-12)
    assert abs(dx[4]) < 1e-15


def test_positive_roll_accelerates_minus_y():
    dx = _hover_with(6, 0.05)
    assert dx[4] < 0
    assert abs(dx[3]) < 1e-15


def test_pure_yaw_torque_turns_only_psi():
    x0, _ = THESIS.hover()
    U = np.array([THESIS.params.mass * THESIS.params.g, 0.0, 0.0, 2.0])
    dx = THESIS.derivative_u(x0, U)
    assert dx[11] == pytest.approx(2.0 / THESIS.params.Iz)
    others = np.delete(dx, 11)
    assert np.max(np.abs(others)) < 1e-12
    # Integrated: only psi and r move.
    x = x0.copy()
    w = THESIS.mix(U)
    for _ in range(200):
        x = THESIS.step(x, w, 0.005)
    moved = np.abs(x - x0) > 1e-12
    assert moved[8] and moved[11]
    assert not np.any(np.delete(moved, [8, 11]))


def test_mixing_matches_design_conventions():
    p = THESIS.params
    w = np.array([0.1, 0.2, 0.3, 0.4])
    F, tx, ty, tz = THESIS.unmix(w)
    assert F == pytest.approx(p.kf * w.sum())
    assert tx == pytest.approx(p.kf * p.arm_length * (w[1] - w[3]))
    assert ty == pytest.approx(p.kf * p.arm_length * (w[2] - w[0]))
    assert tz == pytest.approx(p.km * (w[0] - w[1] + w[2] - w[3]))


def test_x_layout_mixing_from_geometry():
    cf = QUADS[1]
    p = cf.params
    a = p.arm_length / np.sqrt(2)
    w = np.array([1.0, 0.0, 0.0, 0.0])  # front-right rotor alone
    F, tx, ty, tz = cf.unmix(w)
    assert F == pytest.approx(p.kf)
    assert tx == pytest.approx(-p.kf * a)  # right side up -> roll left (negative)
    assert ty == pytest.approx(-p.kf * a)  # front up -> pitch nose up is negative about +y
    assert tz == pytest.approx(p.km)


@pytest.mark.parametrize("quad", QUADS, ids=lambda q: q.params.name)
@settings(max_examples=50, deadline=None)
@given(
    w=arrays(float, 4, elements=st.floats(0, 1)), U=arrays(float, 4, elements=st.floats(-50, 50))
)
def test_mix_unmix_roundtrip(quad, w, U):
    np.testing.assert_allclose(quad.mix(quad.unmix(w)), w, atol=1e-9)
    np.testing.assert_allclose(quad.unmix(quad.mix(U)), U, atol=1e-9 * (1 + np.abs(U).max()))


def test_saturation_reports_rotors():
    w_sat, mask = THESIS.saturate([-0.1, 0.5, 1.2, 1.0])
    np.testing.assert_array_equal(w_sat, [0.0, 0.5, 1.0, 1.0])
    np.testing.assert_array_equal(mask, [True, False, True, False])
    w_sat, mask = THESIS.mix_saturated([400.0, 0, 0, 0])
    assert np.all(mask) and np.all(w_sat == 1.0)


def test_rk4_conserves_energy_and_momentum_torque_free():
    x = np.zeros(12)
    x[9:12] = [1.5, -0.8, 0.6]  # rad/s, tumbling with distinct inertias
    I = np.array([THESIS.params.Ix, THESIS.params.Iy, THESIS.params.Iz])
    quad = Quadrotor(THESIS.params.replace(Iy=12.0))  # asymmetric body: all couplings live
    I[1] = 12.0
    E0 = 0.5 * np.sum(I * x[9:12] ** 2)
    L0 = np.linalg.norm(I * x[9:12])
    w_free = np.zeros(4)  # no thrust, no torque: free fall and free rotation
    xs = x.copy()
    for _ in range(10_000):  # 10 s at 1 ms
        xs = quad.step(xs, w_free, 1e-3)
    omega = xs[9:12]
    assert abs(0.5 * np.sum(I * omega**2) - E0) / E0 < 1e-6
    assert abs(np.linalg.norm(I * omega) - L0) / L0 < 1e-6
    assert np.max(np.abs(omega - x[9:12])) > 0.1  # the rates really did change


def test_advance_matches_repeated_step():
    x0, w0 = THESIS.hover()
    x0[9] = 0.2
    d = np.tile([0.1, 0, -0.2, 0.01, 0, 0], (50, 1))
    out = np.empty((50, 12))
    n = THESIS.advance(x0, THESIS.unmix(w0), d, 1e-3, out)
    assert n == 50
    x = x0
    for k in range(50):
        x = THESIS.step(x, w0, 1e-3, d[k])
    np.testing.assert_allclose(out[-1], x, rtol=0, atol=1e-13)


def test_advance_stops_at_nonfinite():
    x0, w0 = THESIS.hover()
    d = np.zeros((10, 6))
    d[3, 0] = np.inf
    out = np.empty((10, 12))
    assert THESIS.advance(x0, THESIS.unmix(w0), d, 1e-3, out) == 3


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: THESIS.derivative(np.zeros(11), np.zeros(4)), r"x: expected shape \(12\)"),
        (lambda: THESIS.derivative(np.zeros(12), np.zeros(3)), r"w: expected shape \(4\)"),
        (
            lambda: THESIS.derivative(np.zeros(12), np.zeros(4), np.zeros(3)),
            r"d: expected shape \(6\)",
        ),
        (lambda: THESIS.derivative_u(np.zeros((12, 1)), np.zeros(4)), r"x: expected shape"),
        (lambda: THESIS.mix(np.zeros(5)), r"U: expected shape \(4\)"),
    ],
)
def test_wrong_shapes_name_expected_shape(call, message):
    with pytest.raises(ShapeError, match=message):
        call()


def test_nonfinite_state_rejected():
    x = np.zeros(12)
    x[2] = np.nan
    with pytest.raises(NonFiniteError, match="x"):
        THESIS.derivative(x, np.zeros(4))


def test_bad_step_and_params_type():
    with pytest.raises(ParameterError, match="dt"):
        THESIS.step(np.zeros(12), np.zeros(4), 0.0)
    with pytest.raises(ParameterError, match="QuadParams"):
        Quadrotor({"mass": 1.0})  # type: ignore[arg-type]


U_LIMITS = st.tuples(st.floats(0, 120), st.floats(-8, 8), st.floats(-8, 8), st.floats(-30, 30)).map(
    np.array
)


@settings(max_examples=200, deadline=None)
@given(U=U_LIMITS)
def test_prioritized_mixing_stays_in_limits_and_gives_up_yaw_first(U):
    w, sat = THESIS.mix_prioritized(U)
    assert np.all(w >= 0.0) and np.all(w <= 1.0)
    exact = THESIS.mix(U)
    if np.all((exact >= 0) & (exact <= 1)):
        np.testing.assert_array_equal(w, exact)
        assert not sat.any()
        return
    got = THESIS.unmix(w)
    no_yaw = THESIS.mix([U[0], U[1], U[2], 0.0])
    if np.all((no_yaw >= 0) & (no_yaw <= 1)):
        # Thrust, roll and pitch kept exactly; yaw scaled down, same sign.
        np.testing.assert_allclose(got[:3], U[:3], atol=1e-9)
        assert 0 <= got[3] / U[3] <= 1 + 1e-12
        # ... and by the least amount: a slightly larger yaw share would not fit.
        bigger = THESIS.mix([*U[:3], got[3] + 1e-6 * np.sign(U[3])])
        assert np.any((bigger < 0) | (bigger > 1))


def test_prioritized_mixing_example():
    # Hover thrust, a roll torque, and a yaw torque that needs rotor 1 above full command.
    U = np.array([78.4, 3.0, 0.0, 20.0])
    assert THESIS.mix(U)[0] > 1.0
    w, sat = THESIS.mix_prioritized(U)
    F, tx, ty, tz = THESIS.unmix(w)
    assert (F, tx, ty) == pytest.approx((78.4, 3.0, 0.0))
    # Rotor 1 ends exactly at its limit: 0.7 + α·20/(4·km) = 1.
    assert tz == pytest.approx(20.0 * 0.3 / (20.0 / (4 * 11.0)))
    assert w[0] == pytest.approx(1.0) and sat[0]


# -- motor dynamics, limits, faults, delay ---------------------------------------------------
CF = Quadrotor(QuadParams.preset("crazyflie"))  # τ = 72 ms


def motor_run(quad, x0, w0, w_cmd, n, dt, eff=None, d=None):
    """advance_motors from a fresh output buffer; returns (done, states, rotor states)."""
    x_out, w_out = np.full((n, 12), np.nan), np.full((n, 4), np.nan)
    eff = np.ones(4) if eff is None else np.asarray(eff, float)
    d = np.zeros((n, 6)) if d is None else d
    done = quad.advance_motors(
        np.asarray(x0, float),
        np.asarray(w0, float),
        np.asarray(w_cmd, float),
        eff,
        d,
        dt,
        x_out,
        w_out,
    )
    return done, x_out, w_out


def test_rotor_speed_step_response_is_first_order():
    """From rest, each rotor's speed √w follows 1 − e^(−t/τ) of its command's."""
    tau, dt, n = CF.params.motor_time_constant, 1e-3, 400
    x0, _ = CF.hover()
    w_cmd = np.array([0.6, 0.3, 0.9, 0.45])
    done, _, w = motor_run(CF, x0, np.zeros(4), w_cmd, n, dt)
    assert done == n
    t = dt * np.arange(1, n + 1)[:, None]
    np.testing.assert_allclose(
        np.sqrt(w / w_cmd), np.broadcast_to(1 - np.exp(-t / tau), w.shape), rtol=1e-12
    )
    # ... and from any start: √w(t) = √w_c + (√w0 − √w_c)·e^(−t/τ).
    w0 = np.array([0.9, 0.1, 0.5, 0.45])
    _, _, w = motor_run(CF, x0, w0, w_cmd, n, dt)
    ref = np.sqrt(w_cmd) + (np.sqrt(w0) - np.sqrt(w_cmd)) * np.exp(-t / tau)
    np.testing.assert_allclose(np.sqrt(w), ref, rtol=1e-12, atol=1e-15)


def _motor_ode(quad, w_cmd, eff, d):
    """The 16-state plant written out independently: rigid body + ω̇ = (ω_c − ω)/τ."""
    tau = quad.params.motor_time_constant
    s_cmd = np.sqrt(np.clip(w_cmd, quad.params.w_min, quad.params.w_max))

    def f(_t, z):
        x, s = z[:12], z[12:]
        return np.concatenate([quad.derivative(x, eff * s**2, d), (s_cmd - s) / tau])

    return f


@pytest.mark.parametrize(
    ("tau", "dt", "method", "body_tol", "rotor_tol"),
    [(0.03, 1e-3, "DOP853", 1e-10, 1e-10), (1e-4, 1e-2, "Radau", 5e-3, 1e-9)],
    ids=["tau>dt", "tau<<dt (stiff)"],
)
def test_motor_plant_matches_an_independent_ode_solution(tau, dt, method, body_tol, rotor_tol):
    """RK4-accurate for τ > dt. For τ ≪ dt (explicit RK4 on the 16 states would blow up,
    λ·dt = 100) the rotors stay exact and the body carries only the first step's error of
    sampling the sub-step transient at the RK4 stage times, which does not grow."""
    quad = Quadrotor(
        QuadParams.preset("thesis").replace(motor_time_constant=tau, drag=(0.2, 0.1, 0.3))
    )
    x0, w_hover = quad.hover()
    x0[9:12] = [0.2, -0.1, 0.05]
    w0 = w_hover * np.array([1.0, 0.8, 1.1, 0.9])
    w_cmd = np.array([0.9, 0.5, 1.3, 0.6])  # rotor 3 beyond w_max = 1: clipped
    eff, d = np.array([0.8, 1.0, 1.0, 0.9]), np.array([0.1, -0.2, 0.3, 0.01, 0.02, -0.01])
    n = round(0.3 / dt)
    done, x, w = motor_run(quad, x0, w0, w_cmd, n, dt, eff, np.tile(d, (n, 1)))
    assert done == n
    sol = solve_ivp(
        _motor_ode(quad, w_cmd, eff, d),
        (0, n * dt),
        np.concatenate([x0, np.sqrt(w0)]),
        method=method,
        rtol=1e-12,
        atol=1e-12,
        t_eval=dt * np.arange(1, n + 1),
    )
    np.testing.assert_allclose(x, sol.y[:12].T, rtol=0, atol=body_tol)
    np.testing.assert_allclose(w, sol.y[12:].T ** 2, rtol=0, atol=rotor_tol)


def test_motor_kernel_with_tau_zero_is_the_instantaneous_plant():
    """τ = 0: the rotors deliver the clipped command, the step is advance's, bit for bit."""
    quad = THESIS
    assert quad.params.motor_time_constant == 0
    x0, w0 = quad.hover()
    x0[9] = 0.3
    w_cmd, eff = np.array([0.9, 0.5, 1.2, -0.1]), np.array([0.7, 1.0, 1.0, 0.9])
    d = np.random.default_rng(0).normal(size=(200, 6)) * 0.1
    done, x, w = motor_run(quad, x0, w0, w_cmd, 200, 1e-3, eff, d)
    ref = np.empty((200, 12))
    w_sat = np.clip(w_cmd, 0, 1)
    assert quad.advance(x0, quad.M @ (eff * w_sat), d, 1e-3, ref) == done == 200
    np.testing.assert_array_equal(x, ref)
    np.testing.assert_array_equal(w, np.tile(w_sat, (200, 1)))


@settings(max_examples=60, deadline=None)
@given(
    w0=arrays(float, 4, elements=st.floats(0.1, 0.9)),
    w_cmd=arrays(float, 4, elements=st.floats(-1.0, 2.0)),
    tau=st.sampled_from([0.0, 1e-4, 0.02, 0.5]),
)
def test_rotor_state_stays_within_limits_and_between_start_and_command(w0, w_cmd, tau):
    quad = Quadrotor(
        QuadParams.preset("thesis").replace(motor_time_constant=tau, w_min=0.1, w_max=0.9)
    )
    x0, _ = quad.hover()
    _, _, w = motor_run(quad, x0, w0, w_cmd, 50, 2e-3)
    target = np.clip(w_cmd, 0.1, 0.9)
    assert np.all(w >= 0.1) and np.all(w <= 0.9)
    lo, hi = np.minimum(w0, target), np.maximum(w0, target)
    assert np.all(w >= lo * (1 - 1e-15)) and np.all(w <= hi * (1 + 1e-15))
    # Monotone approach: never overshoots, every step closer to the command.
    gap = np.abs(w - target)
    assert np.all(np.diff(gap, axis=0) <= 1e-15)


def test_step_motors_is_the_kernel_one_step_at_a_time():
    x0, w0 = CF.hover()
    w_cmd, eff = w0 * np.array([1.3, 0.7, 1.1, 0.9]), np.array([1.0, 0.6, 1.0, 1.0])
    d = np.tile([0.0, 0.0, -0.5, 0.0, 0.0, 0.0], (100, 1))
    _, x_ref, w_ref = motor_run(CF, x0, w0, w_cmd, 100, 1e-3, eff, d)
    x, w = x0, w0
    for k in range(100):
        x, w = CF.step_motors(x, w, w_cmd, 1e-3, d[k], eff)
    # Continuing from the logged rotor state w = s² loses nothing: √(s²) = s exactly.
    np.testing.assert_array_equal(x, x_ref[-1])
    np.testing.assert_array_equal(w, w_ref[-1])


def test_a_rotor_fault_changes_thrust_and_torque_alike():
    """efficiency_i scales rotor i's thrust and yaw torque: the body input is M·(e ⊙ w)."""
    x0, w0 = CF.hover()
    eff = np.array([0.5, 1.0, 1.0, 1.0])
    x_ok, _ = CF.step_motors(x0, w0, w0, 1e-3)
    x_fault, _ = CF.step_motors(x0, w0, w0, 1e-3, efficiency=eff)
    expected = CF.step(x0, eff * w0, 1e-3)
    np.testing.assert_allclose(x_fault, expected, rtol=1e-12, atol=1e-15)
    assert not np.allclose(x_fault, x_ok)


@pytest.mark.parametrize("tau", [0.0, 0.05])
def test_motor_kernel_stops_at_nonfinite(tau):
    quad = Quadrotor(QuadParams.preset("thesis").replace(motor_time_constant=tau))
    x0, w0 = quad.hover()
    d = np.zeros((10, 6))
    d[3, 0] = np.inf
    done, x, w = motor_run(quad, x0, w0, w0, 10, 1e-3, d=d)
    assert done == 3
    assert np.isfinite(x[:3]).all() and np.isnan(x[3:]).all() and np.isnan(w[3:]).all()


@pytest.mark.parametrize("tau", [0.0, 0.05])
def test_motor_kernel_writes_the_body_input_delivered_at_each_step_start(tau):
    """U_out[k] = M·(eff ⊙ w at the start of step k): the start rotor state, then each
    step's end state; rows of steps not made are not written."""
    quad = Quadrotor(QuadParams.preset("thesis").replace(motor_time_constant=tau))
    x0, w0 = quad.hover()
    w_cmd, eff = np.array([0.9, 0.5, 1.2, -0.1]), np.array([0.7, 1.0, 1.0, 0.9])
    d = np.zeros((50, 6))
    d[40, 0] = np.inf  # step 40 fails
    x_out, w_out, U_out = np.empty((50, 12)), np.empty((50, 4)), np.full((50, 4), np.nan)
    done = quad.advance_motors(x0, w0, w_cmd, eff, d, 1e-3, x_out, w_out, U_out)
    assert done == 40
    start = np.vstack([w0 if tau else np.clip(w_cmd, 0, 1), w_out[: done - 1]])
    np.testing.assert_allclose(U_out[:done], (start * eff) @ quad.M.T, rtol=1e-14, atol=1e-15)
    assert np.isnan(U_out[done:]).all()
    # without U_out the same states
    x2, w2 = np.empty((50, 12)), np.empty((50, 4))
    assert quad.advance_motors(x0, w0, w_cmd, eff, d, 1e-3, x2, w2) == done
    np.testing.assert_array_equal(x2[:done], x_out[:done])


FAST = np.array([0, 0, 0, 1e308, 0, 0, 0, 0, 0, 0, 0, 0.0])  # one step overflows x


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        (
            lambda: CF.step_motors(np.zeros(12), [0.5, 0.5, 0.5, 1.2], np.zeros(4), 1e-3),
            ParameterError,
            r"w: rotor state must lie in \[0.0, 1.0\]",
        ),
        (
            lambda: CF.step_motors(np.zeros(12), np.zeros(4), np.zeros(3), 1e-3),
            ShapeError,
            r"w_cmd: expected shape \(4\)",
        ),
        (
            lambda: CF.step_motors(
                np.zeros(12), np.zeros(4), np.zeros(4), 1e-3, efficiency=[1, 1, 1.5, 1]
            ),
            ParameterError,
            "efficiency",
        ),
        (
            lambda: CF.step_motors(np.zeros(12), np.zeros(4), np.zeros(4), -1.0),
            ParameterError,
            "dt",
        ),
        (
            lambda: CF.step_motors(np.zeros(12), np.zeros(4), [np.nan, 0, 0, 0], 1e-3),
            NonFiniteError,
            "w_cmd",
        ),
        (
            lambda: CF.step_motors(FAST, np.zeros(4), np.zeros(4), 10.0),
            NonFiniteError,
            "non-finite state",
        ),
    ],
)
def test_step_motors_validates(call, error, message):
    with pytest.raises(error, match=message):
        call()


def _applied_per_step(initial, commands, per_tick, delay):
    """The command each plant step sees: the one issued ``delay`` steps earlier."""
    n = len(commands) * per_tick
    issued = np.repeat(np.asarray(commands), per_tick, axis=0)  # command in force at step k
    applied = np.tile(np.asarray(initial, float), (n, 1))
    applied[delay:] = issued[: n - delay]
    return applied


@pytest.mark.parametrize(("delay", "per_tick"), [(0, 10), (3, 10), (10, 10), (25, 10), (7, 1)])
def test_command_delay_fifo(delay, per_tick):
    rng = np.random.default_rng(delay)
    commands = rng.uniform(0, 1, size=(8, 4))
    fifo = CommandDelay(delay, initial=np.full(4, 0.5))
    got = []
    for c in commands:
        segments = fifo.schedule(c, per_tick)
        assert sum(count for _, count in segments) == per_tick
        assert all(count > 0 for _, count in segments)
        got.extend(np.tile(w, (count, 1)) for w, count in segments)
    np.testing.assert_array_equal(
        np.vstack(got), _applied_per_step(np.full(4, 0.5), commands, per_tick, delay)
    )


def test_delayed_plant_run_in_segments_equals_step_by_step():
    """How a simulator uses the FIFO: one kernel call per segment of a held command."""
    quad = Quadrotor(CF.params.replace(motor_delay=0.004))
    dt, per_tick, ticks = 1e-3, 10, 6
    x0, w0 = quad.hover()
    fifo = quad.command_delay(dt, initial=w0)
    assert fifo.steps == 4
    commands = w0 * np.random.default_rng(5).uniform(0.8, 1.2, size=(ticks, 4))
    n = per_tick * ticks
    x_out, w_out = np.empty((n, 12)), np.empty((n, 4))
    d, eff = np.zeros((n, 6)), np.ones(4)
    k, x, w = 0, x0, w0
    for c in commands:
        for w_seg, count in fifo.schedule(c, per_tick):
            assert (
                quad.advance_motors(
                    x,
                    w,
                    w_seg,
                    eff,
                    d[k : k + count],
                    dt,
                    x_out[k : k + count],
                    w_out[k : k + count],
                )
                == count
            )
            k += count
            x, w = x_out[k - 1], w_out[k - 1]
    applied = _applied_per_step(w0, commands, per_tick, fifo.steps)
    xs, ws = x0, w0
    for j in range(n):
        xs, ws = quad.step_motors(xs, ws, applied[j], dt)
        np.testing.assert_array_equal(xs, x_out[j])
        np.testing.assert_array_equal(ws, w_out[j])
    # Nothing moves before the first command arrives: the rotors hold the hover command.
    np.testing.assert_array_equal(w_out[:4], np.tile(w0, (4, 1)))


def test_command_delay_errors():
    with pytest.raises(ParameterError, match=r"delay: .* not an integer multiple"):
        CommandDelay.from_time(0.0125, 1e-3, np.zeros(4))
    assert CommandDelay.from_time(0.025, 1e-3, np.zeros(4)).steps == 25
    assert CommandDelay.from_time(0.0, 1e-3, np.zeros(4)).steps == 0
    with pytest.raises(ParameterError, match="delay"):
        CommandDelay.from_time(-0.01, 1e-3, np.zeros(4))
    with pytest.raises(ParameterError, match=r"QuadParams\.motor_delay"):
        Quadrotor(CF.params.replace(motor_delay=0.0015)).command_delay(1e-3, np.zeros(4))
    with pytest.raises(ParameterError, match="steps"):
        CommandDelay(-1, np.zeros(4))
    with pytest.raises(ParameterError, match="steps"):
        CommandDelay(2.5, np.zeros(4))  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match="initial"):
        CommandDelay(1, np.zeros(3))
    fifo = CommandDelay(1, np.zeros(4))
    with pytest.raises(ParameterError, match="n: expected an integer >= 1"):
        fifo.schedule(np.zeros(4), 0)
    with pytest.raises(ShapeError, match="w_cmd"):
        fifo.schedule(np.zeros(5), 1)
