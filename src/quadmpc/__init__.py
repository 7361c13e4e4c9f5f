"""quadmpc — quadrotor trajectory tracking with MPC, extended state observers and LADRC.

The public names are re-exported here; see README.md for a tour.
"""

from typing import Any

from quadmpc.control import build_controller
from quadmpc.io.scenario import list_scenarios, load_scenario
from quadmpc.model.dynamics import Quadrotor
from quadmpc.model.linearize import zoh
from quadmpc.model.params import QuadParams
from quadmpc.simulation.simulator import SimResult, simulate

__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    # The campaign machinery (process pools, Dask, result tables) loads on first use only.
    if name in ("load_campaign", "run_campaign"):
        from quadmpc.io import campaign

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
