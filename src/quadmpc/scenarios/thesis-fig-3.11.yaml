name: thesis-fig-3.11
figure: "3.11"
description: Scheme 2 (SISO MPC), pseudo-sinusoidal reference under random wind, no estimator
duration: 60.0
seed: 1
vehicle: {preset: thesis}
controller:
  architecture: siso
  preview: false  # the thesis' MPC holds r(t) over its horizon (docs/conventions.md)
  estimator: {kind: none}
reference: {kind: pseudo-sine}
disturbances:
  - {kind: random-wind}
