"""One coercion for every public entry point that takes a graph.

:func:`as_topology` turns what a user is likely to hold (an optform
:class:`Topology`, a networkx ``Graph``/``DiGraph``, a dense or ``scipy.sparse``
adjacency matrix) into a validated :class:`Topology`; :func:`as_laplacian` does
the same for functions that take a Laplacian (a graph, or an ``(N, N)``
Laplacian-like matrix). Bad input is refused with an error that names the
argument, the type or shape received and what was expected.
"""

from __future__ import annotations

import sys

import numpy as np
import scipy.sparse as sp

from .._validation import check_bool, describe
from ..errors import GraphError, NonFiniteError, ShapeMismatchError
from ._topology import Topology

__all__ = ["as_topology", "as_laplacian", "is_networkx_graph"]

_EXPECTED = ("an optform.graphs.Topology, a networkx Graph or DiGraph, or an (N, N) adjacency "
             "matrix (numpy array, nested list or scipy.sparse)")


def is_networkx_graph(obj) -> bool:
    """True for a networkx ``Graph``, ``DiGraph`` or multigraph (without importing networkx)."""
    nx = sys.modules.get("networkx")
    return nx is not None and isinstance(obj, nx.Graph)


def _matrix_like(obj) -> bool:
    return sp.issparse(obj) or isinstance(obj, np.ndarray | list | tuple) or (
        hasattr(obj, "__array__") and not isinstance(obj, type))


def _where(argument: str, index) -> str:
    return f"{argument}[{', '.join(str(int(i)) for i in index)}]"


def _square_matrix(obj, argument: str, what: str):
    """``obj`` as a real, finite, square CSR array or dense float array, validated."""
    if sp.issparse(obj):
        if obj.ndim != 2:
            raise ShapeMismatchError(
                f"{argument} is a sparse array of shape {obj.shape}: expected an (N, N) {what}")
        if np.issubdtype(obj.dtype, np.complexfloating):
            raise GraphError(
                f"{argument} is a complex sparse matrix: expected real {what} entries")
        if not (np.issubdtype(obj.dtype, np.number) or obj.dtype == bool):
            raise GraphError(f"{argument} has dtype {obj.dtype}: expected a numeric {what}")
        mat = sp.csr_array(obj, dtype=float)
        data, coo = mat.data, None
    else:
        if isinstance(obj, str | bytes | dict) or obj is None:
            raise GraphError(f"{argument}={describe(obj)} ({type(obj).__name__}) is invalid: "
                             f"expected {_EXPECTED}")
        try:
            raw = np.asarray(obj)
        except (TypeError, ValueError):  # ragged nested lists
            raise ShapeMismatchError(
                f"{argument} ({type(obj).__name__}) is not a rectangular array (its rows have "
                f"different lengths): expected an (N, N) {what}") from None
        if raw.dtype == object or raw.dtype.kind in "USV":
            raise GraphError(
                f"{argument} ({type(obj).__name__}, dtype {raw.dtype}) has non-numeric "
                f"entries: expected an (N, N) {what} of real numbers; got {describe(obj)}")
        if np.iscomplexobj(raw):
            raise GraphError(f"{argument} has complex entries: expected real {what} entries")
        mat = raw.astype(float)
        data = mat
    shape = mat.shape
    if len(shape) != 2 or shape[0] != shape[1]:
        hint = (" (an edge list? use Topology.from_edges(n, edges))"
                if len(shape) == 2 and shape[1] == 2 else "")
        raise ShapeMismatchError(
            f"{argument} ({type(obj).__name__}) has shape {shape}: expected a square (N, N) "
            f"{what}{hint}")
    if shape[0] == 0:
        raise ShapeMismatchError(f"{argument} has shape {shape}: expected at least one vehicle")
    if not np.all(np.isfinite(data)):
        if sp.issparse(mat):
            coo = mat.tocoo()
            k = int(np.flatnonzero(~np.isfinite(coo.data))[0])
            idx, val = (coo.row[k], coo.col[k]), coo.data[k]
        else:
            idx = np.argwhere(~np.isfinite(mat))[0]
            val = mat[tuple(idx)]
        raise NonFiniteError(
            f"{_where(argument, idx)} = {float(val)!r}: expected finite {what} entries")
    return mat


def _first_bad(mat, mask_fn):
    if sp.issparse(mat):
        coo = mat.tocoo()
        k = np.flatnonzero(mask_fn(coo.row, coo.col, coo.data))
        return None if k.size == 0 else ((coo.row[k[0]], coo.col[k[0]]), coo.data[k[0]])
    n = mat.shape[0]
    rows, cols = np.arange(n)[:, None], np.arange(n)[None, :]  # broadcast: no (N, N) indices
    bad = np.argwhere(mask_fn(rows, cols, mat))
    return None if bad.size == 0 else (tuple(bad[0]), mat[tuple(bad[0])])


def _looks_like_laplacian(mat) -> bool:
    """Zero row sums, a positive diagonal entry and no positive off-diagonal entry."""
    m = sp.csr_array(mat)
    diag = m.diagonal()
    off = m - sp.diags_array(diag)
    rows = np.abs(np.asarray(m.sum(axis=1)).ravel())
    scale = max(1.0, float(abs(m).max()) if m.nnz else 1.0)
    return bool((off.nnz == 0 or off.max() <= 0) and np.any(diag > 0)
                and rows.max() <= 1e-12 * scale)


def as_topology(obj, name: str | None = None, *, argument: str = "topology") -> Topology:
    """A validated :class:`Topology` from a topology, a networkx graph or an adjacency matrix.

    Parameters
    ----------
    obj : Topology, networkx.Graph or networkx.DiGraph, (N, N) array_like or scipy.sparse
        * a :class:`Topology` is returned unchanged;
        * a networkx graph gives its weighted adjacency (``weight`` attribute,
          default 1) in ``graph.nodes`` order, directed for a ``DiGraph``; parallel
          edges of a multigraph add their weights;
        * a matrix is the adjacency ``A`` (``a_ij > 0``: vehicle ``i`` uses ``j``'s
          information, [P] eq 4): real, finite, ``a_ij >= 0``, zero diagonal;
          directed if and only if it is not symmetric.
    name : str, optional
        Name of a topology built from a graph or matrix (default the graph's
        name, ``"networkx"`` or ``"custom"``); a :class:`Topology` keeps its own.
    argument : str
        The argument's name in error messages.

    Returns
    -------
    Topology

    Raises
    ------
    GraphError
        Unknown type, non-numeric or complex entries, negative weights, self loops
        (the message names the argument and the offending entry).
    ShapeMismatchError
        Not a square 2-D matrix.
    NonFiniteError
        NaN or infinite weights.

    Examples
    --------
    >>> import networkx as nx, numpy as np
    >>> as_topology(nx.path_graph(3)).laplacian()
    array([[ 1., -1.,  0.],
           [-1.,  2., -1.],
           [ 0., -1.,  1.]])
    >>> as_topology(np.array([[0, 1], [0, 0]])).directed
    True
    """
    if isinstance(obj, Topology):
        return obj
    if isinstance(obj, type):
        raise GraphError(f"{argument}={obj.__name__} is a class: expected {_EXPECTED}")
    if is_networkx_graph(obj):
        import networkx as nx

        if obj.number_of_nodes() == 0:
            raise GraphError(f"{argument} is an empty networkx graph: expected at least one node")
        try:
            adj = nx.to_scipy_sparse_array(obj, weight="weight", format="csr", dtype=float)
        except (TypeError, ValueError) as exc:
            raise GraphError(
                f"{argument} (networkx {type(obj).__name__}) has an edge weight that is not a "
                f"number ({exc}): expected numeric 'weight' attributes") from None
        gname = name or obj.name or "networkx"
        return _from_matrix(adj, argument, gname, directed=obj.is_directed(),
                            nodes=list(obj.nodes))
    if not _matrix_like(obj):
        raise GraphError(
            f"{argument}={describe(obj)} ({type(obj).__name__}) is invalid: expected {_EXPECTED}")
    mat = _square_matrix(obj, argument, "adjacency matrix")
    return _from_matrix(mat, argument, name or "custom", directed=None)


def _from_matrix(mat, argument, name, directed, nodes=None) -> Topology:
    label = (lambda i: repr(nodes[int(i)])) if nodes is not None else (lambda i: str(int(i)))
    neg = _first_bad(mat, lambda r, c, v: v < 0)
    if neg is not None:
        (i, j), v = neg
        hint = (" (this looks like a Laplacian: pass the adjacency A = diag(L) - L)"
                if nodes is None and _looks_like_laplacian(mat) else "")
        raise GraphError(
            f"{argument} has a negative weight {float(v)!r} on the edge ({label(i)}, {label(j)}): "
            f"expected adjacency weights a_ij >= 0{hint}")
    loop = _first_bad(mat, lambda r, c, v: (r == c) & (v != 0))
    if loop is not None:
        (i, _), v = loop
        raise GraphError(
            f"{argument} has a self loop at vehicle {label(i)} (weight {float(v)!r}): expected a "
            "zero diagonal (a_ii = 0)")
    adj = sp.csr_array(mat)
    adj.eliminate_zeros()
    if directed is None:
        directed = bool(adj.nnz and abs(adj - adj.T).max() > 0)
    return Topology(adj, directed=bool(directed), name=str(name))


def as_laplacian(obj, sparse: bool = False, *, argument: str = "laplacian"):
    """A Laplacian from a graph (anything :func:`as_topology` takes but a plain
    matrix) or an ``(N, N)`` Laplacian-like matrix, and whether it is symmetric.

    Parameters
    ----------
    obj : Topology, networkx graph, (N, N) array_like or scipy.sparse
        A matrix is taken as the Laplacian itself (``L = D - A``, or ``L + A0``):
        it must be real, finite and square; its structure is not checked.
    sparse : bool
        Return a CSR array (else a dense ndarray).
    argument : str
        The argument's name in error messages.

    Returns
    -------
    L : (N, N) ndarray or CSR array
    symmetric : bool
        ``L == L^T`` exactly (an undirected graph).
    """
    check_bool("sparse", sparse)
    if isinstance(obj, Topology) or is_networkx_graph(obj):
        topo = as_topology(obj, argument=argument)
        return topo.laplacian(sparse=sparse), not topo.directed
    if isinstance(obj, type) or not _matrix_like(obj):
        raise GraphError(
            f"{argument}={describe(obj)} ({type(obj).__name__}) is invalid: expected an optform "
            "Topology, a networkx graph or an (N, N) Laplacian matrix (numpy or scipy.sparse)")
    mat = _square_matrix(obj, argument, "Laplacian matrix")
    if sp.issparse(mat):
        sym = mat.nnz == 0 or abs(mat - mat.T).max() == 0
        return (mat if sparse else mat.toarray()), bool(sym)
    sym = bool(np.array_equal(mat, mat.T))
    return (sp.csr_array(mat) if sparse else mat), sym
