name: path-rectangle
description: Crazyflie 2.x on a 4 m x 2 m rectangular line course at 1 m height and 1 m/s (corners rounded to 0.25 m) in Dryden turbulence (5 m/s wind) and a 1.5 s head-wind gust before the first corner, SISO MPC designed for the vehicle, flown by path following (closest point plus 0.1 m look-ahead; reference.follow=time flies the same path on its schedule)
duration: 18.0
seed: 1
vehicle: {preset: crazyflie, overrides: {drag: [0.009, 0.009, 0.009]}}
sensors: {preset: motion-capture}
controller: {design: {estimator: kalman, Ts_outer: 0.05, Ts_inner: 0.01}}
reference:
  kind: path
  waypoints: [[0.0, 0.0, 1.0], [4.0, 0.0, 1.0], [4.0, 2.0, 1.0], [0.0, 2.0, 1.0], [0.0, 0.0, 1.0]]
  speed: 1.0
  max_acceleration: 1.0
  lateral_acceleration: 1.0
  corner_radius: 0.25
  follow: path
  lookahead: 0.1
disturbances:
  - {kind: dryden, wind_speed_20ft: 5.0, drag_per_mass: 0.333}
  - {kind: step, value: [-3.0, 0.0, 0.0, 0.0, 0.0, 0.0], t0: 2.0, t1: 3.5}
