"""Communication topologies and their Laplacians ([P] 2.1, eqs 3-6; SPEC 1).

Convention: ``a_ij > 0`` means vehicle ``i`` uses vehicle ``j``'s information;
``L = D - A`` with out-degrees (networkx's convention for digraphs).
"""

from ._generators import (
    NAMES,
    complete,
    figure3,
    grid,
    k_nearest,
    named,
    path,
    random_geometric,
    ring,
    star,
)
from ._spectrum import algebraic_connectivity, laplacian_eigenvalues, largest_eigenvalue
from ._topology import Topology

__all__ = [
    "Topology", "named", "NAMES", "complete", "ring", "path", "star", "grid",
    "random_geometric", "k_nearest", "figure3", "laplacian_eigenvalues",
    "algebraic_connectivity", "largest_eigenvalue",
]
