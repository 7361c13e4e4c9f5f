name: crazyflie-circle
description: Crazyflie 2.x (27 g, "x" layout) flying a 0.5 m circle in wind, SISO MPC with ESOs on all six axes, fast loops
duration: 20.0
seed: 1
vehicle: {preset: crazyflie}
controller:
  architecture: siso
  estimator:
    kind: eso
    channels: [x, y, z, phi, theta, psi]
    eso: {Ts: 0.002, T_r: 0.4, k_eso: 5.0, form: current}
  loops:
    x: {Ts: 0.05, N: 30, Q: 10.0, R: 20.0, bounds: {x: [-3, 3], vx: [-1.5, 1.5], theta: ["-20 deg", "20 deg"]}}
    y: {Ts: 0.05, N: 30, Q: 10.0, R: 20.0, bounds: {y: [-3, 3], vy: [-1.5, 1.5], phi: ["-20 deg", "20 deg"]}}
    theta: {Ts: 0.01, N: 15, Q: 1000.0, R: 1.0e+4, bounds: {theta: ["-25 deg", "25 deg"], q: ["-300 deg/s", "300 deg/s"]}}
    phi: {Ts: 0.01, N: 15, Q: 1000.0, R: 1.0e+4, bounds: {phi: ["-25 deg", "25 deg"], p: ["-300 deg/s", "300 deg/s"]}}
    psi: {Ts: 0.01, N: 15, Q: 10.0, R: 1.0e+4, bounds: {r: ["-200 deg/s", "200 deg/s"]}}
    z: {Ts: 0.01, N: 15, Q: 500.0, R: 100.0, bounds: {z: [-0.5, 2.0], vz: [-1, 1]}}
reference: {kind: circle, center: [0.0, 0.0, 0.5], radius: 0.5, period: 8.0, climb_time: 3.0, entry_time: 3.0}
disturbances:
  # The thesis wind shape, scaled to a 27 g vehicle (about 5 % of its authority).
  - {kind: random-wind, mean: [0.3, 0.2, -0.3, 5.0, 5.0, 2.0], std: [0.2, 0.2, 0.3, 3.0, 3.0, 1.0], correlation_time: 0.5}
