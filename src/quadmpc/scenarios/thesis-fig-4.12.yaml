name: thesis-fig-4.12
figure: "4.12"
description: Disturbances true vs estimated by the discrete ESOs (run of Fig. 4.11)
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
