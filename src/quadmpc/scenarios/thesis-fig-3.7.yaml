name: thesis-fig-3.7
figure: "3.7"
description: Scheme 1 (cascade MPC), pseudo-sinusoidal reference, no disturbance
duration: 60.0
seed: 1
vehicle: {preset: thesis}
controller:
  architecture: cascade
  preview: false  # the thesis' MPC holds r(t) over its horizon (docs/conventions.md)
  estimator: {kind: none}
reference: {kind: pseudo-sine}
