name: thesis-fig-4.13-preview
figure: "4.13"
description: Circle in 3D under random wind, SISO MPC (scheme 2) with four discrete ESOs (z, φ, θ, ψ); with reference preview (this project's option)
duration: 40.0
seed: 1
vehicle: {preset: thesis}
controller:
  architecture: siso
  preview: true  # the loops see the trajectory over their horizon (not the thesis')
  estimator:
    kind: eso
    channels: [z, phi, theta, psi]
    eso: {Ts: 0.01, T_r: 2.0, k_eso: 5.0, form: current}
reference: {kind: circle, center: [0.0, 0.0, 1.0], radius: 1.5, period: 20.0, climb_time: 5.0, entry_time: 5.0}
disturbances:
  - {kind: random-wind}
