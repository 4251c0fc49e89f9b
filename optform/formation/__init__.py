"""Formations and kinematic formation laws ([P] 3, 4.2, 4.4).

Shapes give offsets, paths move the centre, a :class:`Formation` combines them,
and a law (:class:`Displacement`, :class:`Transformed`, :class:`Weighted`, or a
user's own :class:`FormationLaw`) turns a topology and a formation into the
closed-loop matrix ``M`` of ``e' = -K M e``, its symmetric form and its Lyapunov
matrix: the one place where each law's equations live. Scenario files name laws,
paths and shapes through the registries :data:`LAWS`, :data:`PATHS` and :data:`SHAPES`.
"""

from ._formation import Formation
from ._laws import (
    LAWS,
    Displacement,
    FormationLaw,
    Transformed,
    Weighted,
    formation_direction,
    law_from_name,
    transformed_laplacian,
    weighted_matrix,
)
from ._paths import (
    PATHS,
    Circle,
    Ellipse,
    MovingTarget,
    Path,
    Sawtooth,
    Sine,
    Stationary,
    Waypoints,
    path_from_dict,
)
from ._shapes import SHAPES, custom, diamond, hexagon, line, polygon

__all__ = [
    "Formation", "FormationLaw", "Displacement", "Transformed", "Weighted", "LAWS",
    "law_from_name", "transformed_laplacian", "weighted_matrix", "formation_direction",
    "Path", "Stationary", "Circle", "Ellipse", "Sawtooth", "Sine", "MovingTarget",
    "Waypoints", "path_from_dict", "PATHS", "line", "polygon", "diamond", "hexagon", "custom", "SHAPES",
]
