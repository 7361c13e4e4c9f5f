name: thesis-fig-3.12
figure: "3.12"
description: Scheme 2 (SISO MPC), circle in 3D under random wind, no estimator
duration: 40.0
seed: 1
vehicle: {preset: thesis}
controller:
  architecture: siso
  preview: false  # the thesis' MPC holds r(t) over its horizon (docs/conventions.md)
  estimator: {kind: none}
reference: {kind: circle, center: [0.0, 0.0, 1.0], radius: 1.5, period: 20.0, climb_time: 5.0, entry_time: 5.0}
disturbances:
  - {kind: random-wind}
