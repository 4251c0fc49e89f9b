"""The communication topology: a frozen, validated weighted graph ([P] 2.1, eqs 3-5)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .._validation import (
    as_float_array,
    as_index_pairs,
    check_bool,
    check_int,
    check_str,
    describe,
)
from ..errors import DisconnectedGraphError, GraphError, OptformError

__all__ = ["Topology", "check_topology_size"]


def check_topology_size(n: int, entries: float, what: str, allow_large: bool = False) -> None:
    """Refuse a topology of more than :data:`optform._limits.VEHICLE_LIMIT` vehicles, or
    whose construction is estimated above :data:`optform._limits.MEMORY_LIMIT` bytes
    (``TOPOLOGY_BYTES_PER_VEHICLE`` per vehicle and ``TOPOLOGY_BYTES_PER_ENTRY`` per
    stored adjacency entry), before anything of that size is allocated.

    Parameters
    ----------
    n : int
        Vehicles.
    entries : float
        Stored entries of the adjacency (twice the edges of an undirected graph).
    what : str
        The call, for the message (``"ring(n=1000000000000)"``).
    allow_large : bool
        Lift both limits.

    Raises
    ------
    SizeLimitError
        Naming the estimate, the limit and the override (``allow_large=True``,
        ``--allow-large``).
    """
    from .._limits import (
        MEMORY_LIMIT,
        TOPOLOGY_BYTES_PER_ENTRY,
        TOPOLOGY_BYTES_PER_VEHICLE,
        VEHICLE_LIMIT,
    )
    from .._validation import check_limit

    check_bool("allow_large", allow_large)
    check_limit("vehicles", n, VEHICLE_LIMIT, "vehicles", what, allow_large,
                limit_name="VEHICLE_LIMIT")
    estimate = TOPOLOGY_BYTES_PER_VEHICLE * float(n) + TOPOLOGY_BYTES_PER_ENTRY * float(entries)
    check_limit("memory", estimate, MEMORY_LIMIT, "bytes",
                f"{what} ({float(entries):.3g} adjacency entries)", allow_large,
                limit_name="MEMORY_LIMIT")


@dataclass(frozen=True, eq=False)
class Topology:
    """A communication graph of ``n`` vehicles.

    Convention (networkx's, [P] eq 4): ``adjacency[i, j] = a_ij > 0`` means that
    vehicle ``i`` uses vehicle ``j``'s information (``j`` is in ``N_i``). For an
    undirected graph the adjacency is symmetric. The Laplacian is the out-degree
    Laplacian ``L = D - A`` with ``D = diag(A 1)`` ([P] eq 5), so ``L 1 = 0``.

    Use the constructors :meth:`from_edges`, :meth:`from_adjacency`,
    :meth:`from_networkx` or :func:`optform.graphs.named`.

    Examples
    --------
    >>> from optform.graphs import Topology
    >>> g = Topology.from_edges(3, [(0, 1), (1, 2)])
    >>> g.laplacian()
    array([[ 1., -1.,  0.],
           [-1.,  2., -1.],
           [ 0., -1.,  1.]])
    """

    adjacency_sparse: sp.csr_array
    directed: bool = False
    name: str = "custom"
    positions: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        a = self.adjacency_sparse
        if not sp.issparse(a):
            raise GraphError(f"adjacency_sparse={describe(a)} is not a sparse matrix")
        check_bool("directed", self.directed)
        object.__setattr__(self, "directed", bool(self.directed))
        check_str("name", self.name)
        n, m = a.shape
        if n != m:
            raise GraphError(f"adjacency has shape {a.shape}: expected a square matrix")
        if n == 0:
            raise GraphError("a topology needs at least one vehicle (n=0)")
        data = a.data
        if not np.all(np.isfinite(data)):
            raise GraphError("adjacency contains non-finite weights: expected finite numbers")
        if np.any(data < 0):
            raise GraphError("adjacency contains negative weights: expected a_ij >= 0")
        if np.any(a.diagonal() != 0):
            i = int(np.flatnonzero(a.diagonal())[0])
            raise GraphError(f"adjacency has a self loop at vehicle {i}: expected a_ii = 0")
        if not self.directed and a.nnz and abs(a - a.T).max() > 0:
            raise GraphError(
                "adjacency is not symmetric but directed=False: pass directed=True "
                "for a directed graph"
            )

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_edges(cls, n: int, edges, directed: bool = False, weights=None,
                   name: str = "custom", *, allow_large: bool = False) -> Topology:
        """Build from an edge list.

        Parameters
        ----------
        n : int
            Number of vehicles (nodes ``0 .. n-1``).
        edges : iterable of (i, j)
            Undirected: each pair joins ``i`` and ``j``. Directed: ``(i, j)`` means
            ``i`` uses ``j``'s information (``a_ij = 1``).
        weights : sequence of float, optional
            One positive weight per edge (default 1).
        allow_large : bool
            Build it even above :data:`optform._limits.VEHICLE_LIMIT` vehicles or the
            memory estimate (:func:`check_topology_size`).

        Raises
        ------
        SizeLimitError
            ``n`` above the limits, before anything of size ``n`` is allocated.
        GraphError
            Edges that are not pairs of vehicle indices, self loops, edges listed twice,
            weights that are not positive.
        """
        n = check_int("n", n, minimum=1)
        check_bool("directed", directed)
        check_str("name", name)
        check_topology_size(n, 2 * len(edges) if hasattr(edges, "__len__") else 0,
                            f"Topology.from_edges(n={n})", allow_large)
        e = as_index_pairs("edges", edges, n)
        if np.any(e[:, 0] == e[:, 1]):
            i = int(e[e[:, 0] == e[:, 1]][0, 0])
            raise GraphError(f"edge ({i}, {i}) is a self loop: expected i != j")
        if weights is None:
            w = np.ones(len(e))
        else:
            try:
                w = as_float_array("weights", weights, ndim=1)
            except OptformError as exc:
                raise GraphError(str(exc)) from None
        if w.shape != (len(e),):
            raise GraphError(f"weights has length {w.size}: expected one per edge ({len(e)})")
        if np.any(w <= 0):
            k = int(np.flatnonzero(w <= 0)[0])
            raise GraphError(f"weights[{k}]={float(w[k])!r} is invalid: expected a positive "
                             "finite weight per edge")
        rows, cols, vals = e[:, 0], e[:, 1], w
        if not directed:
            rows, cols, vals = np.r_[rows, cols], np.r_[cols, rows], np.r_[vals, vals]
        keys = rows * n + cols
        uniq, counts = np.unique(keys, return_counts=True)
        if np.any(counts > 1):
            k = int(uniq[counts > 1][0])
            raise GraphError(f"edge ({k // n}, {k % n}) is listed twice: expected each edge once")
        a = sp.csr_array((vals, (rows, cols)), shape=(n, n))
        return cls(a, directed=directed, name=name)

    @classmethod
    def from_adjacency(cls, adjacency, directed: bool | None = None,
                       name: str = "custom") -> Topology:
        """Build from a dense or sparse ``(n, n)`` adjacency matrix.

        The matrix must be square, real, finite, with ``a_ij >= 0`` and a zero diagonal
        (booleans are read as 0/1 weights). ``directed=None`` infers it: a
        non-symmetric matrix is directed.

        Raises
        ------
        GraphError, ShapeMismatchError, NonFiniteError
            Naming the offending entry (as :func:`optform.graphs.as_topology`).
        """
        from ._coerce import _from_matrix, _square_matrix

        if directed is not None:
            check_bool("directed", directed)
        check_str("name", name)
        mat = _square_matrix(adjacency, "adjacency", "adjacency matrix")
        return _from_matrix(mat, "adjacency", name, directed=directed)

    @classmethod
    def from_networkx(cls, graph, weight: str | None = "weight",
                      name: str | None = None) -> Topology:
        """Build from a networkx ``Graph`` or ``DiGraph`` (nodes in ``graph.nodes`` order)."""
        import networkx as nx

        a = nx.to_scipy_sparse_array(graph, weight=weight, format="csr", dtype=float)
        return cls.from_adjacency(a, directed=graph.is_directed(),
                                  name=name or (graph.name or "networkx"))

    def to_networkx(self):
        """The graph as a networkx ``Graph``/``DiGraph`` with ``weight`` attributes."""
        import networkx as nx

        create = nx.DiGraph if self.directed else nx.Graph
        return nx.from_scipy_sparse_array(self.adjacency_sparse, create_using=create)

    # ------------------------------------------------------------------ matrices
    @property
    def n(self) -> int:
        """Number of vehicles."""
        return self.adjacency_sparse.shape[0]

    @property
    def adjacency(self) -> np.ndarray:
        """Dense ``(n, n)`` adjacency matrix ``A`` ([P] eq 4)."""
        return self.adjacency_sparse.toarray()

    @cached_property
    def degrees(self) -> np.ndarray:
        """Weighted (out-)degrees ``n_i = sum_j a_ij``, shape ``(n,)`` ([P] eq 3)."""
        return np.asarray(self.adjacency_sparse.sum(axis=1)).ravel()

    @cached_property
    def neighbor_counts(self) -> np.ndarray:
        """``|N_i|``, the number of neighbours of each vehicle, shape ``(n,)``."""
        return np.diff(self.adjacency_sparse.indptr).astype(np.int64)

    def neighbors(self, i: int) -> np.ndarray:
        """Indices ``j`` with ``a_ij > 0`` (the vehicles ``i`` listens to)."""
        a = self.adjacency_sparse
        return a.indices[a.indptr[i]:a.indptr[i + 1]].copy()

    def laplacian(self, sparse: bool = False):
        """Graph Laplacian ``L = D - A`` ([P] eq 5), out-degree for digraphs.

        Returns a dense ``(n, n)`` array, or a CSR array when ``sparse=True``.
        """
        check_bool("sparse", sparse)
        a = self.adjacency_sparse
        lap = (sp.diags_array(self.degrees) - a).tocsr()
        return lap if sparse else lap.toarray()

    @property
    def edges(self) -> np.ndarray:
        """Edges as an ``(m, 2)`` integer array (``i < j`` once each if undirected)."""
        coo = self.adjacency_sparse.tocoo()
        e = np.column_stack([coo.row, coo.col]).astype(np.int64)
        if not self.directed:
            e = e[e[:, 0] < e[:, 1]]
        return e[np.lexsort((e[:, 1], e[:, 0]))]

    # ------------------------------------------------------------------ connectivity
    def components(self) -> np.ndarray:
        """Label of the (weakly) connected component of each vehicle, shape ``(n,)``."""
        _, labels = connected_components(self.adjacency_sparse, directed=self.directed,
                                         connection="weak")
        return labels

    def is_connected(self) -> bool:
        """Undirected: connected. Directed: a directed spanning tree exists (the
        condition for consensus under ``L``); see :meth:`is_strongly_connected`."""
        if not self.directed:
            return int(self.components().max()) == 0
        return self.spanning_tree_roots().size > 0

    def is_strongly_connected(self) -> bool:
        """Every vehicle reaches every other (directed); same as connected otherwise."""
        n_comp, _ = connected_components(self.adjacency_sparse, directed=True,
                                         connection="strong")
        return n_comp == 1

    def spanning_tree_roots(self) -> np.ndarray:
        """Vehicles whose information reaches every vehicle (roots of a directed
        spanning tree of the information flow ``j -> i`` for ``a_ij > 0``)."""
        a = self.adjacency_sparse
        n_comp, labels = connected_components(a, directed=True, connection="strong")
        # a strong component is a root component iff nobody in it listens outside it
        coo = a.tocoo()
        outside = labels[coo.row] != labels[coo.col]
        listens_out = np.zeros(n_comp, dtype=bool)
        listens_out[labels[coo.row[outside]]] = True
        roots = np.flatnonzero(~listens_out)
        if roots.size != 1:
            return np.zeros(0, dtype=np.int64)
        return np.flatnonzero(labels == roots[0])

    def check_pinning(self, pinning) -> None:
        """Raise :class:`DisconnectedGraphError` unless ``L + diag(pinning)`` is
        nonsingular: every vehicle must be reached, through the information flow,
        by a pinned vehicle (``pinning_k > 0``). For undirected graphs: every
        connected component has a pinned vehicle ([P] eq 18, per component)."""
        pinned = np.asarray(pinning, dtype=float) > 0
        a = self.adjacency_sparse
        # reach from pinned nodes along information flow j -> i (i listens to j)
        flow = a.T.tocsr()  # row j lists the i that listen to j
        seen = pinned.copy()
        frontier = np.flatnonzero(pinned)
        while frontier.size:
            nxt = np.unique(np.concatenate(
                [flow.indices[flow.indptr[j]:flow.indptr[j + 1]] for j in frontier]))
            nxt = nxt[~seen[nxt]] if nxt.size else nxt
            seen[nxt] = True
            frontier = nxt
        if not seen.all():
            missing = np.flatnonzero(~seen)
            comp = self.components()
            raise DisconnectedGraphError(
                f"vehicles {missing.tolist()[:10]} (component {int(comp[missing[0]])}) receive "
                "no information from a pinned vehicle: pinning must be > 0 for at least one "
                "vehicle in every connected component (and reach every vehicle along the "
                "communication edges)"
            )

    def __repr__(self) -> str:
        kind = "directed" if self.directed else "undirected"
        return f"Topology(name={self.name!r}, n={self.n}, {kind}, edges={len(self.edges)})"
