name: thesis-fig-3.10
figure: "3.10"
description: Scheme 2 (SISO MPC), pseudo-sinusoidal reference, no disturbance
duration: 60.0
seed: 1
vehicle: {preset: thesis}
controller:
  architecture: siso
  preview: false  # the thesis' MPC holds r(t) over its horizon (docs/conventions.md)
  estimator: {kind: none}
reference: {kind: pseudo-sine}
