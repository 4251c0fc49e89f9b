"""Optimal assignment of vehicles to formation slots ([P] 4.5, eqs 51-56; SPEC 6).

Public names
------------
linear_sum_assignment
    scipy's call form, ``method="lp"`` (the paper's LP in cvxpy, always a
    permutation), ``"lsa"``, ``"auction"``, ``"sparse"``, ``"auto"``.
AssignmentLP
    The LP for one shape, built once with a ``cp.Parameter`` cost; re-solve
    with new costs cheaply (timings per phase).
"""

from ._lp import LP_SOLVERS, AssignmentLP
from ._lsap import AUTO_SPARSE_MIN, METHODS, linear_sum_assignment

__all__ = [
    "AUTO_SPARSE_MIN",
    "AssignmentLP",
    "LP_SOLVERS",
    "METHODS",
    "linear_sum_assignment",
]
