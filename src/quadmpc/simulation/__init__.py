"""Closed-loop simulation: the plant, its disturbances and sensors, the simulator, results.

:func:`simulate` runs any plant, controller and reference following the documented
protocols; it builds nothing itself (a scenario file builds the parts:
:func:`quadmpc.io.simulate_scenario`).
"""

from quadmpc.result import Termination
from quadmpc.simulation.disturbances import DISTURBANCE_KINDS, make_disturbance
from quadmpc.simulation.plant import MotorFault, Plant
from quadmpc.simulation.result import SimResult
from quadmpc.simulation.sensors import SENSOR_PRESETS, Sensor, SensorSuite
from quadmpc.simulation.simulator import Envelope, simulate

__all__ = [
    "DISTURBANCE_KINDS",
    "SENSOR_PRESETS",
    "Envelope",
    "MotorFault",
    "Plant",
    "Sensor",
    "SensorSuite",
    "SimResult",
    "Termination",
    "make_disturbance",
    "simulate",
]
