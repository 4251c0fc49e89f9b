"""Kinematic formation laws ([P] 3, 4.2, 4.4; eqs 10-21, 44; SPEC 2).

Every law is a small frozen strategy whose closed loop, for the formation error
``e = x - x_f``, reads ``e' = -K M e`` (plus the feed-forward ``x_f'`` for moving
formations), so the engine only needs the matrix ``M`` of each axis:

=============  =========================================  ======================
law            control (per axis)                          ``M``
=============  =========================================  ======================
displacement   ``u = -K (L + A0)(x - x_f)`` (default)      ``L + A0``
transformed    ``u = -K P x - K A0 (x - x_f)`` (eq 21)     ``P + A0``, ``P = R L R^-1``
weighted       ``u_i = -K sum_j a_ij (c_j x_i - c_i x_j)``  ``H + A0``, ``H = diag(A c) - diag(c) A``
=============  =========================================  ======================

``P x_f = 0`` and ``H x_f = 0``, so ``-K P x = -K P e`` and the table holds.
"""

from __future__ import annotations

import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .._validation import as_float_array, check_choice
from ..errors import FormationError, NonNormalWarning, OptformWarning, SingularFormationError
from ..graphs import Topology

__all__ = [
    "transformed_laplacian",
    "weighted_matrix",
    "formation_direction",
    "FormationLaw",
    "Displacement",
    "Transformed",
    "Weighted",
    "law_from_name",
    "LAWS",
]

#: condition number of R above which the transformed law warns (non-normal transient)
KAPPA_WARN = 1e3


def formation_direction(x_f) -> np.ndarray:
    """``c = x_f / |x_f|`` ([P] eq 10), shape ``(N,)`` for one axis."""
    x_f = as_float_array("x_f", x_f, ndim=1)
    norm = np.linalg.norm(x_f)
    if norm == 0:
        raise SingularFormationError("x_f is all zeros: the formation direction c is undefined")
    return x_f / norm


def transformed_laplacian(laplacian, x_f) -> np.ndarray:
    """Transformed Laplacian ``P = R L R^-1``, ``R = diag(c)`` ([P] eqs 10-12).

    Parameters
    ----------
    laplacian : (N, N) array_like or Topology
        Graph Laplacian ``L``.
    x_f : (N,) array_like
        Desired formation on one axis. Only the direction ``c = x_f/|x_f|``
        matters: ``P`` does not change when ``x_f`` is scaled.

    Returns
    -------
    P : (N, N) ndarray
        ``P_ij = c_i L_ij / c_j``; ``P c = 0`` and ``eig P = eig L``.

    Raises
    ------
    SingularFormationError
        If a coordinate ``x_f,k`` is zero (``R`` singular).

    Examples
    --------
    [P] eq 15, with ``c = [2, 3, 6]/7`` and ``L`` of the complete graph (eq 14):

    >>> import numpy as np
    >>> L = 3 * np.eye(3) - np.ones((3, 3))
    >>> transformed_laplacian(L, [2, 3, 6]).round(4)
    array([[ 2.    , -0.6667, -0.3333],
           [-1.5   ,  2.    , -0.5   ],
           [-3.    , -2.    ,  2.    ]])
    """
    lap = laplacian.laplacian() if isinstance(laplacian, Topology) else np.asarray(
        laplacian.toarray() if sp.issparse(laplacian) else laplacian, dtype=float)
    c = formation_direction(x_f)
    if lap.shape != (c.size, c.size):
        from ..errors import ShapeMismatchError

        raise ShapeMismatchError(
            f"x_f has length {c.size} but laplacian has shape {lap.shape}: expected (N,) and (N, N)"
        )
    _require_nonzero(c)
    return c[:, None] * lap / c[None, :]


def _require_nonzero(c: np.ndarray) -> None:
    """Raise SingularFormationError naming the first vehicle with ``c_k = 0``."""
    zero = np.flatnonzero(c == 0)
    if zero.size:
        raise SingularFormationError(
            f"x_f[{int(zero[0])}] = 0 (vehicle {int(zero[0])}): the transformed law needs "
            "R = diag(c) invertible, i.e. every formation coordinate nonzero; use "
            "law='displacement' or shift the formation away from the origin"
        )


def weighted_matrix(adjacency, c) -> np.ndarray:
    """``H = diag(A c) - diag(c) A`` of the weighted law ([P] eq 44, corrected reading).

    Row ``i`` of ``H x`` is ``sum_j a_ij (c_j x_i - c_i x_j)``; ``H c = 0`` and
    ``H = L_w R^-1`` with edge weights ``a_ij c_i c_j``. (The literal reading
    ``S = A o c 1^T`` gives ``H c != 0``.)

    Parameters
    ----------
    adjacency : (N, N) array_like or Topology
    c : (N,) array_like
    """
    a = adjacency.adjacency if isinstance(adjacency, Topology) else np.asarray(
        adjacency.toarray() if sp.issparse(adjacency) else adjacency, dtype=float)
    c = as_float_array("c", c, ndim=1)
    return np.diag(a @ c) - c[:, None] * a


def _pinning_matrix(pinning, n):
    return sp.diags_array(np.asarray(pinning, dtype=float), shape=(n, n))


@dataclass(frozen=True)
class FormationLaw(ABC):
    """Base of the kinematic formation laws.

    Subclasses implement :meth:`matrix` (one axis). ``uses_direction`` says whether
    ``M`` depends on the formation (``c``), in which case the formation must be
    stationary (``c`` is defined by a fixed ``x_f``).
    """

    name = "law"
    uses_direction = False
    default_pinned = True

    @abstractmethod
    def matrix(self, topology: Topology, x_f_axis: np.ndarray, pinning: np.ndarray):
        """Closed-loop matrix ``M`` of one axis (sparse CSR, ``(N, N)``)."""

    def matrices(self, topology: Topology, points: np.ndarray, pinning: np.ndarray) -> list:
        """One ``M`` per axis of ``points`` (``(N, d)`` desired positions)."""
        points = np.asarray(points, dtype=float).reshape(topology.n, -1)
        return [self.matrix(topology, points[:, k], pinning) for k in range(points.shape[1])]

    def lyapunov_matrix(self, topology: Topology, x_f_axis: np.ndarray, pinning) -> sp.csr_array:
        """Symmetric ``Q`` of the sound Lyapunov function ``V = 1/2 e^T Q e`` of one axis
        (continuous closed loop, undirected graph). Displacement: ``Q = I``, so
        ``V = 1/2 |e|^2`` decays at rate ``2 K lambda_min(L + A0)``."""
        return sp.identity(topology.n, format="csr")

    def lyapunov_matrices(self, topology: Topology, points, pinning) -> list:
        """One ``Q`` per axis of ``points`` (``(N, d)``)."""
        points = np.asarray(points, dtype=float).reshape(topology.n, -1)
        return [self.lyapunov_matrix(topology, points[:, k], pinning)
                for k in range(points.shape[1])]

    def lyapunov(self, e, points, topology: Topology, pinning) -> np.ndarray:
        """``V = 1/2 sum_axes e^T Q e`` for errors ``e`` of shape ``(..., N, d)``; returns ``(...)``."""
        e = np.asarray(e, dtype=float)
        qs = self.lyapunov_matrices(topology, points, pinning)
        total = 0.0
        for k, q in enumerate(qs):
            ek = e[..., k]
            qe = (q @ ek.reshape(-1, topology.n).T).T.reshape(ek.shape)
            total = total + 0.5 * np.sum(ek * qe, axis=-1)
        return np.asarray(total)


@dataclass(frozen=True)
class Displacement(FormationLaw):
    """``u = -K (L + A0)(x - x_f)``: the robust default (SPEC 2).

    Same spectrum as the transformed law, no singularity at ``x_f,k = 0``,
    transient gain 1 for symmetric ``L``; valid for moving formations
    (feed-forward ``x_f'``) and applied to vectors in 2-D.
    """

    name = "displacement"

    def matrix(self, topology, x_f_axis, pinning):
        return (topology.laplacian(sparse=True) + _pinning_matrix(pinning, topology.n)).tocsr()


@dataclass(frozen=True)
class Transformed(FormationLaw):
    """The paper's law ``u = -K P x - K A0 (x - x_f)`` ([P] eqs 12, 21).

    ``M = P + A0 = R (L + A0) R^-1``. [P] claims ``V`` of eq 16 is PSD; it is not
    (``sym(P)`` is indefinite when the ``|c_i|`` differ). The sound Lyapunov
    function is ``V = 1/2 sum e_k^2 / c_k^2`` (SPEC 2). Warns with
    :class:`NonNormalWarning` when ``kappa(R) > 1e3``.
    """

    name = "transformed"
    uses_direction = True

    def matrix(self, topology, x_f_axis, pinning):
        c = formation_direction(x_f_axis)
        _require_nonzero(c)
        lap = topology.laplacian(sparse=True)
        p = sp.diags_array(c) @ lap @ sp.diags_array(1.0 / c)  # R L R^-1, kept sparse
        kappa = np.abs(c).max() / np.abs(c).min()
        if kappa > KAPPA_WARN:
            warnings.warn(
                f"kappa(R) = {kappa:.3g} > {KAPPA_WARN:g}: the transformed closed loop is "
                "strongly non-normal (transient gain ~ kappa(R)); prefer law='displacement'",
                NonNormalWarning, stacklevel=3)
        return sp.csr_array(p + sp.diags_array(np.asarray(pinning, dtype=float)))

    def lyapunov_matrix(self, topology, x_f_axis, pinning):
        """``Q = R^-2``: ``V = 1/2 sum_k e_k^2 / c_k^2`` (SPEC 2). With ``w = R^-1 e``,
        ``w' = -K (L + A0) w``, so ``V`` decays at rate ``2 K lambda_min(L + A0)``.
        (The paper's eq 16, ``1/2 x^T P x + ...``, is indefinite.)"""
        c = formation_direction(x_f_axis)
        return sp.diags_array(1.0 / c ** 2).tocsr()


@dataclass(frozen=True)
class Weighted(FormationLaw):
    """``u_i = -K sum_j a_ij (c_j x_i - c_i x_j)`` ([P] eq 44, corrected: ``H c = 0``).

    Without pinning (``[P]`` Fig 12) ``x -> c sum(x0) / sum(c)``, a multiple of the
    formation. For ``c > 0`` the spectrum is real and non-negative; for mixed-sign
    ``c`` ``-H`` can be unstable (refused) and ``sum(c) = 0`` makes the zero
    eigenvalue defective (refused). The default pinning is zero.
    """

    name = "weighted"
    uses_direction = True
    default_pinned = False

    def matrix(self, topology, x_f_axis, pinning):
        c = formation_direction(x_f_axis)
        if c.sum() < 0:
            c = -c  # the direction is defined up to sign; H(-c) = -H(c)
        if abs(c.sum()) < 1e-12 * np.abs(c).sum():
            raise FormationError(
                "sum(c) = 0 for the weighted law: its zero eigenvalue is defective and the "
                "state drifts linearly; shift the formation (e.g. away from the origin)"
            )
        h = weighted_matrix(topology, c) + np.diag(np.asarray(pinning, dtype=float))
        if np.any(c <= 0):
            eig = np.linalg.eigvals(h)
            worst = float(eig.real.min())
            if worst < -1e-9:
                k = int(np.flatnonzero(c <= 0)[0])
                raise FormationError(
                    f"the weighted law is unstable for this formation: c[{k}] = {c[k]:.3g} has "
                    f"the opposite sign (mixed-sign c), and H + A0 has an eigenvalue with real "
                    f"part {worst:.3g} < 0; use law='displacement'"
                )
            warnings.warn(
                "mixed-sign formation under the weighted law: stable here (min Re eig "
                f"{worst:.3g}) but not guaranteed; prefer law='displacement'",
                OptformWarning, stacklevel=3)
        return sp.csr_array(h)

    def lyapunov_matrix(self, topology, x_f_axis, pinning):
        """``Q = R^-1 (L_w + A0 R) R^-1`` for ``c > 0`` (SPEC 2):
        ``V = 1/2 sum_edges a_ij (c_j e_i - c_i e_j)^2 / (c_i c_j) + 1/2 sum_k a0_k e_k^2 / c_k``
        and ``V' = -K |R^-1/2 (L_w + A0 R) R^-1 e|^2 <= 0``."""
        c = formation_direction(x_f_axis)
        c = c * np.sign(c.sum())
        a = topology.adjacency
        lw = np.diag((a * c[None, :]).sum(axis=1) * c) - a * np.outer(c, c)
        g = lw + np.diag(np.asarray(pinning, dtype=float) * c)
        return sp.csr_array(g / np.outer(c, c))


LAWS = {"displacement": Displacement, "transformed": Transformed, "weighted": Weighted}


def law_from_name(law) -> FormationLaw:
    """A :class:`FormationLaw` from its name or itself."""
    if isinstance(law, FormationLaw):
        return law
    return LAWS[check_choice("law", law, tuple(LAWS))]()
