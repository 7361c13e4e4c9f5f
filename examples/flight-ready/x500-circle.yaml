name: flight-ready-x500
description: Holybro X500 (12.5 ms motors) on a 2 m circle in moderate Dryden turbulence with GPS-like sensors, SISO MPC designed for the vehicle
duration: 30.0
seed: 0
vehicle: {preset: x500, overrides: {drag: [0.4, 0.4, 0.4]}}
sensors: {preset: gps}
controller: {design: {estimator: kalman, Ts_outer: 0.05, Ts_inner: 0.01}}
reference: {kind: circle, center: [0.0, 0.0, 2.0], radius: 2.0, period: 15.0, climb_time: 4.0, entry_time: 4.0}
disturbances:
  - {kind: dryden, wind_speed_20ft: 5.0, drag_per_mass: 0.2}
