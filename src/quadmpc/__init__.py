"""quadmpc — quadrotor trajectory tracking with MPC, extended state observers and LADRC.

The public names are re-exported here; see README.md for a tour. The data flow runs one
way: a scenario builds the parts (plant, controller, reference, disturbances, sensors),
:func:`simulate` runs them, and the result feeds metrics, figures and files.
"""

from typing import Any

from quadmpc.control import Command, ControllerSettings, build_controller
from quadmpc.io import list_scenarios, load_result, load_scenario, simulate_scenario
from quadmpc.model import QuadParams, Quadrotor, zoh
from quadmpc.references import FunctionReference, ReferenceSample, SampledReference
from quadmpc.result import RunResult, Termination
from quadmpc.simulation import Plant, SensorSuite, SimResult, simulate

__version__ = "0.2.0"


def __getattr__(name: str) -> Any:
    # The campaign machinery (process pools, Dask, result tables) loads on first use only.
    if name in ("load_campaign", "run_campaign"):
        from quadmpc.io import campaign

        return getattr(campaign, name)
    raise AttributeError(f"module 'quadmpc' has no attribute {name!r}")


__all__ = [
    "Command",
    "ControllerSettings",
    "FunctionReference",
    "Plant",
    "QuadParams",
    "Quadrotor",
    "ReferenceSample",
    "RunResult",
    "SampledReference",
    "SensorSuite",
    "SimResult",
    "Termination",
    "__version__",
    "build_controller",
    "list_scenarios",
    "load_campaign",
    "load_result",
    "load_scenario",
    "run_campaign",
    "simulate",
    "simulate_scenario",
    "zoh",
]
