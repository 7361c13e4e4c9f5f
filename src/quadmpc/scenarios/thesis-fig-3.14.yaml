name: thesis-fig-3.14
figure: "3.14"
description: Scheme 2 with Luenberger disturbance estimators (3.5), pseudo-sinusoidal reference, random wind
duration: 60.0
seed: 1
vehicle: {preset: thesis}
controller:
  architecture: siso
  preview: false  # the thesis' MPC holds r(t) over its horizon (docs/conventions.md)
  estimator: {kind: luenberger}
reference: {kind: pseudo-sine}
disturbances:
  - {kind: random-wind}
