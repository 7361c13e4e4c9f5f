"""Generic linear MPC: condensed prediction (3.6–3.7), QP (3.8–3.16), solver backends."""

from quadmpc.mpc.backends import SolveStatus
from quadmpc.mpc.linear import LinearMPC, MPCSolution

__all__ = ["LinearMPC", "MPCSolution", "SolveStatus"]
