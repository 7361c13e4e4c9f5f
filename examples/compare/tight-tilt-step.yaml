# Every controller on a 2 m step in x with the tilt bound at 10 degrees (the designed
# Crazyflie of crazyflie-circle, motion-capture noise, Kalman filters, calm air: in its
# 5 m/s Dryden wind 10 degrees of tilt barely hold the vehicle against the drag), seeds
# 0-9: where constraints matter. The MPC loops bound each tilt axis; the baselines are told the same
# bound (controller.design.rules.max_tilt). Part of the controller comparison:
#   python examples/compare/table.py
name: compare-tight-tilt-step
description: 2 m step in x, tilt bound 10 deg, calm air - every controller, seeds 0-9
scenario: crazyflie-circle
seeds: {start: 0, count: 10}
set:
  duration: 8.0
  reference: {kind: step, start: [0.0, 0.0, 0.5], target: [2.0, 0.0, 0.5], time: 1.0}
  controller.design.rules.max_tilt: 10 deg
  disturbances: []
variants:
  mpc-siso: {controller.architecture: siso}
  pid: {controller.architecture: pid}
  se3: {controller.architecture: se3}
  lqr: {controller.architecture: lqr}
  mpc-central: {controller.architecture: mpc-central}
  ladrc: {controller.architecture: ladrc}
  nladrc: {controller.architecture: nladrc}
  nmpc: {controller.architecture: nmpc}
metrics: [rmse_position, "max_error_[xyz]", tilt_max, saturation_fraction, effort_w_rms, solve_us_median, solve_us_p95]
