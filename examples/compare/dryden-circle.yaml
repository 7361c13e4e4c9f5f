# Every controller on the Fig. 4.13 circle in Dryden turbulence (thesis vehicle, ESOs on
# all six axes, DARE terminal weights, reference preview; its SISO loops have no cascade
# form), seeds 0-9. Part of the controller comparison:
#   python examples/compare/table.py
name: compare-dryden-circle
description: Fig. 4.13 circle in Dryden turbulence - every controller, seeds 0-9
scenario: dryden-circle
seeds: {start: 0, count: 10}
set: {controller.preview: true}
variants:
  mpc-siso: {controller.architecture: siso}
  pid: {controller.architecture: pid, controller.loops: {}}
  se3: {controller.architecture: se3, controller.loops: {}}
  lqr: {controller.architecture: lqr, controller.loops: {}}
  mpc-central: {controller.architecture: mpc-central, controller.loops: {}}
  ladrc: {controller.architecture: ladrc, controller.loops: {}}
  nladrc: {controller.architecture: nladrc, controller.loops: {}}
  nmpc: {controller.architecture: nmpc, controller.loops: {}}
metrics: [rmse_position, "max_error_[xyz]", tilt_max, saturation_fraction, effort_w_rms, solve_us_median, solve_us_p95]
