"""Input validation shared by every module: one place for the messages.

All helpers raise :mod:`optform.errors` exceptions whose message names the
argument, the value received and what was expected.
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable, Mapping

import numpy as np

from .errors import (
    GraphError,
    InvalidParameterError,
    NonFiniteError,
    OptformError,
    ScenarioError,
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
    check_numeric_entries(name, value)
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



# ====================================================================================
# Schema layer (issue 14): strict readers of the values of TOML, JSON and the command
# line. Integers must be integers, booleans booleans, names safe file names, tables
# tables with known keys; every message names the key, the value and what was expected.
# ====================================================================================

__all__ += ["check_int", "check_bool", "check_str", "check_name", "check_seed", "check_real",
            "check_numeric_entries", "as_index_pairs", "Table", "MISSING", "NAME_CHARACTERS"]

#: characters a name (that becomes a file name) may contain: letters, digits, ``_``,
#: ``-`` and ``.``, starting with a letter or a digit
SAFE_NAME_PATTERN = r"[A-Za-z0-9][A-Za-z0-9_.-]*"
#: longest name
SAFE_NAME_MAX = 100
#: names Windows reserves for devices (refused with any extension)
_WINDOWS_DEVICES = {"CON", "PRN", "AUX", "NUL", *(f"COM{i}" for i in range(1, 10)),
                    *(f"LPT{i}" for i in range(1, 10))}
#: what a name may contain, in messages
NAME_CHARACTERS = (f"1 to {SAFE_NAME_MAX} letters, digits, '_', '-' or '.', starting with a "
                   "letter or digit, not ending with '.', not a Windows device name")


def _is_bool(value) -> bool:
    return isinstance(value, bool | np.bool_)


def check_int(name: str, value, *, minimum: int | None = None,
              maximum: int | None = None) -> int:
    """Return ``int(value)`` if ``value`` is an integer (not a float, not a bool) in range.

    ``2.9`` and ``3.0`` are refused alike: a file that says ``samples = 2.9`` has a
    mistake that truncating would hide.
    """
    if _is_bool(value) or not isinstance(value, numbers.Integral):
        rng = _range_text(minimum, maximum)
        raise InvalidParameterError(
            f"{name}={describe(value)} is invalid: expected an integer{rng}, got "
            f"{type(value).__name__}")
    v = int(value)
    if (minimum is not None and v < minimum) or (maximum is not None and v > maximum):
        raise InvalidParameterError(
            f"{name}={v} is invalid: expected an integer{_range_text(minimum, maximum)}")
    return v


def _range_text(minimum, maximum) -> str:
    if minimum is not None and maximum is not None:
        return f" in [{minimum}, {maximum}]"
    if minimum is not None:
        return f" >= {minimum}"
    if maximum is not None:
        return f" <= {maximum}"
    return ""


def check_bool(name: str, value) -> bool:
    """Return ``value`` if it is a bool (``"false"``, ``0`` and ``1`` are refused)."""
    if not _is_bool(value):
        raise InvalidParameterError(
            f"{name}={describe(value)} is invalid: expected true or false (a bool), got "
            f"{type(value).__name__}")
    return bool(value)


def check_str(name: str, value, *, empty: bool = False) -> str:
    """Return ``value`` if it is a string (non-empty unless ``empty``)."""
    if not isinstance(value, str):
        raise InvalidParameterError(
            f"{name}={describe(value)} is invalid: expected a string, got {type(value).__name__}")
    if not value and not empty:
        raise InvalidParameterError(f"{name}='' is invalid: expected a non-empty string")
    return value


def check_name(name: str, value) -> str:
    """Return ``value`` if it is a safe name: one that can become a file name inside an
    output folder, on every platform, and nothing else (:data:`NAME_CHARACTERS`).

    Refused: non-strings, ``""``, path separators (``"../x"``, ``"/abs/x"``), ``".."``,
    control characters (``"a\\nb"``), spaces, leading dots or dashes, a trailing dot,
    more than :data:`SAFE_NAME_MAX` characters, Windows device names (``CON``, ``NUL``).
    """
    import re

    check_str(name, value)
    problem = None
    if len(value) > SAFE_NAME_MAX:
        problem = f"it has {len(value)} characters"
    elif not value.isprintable():
        problem = "it contains a control character (a newline, a tab, ...)"
    elif ".." in value:
        problem = "it contains '..'"
    elif not re.fullmatch(SAFE_NAME_PATTERN, value):
        bad = [c for c in value if not re.fullmatch(r"[A-Za-z0-9_.-]", c)]
        problem = f"it contains {bad[0]!r}" if bad else f"it starts with {value[0]!r}"
    elif value.endswith("."):
        problem = "it ends with a dot"
    elif value.split(".")[0].upper() in _WINDOWS_DEVICES:
        problem = "it is a Windows device name"
    if problem is not None:
        raise InvalidParameterError(
            f"{name}={describe(value)} is invalid: {problem}; a name becomes a file name, so "
            f"it must be {NAME_CHARACTERS}")
    return value


def check_seed(name: str, value) -> int | None:
    """Return ``value`` if it is None or an integer in ``[0, 2**63 - 1]`` (a numpy seed
    that every file optform writes can hold: integers in files have at most
    ``INTEGER_DIGITS_LIMIT`` digits)."""
    if value is None:
        return None
    return check_int(name, value, minimum=0, maximum=2**63 - 1)


def check_real(name: str, value, *, finite: bool = True) -> float:
    """Return ``float(value)`` for a real number (not a bool, not a string); NaN and,
    when ``finite``, infinities are refused."""
    x = _scalar(name, value)
    if np.isnan(x) or (finite and np.isinf(x)):
        raise InvalidParameterError(
            f"{name}={describe(value)} is invalid: expected a {'finite ' if finite else ''}"
            "real number")
    return x


def _leaf_problem(node):
    """The first entry of a nested list that is not a real number, as (index, value)."""
    if isinstance(node, np.ndarray):
        return None if node.dtype.kind in "iuf" else ((), node)
    if not isinstance(node, list | tuple):
        return None if isinstance(node, numbers.Real) and not _is_bool(node) else ((), node)
    real, boolean = numbers.Real, (bool, np.bool_)
    for k, v in enumerate(node):
        if isinstance(v, list | tuple | np.ndarray):
            bad = _leaf_problem(v)
            if bad is not None:
                return (k, *bad[0]), bad[1]
        elif isinstance(v, boolean) or not isinstance(v, real):
            return (k,), v
    return None


def check_numeric_entries(name: str, value) -> None:
    """Refuse arrays (or nested lists) whose entries are not real numbers: strings
    (numpy would read ``"1.5"`` as 1.5), booleans (``true`` as 1), None, tables.

    Raises
    ------
    InvalidParameterError
        Naming the first offending entry, e.g. ``initial[2]='x'``.
    """
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "iuf" or (value.dtype.kind == "O" and not value.size):
            return
        if value.dtype.kind != "O":
            raise InvalidParameterError(
                f"{name} is an array of dtype {value.dtype}: expected real numbers")
        value = value.tolist()
    if isinstance(value, numbers.Real) and not _is_bool(value):
        return
    if isinstance(value, list | tuple):
        try:  # fast path: the set of the entries' types, collected in C
            kinds = set(map(type, np.array(value, dtype=object).ravel().tolist()))
        except (TypeError, ValueError):
            kinds = None
        if kinds is not None and all(issubclass(k, numbers.Real) and not issubclass(
                k, bool | np.bool_) for k in kinds):
            return
    bad = _leaf_problem(value)
    if bad is not None:
        index, leaf = bad
        where = name + "".join(f"[{i}]" for i in index)
        raise InvalidParameterError(
            f"{where}={describe(leaf)} is invalid: expected a real number, got "
            f"{type(leaf).__name__}")


def as_index_pairs(name: str, value, n: int) -> np.ndarray:
    """Edges as an ``(k, 2)`` int64 array of vehicle indices in ``0 .. n-1``.

    Each edge must be exactly a pair of integers: ``[[0.5, 1.9]]`` (not integers),
    ``[(0, 1, 2, 3)]`` (not pairs, never reshaped), ``[[0, 1, 2]]``, NaN and booleans
    are refused. Floats that are whole numbers (``1.0``, as ``numpy.loadtxt`` gives)
    are accepted. ``None`` or an empty list gives no edges.

    Raises
    ------
    GraphError
        Naming the first offending edge.
    """
    if value is None:
        return np.zeros((0, 2), dtype=np.int64)
    if isinstance(value, str | bytes | dict) or not hasattr(value, "__iter__"):
        raise GraphError(
            f"{name}={describe(value)} is invalid: expected a list of (i, j) pairs, got "
            f"{type(value).__name__}")
    if not isinstance(value, np.ndarray):
        value = list(value)
        for k, edge in enumerate(value):
            if not isinstance(edge, list | tuple | np.ndarray) or len(edge) != 2:
                raise GraphError(
                    f"{name}[{k}]={describe(edge)} is invalid: expected a pair (i, j) of "
                    "vehicle indices")
    try:
        check_numeric_entries(name, value)
    except InvalidParameterError as exc:
        raise GraphError(f"{exc} (vehicle indices)") from None
    arr = np.asarray(value)
    if arr.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise GraphError(f"{name} has shape {arr.shape}: expected (k, 2), one (i, j) pair per edge")
    if arr.dtype.kind == "f":
        bad = ~np.isfinite(arr) | (arr != np.round(arr))
        if bad.any():
            k, c = (int(i) for i in np.argwhere(bad)[0])
            raise GraphError(
                f"{name}[{k}]={describe(arr[k].tolist())} is invalid: {float(arr[k, c])!r} is "
                "not an integer vehicle index")
    elif arr.dtype.kind not in "iu":
        raise GraphError(f"{name} has entries of dtype {arr.dtype}: expected integer indices")
    out = arr.astype(np.int64)
    outside = (out < 0) | (out >= n)
    if outside.any():
        k = int(np.argwhere(outside)[0][0])
        raise GraphError(
            f"{name}[{k}]={tuple(int(v) for v in out[k])} names a vehicle outside 0..{n - 1}")
    return out


class _Missing:
    def __repr__(self) -> str:
        return "MISSING"


#: marks a required key in :class:`Table` readers
MISSING = _Missing()


class Table:
    """Strict reader of one table of a TOML/JSON document (a scenario, a topology file).

    Parameters
    ----------
    value : mapping
        The table; anything else raises :class:`~optform.errors.ScenarioError`.
    where : str
        Its path in the document (``"topology"``, ``"initial.random"``; ``""`` for the
        top level), used in every message.
    allowed : iterable of str, optional
        The keys it may have; another key is refused, naming it and the allowed keys.

    Every reader raises :class:`~optform.errors.ScenarioError` naming the key path, the
    value and what was expected. A reader's ``default`` is returned when the key is
    absent (:data:`MISSING` makes the key required); ``None`` as a value counts as
    absent only where the default is None.

    Examples
    --------
    >>> t = Table({"n": 4, "directed": False}, "topology", {"n", "directed", "edges"})
    >>> t.int("n", minimum=1), t.bool("directed", False), t.get("edges")
    (4, False, None)
    >>> Table({"n": 3.7}, "topology").int("n")
    Traceback (most recent call last):
    ...
    optform.errors.ScenarioError: topology.n=3.7 is invalid: expected an integer, got float
    """

    def __init__(self, value, where: str, allowed=None):
        if not isinstance(value, Mapping):
            raise ScenarioError(
                f"{where or 'the document'}={describe(value)} is invalid: expected a table "
                f"({'[' + where + ']' if where else 'key = value pairs'}), got "
                f"{type(value).__name__}")
        self.data = dict(value)
        self.where = where
        if allowed is not None:
            allowed = set(allowed)
            for key in self.data:
                if key not in allowed:
                    raise ScenarioError(
                        f"{self.path(key)} is not a known key: expected one of "
                        + ", ".join(sorted(allowed)))

    def path(self, key: str) -> str:
        """``where.key``."""
        return f"{self.where}.{key}" if self.where else str(key)

    def __contains__(self, key) -> bool:
        return key in self.data and self.data[key] is not None

    def _value(self, key, default):
        value = self.data.get(key)
        if value is None:
            if default is MISSING:
                raise ScenarioError(f"{self.path(key)} is missing")
            return MISSING
        return value

    def _read(self, key, default, check, *args, **kwargs):
        value = self._value(key, default)
        if value is MISSING:
            return default
        try:
            return check(self.path(key), value, *args, **kwargs)
        except ScenarioError:
            raise
        except OptformError as exc:
            raise ScenarioError(str(exc)) from None

    def get(self, key, default=None):
        """The raw value (no check)."""
        value = self._value(key, default)
        return default if value is MISSING else value

    def int(self, key, default=MISSING, *, minimum=None, maximum=None) -> int:
        return self._read(key, default, check_int, minimum=minimum, maximum=maximum)

    def bool(self, key, default=MISSING) -> bool:
        return self._read(key, default, check_bool)

    def str(self, key, default=MISSING) -> str:
        return self._read(key, default, check_str)

    def name(self, key, default=MISSING) -> str:
        return self._read(key, default, check_name)

    def real(self, key, default=MISSING, *, finite: bool = True) -> float:
        return self._read(key, default, check_real, finite=finite)

    def number(self, key, default=MISSING):
        """A real number, unchecked otherwise (the consumer checks its range)."""
        return self._read(key, default, _scalar)

    def seed(self, key, default=None):
        return self._read(key, default, check_seed)

    def choice(self, key, choices, default=MISSING) -> str:
        return self._read(key, default, check_choice, choices)

    def table(self, key, allowed=None, default=MISSING) -> Table:
        value = self._value(key, default)
        if value is MISSING:
            return Table({} if default is MISSING or default is None else default,
                         self.path(key), allowed)
        return Table(value, self.path(key), allowed)

    def array(self, key, default=MISSING, **kwargs) -> np.ndarray:
        """A float array (strict entries; :func:`as_float_array` keywords)."""
        return self._read(key, default, as_float_array, **kwargs)


def make_rng(rng) -> np.random.Generator:
    """``numpy.random.default_rng`` accepting a Generator, an int seed or None."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, numbers.Integral) and not isinstance(rng, bool)):
        return np.random.default_rng(check_seed("rng", rng))
    raise InvalidParameterError(
        f"rng={describe(rng)} is invalid: expected a numpy Generator, an int seed or None"
    )


# ------------------------------------------------------------------ paths
def check_inside(name: str, path, root):
    """Return ``path`` resolved (relative paths are taken relative to ``root``) if it lies
    inside the folder ``root`` once every symbolic link and ``..`` is resolved.

    Returns
    -------
    pathlib.Path
        The resolved path.
    """
    from pathlib import Path

    try:
        base = Path(root).resolve()
        p = Path(path)
        full = (p if p.is_absolute() else base / p).resolve()
    except (TypeError, ValueError, OSError) as exc:
        raise InvalidParameterError(
            f"{name}={describe(path)} is invalid: expected a path inside {str(root)!r} "
            f"({exc})") from None
    if not full.is_relative_to(base):
        raise InvalidParameterError(
            f"{name}={describe(str(path))} resolves to {str(full)!r}, outside "
            f"{str(base)!r}: expected a path inside that folder")
    return full


# ------------------------------------------------------------------ sizes
def check_limit(what: str, estimate: float, limit: float, unit: str, detail: str,
                allow_large: bool, *, limit_name: str, where: str = "optform._limits",
                hint: str | None = None) -> None:
    """Raise :class:`~optform.errors.SizeLimitError` when ``estimate > limit`` (unless
    ``allow_large``), before anything of that size is allocated or read.

    Parameters
    ----------
    what : str
        The quantity (``"memory"``, ``"work"``, ``"vehicles"``, ``"bytes"``, ...), kept
        as the error's ``quantity``.
    estimate, limit : float
        The estimate and the documented limit, in ``unit`` (``"bytes"``, ``"flop"``,
        ``"vehicles"``, or any other unit name).
    detail : str
        What was estimated, from which parameters (the start of the message).
    limit_name, where : str
        The limit's constant and the module that documents it.
    hint : str, optional
        How to lift the limit (default :data:`optform._limits.ALLOW_LARGE_HINT`).

    Examples
    --------
    >>> try:
    ...     check_limit("vehicles", 10**9, 10**6, "vehicles", "ring(n=1000000000)", False,
    ...                 limit_name="VEHICLE_LIMIT")
    ... except Exception as exc:
    ...     print(type(exc).__name__, exc.estimate, exc.limit)
    ...     print(str(exc).split(";")[0])
    SizeLimitError 1000000000.0 1000000.0
    ring(n=1000000000): N = 1000000000 exceeds VEHICLE_LIMIT = 1000000 (optform._limits)
    """
    from ._limits import ALLOW_LARGE_HINT, human_bytes
    from .errors import SizeLimitError

    if allow_large or not estimate > limit:
        return
    if unit == "bytes":
        est = (f"estimated memory {human_bytes(estimate)}" if what == "memory"
               else f"{human_bytes(estimate)}")
        lim = human_bytes(limit)
    elif unit == "vehicles":
        est, lim = f"N = {int(estimate)}", f"{int(limit)}"
    else:
        est, lim = f"estimated {what} {estimate:.3g} {unit}", f"{limit:.3g} {unit}"
    raise SizeLimitError(
        f"{detail}: {est} exceeds {limit_name} = {lim} ({where}); "
        f"{ALLOW_LARGE_HINT if hint is None else hint}", estimate=estimate, limit=limit,
        quantity=what)
