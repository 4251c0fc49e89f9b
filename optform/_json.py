"""Plain data and JSON: the one JSON encoder of optform, :func:`to_json`, and the
conversions under it.

JSON (RFC 8259) has no NaN or infinity: optform writes non-finite floats as the strings
``"nan"``, ``"inf"`` and ``"-inf"`` (:data:`NONFINITE`; ``float()`` reads them back),
numpy values as plain Python, dictionary keys as strings. The results
(:meth:`optform.results.ResultRecord.to_dict` and ``to_json``), every ``--json`` output
of the command line and the studies' ``.json`` files are written this way.

Standard library only, and numpy is looked up only where a numpy value may exist
(:func:`_numpy`): the command line's renderer uses this module, and ``optform --help``
must stay light.
"""

from __future__ import annotations

import json
import math
import sys

__all__ = ["to_json", "json_ready", "restore_nonfinite", "to_plain", "json_default",
           "NONFINITE"]

#: how JSON (RFC 8259, which has no NaN or infinity) carries non-finite floats: the
#: convention of every ``--json`` output and of every saved result (``float()`` reads
#: the strings back)
NONFINITE = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


def _numpy():
    """numpy if it is imported, else None: no numpy value exists before numpy is
    imported, so the conversions below need it only then (and importing this module
    stays light)."""
    return sys.modules.get("numpy")


def to_plain(obj):
    """Recursively turn numpy arrays and scalars into plain Python (lists, int,
    float, bool); dict keys become strings. Other objects are returned as they are."""
    if isinstance(obj, dict):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_plain(v) for v in obj]
    np = _numpy()
    if np is None:
        return obj
    if isinstance(obj, np.ndarray):
        return to_plain(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    return obj


def json_default(obj):
    """``default=`` for :func:`json.dumps`: numpy values as plain Python, anything
    else as its ``str``."""
    plain = to_plain(obj)
    return str(plain) if plain is obj else plain


def json_ready(obj, where: list | None = None, _at: tuple = ()):
    """``obj`` as plain JSON-ready Python (:func:`to_plain`) with every non-finite float
    written as the string ``"nan"``, ``"inf"`` or ``"-inf"`` (:data:`NONFINITE`).

    Parameters
    ----------
    obj : object
        Dictionaries, lists, tuples, numpy arrays and scalars, plain values.
    where : list, optional
        If given, the path (a list of dictionary keys and list indices from ``obj``) of
        every float that became a string is appended, so :func:`restore_nonfinite`
        can undo exactly those (a string ``"inf"`` that was a string stays one).

    Examples
    --------
    >>> import numpy as np
    >>> paths = []
    >>> json_ready({"a": np.array([1.0, np.inf]), "b": float("nan"), "c": "inf"}, paths)
    {'a': [1.0, 'inf'], 'b': 'nan', 'c': 'inf'}
    >>> paths
    [['a', 1], ['b']]
    """
    np = _numpy()
    if np is not None:
        if isinstance(obj, np.ndarray):
            obj = obj.tolist()
        elif isinstance(obj, np.generic):
            obj = to_plain(obj)
    if isinstance(obj, float):
        if math.isfinite(obj):
            return obj
        if where is not None:
            where.append(list(_at))
        return "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {str(k): json_ready(v, where, (*_at, str(k))) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v, where, (*_at, i)) for i, v in enumerate(obj)]
    return obj


def to_json(obj, indent: int | None = 2) -> str:
    """``obj`` as one valid JSON document (RFC 8259): the one JSON encoder of optform,
    shared by the results (:meth:`optform.results.ResultRecord.to_json`), every
    ``--json`` output of the command line and the studies' ``.json`` files.

    numpy arrays and scalars become plain Python, NaN and infinities the strings
    ``"nan"``, ``"inf"`` and ``"-inf"`` (:func:`json_ready`; ``float()`` reads them
    back), dictionary keys strings, and any other object its ``str`` (a path, say).

    Parameters
    ----------
    obj : object
        Dictionaries, lists, tuples, numpy values, plain values.
    indent : int or None
        As :func:`json.dumps` (None: one line).

    Examples
    --------
    >>> print(to_json({"tau": float("inf"), "ok": True}, indent=None))
    {"tau": "inf", "ok": true}
    """
    return json.dumps(json_ready(obj), indent=indent, allow_nan=False, default=str)


def restore_nonfinite(obj, paths):
    """Undo :func:`json_ready` at ``paths``: the strings there become floats again.

    Returns ``obj`` (changed in place). Raises :class:`ValueError` (or ``KeyError``,
    ``IndexError``, ``TypeError``) for a path that does not lead to one of the strings
    of :data:`NONFINITE`; callers turn that into their own error.
    """
    for path in paths:
        if not isinstance(path, list) or not path:
            raise ValueError(f"non-finite path {path!r} is not a non-empty list")
        parent = obj
        for key in path[:-1]:
            parent = parent[key]
        key = path[-1]
        value = parent[key]
        if not isinstance(value, str) or value not in NONFINITE:
            raise ValueError(f"the value at {path!r} is {value!r}, not one of "
                             f"{', '.join(map(repr, NONFINITE))}")
        parent[key] = NONFINITE[value]
    return obj
