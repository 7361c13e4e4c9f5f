name: flight-ready-thesis
description: The same design rules on the thesis vehicle, its sensor preset, moderate turbulence; every estimator over ten seeds, and calm air
scenario: thesis-circle.yaml
seeds: {start: 0, count: 10}
variants:
  kalman: {controller.design.estimator: kalman}
  eso: {controller.design.estimator: eso}
  none: {controller.design.estimator: none}
  calm: {disturbances: []}
metrics: [rmse_position, "rmse_[xyz]", max_error_position, saturation_fraction, fallbacks_total, real_time_factor]
