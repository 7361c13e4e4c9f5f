"""Linear ADRC (thesis Chapter 4): the controller, its test process and the experiments."""

from quadmpc.adrc.controller import LADRC, SecondOrderProcess

__all__ = ["LADRC", "SecondOrderProcess"]
