# Every controller on the thesis' Fig. 4.13 circle in random wind (thesis vehicle, ESOs on
# all six axes, reference preview), seeds 0-9. Part of the controller comparison:
#   python examples/compare/table.py
name: compare-thesis-circle
description: Fig. 4.13 circle in random wind - every controller, seeds 0-9
scenario: thesis-fig-4.13-all-axes
seeds: {start: 0, count: 10}
set: {controller.preview: true}
variants:
  mpc-siso: {controller.architecture: siso}
  mpc-cascade: {controller.architecture: cascade}
  pid: {controller.architecture: pid}
  se3: {controller.architecture: se3}
  lqr: {controller.architecture: lqr}
  mpc-central: {controller.architecture: mpc-central}
  ladrc: {controller.architecture: ladrc}
  nladrc: {controller.architecture: nladrc}
  nmpc: {controller.architecture: nmpc}
metrics: [rmse_position, "max_error_[xyz]", tilt_max, saturation_fraction, effort_w_rms, solve_us_median, solve_us_p95]
