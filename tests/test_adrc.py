"""Linear ADRC (4.5–4.23), the process (4.12) and the Chapter 4 reproductions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.figure import Figure

from quadmpc.adrc import LADRC, SecondOrderProcess
from quadmpc.adrc import experiments as ex
from quadmpc.adrc import figures as fx
from quadmpc.errors import NonFiniteError, ParameterError
from quadmpc.result import RunResult, Termination


@pytest.fixture(scope="module")
def continuous_run() -> ex.LadrcRun:
    (run,) = ex.continuous_example().runs
    return run


@pytest.fixture(scope="module", params=["current", "prediction"])
def discrete_run(request) -> ex.LadrcRun:
    (run,) = ex.discrete_example(form=request.param).runs
    return run


def test_gains_from_settling_time():
    c = LADRC(1.0, 1.0, 10.0)
    np.testing.assert_allclose(c.controller_gains, [36.0, 12.0], rtol=1e-14)  # 4.22, Fig 4.3
    assert c.observer_pole == pytest.approx(-60.0)
    np.testing.assert_allclose(c.observer.gains, [180.0, 3 * 60.0**2, 60.0**3], rtol=1e-12)
    d = LADRC(2.0, 2.0, 5.0, Ts=0.01)
    np.testing.assert_allclose(d.controller_gains, [9.0, 6.0], rtol=1e-14)
    np.testing.assert_allclose(d.observer.z_poles, np.exp(-15.0 * 0.01))
    # Order 3: s³ + k3 s² + k2 s + k1 = (s + 3)³.
    np.testing.assert_allclose(LADRC(1.0, 2.0, 5.0, order=3).controller_gains, [27, 27, 9])


def test_control_law_4_20():
    c = LADRC(2.0, 1.0, 10.0)
    xhat = np.array([0.2, -0.5, 1.5])
    expected = (36.0 * (1.0 - 0.2) - 12.0 * (-0.5) - 1.5) / 2.0
    assert c.control(1.0, xhat) == pytest.approx(expected)
    # Reference derivative term of (4.10).
    assert c.control([1.0, 0.3], xhat) == pytest.approx(expected + 12.0 * 0.3 / 2.0)
    sat = LADRC(2.0, 1.0, 10.0, u_min=-1.0, u_max=1.0)
    assert sat.control(1.0, xhat) == 1.0


@pytest.mark.parametrize("method", ["exact", "rk4"])
def test_process_step_response_4_12(method):
    """Critically damped (D = 1) step response y = K·(1 − (1 + t/T)·e^(−t/T))."""
    p = SecondOrderProcess(K=2.0, D=1.0, T=0.5)
    assert p.b == pytest.approx(8.0)
    dt, x = 0.01, np.zeros(2)
    for _ in range(100):
        x = p.step(x, 1.0, dt, method=method)
    t = 1.0
    np.testing.assert_allclose(x[0], 2.0 * (1 - (1 + t / 0.5) * math.exp(-t / 0.5)), atol=1e-9)


def test_process_disturbance_and_total_disturbance():
    p = SecondOrderProcess(K=2.0, D=0.5, T=2.0)
    x = np.array([0.3, -0.1])
    ydd = (-2 * 0.5 * 2.0 * -0.1 - 0.3 + 2.0 * 1.5 + 0.4) / 4.0
    np.testing.assert_allclose(p.derivative(x, 1.5, 0.4), [-0.1, ydd])
    assert p.total_disturbance(x, 1.5, 0.4, b0=1.0) == pytest.approx(ydd - 1.5)
    # Steady state: y = K·u + d.
    Ad, Bd = p.discretize(0.1)
    x_ss = np.linalg.solve(np.eye(2) - Ad, Bd @ [1.0, 0.4])
    np.testing.assert_allclose(x_ss, [2.0 + 0.4, 0.0], atol=1e-12)


def _check_nominal(res: ex.LadrcRun, T_r: float = 1.0) -> None:
    m = res.metrics
    assert m["diverged"] == 0.0
    assert m["settling_time"] <= 1.2 * T_r
    assert m["overshoot_pct"] < 5.0
    # Input disturbance d = 0.5 from d_time: rejected — the output stays in the 2 % band
    # and returns to the reference, while the estimate moves by d/T² to cancel it.
    before = res.t < res.settings["d_time"]
    assert m["disturbance_recovery_time"] < T_r
    assert m["disturbance_peak"] < 0.02
    assert abs(res.y[-1] - res.r[-1]) < 1e-4
    assert res.f_hat[-1] - res.f_hat[before][-1] == pytest.approx(0.5, abs=1e-3)
    assert m["estimate_error_final"] < 1e-3


def test_continuous_nominal_loop(continuous_run):
    assert continuous_run.settings["K_P"] == 36.0
    assert continuous_run.settings["K_D"] == 12.0
    _check_nominal(continuous_run)


def test_discrete_nominal_loop(discrete_run):
    assert discrete_run.settings["Ts"] == 0.01
    assert discrete_run.settings["d_time"] == 10.0
    _check_nominal(discrete_run)


@pytest.mark.parametrize("runner", [ex.continuous_example, ex.discrete_example])
def test_saturated_actuator_bounded_and_recovers(runner):
    (res,) = runner(u_min=-2.0, u_max=2.0).runs
    assert np.all(np.abs(res.u) <= 2.0)
    assert np.mean(np.abs(res.u) == 2.0) > 0.05  # the limit really is active
    m = res.metrics
    assert m["diverged"] == 0.0
    assert np.max(np.abs(res.y)) < 1.05
    assert m["overshoot_pct"] < 2.0
    assert m["settling_time"] < 3.0
    assert abs(res.y[-1] - 1.0) < 1e-4


def _clipped_loop(tell_observer: bool) -> np.ndarray:
    """Unlimited controller, plant input clipped to ±2 downstream."""
    p = SecondOrderProcess()
    Ad, Bd = p.discretize(0.01)
    c = LADRC(1.0, 1.0, 5.0, Ts=0.01)
    x, u_plant, ys = np.zeros(2), 0.0, []
    for _ in range(1000):
        u_cmd = c.update(x[0], 1.0, u_applied=u_plant if tell_observer else None)
        u_plant = float(np.clip(u_cmd, -2.0, 2.0))
        x = Ad @ x + Bd @ np.array([u_plant, 0.0])
        ys.append(x[0])
    return np.array(ys)


def test_observer_fed_applied_input_prevents_windup():
    good = _clipped_loop(tell_observer=True)
    wound = _clipped_loop(tell_observer=False)
    assert good.max() < 1.02
    assert wound.max() > 1.2  # the failure mode the applied-input feedback avoids


def test_robustness_family():
    family = ex.robustness_family("T", (1.0, 1.5, 0.3), discrete=True)
    assert family.termination is Termination.DIVERGED and "T = 0.3" in family.message
    results = family.runs
    assert [r.name for r in results] == ["T = 1", "T = 1.5", "T = 0.3"]
    (nominal,) = ex.discrete_example().runs
    assert results[0].metrics == nominal.metrics
    assert results[1].process.T == 1.5
    assert results[1].metrics["settling_time"] > nominal.metrics["settling_time"]
    assert results[2].metrics["diverged"] == 1.0
    assert math.isinf(results[2].metrics["iae"])
    assert np.isnan(results[2].y[-1])
    with pytest.raises(ParameterError, match="parameter"):
        ex.robustness_family("b0")


def test_loop_metrics_on_known_signal():
    tau = 0.2
    t = np.linspace(0.0, 4.0, 40001)
    y = np.where(t >= 1.0, 1.0 - np.exp(-(t - 1.0) / tau), 0.0)
    r = (t >= 1.0).astype(float)
    m = ex.loop_metrics(t, r, y, r, r, y, r_time=1.0, r_amp=1.0, d_time=3.0)
    assert m["settling_time"] == pytest.approx(tau * math.log(50), abs=1e-3)
    assert m["overshoot_pct"] == 0.0
    # The trapezoid across the step adds dt/2 = 5e-5.
    assert m["iae"] == pytest.approx(tau * (1 - math.exp(-3.0 / tau)), abs=1e-4)


def test_figures(discrete_run):
    results = [discrete_run]
    for fig in (
        fx.plot_outputs(discrete_run),
        fx.plot_disturbances(discrete_run),
        fx.plot_robustness(results),
    ):
        assert isinstance(fig, Figure)
        axes = fig.get_axes()
        assert axes[-1].get_xlabel() == "time t (s)"
        assert all(ax.get_ylabel() for ax in axes)
        assert axes[0].get_legend() is not None


def test_bad_input():
    with pytest.raises(ParameterError, match="T_r"):
        LADRC(1.0, 0.0, 5.0)
    with pytest.raises(ParameterError, match="T_r"):
        LADRC(1.0, -1.0, 5.0)
    with pytest.raises(ParameterError, match="Ts"):
        LADRC(1.0, 1.0, 5.0, Ts=0.0)
    with pytest.raises(ParameterError, match="b0"):
        LADRC(0.0, 1.0, 5.0)
    with pytest.raises(ParameterError, match="k_eso"):
        LADRC(1.0, 1.0, -5.0)
    with pytest.raises(ParameterError, match="u_min"):
        LADRC(1.0, 1.0, 5.0, u_min=1.0, u_max=1.0)
    with pytest.raises(ParameterError, match="update"):
        LADRC(1.0, 1.0, 5.0).update(0.0, 1.0)
    with pytest.raises(ParameterError, match="r"):
        LADRC(1.0, 1.0, 5.0).control([1.0, 0.0, 0.0], np.zeros(3))
    c = LADRC(1.0, 1.0, 5.0, Ts=0.01)
    with pytest.raises(NonFiniteError, match="y"):
        c.update(float("nan"), 1.0)
    for field, kwargs in (("K", {"K": 0.0}), ("T", {"T": -1.0}), ("D", {"D": -0.1})):
        with pytest.raises(ParameterError, match=field):
            SecondOrderProcess(**kwargs)
    with pytest.raises(ParameterError, match="method"):
        SecondOrderProcess().step(np.zeros(2), 1.0, 0.01, method="euler")
    with pytest.raises(ParameterError, match="r_time"):
        ex.continuous_example(d_time=0.5)


def test_control_law_refuses_a_non_finite_estimate():
    ctrl = LADRC(1.0, 1.0, 10.0)
    with pytest.raises(NonFiniteError):
        ctrl.control(1.0, np.array([np.nan, 0.0, 0.0]))


def test_simulate_loop_resets_a_reused_controller():
    from quadmpc.adrc.experiments import simulate_loop

    ctrl = LADRC(1.0, 1.0, 5.0, Ts=0.01)
    kw = {"t_end": 5.0, "r_time": 1.0, "r_amp": 1.0, "d_time": 3.0, "d_amp": 0.5}
    first = simulate_loop(SecondOrderProcess(), ctrl, **kw)
    second = simulate_loop(SecondOrderProcess(), ctrl, **kw)
    np.testing.assert_array_equal(first.y, second.y)
    with pytest.raises(ParameterError, match="r_amp"):
        simulate_loop(SecondOrderProcess(), ctrl, **{**kw, "r_amp": 0.0})


def test_experiments_follow_the_result_protocol():
    res = ex.discrete_example(t_end=12.0)
    assert isinstance(res, RunResult)
    assert res.termination is Termination.COMPLETED
    cols = res.columns()
    assert set(cols) == {"run", *ex.LADRC_COLUMNS}
    assert set(res.units()) == set(cols)
    assert len(res.to_pandas()) == res.runs[0].t.size
    assert set(res.figures()) == {"outputs", "disturbances"}
    family = ex.robustness_family("K", (1.0, 2.0))
    assert set(family.figures()) == {"robustness"}
    assert set(family.metrics) == {"K = 1", "K = 2"}
    overlay = ex.LadrcResult.overlay({"a": res, "b": family})
    labels = [line.get_label() for line in overlay["outputs"].axes[0].get_lines()]
    assert {"a", "b: K = 1", "b: K = 2"} <= set(labels)
