name: motor-fault-hover
description: Crazyflie hovering at 0.5 m in Dryden wind with rotor 1 at 50 % from t = 10 s, isolated by the fault detector; rotor-feasible input bounds, mixing and bounds reconfigured on detection (the hover companion of motor-fault)
duration: 20.0
seed: 1
vehicle: {preset: crazyflie, overrides: {drag: [0.009, 0.009, 0.009]}}
sensors: {preset: motion-capture}
controller:
  design: {estimator: kalman, Ts_outer: 0.05, Ts_inner: 0.01}
  input_bounds: rotor  # the loops plan only what the rotors deliver together
  faults: {knowledge: detected}
reference: {kind: step, start: [0.0, 0.0, 0.0], target: [0.0, 0.0, 0.5], time: 1.0}
disturbances:
  - {kind: dryden, wind_speed_20ft: 5.0, drag_per_mass: 0.333}
faults:
  - {rotor: 1, efficiency: 0.5, t0: 10.0}
