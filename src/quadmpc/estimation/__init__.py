"""Disturbance estimation: Luenberger and Kalman disturbance observers, extended state observers.

* :class:`DisturbanceObserver` — state and constant-disturbance observer of any discrete
  (A, B, C), thesis Section 3.5 (3.25–3.30).
* :class:`DisturbanceKalmanFilter` — steady-state Kalman filter of the same augmented model
  with a random-walk disturbance, fusing every measured state; built from per-sample
  covariances, continuous noise intensities (:meth:`~DisturbanceKalmanFilter.from_continuous`)
  or a channel's physical quantities (:meth:`~DisturbanceKalmanFilter.for_channel`).
* :class:`ESO` — continuous linear extended state observer of order n (4.2–4.4, 4.17–4.18).
* :class:`DiscreteESO` — ZOH-discretized ESO, current or prediction form (4.24–4.34), with
  optional known drag; order 1 on a measured velocity is the velocity ESO.
* :func:`thesis_quadrotor_esos` — the four quadrotor ESOs of the thesis' MPC design (4.39).
* :class:`ChannelModel`, :func:`eso_bank`, :class:`ObserverBank` — per-channel ESOs with their
  own bandwidths, stacked into one block-diagonal observer.
* :func:`estimate_noise_std`, :func:`estimate_noise_covariance`,
  :func:`disturbance_bandwidth`, :func:`noise_limited_bandwidth` — noise gain and
  disturbance-tracking bandwidth of any of these observers, and the bandwidth rule.
* :class:`DiscreteLuenberger` — the shared discrete observer (prediction/current form) for
  any model and gain.
"""

from quadmpc.estimation._observer import DiscreteLuenberger
from quadmpc.estimation.analysis import (
    disturbance_bandwidth,
    disturbance_response,
    estimate_noise_covariance,
    estimate_noise_std,
    noise_limited_bandwidth,
)
from quadmpc.estimation.bank import ChannelModel, ObserverBank, eso_bank
from quadmpc.estimation.disturbance import DisturbanceObserver
from quadmpc.estimation.eso import (
    ESO,
    DiscreteESO,
    discrete_eso_gains,
    discrete_eso_gains_closed_form,
    discrete_eso_model,
    eso_gains,
    eso_model,
    settling_time_pole,
    thesis_quadrotor_esos,
)
from quadmpc.estimation.kalman import DisturbanceKalmanFilter, van_loan

__all__ = [
    "ESO",
    "ChannelModel",
    "DiscreteESO",
    "DiscreteLuenberger",
    "DisturbanceKalmanFilter",
    "DisturbanceObserver",
    "ObserverBank",
    "discrete_eso_gains",
    "discrete_eso_gains_closed_form",
    "discrete_eso_model",
    "disturbance_bandwidth",
    "disturbance_response",
    "eso_bank",
    "eso_gains",
    "eso_model",
    "estimate_noise_covariance",
    "estimate_noise_std",
    "noise_limited_bandwidth",
    "settling_time_pole",
    "thesis_quadrotor_esos",
    "van_loan",
]
