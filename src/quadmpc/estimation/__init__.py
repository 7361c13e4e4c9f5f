"""Disturbance estimation: Luenberger disturbance observer and extended state observers.

* :class:`DisturbanceObserver` — state and constant-disturbance observer of any discrete
  (A, B, C), thesis Section 3.5 (3.25–3.30).
* :class:`ESO` — continuous linear extended state observer of order n (4.2–4.4, 4.17–4.18).
* :class:`DiscreteESO` — ZOH-discretized ESO, current or prediction form (4.24–4.34).
* :func:`thesis_quadrotor_esos` — the four quadrotor ESOs of the thesis' MPC design (4.39).
* :class:`DiscreteLuenberger` — the shared discrete observer (prediction/current form) for
  any model and gain, e.g. a block-diagonal bank of ESOs.
"""

from quadmpc.estimation._observer import DiscreteLuenberger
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

__all__ = [
    "ESO",
    "DiscreteESO",
    "DiscreteLuenberger",
    "DisturbanceObserver",
    "discrete_eso_gains",
    "discrete_eso_gains_closed_form",
    "discrete_eso_model",
    "eso_gains",
    "eso_model",
    "settling_time_pole",
    "thesis_quadrotor_esos",
]
