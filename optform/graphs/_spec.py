"""Topologies from tables (a scenario's ``[topology]``, a JSON object) and from files.

A table gives exactly one of

* ``name`` (a generator of :data:`~optform.graphs.TOPOLOGIES`) with ``n`` and the
  generator's parameters (``radius``, ``k``, ``dim``, ``seed`` for the random ones);
* ``n`` and ``edges`` (``[[i, j], ...]``, exact integer pairs in ``0..n-1``), with
  optional ``directed`` (a bool), ``weights`` (one positive number per edge) and
  ``name`` (a label);
* ``adjacency`` (a square matrix), with optional ``directed`` and ``name``.

Every value is checked strictly (:mod:`optform._validation`): ``n = 3.7``,
``directed = "false"``, ``edges = [[0.5, 1.9]]`` or ``[[0, 1, 2, 3]]`` are refused
with a message naming the key.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from .._io import check_regular, open_regular, parse_json, read_text, with_position
from .._registry import check_parameters, parameters_of
from .._validation import Table, as_float_array, as_index_pairs
from ..errors import GraphError, OptformError, ScenarioError
from ._generators import TOPOLOGIES, named
from ._topology import Topology, check_topology_size

__all__ = ["topology_from_dict", "load_topology"]

_EDGE_KEYS = {"name", "n", "edges", "directed", "weights"}
_ADJACENCY_KEYS = {"name", "n", "adjacency", "directed"}


def _rewrap(exc: OptformError, where: str, names) -> OptformError:
    """The same error class with the table path in front of a message that starts with
    one of the table's keys (``adjacency has shape`` -> ``topology.adjacency has shape``)."""
    text = str(exc)
    first = re.match(r"^[A-Za-z_][A-Za-z0-9_]*", text)
    if where and first and first.group(0) in names:
        text = f"{where}.{text}"
    elif where:
        text = f"{where}: {text}"
    return exc.reworded(text)


def topology_from_dict(spec, *, where: str = "topology", seed=None,
                       name: str | None = None, allow_large: bool = False) -> Topology:
    """A :class:`Topology` from a table (module docstring for the layout).

    Parameters
    ----------
    spec : mapping
        The table (a TOML ``[topology]`` table or a JSON object).
    where : str
        Its path, for messages (``""`` at the top level of a file).
    seed : int, optional
        Seed of a random generator when the table gives none (the scenario's).
    name : str, optional
        Label of an edge-list or adjacency topology when the table gives none.
    allow_large : bool
        Lift the size limits (``n`` above :data:`optform._limits.VEHICLE_LIMIT`, a
        construction above the memory estimate).

    Raises
    ------
    SizeLimitError
        ``n`` above the limits, before anything of that size is allocated.
    ScenarioError
        A key that is unknown or not a parameter of the generator, a value of the wrong
        type, a missing ``n``; the message names the key.
    GraphError, ShapeMismatchError, NonFiniteError, UnknownNameError
        Edges or matrices that are not a graph, an unknown generator.

    Examples
    --------
    >>> topology_from_dict({"n": 3, "edges": [[0, 1], [1, 2]]}).laplacian()[1]
    array([-1.,  2., -1.])
    >>> topology_from_dict({"name": "ring", "n": 3.7})
    Traceback (most recent call last):
    ...
    optform.errors.ScenarioError: topology.n=3.7 is invalid: expected an integer >= 1, got float
    """
    t = Table(spec, where)
    label = where or "the topology"
    has_edges, has_adj = "edges" in t, "adjacency" in t
    if has_edges and has_adj:
        raise ScenarioError(f"{label} gives both edges and adjacency: expected one of them")
    if has_edges:
        Table(spec, where, _EDGE_KEYS)
        if "n" not in t:
            raise ScenarioError(f"{t.path('n')} is missing: it is required with {t.path('edges')}")
        n = t.int("n", minimum=1)
        raw_edges = t.get("edges")
        check_topology_size(n, 2 * len(raw_edges) if hasattr(raw_edges, "__len__") else 0,
                            f"{t.path('n')}={n}", allow_large)
        edges = as_index_pairs(t.path("edges"), raw_edges, n)
        weights = t.get("weights")
        if weights is not None:
            try:
                weights = as_float_array(t.path("weights"), weights, ndim=1)
            except OptformError as exc:
                raise ScenarioError(str(exc)) from None
        directed = t.bool("directed", False)
        label_name = t.name("name", name or "custom")
        try:
            return Topology.from_edges(n, edges, directed=directed, weights=weights,
                                       name=label_name, allow_large=allow_large)
        except OptformError as exc:
            raise _rewrap(exc, where, _EDGE_KEYS) from exc
    if has_adj:
        Table(spec, where, _ADJACENCY_KEYS)
        directed = t.bool("directed", None)
        label_name = t.name("name", name or "custom")
        n = t.int("n", None, minimum=1)
        try:
            topo = Topology.from_adjacency(t.get("adjacency"), directed=directed, name=label_name)
        except OptformError as exc:
            raise _rewrap(exc, where, _ADJACENCY_KEYS) from exc
        if n is not None and n != topo.n:
            raise ScenarioError(
                f"{t.path('n')}={n} disagrees with {t.path('adjacency')}, which has {topo.n} rows")
        return topo
    if "name" not in t:
        Table(spec, where, _EDGE_KEYS | _ADJACENCY_KEYS)  # names an unknown key first
        raise ScenarioError(
            f"{label} needs name (a generator, with n), n and edges, or adjacency")
    canonical = TOPOLOGIES.canonical(t.str("name"), where=t.path("name"))
    gen = TOPOLOGIES.get(canonical)
    params = {k: v for k, v in t.data.items() if k not in ("name", "n", "seed")}
    takes_rng = "rng" in parameters_of(gen)[0]
    if "seed" in t:
        if not takes_rng:
            raise ScenarioError(f"{t.path('seed')} is not a parameter of topology {canonical!r}: "
                                "only the random generators take a seed")
        params["rng"] = t.seed("seed")
    elif takes_rng and "rng" not in params:
        params["rng"] = seed
    n = t.int("n", None, minimum=1)
    kw = check_parameters(gen, params, where=where, what=f"topology {canonical!r}",
                          exclude={"n", "rows", "allow_large"})
    try:
        return named(canonical, n, allow_large=allow_large, **kw)
    except OptformError as exc:
        raise _rewrap(exc, where, {"n", "seed", "rng", *params}) from exc


def _csv_matrix(path: Path, allow_large: bool) -> np.ndarray:
    """An adjacency matrix from a CSV (or blank separated) text file; errors name the
    line and column, never the file's content."""
    text = read_text(path, "topology file", GraphError, allow_large=allow_large)
    rows, first = [], None
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0]
        if not line.strip():
            continue
        comma = "," in line
        tokens = line.split(",") if comma else line.split()
        try:
            values = [float(tok) for tok in tokens]
        except ValueError:
            col, start = _bad_token(line, tokens, comma)
            raise GraphError(
                f"{path}: line {lineno}, column {start} (entry {col}): not a number: expected "
                "an adjacency matrix, one row per line, comma or blank separated") from None
        if first is None:
            first = (lineno, len(values))
            check_topology_size(len(values), 0, f"{path}: line {lineno} has {len(values)} "
                                "entries", allow_large)
        elif len(values) != first[1]:
            raise GraphError(
                f"{path}: line {lineno} has {len(values)} entries but line {first[0]} has "
                f"{first[1]}: expected a square adjacency matrix")
        rows.append(values)
        if len(rows) > first[1]:
            raise GraphError(f"{path}: line {lineno}: more rows than the {first[1]} entries of "
                             f"line {first[0]}: expected a square adjacency matrix")
    if not rows:
        raise GraphError(f"{path}: the file is empty: expected an adjacency matrix")
    return np.array(rows)


def _bad_token(line: str, tokens: list[str], comma: bool) -> tuple[int, int]:
    """The 1-based entry and character column of the first token that is not a number."""
    pos = 0
    for k, tok in enumerate(tokens, 1):
        if comma:
            start = pos
            pos += len(tok) + 1
        else:
            start = line.index(tok, pos)
            pos = start + len(tok)
        try:
            float(tok)
        except ValueError:
            return k, start + (len(tok) - len(tok.lstrip())) + 1
    return len(tokens), len(line)  # pragma: no cover - only called when a token is bad


def _npy_matrix(path: Path, allow_large: bool) -> np.ndarray:
    """An adjacency matrix from an ``.npy`` file: the header (shape, dtype) is checked
    before the data is read: a square 2-D real array, within the size limits, whose
    declared data the file holds."""
    from .._limits import INPUT_BYTES_LIMIT
    from .._validation import check_limit

    fmt = np.lib.format
    with open_regular(path, "topology file", GraphError) as fh:
        try:
            version = fmt.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = fmt.read_array_header_1_0(fh, max_header_size=10000)
            elif version in ((2, 0), (3, 0)):
                shape, fortran, dtype = fmt.read_array_header_2_0(fh, max_header_size=10000)
            else:
                raise ValueError(f"version {version}")
        except (ValueError, OSError, EOFError, SyntaxError, TypeError):
            raise GraphError(f"{path}: not a numpy .npy file (its header is not one numpy.save "
                             "writes): expected an adjacency matrix written by numpy.save") \
                from None
        if dtype.hasobject or dtype.kind not in "biuf":
            raise GraphError(f"{path}: the array has dtype {dtype.str}: expected real numbers "
                             "(pickled objects are never loaded)")
        if len(shape) != 2 or shape[0] != shape[1]:
            raise GraphError(f"{path}: the array has shape {shape}: expected a square (N, N) "
                             "adjacency matrix")
        n = int(shape[0])
        check_topology_size(n, 0, f"{path}: an adjacency of {n} vehicles", allow_large)
        nbytes = n * n * dtype.itemsize
        check_limit("bytes", nbytes, INPUT_BYTES_LIMIT, "bytes", f"{path}: its data",
                    allow_large, limit_name="INPUT_BYTES_LIMIT",
                    hint="pass allow_large=True (command line: --allow-large) to read it anyway")
        held = os.fstat(fh.fileno()).st_size - fh.tell()
        if held < nbytes:
            raise GraphError(f"{path}: the header declares {nbytes} bytes of data but the file "
                             f"holds {held}: truncated, or not written by numpy.save")
        fh.seek(0)
        try:
            arr = fmt.read_array(fh, allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise GraphError(f"{path}: not a numpy .npy array ({type(exc).__name__})") from None
    return arr


def load_topology(path, *, allow_large: bool = False) -> Topology:
    """A :class:`Topology` from a file; its name is the file's stem.

    Parameters
    ----------
    path : str or path-like
        The file, in one of the formats below (chosen by its suffix).
    allow_large : bool
        Read it even above :data:`optform._limits.INPUT_BYTES_LIMIT` bytes, or with more
        than :data:`optform._limits.VEHICLE_LIMIT` vehicles.

    Returns
    -------
    Topology

    Notes
    -----
    ``.json``
        An object with the keys of :func:`topology_from_dict`
        (``{"n": 4, "edges": [[0, 1], ...], "directed": false}``, ``{"adjacency": ...}``
        or ``{"name": "ring", "n": 6}``).
    ``.npy``
        An adjacency matrix (``numpy.save``; pickles are refused). The header's shape and
        dtype are checked before the data is read.
    ``.csv``, ``.txt`` (or any other name)
        An adjacency matrix, one row per line, comma or blank separated; ``#`` starts
        a comment.

    Only a regular file is read: a folder, a FIFO, a device or a socket is refused before
    it is opened. Errors name the file and, where the content is at fault, the line and
    column (or the key), never the content.

    Raises
    ------
    GraphError
        The file is missing, not a regular file, not UTF-8 text, not JSON, not an ``.npy``
        array, a ragged or non-numeric matrix, or not a graph; the message names the file
        and, for JSON, the key. (Other optform errors of the contents, with the file named.)
    SizeLimitError
        The file, or the topology it declares, is above the size limits (unless
        ``allow_large``), before it is read or allocated.
    """
    p = Path(path)
    check_regular(p, "topology file", GraphError)
    suffix = p.suffix.lower()
    try:
        if suffix == ".json":
            text = read_text(p, "topology file", GraphError, allow_large=allow_large)
            data = parse_json(text, str(p), GraphError)
            if not isinstance(data, dict):
                raise GraphError(f"{p}: expected a JSON object with n and edges (or adjacency), "
                                 f"got a JSON {type(data).__name__}")
            try:
                return topology_from_dict(data, where="", name=p.stem, allow_large=allow_large)
            except OptformError as exc:  # the line and column of the key it names
                raise exc.reworded(with_position(f"{p}: {exc}", str(p), text, data, "JSON")) \
                    from None
        if suffix == ".npy":
            return Topology.from_adjacency(_npy_matrix(p, allow_large), name=p.stem)
        return Topology.from_adjacency(_csv_matrix(p, allow_large), name=p.stem)
    except OptformError as exc:
        if str(exc).startswith(str(p)) or str(exc).startswith("topology file"):
            raise
        raise exc.reworded(f"{p}: {exc}") from exc
