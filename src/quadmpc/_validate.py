"""Small input-validation helpers shared by every module (no ``assert`` for user input)."""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from quadmpc.errors import NonFiniteError, ParameterError, ShapeError


def as_array(
    value: object,
    name: str,
    shape: Sequence[int | None] | None = None,
    *,
    finite: bool = True,
) -> np.ndarray:
    """Convert ``value`` to a float64 array and check its shape and finiteness.

    Parameters
    ----------
    value
        Anything ``numpy.asarray`` accepts.
    name
        Name used in error messages (e.g. ``"x"`` or ``"Q"``).
    shape
        Expected shape; ``None`` entries accept any length along that axis.
        ``None`` skips the shape check.
    finite
        If true, NaN or infinite entries raise :class:`NonFiniteError`.

    Returns
    -------
    numpy.ndarray
        A float64 array (a copy only when a conversion is needed).
    """
    if isinstance(value, np.ndarray) and value.dtype == np.float64:
        arr = value
    else:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"{name}: cannot be read as a float array ({exc})") from None
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            s is None or s == a for s, a in zip(shape, arr.shape, strict=True)
        )
        if not ok:
            want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise ShapeError(f"{name}: expected shape {want}, got {arr.shape}")
    # A finite sum proves every entry finite (cheap for the small arrays of the hot path).
    if finite and not math.isfinite(arr.sum()) and not np.isfinite(arr).all():
        raise NonFiniteError(f"{name}: contains NaN or infinity")
    return arr


def positive(value: float, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float if finite and positive (or non-negative), else raise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        need = "non-negative" if allow_zero else "positive"
        raise ParameterError(f"{name}: must be finite and {need}, got {value!r}")
    return v


def integer_multiple(period: float, step: float, name: str, *, rtol: float = 1e-9) -> int:
    """Return ``period / step`` as an int, raising if it is not an integer multiple."""
    ratio = period / step
    k = round(ratio)
    if k < 1 or abs(ratio - k) > rtol * max(1.0, ratio):
        raise ParameterError(
            f"{name}: period {period!r} s is not an integer multiple of the step {step!r} s"
        )
    return k


def build_kind(kinds: Mapping[str, type], kind: object, what: str, params: dict[str, Any]) -> Any:
    """Instantiate ``kinds[kind](**params)``, rejecting unknown kinds and parameter names.

    The messages list the allowed kinds or parameters (``what`` names the family, e.g.
    ``"reference"``).
    """
    try:
        cls = kinds[kind]  # type: ignore[index]
    except (KeyError, TypeError):
        raise ParameterError(
            f"kind: unknown {what} kind {kind!r}; known: {', '.join(kinds)}"
        ) from None
    allowed = inspect.signature(cls).parameters
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ParameterError(
            f"{kind}: unknown parameter(s) {', '.join(unknown)}; allowed: {', '.join(allowed)}"
        )
    return cls(**params)
