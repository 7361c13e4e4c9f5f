"""Closed-loop simulation: plant disturbances, the multi-rate simulator, results and metrics."""

from quadmpc.simulation.simulator import SimResult, Termination, simulate

__all__ = ["SimResult", "Termination", "simulate"]
