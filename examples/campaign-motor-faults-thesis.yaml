# Rotor 1 of the thesis vehicle on the Fig. 4.13 circle (ESOs on all six axes, reference
# preview, rotor-feasible bounds, random wind): no fault (efficiency 1), loss of 30 %, 50 %
# or all of it from t = 10 s, unknown, known or detected; three wind seeds (36 runs, about
# two minutes on two cores). On this vehicle (hover at w = 0.7) full-attitude hover survives
# a loss of 30 % at most: at 50 % the controller gives up yaw and holds, at 0 % no hover is
# possible. Prints one table per group and the success table (outcomes) last.
#   quadmpc campaign examples/campaign-motor-faults-thesis.yaml --workers 2
name: motor-faults-thesis
description: Fig. 4.13 circle, thesis vehicle - fault size x knowledge, seeds 0-2
scenario: thesis-fig-4.13-all-axes
seeds: {start: 0, count: 3}
set: {controller.preview: true, controller.input_bounds: rotor}
grid:
  faults:
    - [{rotor: 1, efficiency: 1.0, t0: 10.0}]
    - [{rotor: 1, efficiency: 0.7, t0: 10.0}]
    - [{rotor: 1, efficiency: 0.5, t0: 10.0}]
    - [{rotor: 1, efficiency: 0.0, t0: 10.0}]
variants:
  unknown: {controller.faults.knowledge: unknown}
  known: {controller.faults.knowledge: known}
  detected: {controller.faults.knowledge: detected}
metrics:
  - rmse_position
  - rmse_position_after_fault
  - detection_delay
  - false_detections
  - "hold_*"
  - saturation_fraction
