"""quadmpc — quadrotor trajectory tracking with MPC, extended state observers and LADRC.

The public names are re-exported here; see README.md for a tour.
"""

from typing import Any

from quadmpc.control import build_controller
from quadmpc.dynamics import Quadrotor
from quadmpc.linearize import zoh
from quadmpc.params import QuadParams
from quadmpc.scenario import list_scenarios, load_scenario
from quadmpc.sim import SimResult, simulate

__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    # The campaign machinery (process pools, Dask, result tables) loads on first use only.
    if name in ("load_campaign", "run_campaign"):
        from quadmpc import campaign

        return getattr(campaign, name)
    raise AttributeError(f"module 'quadmpc' has no attribute {name!r}")

__all__ = [
    "QuadParams",
    "Quadrotor",
    "SimResult",
    "__version__",
    "build_controller",
    "list_scenarios",
    "load_campaign",
    "load_scenario",
    "run_campaign",
    "simulate",
    "zoh",
]
