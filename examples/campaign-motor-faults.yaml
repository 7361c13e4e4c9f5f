# Rotor 1 of the Crazyflie (rotor-feasible bounds, Kalman filters, Dryden wind): no fault
# (efficiency 1: the fault-free run over the same window), loss of 30 %, 50 % or all of it,
# at t = 8 s or 12 s, on the motor-fault circle and on a hover at 0.5 m; unknown to the
# controller (absorbed by its Kalman filters), known at its onset, or isolated by the fault
# detector; three wind seeds each (144 runs, about 10 minutes on two cores). Prints one
# table per group and the success table (outcomes) last.
#   quadmpc campaign examples/campaign-motor-faults.yaml --workers 2
name: motor-faults
description: motor-fault circle and hover - reference x fault size x fault time x knowledge, seeds 0-2
scenario: motor-fault
seeds: {start: 0, count: 3}
grid:
  reference:
    - {kind: circle, center: [0.0, 0.0, 0.5], radius: 0.5, period: 8.0, climb_time: 3.0, entry_time: 3.0}
    - {kind: step, start: [0.0, 0.0, 0.0], target: [0.0, 0.0, 0.5], time: 1.0}
  faults:
    - [{rotor: 1, efficiency: 1.0, t0: 8.0}]
    - [{rotor: 1, efficiency: 0.7, t0: 8.0}]
    - [{rotor: 1, efficiency: 0.5, t0: 8.0}]
    - [{rotor: 1, efficiency: 0.0, t0: 8.0}]
    - [{rotor: 1, efficiency: 1.0, t0: 12.0}]
    - [{rotor: 1, efficiency: 0.7, t0: 12.0}]
    - [{rotor: 1, efficiency: 0.5, t0: 12.0}]
    - [{rotor: 1, efficiency: 0.0, t0: 12.0}]
variants:
  unknown: {controller.faults.knowledge: unknown}
  known: {controller.faults.knowledge: known}
  detected: {controller.faults.knowledge: detected}
metrics:
  - rmse_position
  - rmse_position_after_fault
  - max_error_*
  - detection_delay
  - false_detections
  - "hold_*"
  - saturation_fraction
  - "shortfall_rms_*"
