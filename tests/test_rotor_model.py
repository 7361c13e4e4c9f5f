"""The controller's own rotor model (RotorModel) and what each loop is told it applied."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc.control.actuators import RotorModel
from quadmpc.io.scenario import load_scenario
from quadmpc.model import INPUT_NAMES, QuadParams, Quadrotor


@pytest.mark.parametrize("tau", [0.0, 0.072])
def test_the_rotor_model_follows_the_plants_rotors(tau):
    """Fed the plant's commands at the controller's ticks, the model delivers what the
    plant's motor kernel (its exact lag solution, integrated at 1 ms) says the rotors do."""
    quad = Quadrotor(QuadParams.preset("crazyflie").replace(motor_time_constant=tau))
    p, rng = quad.params, np.random.default_rng(1)
    model = RotorModel(quad)
    x, w = quad.hover()
    model.reset(w, 0.0)
    x_out, w_out = np.empty((10, 12)), np.empty((10, 4))
    for j in range(60):
        t = j * 0.01
        model.advance(t)
        np.testing.assert_allclose(model.w, w, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(model.U, quad.M @ w, rtol=1e-12, atol=1e-15)
        cmd = np.clip(w * rng.uniform(0.7, 1.3, 4), p.w_min, p.w_max)
        model.command(cmd, t)
        quad.advance_motors(x, w, cmd, np.ones(4), np.zeros((10, 6)), 1e-3, x_out, w_out)
        x, w = x_out[-1].copy(), w_out[-1].copy()


def test_each_loop_is_told_the_input_it_applied():
    """Body inputs and rotor commands come from what the rotors deliver; a virtual input
    (a tilt or a climb rate) is the loop's own last command, its trim before any."""
    U, w = np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.1, 0.2, 0.3, 0.4])
    siso = load_scenario("thesis-fig-4.13").make_controller().loops
    for name in ("z", "phi", "theta", "psi"):
        (inp,) = siso[name].model.inputs
        np.testing.assert_array_equal(siso[name].applied_input(U, w), [U[INPUT_NAMES.index(inp)]])
    x_loop = siso["x"]
    np.testing.assert_array_equal(x_loop.applied_input(U, w), x_loop.model.u_trim)
    x_loop.u0 = np.array([0.05])
    np.testing.assert_array_equal(x_loop.applied_input(U, w), [0.05])
    cascade = load_scenario("thesis-fig-3.6").make_controller().loops
    np.testing.assert_array_equal(cascade["inner"].applied_input(U, w), w)  # rotor commands
    outer = cascade["outer"]
    outer.u0 = np.array([0.1, -0.2, 0.3])
    np.testing.assert_array_equal(outer.applied_input(U, w), outer.u0)
