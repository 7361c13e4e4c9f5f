name: x500-figure-eight
description: Holybro X500 (2 kg, 12.5 ms motors) on an 8 m figure-eight in strong Dryden turbulence (10 m/s wind), GPS-like sensors, SISO MPC designed for the vehicle, Kalman filters on all six axes
duration: 40.0
seed: 1
vehicle: {preset: x500, overrides: {drag: [0.4, 0.4, 0.4]}}
sensors: {preset: gps}
controller: {design: {estimator: kalman, Ts_outer: 0.05, Ts_inner: 0.01}}
reference: {kind: figure-eight, center: [0.0, 0.0, 2.0], amplitude: [4.0, 2.0], period: 20.0, climb_time: 4.0, entry_time: 4.0}
disturbances:
  - {kind: dryden, wind_speed_20ft: 10.0, drag_per_mass: 0.2}
