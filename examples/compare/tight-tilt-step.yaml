# Every controller on a 2 m step in x with the tilt bound at 10 degrees (the designed
# Crazyflie of crazyflie-circle, Dryden wind, Kalman filters), seeds 0-9: where
# constraints matter. The MPC loops bound each tilt axis; the baselines are told the same
# bound (controller.design.rules.max_tilt). Part of the controller comparison:
#   python examples/compare/table.py
name: compare-tight-tilt-step
description: 2 m step in x, tilt bound 10 deg - every controller, seeds 0-9
scenario: crazyflie-circle
seeds: {start: 0, count: 10}
set:
  duration: 8.0
  reference: {kind: step, start: [0.0, 0.0, 0.5], target: [2.0, 0.0, 0.5], time: 1.0}
  controller.design.rules.max_tilt: 10 deg
variants:
  mpc-siso: {controller.architecture: siso}
  pid: {controller.architecture: pid}
  se3: {controller.architecture: se3}
  lqr: {controller.architecture: lqr}
  mpc-central: {controller.architecture: mpc-central}
  ladrc: {controller.architecture: ladrc}
  nladrc: {controller.architecture: nladrc}
metrics: [rmse_position, "max_error_[xyz]", tilt_max, saturation_fraction, effort_w_rms, solve_us_median, solve_us_p95]
