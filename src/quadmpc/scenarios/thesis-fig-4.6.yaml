name: thesis-fig-4.6
kind: ladrc
figure: "4.6, 4.7"
description: Discrete LADRC (Ts = 0.01 s, k_ESO = 5, current-form ESO), step reference and input disturbance from t = 10 s
experiment: discrete
params: {K: 1.0, D: 1.0, T: 1.0, b0: 1.0, T_r: 1.0, k_eso: 5.0, Ts: 0.01, form: current, t_end: 20.0, r_time: 1.0, d_time: 10.0, d_amp: 0.5}
