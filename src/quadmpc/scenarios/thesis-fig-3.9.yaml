name: thesis-fig-3.9
figure: "3.9"
description: Scheme 2 (SISO MPC), 1 m step in x, y, z, no disturbance
duration: 20.0
seed: 1
vehicle: {preset: thesis}
controller:
  architecture: siso
  preview: false  # the thesis' MPC holds r(t) over its horizon (docs/conventions.md)
  estimator: {kind: none}
reference: {kind: step, start: [0.0, 0.0, 0.0], target: [1.0, 1.0, 1.0], time: 1.0}
