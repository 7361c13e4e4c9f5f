# Rotor 1 of the Crazyflie on the motor-fault circle: loss of 30 %, 50 % or all of it, at
# t = 8 s or 12 s, unknown to the controller (absorbed by its Kalman filters), known at its
# onset, or isolated by the fault detector; three wind seeds each (54 runs).
#   quadmpc campaign examples/campaign-motor-faults.yaml --workers 2
name: motor-faults
description: motor-fault circle - fault size x fault time x knowledge, seeds 0-2
scenario: motor-fault
seeds: {start: 0, count: 3}
grid:
  faults:
    - [{rotor: 1, efficiency: 0.7, t0: 8.0}]
    - [{rotor: 1, efficiency: 0.5, t0: 8.0}]
    - [{rotor: 1, efficiency: 0.0, t0: 8.0}]
    - [{rotor: 1, efficiency: 0.7, t0: 12.0}]
    - [{rotor: 1, efficiency: 0.5, t0: 12.0}]
    - [{rotor: 1, efficiency: 0.0, t0: 12.0}]
variants:
  unknown: {controller.faults.knowledge: unknown}
  known: {controller.faults.knowledge: known}
  detected: {controller.faults.knowledge: detected}
metrics:
  - rmse_position
  - max_error_*
  - detection_delay
  - false_detections
  - "hold_*"
  - saturation_fraction
  - "shortfall_rms_*"
