name: thesis-fig-3.7
figure: "3.7"
description: Scheme 1 (cascade MPC), pseudo-sinusoidal reference, no disturbance
duration: 60.0
seed: 1
vehicle: {preset: thesis}
controller:
  architecture: cascade
  estimator: {kind: none}
reference: {kind: pseudo-sine}
