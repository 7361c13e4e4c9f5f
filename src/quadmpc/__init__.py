"""quadmpc — quadrotor trajectory tracking with MPC, extended state observers and LADRC.

The public names are re-exported here; see README.md for a tour.
"""

from quadmpc.dynamics import Quadrotor
from quadmpc.linearize import zoh
from quadmpc.params import QuadParams

__version__ = "0.1.0"

__all__ = ["QuadParams", "Quadrotor", "__version__", "zoh"]
