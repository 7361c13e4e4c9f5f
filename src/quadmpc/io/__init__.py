"""Files: scenario files and their schema, result folders, campaigns.

A scenario file builds the parts (plant, controller, reference, disturbances, sensors) and
:func:`simulate_scenario` flies them with :func:`quadmpc.simulate`; :func:`save_result` and
:func:`load_result` write and read a result folder of any kind of run.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from quadmpc.io.files import load_result, save_figures, save_result
from quadmpc.io.scenario import (
    LadrcScenario,
    QuadrotorScenario,
    Scenario,
    list_scenarios,
    load_scenario,
    scenario_from_dict,
)
from quadmpc.result import RunResult


def simulate_scenario(
    scenario: Scenario,
    progress: Callable[[float], None] | None = None,
    *,
    series_file: str | Path | None = None,
) -> RunResult:
    """Build a scenario's parts and run it: a quadrotor flight or an LADRC experiment.

    Parameters
    ----------
    scenario
        From :func:`load_scenario` (validated).
    progress
        Called with the completed fraction (0–1) during a flight.
    series_file
        Where a flight writes its time series as it goes, keeping only a decimated copy
        in memory (:func:`quadmpc.simulate`); an LADRC experiment keeps its own.
    """
    return scenario.run(progress, series_file=series_file)


__all__ = [
    "LadrcScenario",
    "QuadrotorScenario",
    "Scenario",
    "list_scenarios",
    "load_result",
    "load_scenario",
    "save_figures",
    "save_result",
    "scenario_from_dict",
    "simulate_scenario",
]
