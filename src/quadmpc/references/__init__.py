"""Trajectory references: what the vehicle should do at any time (thesis Section 3.4).

Any object following :class:`ReferenceLike` (a vectorised ``sample(t)`` returning a
:class:`ReferenceSample`, an ``initial_position`` and an ``initial_yaw``) can drive a
controller: the built-in kinds of :func:`make_reference`, :class:`FunctionReference`,
:class:`SampledReference`, or a subclass of :class:`Reference` implementing ``evaluate``.
:func:`state_on_reference` gives the vehicle's 12-state on a reference (differential
flatness), to start a run on a trajectory at speed.
"""

from quadmpc.references.analytic import (
    REFERENCE_KINDS,
    Circle,
    FigureEight,
    Helix,
    PseudoSine,
    Step,
    Waypoints,
    make_reference,
)
from quadmpc.references.base import Reference, ReferenceLike, ReferenceSample
from quadmpc.references.flatness import state_on_reference
from quadmpc.references.path import PathLike, PolylinePath, advance
from quadmpc.references.sampled import FunctionReference, SampledReference

__all__ = [
    "REFERENCE_KINDS",
    "Circle",
    "FigureEight",
    "FunctionReference",
    "Helix",
    "PathLike",
    "PolylinePath",
    "PseudoSine",
    "Reference",
    "ReferenceLike",
    "ReferenceSample",
    "SampledReference",
    "Step",
    "Waypoints",
    "advance",
    "make_reference",
    "state_on_reference",
]
