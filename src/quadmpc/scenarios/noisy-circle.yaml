name: noisy-circle
figure: "4.13 (noisy sensors)"
description: The Fig. 4.13 circle in wind with noisy sensors (1 cm, 0.02 m/s, 0.2°, 0.5°/s), the thesis' SISO loops with preview and Kalman filters on all six axes feeding state and disturbance to the MPC
duration: 40.0
seed: 1
vehicle: {preset: thesis}
sensors: {preset: noisy}
controller:
  architecture: siso
  preview: true
  estimator: {kind: kalman, channels: [x, y, z, phi, theta, psi], use_state: true}
reference: {kind: circle, center: [0.0, 0.0, 1.0], radius: 1.5, period: 20.0, climb_time: 5.0, entry_time: 5.0}
disturbances:
  - {kind: random-wind}
