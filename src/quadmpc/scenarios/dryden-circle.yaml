name: dryden-circle
description: Thesis vehicle on the Fig. 4.13 circle in Dryden turbulence (5 m/s wind at 20 ft), SISO MPC with ESOs on all six axes and DARE terminal weights
duration: 40.0
seed: 1
vehicle: {preset: thesis}
controller:
  architecture: siso
  estimator: {kind: eso, channels: [x, y, z, phi, theta, psi]}
  loops:
    x: {terminal: dare}
    y: {terminal: dare}
    psi: {terminal: dare}
reference: {kind: circle, center: [0.0, 0.0, 1.0], radius: 1.5, period: 20.0, climb_time: 5.0, entry_time: 5.0}
disturbances:
  - {kind: dryden, wind_speed_20ft: 5.0, wind_direction: 0.5}
