"""Linear ADRC (thesis Chapter 4): the controller, its test process and the experiments."""

from quadmpc.adrc.controller import LADRC
from quadmpc.adrc.experiments import (
    EXPERIMENTS,
    LadrcResult,
    LadrcRun,
    continuous_example,
    discrete_example,
    robustness_family,
    simulate_loop,
)
from quadmpc.adrc.process import SecondOrderProcess

__all__ = [
    "EXPERIMENTS",
    "LADRC",
    "LadrcResult",
    "LadrcRun",
    "SecondOrderProcess",
    "continuous_example",
    "discrete_example",
    "robustness_family",
    "simulate_loop",
]
