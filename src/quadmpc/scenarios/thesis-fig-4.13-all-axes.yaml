name: thesis-fig-4.13-all-axes
figure: "4.13"
description: Circle in 3D under random wind, SISO MPC (scheme 2) with discrete ESOs on all six axes (x and y too, this project's option)
duration: 40.0
seed: 1
vehicle: {preset: thesis}
controller:
  architecture: siso
  preview: false  # the thesis' MPC holds r(t) over its horizon (docs/conventions.md)
  estimator:
    kind: eso
    channels: [x, y, z, phi, theta, psi]  # the thesis estimates z, φ, θ, ψ only
    eso: {Ts: 0.01, T_r: 2.0, k_eso: 5.0, form: current}
reference: {kind: circle, center: [0.0, 0.0, 1.0], radius: 1.5, period: 20.0, climb_time: 5.0, entry_time: 5.0}
disturbances:
  - {kind: random-wind}
