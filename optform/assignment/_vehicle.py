"""Vehicle-level assignment: which formation slot each vehicle takes ([P] 4.5).

``assign(positions, slots)`` builds the trip costs (eq 51: Euclidean distance,
or its square, the CAPT cost of Turpin et al. 2014, which gives non-crossing
straight paths), solves for the ``sum`` or the ``bottleneck`` (longest trip)
objective and returns a frozen :class:`AssignmentResult`.
``permute_formation`` applies the permutation to the slots, eq (56)
``x_f* = Q x_f``, so that row i of the result is vehicle i's slot.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._results import ArraySpec, ResultRecord, axes_for, frozen
from .._validation import as_positions, check_bool, check_choice, check_positive, describe
from ..errors import DisconnectedGraphError, InvalidParameterError, ShapeMismatchError
from ._lsap import (
    AUTO_SPARSE_MIN,
    LP_BYTES_PER_PAIR,
    _check_memory,
    linear_sum_assignment,
    solve_lsap,
)

__all__ = ["AssignmentResult", "assign", "permute_formation", "cost_matrix", "COSTS",
           "OBJECTIVES", "VEHICLE_METHODS"]

COSTS = ("euclidean", "sqeuclidean")
OBJECTIVES = ("sum", "bottleneck")
VEHICLE_METHODS = ("auto", "lp", "lsa", "auction", "sparse", "distributed")
#: Methods accepted with ``objective="bottleneck"``: ``"auto"`` / ``"sparse"`` build
#: k-nearest candidates from the points, ``"lsa"`` works on the dense distance matrix.
BOTTLENECK_METHODS = ("auto", "sparse", "lsa")


@dataclass(frozen=True)
class AssignmentResult(ResultRecord):
    """Result of :func:`assign`.

    Follows the result protocol of :mod:`optform._results` (``to_dict``, ``summary``,
    ``plot``: the trip lengths, ``save``/``load``; ``to_pandas``: one row per vehicle).

    Attributes
    ----------
    slot_of : (N,) int array
        Slot index of each vehicle (row i of ``slots[slot_of]`` is vehicle i's slot).
    total : float
        Sum of the chosen cost over the vehicles (distance, or squared distance).
    total_distance : float
        Sum of the straight-line trip lengths.
    longest : float
        Longest trip (Euclidean distance).
    trips : (N,) float array
        Trip length of each vehicle.
    cost, objective, method : str
        What was solved and how (``method`` is the back end actually used).
    learn_rounds : (N,) int array
        Hops after which each vehicle knows the slots (0 where ``known``).
    messages : int or None
        Messages of the distributed auction.
    gap : float or None
        Distributed auction: total minus the exact optimum (>= 0).
    stats : dict
        Back-end details (sparse rounds, auction bids, ...).
    certified : bool
        The assignment was checked optimal by LP duality over all pairs (for
        the bottleneck: the threshold search is exact and the tie-break total
        certified on the bottleneck graph; points on a line: the sorted
        matching, optimal by the monotone matching theorem).
    gap_bound : float
        Certified upper bound on ``total - optimum`` (cost units; NaN if not certified).
    fallback : bool
        The fast path (sparse candidates) could not certify and an exact dense
        solve produced the answer; ``fallback_reason`` says why.
    fallback_reason : str
    verification : str
        How the certificate evaluated the reduced costs (``"float64"``,
        ``"compensated"``, ``"rational"``; ``"exact"`` for the sorted matching on a
        line; ``"none"`` when not certified), see :class:`LSAPResult`.
    """

    slot_of: np.ndarray
    total: float
    total_distance: float
    longest: float
    trips: np.ndarray
    cost: str
    objective: str
    method: str
    learn_rounds: np.ndarray
    messages: int | None = None
    gap: float | None = None
    stats: dict = field(default_factory=dict)
    certified: bool = False
    gap_bound: float = float("nan")
    fallback: bool = False
    fallback_reason: str = ""
    verification: str = "none"

    ARRAYS = {"slot_of": ArraySpec("int64", ("N",)), "trips": ArraySpec("float64", ("N",)),
              "learn_rounds": ArraySpec("int64", ("N",))}
    _TYPES = {"total": float, "total_distance": float, "longest": float, "cost": str,
              "objective": str, "method": str, "messages": (int, type(None)),
              "gap": (float, type(None)), "stats": dict, "certified": bool,
              "gap_bound": float, "fallback": bool, "fallback_reason": str}

    def __post_init__(self):
        for name, dtype in (("slot_of", np.int64), ("trips", np.float64),
                            ("learn_rounds", np.int64)):
            object.__setattr__(self, name, frozen(np.asarray(getattr(self, name), dtype=dtype)))

    # -- result protocol --------------------------------------------------------------
    def _record(self) -> dict:
        return {"slot_of": self.slot_of, "trips": self.trips, "learn_rounds": self.learn_rounds,
                **{k: getattr(self, k) for k in self._TYPES}, "verification": self.verification}

    @classmethod
    def _from_record(cls, record: dict, reader) -> AssignmentResult:
        """Rebuild, checking that ``slot_of`` is an assignment into ``stats["slots"]``
        slots and that the totals follow from the trips (``total`` their sum, or the sum
        of their squares for ``cost="sqeuclidean"``; ``longest`` their maximum)."""
        from ._records import check_matching

        vals = {k: reader.field(record, k, t) for k, t in cls._TYPES.items()}
        # added later: files written before it load with the default
        vals["verification"] = reader.field(record, "verification", str) \
            if "verification" in record else "none"
        if vals["cost"] not in COSTS or vals["objective"] not in OBJECTIVES:
            raise reader.error(f"cost={vals['cost']!r}, objective={vals['objective']!r}: "
                               f"expected one of {COSTS} and of {OBJECTIVES}")
        slots = vals["stats"].get("slots")
        check_matching(reader, "slot_of", record["slot_of"],
                       slots if isinstance(slots, int) else None)
        trips = record["trips"]
        expect = {"total": float(np.sum(trips ** 2) if vals["cost"] == "sqeuclidean"
                                 else np.sum(trips)),
                  "total_distance": float(trips.sum()), "longest": float(trips.max(initial=0.0))}
        for k, v in expect.items():
            if not np.isclose(vals[k], v, rtol=1e-9, atol=1e-12):
                raise reader.error(f"{k} = {vals[k]!r} but the stored trips give {v!r}: the "
                                   "numbers were edited")
        return cls(slot_of=record["slot_of"], trips=trips, learn_rounds=record["learn_rounds"],
                   **vals)

    def summary(self) -> dict:
        """Size, objective values, back end and certificate."""
        return {"vehicles": int(self.slot_of.size), "slots": self._m, "cost": self.cost,
                "objective": self.objective, "method": self.method, "total": self.total,
                "total_distance": self.total_distance, "longest": self.longest,
                "certified": self.certified, "gap_bound": self.gap_bound,
                "fallback": self.fallback, "messages": self.messages, "gap": self.gap,
                "max_learn_rounds": int(self.learn_rounds.max(initial=0))}

    def _rows(self):
        """One row per vehicle: its slot, trip length and learning round."""
        return {"vehicle": np.arange(self.slot_of.size), "slot": self.slot_of,
                "trip": self.trips, "learn_round": self.learn_rounds}

    def plot(self, ax=None, **kwargs):
        """Trip length of each vehicle (m, vehicles numbered 1..N), the longest trip and
        the mean marked; returns the axes."""
        ax = axes_for(ax)
        n = self.slot_of.size
        x = np.arange(1, n + 1)
        if n <= 200:
            ax.bar(x, self.trips, width=0.8, **kwargs)
        else:
            ax.plot(x, self.trips, ".", ms=1, **kwargs)
        ax.axhline(self.longest, color="tab:red", ls="--", lw=1,
                   label=f"longest trip {self.longest:.4g} m")
        if n:
            ax.axhline(self.total_distance / n, color="k", ls=":", lw=1,
                       label=f"mean trip {self.total_distance / n:.4g} m")
        ax.set_xlabel("vehicle (1..N)")
        ax.set_ylabel("trip length (m)")
        ax.set_title(f"{self.objective} of {self.cost} costs by {self.method}: total "
                     f"{self.total:.4g}" + (" (certified)" if self.certified else ""),
                     fontsize=9)
        ax.legend(fontsize=7, loc="best")
        return ax

    @property
    def permutation(self) -> np.ndarray:
        """Q with ``Q[i, slot_of[i]] = 1`` (N x M), so ``Q @ slots`` is eq (56)."""
        q = np.zeros((self.slot_of.size, self._m))
        q[np.arange(self.slot_of.size), self.slot_of] = 1.0
        return q

    @property
    def _m(self) -> int:
        return int(self.stats.get("slots", self.slot_of.size))


def _points(positions, slots) -> tuple[np.ndarray, np.ndarray]:
    """Validated ``(N, d)`` positions and ``(M, d)`` slots with the same ``d``."""
    p = as_positions("positions", positions)
    g = as_positions("slots", slots)
    if p.shape[1] != g.shape[1]:
        raise ShapeMismatchError(
            f"positions have {p.shape[1]} coordinates and slots {g.shape[1]}: expected the same"
        )
    return p, g


def cost_matrix(positions, slots, cost: str = "euclidean") -> np.ndarray:
    """Trip costs ``c_ij`` (N x M) between vehicles and slots (eq 51, or squared).

    Examples
    --------
    >>> cost_matrix([[8.0], [9.0]], [[1.0], [4.0]])
    array([[7., 4.],
           [8., 5.]])
    """

    check_choice("cost", cost, COSTS)
    p, g = _points(positions, slots)
    return _costs(p, g, cost)


def _costs(p, g, cost):
    """Cost matrix of validated (N, d), (M, d) arrays.

    From the coordinate differences (``cdist`` sums squared differences, it
    does not expand ``|p|^2 + |q|^2 - 2 p.q``), after subtracting a common
    centre (exact for nearby coordinates), so offsets such as UTM coordinates
    lose no precision.
    """
    from scipy.spatial.distance import cdist

    if p.size and g.size:
        centre = 0.5 * (np.minimum(p.min(axis=0), g.min(axis=0))
                        + np.maximum(p.max(axis=0), g.max(axis=0)))
        p, g = p - centre, g - centre
    return cdist(p, g, "sqeuclidean" if cost == "sqeuclidean" else "euclidean")


def _learn_rounds(n, known, graph):
    adj = None if graph is None else _adjacency(n, graph)  # validated whenever it is given
    if known is None:
        return np.zeros(n, int), adj
    k = np.asarray(known)
    if k.dtype == bool:
        if k.shape != (n,):
            raise ShapeMismatchError(f"known has shape {k.shape}: expected ({n},) booleans")
        mask = k
    else:
        if k.ndim != 1 or (k.size and (k.min() < 0 or k.max() >= n)) or \
                not np.issubdtype(k.dtype, np.integer):
            raise InvalidParameterError(
                f"known={describe(known)} is invalid: expected vehicle indices in [0, {n}) "
                f"or a boolean mask of length {n}"
            )
        mask = np.zeros(n, bool)
        mask[k] = True
    if not mask.any():
        raise InvalidParameterError(
            f"known={describe(known)} is invalid: at least one vehicle must know the slots (a0 = 1)"
        )
    adj = _adjacency(n, graph) if adj is None else adj
    from scipy.sparse.csgraph import shortest_path

    d = shortest_path(adj.astype(float), unweighted=True, indices=np.nonzero(mask)[0])
    hops = d.min(axis=0)
    if not np.isfinite(hops).all():
        bad = int(np.nonzero(~np.isfinite(hops))[0][0])
        raise DisconnectedGraphError(
            f"vehicle {bad} cannot learn the slots: no path in graph from a vehicle that "
            "knows them "
            f"(known={describe(known)})"
        )
    return hops.astype(int), adj


def _adjacency(n, graph):
    if graph is None:
        adj = np.ones((n, n), bool)
        np.fill_diagonal(adj, False)
        return adj
    from ..graphs import Topology, as_topology
    from ..graphs._coerce import is_networkx_graph

    if not (isinstance(graph, Topology) or is_networkx_graph(graph)) and hasattr(
            graph, "adjacency"):  # an object holding its adjacency
        graph = graph.adjacency() if callable(graph.adjacency) else graph.adjacency
    # the one coercion of a graph: NaN, negative weights, self loops, strings are refused
    topo = as_topology(graph, argument="graph")
    if topo.n != n:
        raise ShapeMismatchError(f"graph has {topo.n} vehicles: expected one per vehicle ({n})")
    adj = topo.adjacency_sparse.toarray() != 0
    return adj | adj.T


def assign(positions, slots, cost: str = "euclidean", objective: str = "sum", known=None,
           graph=None, method: str = "auto", solver: str | None = None,
           eps: float | None = None, *, allow_large: bool = False) -> AssignmentResult:
    """Assign each vehicle a formation slot ([P] eqs 51-56).

    Parameters
    ----------
    positions : (N,) or (N, d) array
        Vehicle positions (d = 1, 2 or 3).
    slots : (M,) or (M, d) array
        Formation slots x_f (M >= N).
    cost : {"euclidean", "sqeuclidean"}
        Trip cost: distance (eq 51) or squared distance (CAPT; strictly convex,
        so the optimal straight paths do not cross and ties are rare).
    objective : {"sum", "bottleneck"}
        Minimise the total cost, or the longest trip (then the total among those).
    known : bool mask or indices, optional
        Vehicles that know the slots (the paper's a0 = 1 subset). The others
        learn them through ``graph`` one hop per round; reported as
        ``learn_rounds`` and used by ``method="distributed"``.
    graph : (N, N) adjacency or object with ``.adjacency``, optional
        Communication graph (default complete).
    method : {"auto", "lp", "lsa", "auction", "sparse", "distributed"}
        ``"auto"``: points on a line with as many slots as vehicles take the
        sorted matching (optimal for both costs and both objectives); otherwise
        below ``AUTO_SPARSE_MIN`` vehicles the dense matrix with
        ``linear_sum_assignment(method="auto")``; above, the certified
        k-nearest sparse solver (k-d trees, no dense matrix) when the k-nearest
        graph has a full matching, the dense matrix otherwise.
        ``"distributed"``: the distributed auction over ``graph``. With
        ``objective="bottleneck"``: ``"auto"`` or ``"sparse"`` (threshold search
        on k-nearest candidates from the points) or ``"lsa"`` (on the dense matrix).
    solver : str, optional
        cvxpy solver for ``method="lp"``.
    eps : float, optional
        Bid increment of ``method="distributed"`` (or final epsilon of ``"auction"``).
    allow_large : bool, keyword-only
        Build the dense ``N x M`` cost matrix (and solve) even when the estimated
        memory exceeds :data:`optform.assignment.MEMORY_LIMIT`; otherwise
        :class:`~optform.errors.SizeLimitError` names the estimate (``"auto"`` and
        ``"sparse"`` build it only if the candidate graphs fail).

    Returns
    -------
    AssignmentResult

    Examples
    --------
    >>> r = assign([10.0, 0.0, 5.0], [1.0, 4.0, 7.0], cost="sqeuclidean")
    >>> r.slot_of, r.total
    (array([2, 0, 1]), 11.0)
    """
    check_choice("cost", cost, COSTS)
    check_choice("objective", objective, OBJECTIVES)
    check_choice("method", method, VEHICLE_METHODS)
    p, g = _points(positions, slots)
    n, m = p.shape[0], g.shape[0]
    if m < n:
        raise ShapeMismatchError(f"slots has {m} rows: expected at least one per vehicle ({n})")
    if eps is not None:
        check_positive("eps", eps)
    allow_large = check_bool("allow_large", allow_large)
    dense_always = method not in ("auto", "sparse") or (objective == "sum" and method == "auto"
                                                        and n < AUTO_SPARSE_MIN)

    def check_dense(what="the dense cost matrix"):
        _check_memory({f"{what} ({n} x {m} float64)": 8.0 * n * m,
                       **({"the LP": LP_BYTES_PER_PAIR * float(n) * m} if method == "lp"
                          else {})},
                      f"assign(method={method!r}) of {n} vehicles to {m} slots", allow_large)

    if dense_always:
        check_dense()
    learn, adj = _learn_rounds(n, known, graph)
    stats: dict = {"slots": m}
    messages = gap = None
    squared = cost == "sqeuclidean"
    used = method
    certified, gap_bound, fallback, reason = False, float("nan"), False, ""
    verification = "none"
    line = p.shape[1] == 1 and n == m
    if n == 0:
        col4row = np.empty(0, np.int64)
        used = "none"
        certified, gap_bound, verification = True, 0.0, "exact"
    elif objective == "bottleneck":
        from ._bottleneck import bottleneck_matrix, bottleneck_points, sorted_matching_1d

        if method not in BOTTLENECK_METHODS:
            raise InvalidParameterError(
                f"method={method!r} is invalid with objective='bottleneck': "
                f"expected one of {', '.join(repr(x) for x in BOTTLENECK_METHODS)}"
            )
        if line and method == "auto":
            col4row = sorted_matching_1d(p[:, 0], g[:, 0])
            used = "sorted"
            certified, gap_bound, verification = True, 0.0, "exact"
        elif method in ("auto", "sparse"):
            col4row, t, info = bottleneck_points(p, g, squared)
            stats.update(info)
            used = "bottleneck"
            certified, gap_bound = info["tiebreak_certified"], float(info["tiebreak_gap_bound"])
            verification = "float64"
        else:
            c = _costs(p, g, cost)
            d = c if not squared else np.sqrt(c)
            col4row, t, info = bottleneck_matrix(d, tiebreak=c)
            stats.update(info)
            used = "bottleneck"
            certified, gap_bound = info["tiebreak_certified"], float(info["tiebreak_gap_bound"])
            verification = "float64"
    elif method == "distributed":
        from ._distributed import distributed_auction

        c = _costs(p, g, cost)
        res = distributed_auction(c, _adjacency(n, graph) if adj is None else adj,
                                  learn_round=learn, eps=eps)
        col4row = res.col4row
        messages = res.messages
        opt = c[linear_sum_assignment(c, method="auto")].sum()
        gap = float(c[np.arange(n), col4row].sum() - opt)
        stats.update(rounds=res.rounds, bids=res.bids, eps=res.eps, bound=res.bound)
    elif method == "auto" and line:
        from ._bottleneck import sorted_matching_1d

        col4row = sorted_matching_1d(p[:, 0], g[:, 0])
        used = "sorted"
        certified, gap_bound, verification = True, 0.0, "exact"
    else:
        res = None
        if method == "sparse" or (method == "auto" and n >= AUTO_SPARSE_MIN):
            from ._lsap import EDGES_PER_ROW, _auction_fallback
            from ._sparse import solve_points_sparse

            res = solve_points_sparse(
                p, g, squared=squared, local_only=method == "auto",
                max_edges=EDGES_PER_ROW[method] * n,
                fallback=_auction_fallback if method == "auto" and n == m else None,
                check_size=lambda: check_dense("the dense fallback's cost matrix"))
        if res is not None:
            col4row, _, _, st, scale = res
            stats.update(st.to_dict())
            used = "sparse" if not st.fallback else (
                "auction" if method == "auto" and n == m else "dense")
            certified = st.certified
            unit = scale * scale if squared else scale
            gap_bound = st.bound / unit if certified else float("nan")
            fallback, reason = st.fallback, st.reason
            verification = st.cert.verification if certified and st.cert else "none"
        else:
            if method == "auction" and eps is not None:
                from ._auction import auction_assignment

                c = _costs(p, g, cost)
                ares = auction_assignment(c, eps=eps)
                col4row = ares.col4row
                stats.update(bids=ares.bids, phases=ares.phases, eps=ares.eps, bound=ares.bound)
            else:
                if method == "auto" and n >= AUTO_SPARSE_MIN:
                    stats["knn_full_matching"] = False
                    check_dense()
                lres = solve_lsap(_costs(p, g, cost), method=method, solver=solver,
                                  allow_large=allow_large)
                col4row = lres.col_ind
                used = lres.method
                certified, gap_bound = lres.certified, lres.gap_bound
                fallback, reason = lres.fallback, lres.reason
                verification = lres.verification
                stats.update(lres.stats)
    col4row = np.asarray(col4row, np.int64)
    diff = p - g[col4row]
    trips = np.sqrt(np.einsum("ij,ij->i", diff, diff))
    total = float(np.sum(trips ** 2) if squared else np.sum(trips))
    return AssignmentResult(
        slot_of=col4row, total=total, total_distance=float(trips.sum()),
        longest=float(trips.max(initial=0.0)), trips=trips, cost=cost, objective=objective,
        method=used, learn_rounds=learn, messages=messages, gap=gap, stats=stats,
        certified=bool(certified), gap_bound=float(gap_bound), fallback=bool(fallback),
        fallback_reason=reason, verification=verification,
    )


def permute_formation(positions, slots, **assign_kwargs) -> np.ndarray:
    """Reorder the formation slots so that row i is vehicle i's optimal slot (eq 56).

    ``x_f* = Q x_f`` with Q the assignment's permutation matrix. Takes the
    keyword arguments of :func:`assign` (``cost``, ``objective``, ``method``...).

    Parameters
    ----------
    positions : (N, d) array
        Current vehicle positions.
    slots : (N, d) array
        Formation slots x_f in their preassigned order.

    Returns
    -------
    (N, d) array (the same shape as ``slots``; 1-D in, 1-D out)

    Examples
    --------
    >>> permute_formation([10.0, 0.0, 5.0], [1.0, 4.0, 7.0], cost="sqeuclidean")
    array([7., 1., 4.])
    """
    g = np.asarray(slots, dtype=float)
    res = assign(positions, slots, **assign_kwargs)
    return g[res.slot_of].copy()
