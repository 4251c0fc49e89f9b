"""Formation shapes: offsets of each vehicle from the formation centre (SPEC 2)."""

from __future__ import annotations

import numpy as np

from .._validation import as_positions, check_positive, describe
from ..errors import InvalidParameterError

__all__ = ["line", "polygon", "diamond", "hexagon", "custom"]


def _n(n, minimum=1):
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < minimum:
        raise InvalidParameterError(f"n={describe(n)} is invalid: expected an integer >= {minimum}")
    return int(n)


def line(n: int, spacing: float = 1.0, start: float = 0.0, dim: int = 1) -> np.ndarray:
    """``n`` vehicles on a line: offsets ``start + spacing * k``; shape ``(n, dim)``
    (the line lies on the first axis)."""
    n = _n(n)
    spacing = check_positive("spacing", spacing)
    out = np.zeros((n, dim))
    out[:, 0] = start + spacing * np.arange(n)
    return out


def polygon(n: int, radius: float = 1.0, phase: float = 0.0) -> np.ndarray:
    """Regular ``n``-gon of circumradius ``radius`` centred at the origin; ``(n, 2)``."""
    n = _n(n, 3)
    radius = check_positive("radius", radius)
    ang = phase + 2 * np.pi * np.arange(n) / n
    return radius * np.column_stack([np.cos(ang), np.sin(ang)])


def diamond(radius: float = 1.0) -> np.ndarray:
    """Diamond of 4 vehicles ([P] Fig 16): vertices on the axes; ``(4, 2)``."""
    return polygon(4, radius)


def hexagon(radius: float = 1.0) -> np.ndarray:
    """Regular hexagon of 6 vehicles ([P] Fig 17); ``(6, 2)``."""
    return polygon(6, radius)


def custom(offsets) -> np.ndarray:
    """Validated custom offsets, ``(N,)`` or ``(N, d)`` -> ``(N, d)``."""
    return as_positions("offsets", offsets)
