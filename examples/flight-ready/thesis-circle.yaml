name: flight-ready-thesis
description: Thesis vehicle (8 kg, instantaneous rotors) on the Fig. 4.13 circle in moderate Dryden turbulence with noisy sensors, SISO MPC designed for the vehicle
duration: 40.0
seed: 0
vehicle: {preset: thesis, overrides: {drag: [0.8, 0.8, 0.8]}}
sensors: {preset: noisy}
controller: {design: {estimator: kalman, Ts_outer: 0.1, Ts_inner: 0.02}}
reference: {kind: circle, center: [0.0, 0.0, 1.0], radius: 1.5, period: 20.0, climb_time: 5.0, entry_time: 5.0}
disturbances:
  - {kind: dryden, wind_speed_20ft: 5.0, drag_per_mass: 0.1}
