"""Rotor-feasible input bounds and rotor-fault handling in closed loop (issue 11's
acceptance): the thesis' Fig. 3.9 step with the bounds the rotors deliver together, and
rotor faults known, unknown or detected, with degraded modes that are never a success."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc import load_scenario, simulate_scenario
from quadmpc.errors import ConfigError
from quadmpc.model.frames import euler_to_matrix
from quadmpc.result import Termination

ROTOR = {"controller.input_bounds": "rotor"}
#: The thesis vehicle hovering 1 m up, ESOs on all six axes (the Fig. 4.13 observer).
HOVER = {
    "duration": 12.0,
    "reference": {"kind": "step", "start": [0, 0, 1], "target": [0, 0, 1], "time": 1.0},
    "controller.estimator.channels": ["x", "y", "z", "phi", "theta", "psi"],
    "disturbances": [],
    **ROTOR,
}


def _fly(name, **over):
    return simulate_scenario(load_scenario(name, over))


def _delivered_equals_planned_off_bounds(res) -> float:
    """Largest |planned − delivered| body input over the steps with no rotor at a bound."""
    p = res.params
    free = ~np.any((res.w <= p.w_min + 1e-12) | (res.w >= p.w_max - 1e-12), axis=1)
    assert free.mean() > 0.9
    scale = np.array([4 * p.kf, p.kf * p.arm_length, p.kf * p.arm_length, 2 * p.km])
    return float(np.max(np.abs(res.U_cmd - res.U)[free] / scale))


@pytest.fixture(scope="module")
def step_runs():
    return {
        "fixed": _fly("thesis-fig-3.9"),
        "rotor": _fly("thesis-fig-3.9", **ROTOR),
        "z-alone": _fly("thesis-fig-3.9", **ROTOR, **{"reference.target": [0, 0, 1]}),
    }


def test_fixed_boxes_plan_what_the_rotors_do_not_deliver(step_runs):
    m = step_runs["fixed"].metrics
    assert m["saturation_fraction"] > 0.03  # the 5.5 %
    assert m["shortfall_max_F"] > 10.0 and m["shortfall_max_tau_x"] > 1.0


def test_rotor_bounds_plan_only_what_the_rotors_deliver(step_runs):
    res = step_runs["rotor"]
    m = res.metrics
    assert res.termination is Termination.COMPLETED
    assert m["saturation_fraction"] < 0.005
    assert _delivered_equals_planned_off_bounds(res) < 1e-6
    fixed = step_runs["fixed"].metrics
    for ax in ("x", "y"):
        assert abs(m[f"overshoot_pct_{ax}"] - fixed[f"overshoot_pct_{ax}"]) <= 1.0
        assert abs(m[f"settling_time_{ax}"] - fixed[f"settling_time_{ax}"]) <= 0.5
    # z: the thesis' boxes clipped the climb's thrust (damping the step); with the rotor
    # bounds the climb is the z loop's own, as flown alone
    alone = step_runs["z-alone"].metrics
    assert abs(m["overshoot_pct_z"] - alone["overshoot_pct_z"]) <= 0.5
    assert abs(m["settling_time_z"] - alone["settling_time_z"]) <= 0.1


def test_fault_tolerance_needs_the_controller_to_know(tmp_path):
    """Thesis vehicle, rotor 1 at 75 %: told, the reconfigured controller holds hover with
    full attitude; detected, it is isolated within 0.5 s; untold, the ESOs absorb it."""
    fault = {"faults": [{"rotor": 1, "efficiency": 0.75, "t0": 6.0}]}
    runs = {
        k: _fly("thesis-fig-4.13-all-axes", **HOVER, **fault, **{"controller.faults.knowledge": k})
        for k in ("known", "detected", "unknown")
    }
    for res in runs.values():
        assert res.termination is Termination.COMPLETED, res.message
    known, detected, unknown = (runs[k].metrics for k in ("known", "detected", "unknown"))
    assert known["detection_delay"] == 0.0
    assert 0.0 < detected["detection_delay"] <= 0.5 and detected["false_detections"] == 0
    assert unknown["detection_delay"] == np.inf
    ev = [e for e in runs["detected"].events if e["kind"] == "fault-detected"]
    assert ev[0]["rotor"] == 1 and abs(ev[0]["efficiency"] - 0.75) < 0.05
    assert known["max_error_x"] < 0.01 < unknown["max_error_x"]
    # the unknown fault costs the rotors' clipping; the reconfigured ones plan around it
    assert known["shortfall_max_F"] < 1e-6 < unknown["shortfall_max_F"]


def test_no_false_detection_in_wind():
    res = _fly(
        "thesis-fig-4.13-all-axes",
        **{**HOVER, "disturbances": [{"kind": "random-wind"}]},
        **{"controller.faults.knowledge": "detected"},
    )
    assert res.termination is Termination.COMPLETED
    assert not res.events and "detection_delay" not in res.metrics


def test_losing_yaw_is_degraded_never_completed():
    """Rotor 1 at 50 %: the thesis vehicle ('+', hover at w = 0.7) can hover only with a
    yaw torque of at least 8.8 N·m; the controller gives yaw up and holds its position."""
    res = _fly(
        "thesis-fig-4.13-all-axes",
        **HOVER,
        faults=[{"rotor": 1, "efficiency": 0.5, "t0": 6.0}],
        **{"controller.faults.knowledge": "known", "controller.faults.on_loss": "hold"},
    )
    assert res.termination is Termination.DEGRADED and "yaw" in res.message
    m = res.metrics
    assert m["hold_time"] >= 5.0 and m["hold_error_max"] < 1.0
    assert m["hold_yaw_rate_max"] > 1.0  # the heading spins
    assert [e["kind"] for e in res.events] == ["fault-known", "degraded"]


def test_total_loss_of_a_rotor_is_never_a_success():
    """Rotor 1 lost: on the thesis vehicle hover itself is impossible (2·28 N of thrust
    left on the other axis against 78.4 N of weight)."""
    res = _fly(
        "thesis-fig-4.13-all-axes",
        **HOVER,
        faults=[{"rotor": 1, "efficiency": 0.0, "t0": 6.0}],
        **{"controller.faults.knowledge": "known"},
    )
    assert res.termination not in (Termination.COMPLETED,)
    assert res.events[1]["kind"] == "hover-impossible"


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ({"controller.allocation.priority": [["F"], ["tau_x"]]}, "priority"),
        ({"controller.allocation.priority": [["F", "thrust"]]}, "controller.allocation.priority"),
        ({"controller.allocation.weights": {"F": -1}}, "controller.allocation.weights.F"),
        ({"controller.faults.knowledge": "guessed"}, "controller.faults.knowledge"),
        ({"controller.faults.detector.threshold": 2}, "controller.faults.detector.threshold"),
        ({"controller.input_bounds": "soft"}, "controller.input_bounds"),
        (
            {"controller.architecture": "cascade", "controller.faults.knowledge": "known"},
            "siso",
        ),
    ],
)
def test_bad_allocation_and_fault_settings_name_the_field(override, fragment):
    with pytest.raises(ConfigError) as err:
        load_scenario("thesis-fig-4.13", override)
    assert fragment in str(err.value)
    assert len(str(err.value).splitlines()) == 1


def test_rmse_after_a_fault_and_a_null_fault():
    """A fault of efficiency 1 changes nothing and measures the window of a fault-free run:
    from t0 = 0 on, over every plant step, it is the run's own plant-rate RMSE."""
    over = {"duration": 3.0, "log": {"rate": "plant"}, **ROTOR}
    plain = _fly("thesis-fig-3.9", **over)
    null = _fly("thesis-fig-3.9", **over, faults=[{"rotor": 2, "efficiency": 1.0, "t0": 0.0}])
    m = null.metrics
    assert m["rmse_position"] == plain.metrics["rmse_position"]
    assert abs(m["rmse_position_after_fault"] - m["rmse_position"]) <= 1e-12 * m["rmse_position"]
    assert m["detection_delay"] == np.inf and m["false_detections"] == 0 and not null.events
    late = _fly("thesis-fig-3.9", **over, faults=[{"rotor": 2, "efficiency": 1.0, "t0": 2.0}])
    after = late.t >= 2.0
    err = late.x[after, 0:3] - late.ref_pos[after]
    expected = np.sqrt(np.sum(err**2) / after.sum())
    assert abs(late.metrics["rmse_position_after_fault"] - expected) <= 1e-12 * expected
    assert late.metrics["rmse_position_after_fault"] < m["rmse_position"]  # the step is over


def test_crazyflie_circle_with_half_a_rotor_known_detected_unknown():
    """Issue 11's acceptance on the motor-fault circle (rotor 1 at 50 % from t = 10 s):
    known, the RMSE after the fault stays within 2× the fault-free run's over the same
    window; detected within 0.5 s and, once recovered (from 4 s after the fault), as good
    as known; unknown, bounded and reported as completed with a larger error."""

    def fly(knowledge, efficiency=0.5):
        res = _fly(
            "motor-fault",
            faults=[{"rotor": 1, "efficiency": efficiency, "t0": 10.0}],
            **{"controller.faults.knowledge": knowledge},
        )
        assert res.termination is Termination.COMPLETED, res.message
        late = res.t >= 14.0
        err = np.linalg.norm(res.x[late, 0:3] - res.ref_pos[late], axis=1)
        return res.metrics, float(np.sqrt(np.mean(err**2)))

    (free, free_late), (known, known_late) = fly("known", 1.0), fly("known")
    (detected, detected_late), (unknown, unknown_late) = fly("detected"), fly("unknown")
    assert known["rmse_position_after_fault"] <= 2.0 * free["rmse_position_after_fault"]
    assert 0.0 < detected["detection_delay"] <= 0.5 and detected["false_detections"] == 0
    assert abs(detected_late - known_late) <= 0.05 * known_late
    assert abs(known_late - free_late) <= 0.05 * free_late  # reconfigured: as if healthy
    assert unknown["rmse_position_after_fault"] > 2.0 * known["rmse_position_after_fault"]
    assert unknown_late > known_late and np.isfinite(unknown["rmse_position_after_fault"])


def test_tilt_max_is_the_largest_angle_of_the_body_axis_from_the_vertical():
    """tilt_max against the body z axis of the rotation matrix (quadmpc.model.frames),
    over every plant step of a diagonal step (both tilt axes at once)."""
    res = _fly("thesis-fig-3.9", duration=4.0, log={"rate": "plant"})
    R = euler_to_matrix(res.x[:, 6:9])
    expected = float(np.max(np.arccos(np.clip(R[:, 2, 2], -1.0, 1.0))))
    assert abs(res.metrics["tilt_max"] - expected) <= 1e-9
    assert res.metrics["tilt_max"] > np.max(np.abs(res.x[:, 6:8]))  # the cone, not the box
