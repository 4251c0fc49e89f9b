"""Input validation shared by every module: one place for the messages.

All helpers raise :mod:`optform.errors` exceptions whose message names the
argument, the value received and what was expected.
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable

import numpy as np

from .errors import (
    InvalidParameterError,
    NonFiniteError,
    ShapeMismatchError,
    UnknownNameError,
)

__all__ = [
    "as_float_array",
    "as_positions",
    "check_choice",
    "check_length",
    "check_nonnegative",
    "check_positive",
    "check_probability_open",
    "describe",
    "make_rng",
]


def describe(value, limit: int = 60) -> str:
    """Short ``repr`` of a value, with its type for non-obvious values."""
    if isinstance(value, np.generic):
        value = value.item()
    text = repr(value)
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    if isinstance(value, np.ndarray):
        return f"array of shape {value.shape} ({text})"
    return text


def _scalar(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real | np.ndarray):
        raise InvalidParameterError(
            f"{name}={describe(value)} is invalid: expected a real number, "
            f"got {type(value).__name__}"
        )
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 0:
        raise InvalidParameterError(
            f"{name}={describe(value)} is invalid: expected a scalar, got shape {arr.shape}"
        )
    return float(arr)


def check_positive(name: str, value, *, allow_inf: bool = False) -> float:
    """Return ``float(value)`` if it is > 0 (and finite unless ``allow_inf``)."""
    x = _scalar(name, value)
    if np.isnan(x) or x <= 0 or (np.isinf(x) and not allow_inf):
        what = "a positive number" if allow_inf else "a positive finite number"
        raise InvalidParameterError(f"{name}={describe(value)} is invalid: expected {what}")
    return x


def check_nonnegative(name: str, value, *, allow_inf: bool = False) -> float:
    """Return ``float(value)`` if it is >= 0 (and finite unless ``allow_inf``)."""
    x = _scalar(name, value)
    if np.isnan(x) or x < 0 or (np.isinf(x) and not allow_inf):
        what = "a non-negative number" if allow_inf else "a non-negative finite number"
        raise InvalidParameterError(f"{name}={describe(value)} is invalid: expected {what}")
    return x


def check_probability_open(name: str, value) -> float:
    """Return ``float(value)`` if it lies in the open interval (0, 1)."""
    x = _scalar(name, value)
    if not (0.0 < x < 1.0):
        raise InvalidParameterError(
            f"{name}={describe(value)} is invalid: expected a number in the open interval (0, 1)"
        )
    return x


def check_choice(name: str, value, choices: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``choices``; otherwise raise UnknownNameError."""
    choices = tuple(choices)
    if not isinstance(value, str) or value not in choices:
        raise UnknownNameError(
            f"{name}={describe(value)} is not known: expected one of "
            + ", ".join(repr(c) for c in choices)
        )
    return value


def as_float_array(name: str, value, *, ndim: int | tuple[int, ...] | None = None,
                   finite: bool = True, allow_inf: bool = False) -> np.ndarray:
    """Convert to a float ndarray (a copy), checking dimension and finiteness.

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    ndim : int or tuple of int, optional
        Accepted numbers of dimensions.
    finite : bool
        Refuse NaN (always, when True) and infinities (unless ``allow_inf``).
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(
            f"{name}={describe(value)} is invalid: expected an array of real numbers ({exc})"
        ) from None
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else tuple(ndim)
        if arr.ndim not in allowed:
            raise ShapeMismatchError(
                f"{name} has shape {arr.shape}: expected {' or '.join(map(str, allowed))}"
                " dimension(s)"
            )
    if finite:
        bad = np.isnan(arr) if allow_inf else ~np.isfinite(arr)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            raise NonFiniteError(
                f"{name} contains a non-finite value {float(arr[idx])!r} at index {idx}: "
                "expected finite numbers"
            )
    return arr


def as_positions(name: str, value, n: int | None = None) -> np.ndarray:
    """Positions as an ``(N, d)`` float array; a 1-D input of length N becomes ``(N, 1)``."""
    arr = as_float_array(name, value, ndim=(1, 2))
    if arr.ndim == 1:
        arr = arr[:, None]
    if n is not None and arr.shape[0] != n:
        raise ShapeMismatchError(
            f"{name} has {arr.shape[0]} rows: expected one per vehicle ({n})"
        )
    if arr.shape[1] not in (1, 2, 3):
        raise ShapeMismatchError(f"{name} has {arr.shape[1]} columns: expected 1, 2 or 3")
    return arr


def check_length(name: str, value: np.ndarray, n: int) -> np.ndarray:
    """Raise ShapeMismatchError unless ``len(value) == n``."""
    if value.shape[0] != n:
        raise ShapeMismatchError(f"{name} has length {value.shape[0]}: expected {n}")
    return value


def make_rng(rng) -> np.random.Generator:
    """``numpy.random.default_rng`` accepting a Generator, an int seed or None."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, numbers.Integral) and not isinstance(rng, bool)):
        return np.random.default_rng(rng)
    raise InvalidParameterError(
        f"rng={describe(rng)} is invalid: expected a numpy Generator, an int seed or None"
    )
