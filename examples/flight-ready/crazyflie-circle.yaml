name: flight-ready-crazyflie
description: Crazyflie 2.x (72 ms motors) on a 0.5 m circle in moderate Dryden turbulence with motion-capture sensors, SISO MPC designed for the vehicle
duration: 20.0
seed: 0
vehicle: {preset: crazyflie, overrides: {drag: [0.009, 0.009, 0.009]}}
sensors: {preset: motion-capture}
controller: {design: {estimator: kalman, Ts_outer: 0.05, Ts_inner: 0.01}}
reference: {kind: circle, center: [0.0, 0.0, 0.5], radius: 0.5, period: 8.0, climb_time: 3.0, entry_time: 3.0}
disturbances:
  - {kind: dryden, wind_speed_20ft: 5.0, drag_per_mass: 0.333}
