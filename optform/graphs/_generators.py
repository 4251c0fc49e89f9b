"""Named topologies: complete, ring, path, star, grid, random geometric, k-nearest, figure3."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .._registry import Registry, check_parameters, parameters_of
from .._validation import as_float_array, check_bool, check_int, check_positive, make_rng
from ..errors import InvalidParameterError
from ._topology import Topology, check_topology_size

__all__ = [
    "complete", "ring", "path", "star", "grid", "random_geometric", "k_nearest",
    "figure3", "named", "NAMES", "TOPOLOGIES",
]

#: named topologies: ``named(name, n, **parameters)``, ``[topology] name = ...`` in
#: scenario files, ``optform margins NAME``
TOPOLOGIES = Registry("topology", key="name")


def _kdtree(points):
    """scipy's ``cKDTree`` of ``points``. scipy.spatial (and scipy.special with it) is
    imported here, on first use, not with :mod:`optform.graphs`: about 0.1 s of the
    start-up of every command that reads a topology."""
    from scipy.spatial import cKDTree

    return cKDTree(points)


def _check_n(n, minimum: int = 1, name: str = "n") -> int:
    return check_int(name, n, minimum=minimum)


def _sized(call: str, n: int, entries: float, allow_large: bool) -> None:
    """:func:`~optform.graphs._topology.check_topology_size` before a generator allocates."""
    check_topology_size(n, entries, call, allow_large)


@TOPOLOGIES.register(name="complete")
def complete(n: int, *, allow_large: bool = False) -> Topology:
    """All-to-all graph ``K_n`` ([P] eq 14 is ``L`` of ``K_3``).

    ``allow_large`` lifts the size limits of :func:`check_topology_size` (``n (n - 1)``
    adjacency entries), as for every generator."""
    n = _check_n(n)
    _sized(f"complete(n={n})", n, float(n) * n, allow_large)
    a = np.ones((n, n)) - np.eye(n)
    return Topology(sp.csr_array(a), name=f"complete{n}")


@TOPOLOGIES.register(name="ring", aliases=("cycle",))
def ring(n: int, *, allow_large: bool = False) -> Topology:
    """Cycle ``0-1-...-(n-1)-0`` (n >= 3)."""
    n = _check_n(n, 3)
    _sized(f"ring(n={n})", n, 2.0 * n, allow_large)
    i = np.arange(n)
    return Topology.from_edges(n, np.column_stack([i, (i + 1) % n]), name=f"ring{n}",
                               allow_large=allow_large)


@TOPOLOGIES.register(name="path")
def path(n: int, *, allow_large: bool = False) -> Topology:
    """Path ``0-1-...-(n-1)``."""
    n = _check_n(n)
    _sized(f"path(n={n})", n, 2.0 * n, allow_large)
    i = np.arange(n - 1)
    return Topology.from_edges(n, np.column_stack([i, i + 1]), name=f"path{n}",
                               allow_large=allow_large)


@TOPOLOGIES.register(name="star")
def star(n: int, *, allow_large: bool = False) -> Topology:
    """Star with centre 0 and leaves ``1..n-1`` (n >= 2)."""
    n = _check_n(n, 2)
    _sized(f"star(n={n})", n, 2.0 * n, allow_large)
    i = np.arange(1, n)
    return Topology.from_edges(n, np.column_stack([np.zeros_like(i), i]), name=f"star{n}",
                               allow_large=allow_large)


@TOPOLOGIES.register(name="grid")
def grid(rows: int, cols: int | None = None, *, allow_large: bool = False) -> Topology:
    """4-neighbour ``rows x cols`` grid (row-major numbering)."""
    rows = _check_n(rows, name="rows")
    cols = rows if cols is None else _check_n(cols, name="cols")
    _sized(f"grid(rows={rows}, cols={cols})", rows * cols, 4.0 * rows * cols, allow_large)
    idx = np.arange(rows * cols).reshape(rows, cols)
    e = np.r_[np.column_stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()]),
              np.column_stack([idx[:-1, :].ravel(), idx[1:, :].ravel()])]
    return Topology.from_edges(rows * cols, e, name=f"grid{rows}x{cols}",
                               allow_large=allow_large)


def _expected_pairs(n: int, radius: float, dim: int) -> float:
    """An upper bound on the expected adjacency entries of a random geometric graph:
    ``n (n - 1)`` times the volume of the ball of ``radius`` in ``dim`` dimensions
    (boundary effects only lower it), at most ``n (n - 1)``."""
    volume = {1: 2.0 * radius, 2: np.pi * radius ** 2, 3: 4.0 / 3.0 * np.pi * radius ** 3}[dim]
    return float(n) * (n - 1) * min(1.0, volume)


@TOPOLOGIES.register(name="random_geometric", aliases=("rgg",))
def random_geometric(n: int, radius: float | None = None, *, dim: int = 2, rng=None,
                     connected: bool = True, max_tries: int = 100,
                     allow_large: bool = False) -> Topology:
    """Random geometric graph: ``n`` points uniform in the unit square (cube), edges
    between points closer than ``radius``.

    ``radius=None`` picks ``1.5 * sqrt(log(n) / (pi n))`` (just above the
    connectivity threshold in 2-D). With ``connected=True`` draws are repeated
    (same generator) until the graph is connected. Points are kept in
    ``Topology.positions``. The expected number of edges is estimated before the points
    are drawn (:func:`check_topology_size`; ``allow_large`` lifts the limits).
    """
    n = _check_n(n)
    dim = check_int("dim", dim, minimum=1, maximum=3)
    check_bool("connected", connected)
    max_tries = check_int("max_tries", max_tries, minimum=1)
    check_bool("allow_large", allow_large)
    if n > 1:  # the vehicle limit before the radius: log(n) of any size
        _sized(f"random_geometric(n={n})", n, 0.0, allow_large)
    gen = make_rng(rng)
    if radius is None:
        radius = 1.5 * np.sqrt(max(np.log(max(n, 2)), 1.0) / (np.pi * n)) if dim == 2 else 0.3
    radius = check_positive("radius", radius)
    _sized(f"random_geometric(n={n}, radius={radius:.3g}, dim={dim})", n,
           _expected_pairs(n, radius, dim), allow_large)
    for _ in range(max_tries):
        pts = gen.random((n, dim))
        pairs = _kdtree(pts).query_pairs(radius, output_type="ndarray")
        g = Topology.from_edges(n, pairs, name=f"rgg{n}", allow_large=allow_large)
        if not connected or g.is_connected():
            return Topology(g.adjacency_sparse, name=g.name, positions=pts)
    raise InvalidParameterError(
        f"radius={radius!r} is too small: no connected random geometric graph on n={n} "
        f"points in {max_tries} draws; use a larger radius or connected=False"
    )


@TOPOLOGIES.register(name="k_nearest", aliases=("knn",))
def k_nearest(n: int, k: int = 3, *, points=None, dim: int = 2, rng=None,
              allow_large: bool = False) -> Topology:
    """Symmetrised k-nearest-neighbour graph of ``n`` random (or given) points.

    Each vehicle is joined to its ``k`` nearest vehicles (and every vehicle that
    has it among its ``k`` nearest), so degrees lie in ``[k, ...]``.
    """
    n = _check_n(n, 2)
    k = check_int("k", k, minimum=1, maximum=n - 1)
    dim = check_int("dim", dim, minimum=1, maximum=3)
    _sized(f"k_nearest(n={n}, k={k})", n, 4.0 * n * k, allow_large)
    if points is None:
        pts = make_rng(rng).random((n, dim))
    else:
        pts = as_float_array("points", points, ndim=2)
        if pts.shape[0] != n:
            raise InvalidParameterError(
                f"points has {pts.shape[0]} rows: expected one per vehicle ({n})")
    _, nn = _kdtree(pts).query(pts, k=k + 1)
    rows = np.repeat(np.arange(n), k)
    cols = nn[:, 1:].ravel()
    a = sp.csr_array((np.ones(rows.size), (rows, cols)), shape=(n, n))
    a = ((a + a.T) > 0).astype(float).tocsr()
    return Topology(sp.csr_array(a), name=f"knn{n}k{k}", positions=pts)


@TOPOLOGIES.register(name="figure3")
def figure3() -> Topology:
    """The 5-vehicle graph of [P] Fig. 3, adjacency of eq 4.

    Eq 4 is symmetric, so the graph is undirected: the path 3-4-1-5-2 in the
    paper's 1-based numbering (edges 1-4, 1-5, 2-5, 3-4), vehicles 0..4 here.
    Its Laplacian is eq 6.
    """
    return Topology.from_edges(5, [(0, 3), (0, 4), (1, 4), (2, 3)], name="figure3")


#: every accepted name (aliases included)
NAMES = tuple(sorted(TOPOLOGIES.names()))


def named(name: str, n: int | None = None, *, allow_large: bool = False,
          **kwargs) -> Topology:
    """A topology by name: one of ``NAMES`` ("complete", "ring", "path", "star",
    "grid", "random_geometric", "k_nearest", "figure3", ...), from :data:`TOPOLOGIES`.

    ``figure3`` takes no ``n`` (it has 5 vehicles); the others need it. Extra
    keyword arguments go to the generator (``radius``, ``k``, ``rng``, ...); one it does
    not take is refused. ``allow_large`` lifts the size limits of the generators
    (:func:`~optform.graphs._topology.check_topology_size`).

    Raises
    ------
    UnknownNameError
        An unknown name.
    InvalidParameterError
        A missing or invalid ``n``, or a keyword the generator does not take.
    SizeLimitError
        More than ``VEHICLE_LIMIT`` vehicles, or a construction estimated above
        ``MEMORY_LIMIT`` (unless ``allow_large``), before anything is allocated.

    >>> named("ring", 4).laplacian()[0]
    array([ 2., -1.,  0., -1.])
    """
    canonical = TOPOLOGIES.canonical(name, where="name")
    gen = TOPOLOGIES.get(canonical)
    kw = check_parameters(gen, kwargs, where=None, what=f"topology {canonical!r}",
                          exclude={"n", "rows", "allow_large"})
    check_bool("allow_large", allow_large)
    if "allow_large" in parameters_of(gen)[0]:
        kw["allow_large"] = allow_large
    if canonical == "figure3":
        if n is not None and (isinstance(n, bool) or n != 5):
            raise InvalidParameterError(f"n={n!r} is invalid for 'figure3': it has 5 vehicles")
        return gen(**kw)
    if n is None:
        raise InvalidParameterError(
            f"n=None is invalid for topology {canonical!r}: give the number of vehicles")
    return gen(n, **kw)
