name: thesis-fig-4.3
kind: ladrc
figure: "4.3, 4.4"
description: Continuous LADRC on the second-order process K = D = T = 1 (Kp = 36, Kd = 12), step reference and input disturbance
experiment: continuous
params: {K: 1.0, D: 1.0, T: 1.0, b0: 1.0, T_r: 1.0, k_eso: 10.0, t_end: 10.0, r_time: 1.0, d_time: 5.0, d_amp: 0.5}
