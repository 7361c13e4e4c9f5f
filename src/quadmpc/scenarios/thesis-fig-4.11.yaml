name: thesis-fig-4.11
figure: "4.11"
description: Scheme 2 with four discrete ESOs (4.6-4.7), pseudo-sinusoidal reference, random wind
duration: 60.0
seed: 1
vehicle: {preset: thesis}
controller:
  architecture: siso
  preview: false  # the thesis' MPC holds r(t) over its horizon (docs/conventions.md)
  estimator: {kind: eso}
reference: {kind: pseudo-sine}
disturbances:
  - {kind: random-wind}
