name: thesis-fig-3.15
figure: "3.15"
description: Disturbances true vs estimated by the Luenberger estimators (run of Fig. 3.14)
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
