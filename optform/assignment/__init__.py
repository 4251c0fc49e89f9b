"""Optimal assignment of vehicles to formation slots ([P] 4.5, eqs 51-56; docs/corrections.md, C17 and D5).

Public names
------------
linear_sum_assignment, solve_lsap, LSAPResult
    scipy's call form; ``method="auto"`` (default: the fastest exact method),
    ``"lp"`` (the paper's LP in cvxpy, always a permutation), ``"lsa"``,
    ``"auction"``, ``"sparse"``; every method normalises the costs and (except
    ``"lsa"``, scipy's) certifies its answer by LP duality with a rigorous
    bound relative to the total it certifies, falling back to exact re-solves
    where float64 cannot decide. ``solve_lsap`` also reports how (back end,
    gap bound, tolerance, verification, fallback).
MEMORY_LIMIT
    Extra memory a solve may allocate before ``SizeLimitError`` (override
    ``allow_large=True``).
AssignmentLP
    The LP for one shape, built once with a ``cp.Parameter`` cost; re-solve
    with new costs cheaply (timings per phase).
assign, AssignmentResult, cost_matrix
    Vehicle-level: slot of each vehicle for Euclidean / squared cost, sum or
    bottleneck objective, partial knowledge (``known``), distributed auction.
permute_formation
    Eq (56), ``x_f* = Q x_f``: the slots reordered so row i is vehicle i's.
bottleneck_assignment, auction_assignment, distributed_auction
    The back ends, on a cost matrix.
"""

from ._auction import AuctionResult, auction_assignment
from ._bottleneck import bottleneck_assignment
from ._distributed import DistributedResult, distributed_auction
from ._lp import LP_SOLVERS, AssignmentLP
from ._lsap import (
    AUTO_SPARSE_MIN,
    MEMORY_LIMIT,
    METHODS,
    LSAPResult,
    linear_sum_assignment,
    solve_lsap,
)
from ._vehicle import COSTS, OBJECTIVES, AssignmentResult, assign, cost_matrix, permute_formation

__all__ = [
    "AUTO_SPARSE_MIN",
    "COSTS",
    "OBJECTIVES",
    "AssignmentLP",
    "AssignmentResult",
    "AuctionResult",
    "DistributedResult",
    "assign",
    "auction_assignment",
    "bottleneck_assignment",
    "cost_matrix",
    "distributed_auction",
    "permute_formation",
    "LP_SOLVERS",
    "LSAPResult",
    "MEMORY_LIMIT",
    "METHODS",
    "linear_sum_assignment",
    "solve_lsap",
]
