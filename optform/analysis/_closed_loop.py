"""Closed-loop matrices of the formation laws and their spectra, dense or sparse.

Every law gives, per axis, ``e' = -K M e`` for the formation error ``e = x - x_f``
(:mod:`optform.formation`). For the spectral margins only the eigenvalues of
``M`` matter, and for the cases that occur in practice ``M`` is similar to a
symmetric matrix ``S`` that is cheap to build sparse:

==============================  ===========================================
law, graph                      symmetric form ``S`` (``eig S = eig M``)
==============================  ===========================================
displacement, undirected        ``S = M = L + A0``
transformed, undirected         ``S = L + A0`` (``M = R (L + A0) R^-1``)
weighted, undirected, ``c > 0``  ``S = R^-1/2 L_w R^-1/2 + A0`` with
                                ``L_w`` the Laplacian of weights
                                ``a_ij c_i c_j`` (``M = (L_w + A0 R) R^-1``)
==============================  ===========================================

Directed graphs and mixed-sign weighted formations have no symmetric form; their
(complex) spectrum is computed densely.

Large ``N`` (``method="sparse"``): ``lambda_max`` by ARPACK shift-invert just above
the Gershgorin bound (measured 0.07 s on a 10^4 ring, against 35 s for plain
Lanczos ``which="LA"`` on its clustered top), the bottom by shift-invert below
zero; uniform pinning ``A0 = a I`` is handled exactly by shifting the spectrum of
the unpinned form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .._validation import as_float_array, as_positions, check_choice, describe
from ..errors import (
    DisconnectedGraphError,
    FormationError,
    ShapeMismatchError,
    SingularFormationError,
)
from ..formation import Formation, law_from_name
from ..graphs import Topology
from ..graphs._spectrum import bottom_pair
from ..graphs._spectrum import sparse_top as _top

__all__ = ["ClosedLoop", "closed_loop", "SPARSE_THRESHOLD"]

#: above this many vehicles ``method="auto"`` uses the sparse eigensolvers
SPARSE_THRESHOLD = 1500
#: dense eigenvalue problems refused above this size (``eig`` of a 10^4 matrix: minutes)
DENSE_LIMIT = 6000





def _formation_points(formation, n: int) -> np.ndarray | None:
    if formation is None:
        return None
    if isinstance(formation, Formation):
        pts = formation.points
    else:
        pts = as_positions("formation", formation)
    if pts.shape[0] != n:
        raise ShapeMismatchError(
            f"formation has {pts.shape[0]} vehicles but the topology has {n}: expected one "
            "desired position per vehicle")
    return pts


def _pinning(pinning, n: int, default_pinned: bool) -> np.ndarray:
    if pinning is None:
        return np.ones(n) if default_pinned else np.zeros(n)
    if np.isscalar(pinning):
        pinning = np.full(n, pinning, dtype=float)
    a0 = as_float_array("pinning", pinning, ndim=1)
    if a0.shape != (n,):
        raise ShapeMismatchError(
            f"pinning has length {a0.size}: expected one gain a0_k per vehicle ({n})")
    if np.any(a0 < 0):
        k = int(np.flatnonzero(a0 < 0)[0])
        raise FormationError(
            f"pinning[{k}] = {float(a0[k])!r} is invalid: expected pinning gains a0_k >= 0")
    return a0


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The per-axis closed loops ``e' = -K M e`` of one law on one topology.

    Attributes
    ----------
    law : str
    topology : Topology
    pinning : (N,) ndarray
    unpinned : bool
        All pinning gains zero: ``M`` has a simple zero eigenvalue (consensus, or a
        scaled formation for ``weighted``), excluded from the margins.
    directions : list of (N,) ndarray or None
        ``c`` per axis for the laws that use it.
    condition_number : float or None
        ``kappa(R) = max|c| / min|c|`` (worst axis) for laws that use ``R``.
    """

    law: str
    topology: Topology
    pinning: np.ndarray
    unpinned: bool
    directions: list | None
    condition_number: float | None

    @property
    def n(self) -> int:
        return self.topology.n

    @property
    def axes(self) -> int:
        return 1 if self.directions is None else len(self.directions)

    # ---------------------------------------------------------------- matrices
    def matrix(self, axis: int = 0, sparse: bool = True):
        """``M`` of one axis (CSR, or dense ``(N, N)``)."""
        g, a0 = self.topology, self.pinning
        if self.law == "displacement":
            m = (g.laplacian(sparse=True) + sp.diags_array(a0)).tocsr()
        elif self.law == "transformed":
            c = self.directions[axis]
            lap = g.laplacian(sparse=True).tocoo()
            vals = c[lap.row] * lap.data / c[lap.col]
            m = (sp.csr_array((vals, (lap.row, lap.col)), shape=lap.shape)
                 + sp.diags_array(a0)).tocsr()
        else:
            c = self.directions[axis]
            a = g.adjacency_sparse
            h = sp.diags_array(a @ c) - sp.diags_array(c) @ a
            m = (h + sp.diags_array(a0)).tocsr()
        return m if sparse else m.toarray()

    def symmetric_form(self, axis: int = 0):
        """Sparse symmetric ``S`` similar to ``M`` (module docstring), or None."""
        g, a0 = self.topology, self.pinning
        if g.directed:
            return None
        if self.law in ("displacement", "transformed"):
            return (g.laplacian(sparse=True) + sp.diags_array(a0)).tocsr()
        c = self.directions[axis]
        if np.any(c <= 0):
            return None
        coo = g.adjacency_sparse.tocoo()
        w = coo.data * np.sqrt(c[coo.row] * c[coo.col])  # a_ij c_i c_j / sqrt(c_i c_j)
        off = sp.csr_array((w, (coo.row, coo.col)), shape=coo.shape)
        deg = np.asarray(g.adjacency_sparse @ c).ravel()  # sum_j a_ij c_j = (L_w)_ii / c_i
        return (sp.diags_array(deg + a0) - off).tocsr()

    @property
    def symmetric(self) -> bool:
        """Real spectrum through a symmetric form on every axis."""
        return all(self.symmetric_form(k) is not None for k in range(self.axes))

    @property
    def normal(self) -> bool:
        """``M`` itself is normal (symmetric): transient gain 1."""
        if self.topology.directed:
            if self.n > 2000:
                return False
            m = self.matrix(0, sparse=False)
            return bool(np.allclose(m @ m.T, m.T @ m, atol=1e-12 * max(1, np.abs(m).max())))
        if self.law == "displacement":
            return True
        return bool(self.condition_number is not None and self.condition_number == 1.0)

    # ---------------------------------------------------------------- spectra
    def eigenvalues(self, axis: int = 0) -> np.ndarray:
        """All eigenvalues of ``M`` (dense), zero mode removed when unpinned; ascending
        by real part. Real when a symmetric form exists."""
        if self.n > DENSE_LIMIT:
            raise FormationError(
                f"N = {self.n} > {DENSE_LIMIT}: the full spectrum is a dense problem; use the "
                "extremal eigenvalues (margins(..., method='sparse'))")
        s = self.symmetric_form(axis)
        if s is not None:
            w = sla.eigh(s.toarray(), eigvals_only=True, driver="evd")
        else:
            w = np.linalg.eigvals(self.matrix(axis, sparse=False))
            w = w[np.lexsort((w.imag, w.real))]
            if np.allclose(w.imag, 0, atol=1e-12 * max(1.0, np.abs(w).max())):
                w = np.sort(w.real)
        if self.unpinned:
            w = np.delete(w, int(np.argmin(np.abs(w))))
        return w

    def extremes(self, axis: int = 0, method: str = "auto") -> tuple[float, float, float]:
        """``(lambda_min, lambda_max, lambda_2)`` of a symmetric form: the extremes of
        the nonzero spectrum (zero mode excluded when unpinned) and, when it comes for
        free (displacement/transformed with uniform pinning, ``S = L + a I``), the
        algebraic connectivity of ``L`` (else NaN)."""
        s = self.symmetric_form(axis)
        if s is None:
            raise FormationError("no symmetric form: use eigenvalues()")
        a0 = self.pinning
        free = self.law in ("displacement", "transformed") and bool(np.all(a0 == a0[0]))
        use_sparse = method == "sparse" or (method == "auto" and self.n > SPARSE_THRESHOLD)
        if not use_sparse or self.n < 4:
            w = self.eigenvalues(axis)
            lam2 = float("nan")
            if free:
                lam2 = float(w[0]) if self.unpinned else (
                    float(w[1] - a0[0]) if w.size > 1 else 0.0)
            return float(w[0]), float(w[-1]), lam2
        lo, hi, second = _sparse_extremes(s, a0, self.unpinned)
        return lo, hi, (second if free else float("nan"))


def _sparse_extremes(s, a0: np.ndarray, unpinned: bool) -> tuple[float, float, float]:
    n = s.shape[0]
    absrow = np.asarray(abs(s).sum(axis=1)).ravel()
    gersh = float(absrow.max())
    lmax = _top(s, gersh)
    uniform = np.all(a0 == a0[0])
    if uniform:
        # S = S0 + a I with S0 singular (zero pinning form): shift its spectrum exactly
        vals = bottom_pair(s - sp.diags_array(a0), gersh)
        lmin = float(vals[1]) if unpinned else float(a0[0] + max(vals[0], 0.0))
        return lmin, lmax, float(vals[1])
    # non-uniform pinning: the bottom of L + A0 can be tightly clustered (a 10^4 ring
    # with every 5th vehicle pinned: 8.3 s with ncv=20, 2.9 s with ncv=60)
    vals = spla.eigsh(s.tocsc(), k=1, sigma=-1e-3 * max(gersh, 1.0), which="LM",
                      return_eigenvectors=False, tol=1e-8, ncv=min(n - 1, 60))
    return float(vals[0]), lmax, float("nan")


def closed_loop(topology, law="displacement", formation=None, pinning=None) -> ClosedLoop:
    """Validate a topology, law, formation and pinning into a :class:`ClosedLoop`.

    Raises
    ------
    DisconnectedGraphError
        Unpinned and the graph has no (directed) spanning tree; or pinned and some
        vehicle receives no information from a pinned vehicle.
    SingularFormationError
        ``law="transformed"`` with a zero formation coordinate (names the vehicle).
    FormationError
        ``law="weighted"`` with ``sum(c) = 0`` or an unstable mixed-sign formation.
    """
    if not isinstance(topology, Topology):
        raise FormationError(
            f"topology={describe(topology)} is invalid: expected an optform.graphs.Topology")
    law_obj = law_from_name(law)
    name = law_obj.name
    check_choice("law", name, ("displacement", "transformed", "weighted"))
    n = topology.n
    a0 = _pinning(pinning, n, law_obj.default_pinned)
    unpinned = not np.any(a0 > 0)
    if unpinned:
        if n == 1:
            raise DisconnectedGraphError(
                "a single unpinned vehicle has no closed loop (M = 0): pin it (pinning > 0)")
        if not topology.is_connected():
            kind = ("has no directed spanning tree (no vehicle's information reaches all "
                    "others)" if topology.directed else "is disconnected")
            raise DisconnectedGraphError(
                f"topology {topology.name!r} {kind}: with zero pinning the closed loop has a "
                "repeated zero eigenvalue and no formation is reached; connect the graph or "
                "pin a vehicle in every component")
    else:
        topology.check_pinning(a0)
    pts = _formation_points(formation, n)
    directions = None
    kappa = None
    if law_obj.uses_direction:
        if pts is None:
            raise FormationError(
                f"law={name!r} needs the formation (its matrix depends on c = x_f/|x_f|): "
                "pass formation=Formation(...) or an (N,) / (N, d) array")
        directions = []
        for k in range(pts.shape[1]):
            x = pts[:, k]
            norm = np.linalg.norm(x)
            if norm == 0:
                raise SingularFormationError(
                    f"formation axis {k} is all zeros: c = x_f/|x_f| is undefined")
            c = x / norm
            zero = np.flatnonzero(c == 0)
            if name == "transformed" and zero.size:
                raise SingularFormationError(
                    f"x_f[{int(zero[0])}] = 0 on axis {k} (vehicle {int(zero[0])}): the "
                    "transformed law needs R = diag(c) invertible, i.e. every formation "
                    "coordinate nonzero; use law='displacement' or shift the formation")
            if name == "weighted":
                if c.sum() < 0:
                    c = -c
                if abs(c.sum()) < 1e-12 * np.abs(c).sum():
                    raise FormationError(
                        f"sum(c) = 0 on axis {k} for the weighted law: its zero eigenvalue is "
                        "defective and the state drifts linearly; shift the formation")
                if np.any(c <= 0):
                    # delegate the stability verdict (raise or warn) to the law itself
                    law_obj.matrix(topology, x, a0)
            directions.append(c)
        kappa = 0.0
        for c in directions:
            lo = float(np.abs(c).min())
            kappa = max(kappa, float(np.abs(c).max()) / lo if lo > 0 else np.inf)
    return ClosedLoop(name, topology, a0, bool(unpinned), directions, kappa)
