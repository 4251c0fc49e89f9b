"""A formation: offsets about a (possibly moving) centre, ``x_f(t) = center(t) + offsets``."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import as_positions
from ..errors import ShapeMismatchError
from ._paths import Path, Stationary

__all__ = ["Formation"]


@dataclass(frozen=True, eq=False)
class Formation:
    """Desired positions of ``N`` vehicles.

    Parameters
    ----------
    offsets : (N,) or (N, d) array_like
        Position of each vehicle relative to the centre (or absolute positions for
        a stationary formation at the origin), e.g. ``[1, 2, 3, 4, 5]`` ([P] Fig 7).
    path : Path, optional
        Motion of the centre (default: stationary at the origin).

    Examples
    --------
    >>> f = Formation([1, 2, 3])
    >>> f.positions(0.0).ravel()
    array([1., 2., 3.])
    """

    offsets: np.ndarray
    path: Path = field(default=None)

    def __post_init__(self):
        off = as_positions("offsets", self.offsets)
        object.__setattr__(self, "offsets", off)
        path = self.path if self.path is not None else Stationary((0.0,) * off.shape[1])
        if path.dim != off.shape[1]:
            raise ShapeMismatchError(
                f"path has {path.dim} axes but offsets has {off.shape[1]} columns: "
                "expected the same dimension")
        object.__setattr__(self, "path", path)

    @property
    def n(self) -> int:
        return self.offsets.shape[0]

    @property
    def dim(self) -> int:
        return self.offsets.shape[1]

    @property
    def is_stationary(self) -> bool:
        return isinstance(self.path, Stationary)

    @property
    def points(self) -> np.ndarray:
        """Desired positions at ``t = 0``, ``(N, d)`` (the ``x_f`` of [P] eq 10)."""
        return self.positions(0.0)

    def positions(self, t) -> np.ndarray:
        """``x_f(t)``: ``(N, d)`` for scalar ``t``, ``(T, N, d)`` for ``t`` of shape ``(T,)``."""
        c = self.path.center(t)
        return c[..., None, :] + self.offsets

    def velocities(self, t) -> np.ndarray:
        """``x_f'(t)``: same shapes as :meth:`positions`."""
        v = self.path.velocity(t)
        return np.broadcast_to(v[..., None, :], np.shape(v)[:-1] + self.offsets.shape).copy()
