# Monte Carlo comparison of the disturbance estimators on the thesis' Fig. 4.13 flight:
# circle in random wind, SISO MPC (scheme 2), 20 s, five wind seeds per estimator.
#   quadmpc campaign examples/campaign-estimators.yaml --workers 2
name: estimators-circle
description: Fig. 4.13 circle in random wind, 20 s - no estimator, Luenberger, ESO (z, phi, theta, psi), ESO on all six axes; seeds 0-4
scenario: thesis-fig-4.13
duration: 20.0
seeds: {start: 0, count: 5}
variants:
  none: {controller.estimator.kind: none}
  luenberger: {controller.estimator.kind: luenberger}
  eso: {controller.estimator.kind: eso}
  eso-all-axes:
    controller.estimator.kind: eso
    controller.estimator.channels: [x, y, z, phi, theta, psi]
metrics:
  - rmse_position
  - "rmse_[xyz]"
  - rmse_psi
  - "disturbance_rmse_*"
  - fallbacks_total
  - saturation_fraction
  - real_time_factor
