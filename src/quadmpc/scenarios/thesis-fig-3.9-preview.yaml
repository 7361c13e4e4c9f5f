name: thesis-fig-3.9-preview
figure: "3.9"
description: Scheme 2 (SISO MPC), 1 m step in x, y, z, no disturbance; with reference preview (this project's option)
duration: 20.0
seed: 1
vehicle: {preset: thesis}
controller:
  architecture: siso
  preview: true  # the loops see the trajectory over their horizon (not the thesis')
  estimator: {kind: none}
reference: {kind: step, start: [0.0, 0.0, 0.0], target: [1.0, 1.0, 1.0], time: 1.0}
