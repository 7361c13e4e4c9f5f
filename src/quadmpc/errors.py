"""Typed exceptions of quadmpc.

Every error a user can trigger with bad input subclasses a builtin (``ValueError`` or
``TypeError``) so that ``except ValueError`` keeps working, and names what was wrong.
"""

from __future__ import annotations


class QuadmpcError(Exception):
    """Base class of every quadmpc-specific error."""


class ParameterError(QuadmpcError, ValueError):
    """A parameter value is invalid; the message names the field and the value."""


class ShapeError(QuadmpcError, ValueError):
    """An array has the wrong shape; the message gives the expected and the actual shape."""


class NonFiniteError(QuadmpcError, ValueError):
    """An array that must be finite contains NaN or infinity."""


class ObservabilityError(QuadmpcError, ValueError):
    """An observer was asked to estimate something the measurements cannot see."""


class ConfigError(QuadmpcError, ValueError):
    """A scenario file or override is invalid; the message names the field path."""


class SimulationError(QuadmpcError, RuntimeError):
    """A simulation could not continue (divergence, non-finite state)."""


class TimingError(QuadmpcError, ValueError):
    """A controller was called at times that miss or delay its loops' ticks."""
