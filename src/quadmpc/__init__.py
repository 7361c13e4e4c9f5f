"""quadmpc — quadrotor trajectory tracking with MPC, extended state observers and LADRC.

The public names are re-exported here; see README.md for a tour. The data flow runs one
way: a scenario builds the parts (plant, controller, reference, disturbances, sensors),
:func:`simulate` runs them, and the result feeds metrics, figures and files.
"""

import importlib
from typing import Any

__version__ = "0.2.0"

#: Where each public name lives; a name's module loads on its first use (``import quadmpc``
#: itself loads nothing heavy, so the command line can start handling Ctrl-C first).
_EXPORTS = {
    "Command": "quadmpc.control",
    "ControllerSettings": "quadmpc.control",
    "build_controller": "quadmpc.control",
    "list_scenarios": "quadmpc.io",
    "load_result": "quadmpc.io",
    "load_scenario": "quadmpc.io",
    "simulate_scenario": "quadmpc.io",
    "load_campaign": "quadmpc.io.campaign",
    "run_campaign": "quadmpc.io.campaign",
    "QuadParams": "quadmpc.model",
    "Quadrotor": "quadmpc.model",
    "zoh": "quadmpc.model",
    "FunctionReference": "quadmpc.references",
    "ReferenceSample": "quadmpc.references",
    "SampledReference": "quadmpc.references",
    "RunResult": "quadmpc.result",
    "Termination": "quadmpc.result",
    "Plant": "quadmpc.simulation",
    "SensorSuite": "quadmpc.simulation",
    "SimResult": "quadmpc.simulation",
    "simulate": "quadmpc.simulation",
}


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'quadmpc' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})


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
