# Every controller on the motor-fault circle (the designed Crazyflie, rotor 1 at 50 % from
# t = 10 s, Dryden wind), seeds 0-9. The SISO MPC reconfigures once its detector isolates
# the fault (mpc-siso) or is left to absorb it (mpc-siso-unknown, as every baseline: they
# do not reconfigure). Part of the controller comparison:
#   python examples/compare/table.py
name: compare-motor-fault
description: motor-fault circle - every controller, seeds 0-9
scenario: motor-fault
seeds: {start: 0, count: 10}
variants:
  mpc-siso: {controller.architecture: siso, controller.faults.knowledge: detected}
  mpc-siso-unknown: {controller.architecture: siso, controller.faults.knowledge: unknown}
  pid: {controller.architecture: pid, controller.faults.knowledge: unknown}
  se3: {controller.architecture: se3, controller.faults.knowledge: unknown}
  lqr: {controller.architecture: lqr, controller.faults.knowledge: unknown}
  mpc-central: {controller.architecture: mpc-central, controller.faults.knowledge: unknown}
  ladrc: {controller.architecture: ladrc, controller.faults.knowledge: unknown}
  nladrc: {controller.architecture: nladrc, controller.faults.knowledge: unknown}
  nmpc: {controller.architecture: nmpc, controller.faults.knowledge: unknown}
metrics: [rmse_position, rmse_position_after_fault, "max_error_[xyz]", tilt_max, saturation_fraction, effort_w_rms, solve_us_median, solve_us_p95]
