"""Trajectory references: what the vehicle should do at any time (thesis Section 3.4)."""

from quadmpc.references.analytic import (
    REFERENCE_KINDS,
    Circle,
    FigureEight,
    Helix,
    PseudoSine,
    Reference,
    ReferenceSample,
    Step,
    Waypoints,
    make_reference,
)

__all__ = [
    "REFERENCE_KINDS",
    "Circle",
    "FigureEight",
    "Helix",
    "PseudoSine",
    "Reference",
    "ReferenceSample",
    "Step",
    "Waypoints",
    "make_reference",
]
