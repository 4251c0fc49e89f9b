"""The closed loop of one formation law on one topology, and its spectra, dense or sparse.

Every law gives, per axis, ``e' = -K M e`` for the formation error ``e = x - x_f``.
:class:`ClosedLoop` holds the law *object* (:class:`optform.formation.FormationLaw`,
built in or a user's own) and asks it for everything law-specific: the matrix
``M`` of each axis (built once, when the loop is built; this is also where the law
validates the formation), its symmetric form ``(S, t)`` with
``M = diag(t) S diag(t)^-1`` (when it has one) and its Lyapunov matrix. No
equation of a law is written here.

For the spectral margins only the eigenvalues of ``M`` matter. With a symmetric
form they are those of ``S`` (real, sparse solvers apply); otherwise (directed
graphs, mixed-sign weighted formations, laws that declare no form) the complex
spectrum is computed densely.

Large ``N`` (``method="sparse"``): ``lambda_max`` by ARPACK shift-invert just above
the Gershgorin bound (measured 0.07 s on a 10^4 ring, against 35 s for plain
Lanczos ``which="LA"`` on its clustered top), the bottom by shift-invert below
zero; uniform pinning ``A0 = a I`` is handled exactly by shifting the spectrum of
the unpinned form.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .._validation import as_float_array, as_positions, check_bool, describe
from ..errors import (
    DisconnectedGraphError,
    FormationError,
    InvalidParameterError,
    ShapeMismatchError,
)
from ..formation import Formation, FormationLaw, law_from_name
from ..graphs import (
    SPARSE_THRESHOLD,
    Topology,
    as_topology,
    sparse_bottom_pair,
    sparse_top_eigenvalue,
)

__all__ = ["ClosedLoop", "closed_loop", "SPARSE_THRESHOLD", "DENSE_LIMIT"]

#: dense eigenvalue problems (and state-space exports) refused above this size
#: (``eig`` of a 10^4 matrix: minutes)
DENSE_LIMIT = 6000
#: the normality test ``M M^T = M^T M`` is skipped (reported non-normal) above this work
_NORMAL_CHECK_WORK = 5e8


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
    if isinstance(pinning, bool | str | bytes) or (
            isinstance(pinning, np.ndarray) and pinning.dtype.kind in "bUSO"):
        raise InvalidParameterError(
            f"pinning={describe(pinning)} is invalid: expected a number or one gain a0_k >= 0 "
            f"per vehicle, got {type(pinning).__name__}")
    if np.ndim(pinning) == 0:
        pinning = np.full(n, as_float_array("pinning", pinning, ndim=0))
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

    Build it with :func:`closed_loop`. Every law-specific quantity is delegated to
    ``law``; the matrices are built once, at construction.

    Attributes
    ----------
    law : FormationLaw
        The law object (``law.name`` is its name).
    topology : Topology
    pinning : (N,) ndarray
    unpinned : bool
        All pinning gains zero: ``M`` has a simple zero eigenvalue (consensus, or a
        scaled formation for ``weighted``), excluded from the margins.
    points : (N, d) ndarray or None
        The formation the loop was built for (None if none was given).
    directions : list of (N,) ndarray or None
        ``c`` per axis (``law.direction``) for the laws that use it.
    condition_number : float or None
        ``kappa(R) = max|c| / min|c|`` (worst axis) for laws that use ``c``.
    """

    law: FormationLaw
    topology: Topology
    pinning: np.ndarray
    unpinned: bool
    points: np.ndarray | None
    directions: list | None
    condition_number: float | None
    _matrices: tuple = field(repr=False, default=())
    _cache: dict = field(repr=False, default_factory=dict)

    @property
    def n(self) -> int:
        return self.topology.n

    @property
    def name(self) -> str:
        """The law's name."""
        return self.law.name

    @property
    def axes(self) -> int:
        """Number of distinct per-axis matrices (1 for a law that does not use ``c``)."""
        return len(self._matrices)

    @property
    def dims(self) -> int:
        """Number of formation axes ``d`` (1 without a formation)."""
        return 1 if self.points is None else int(self.points.shape[1])

    def _axis(self, axis) -> int:
        if isinstance(axis, bool) or not isinstance(axis, int | np.integer) or not (
                0 <= axis < max(self.dims, self.axes)):
            raise InvalidParameterError(
                f"axis={describe(axis)} is invalid: expected an integer in "
                f"0..{max(self.dims, self.axes) - 1}")
        return int(axis) if self.axes > 1 else 0

    def _x_f(self, k: int) -> np.ndarray:
        return np.zeros(self.n) if self.points is None else self.points[:, k]

    # ---------------------------------------------------------------- law data
    def matrix(self, axis: int = 0, sparse: bool = True):
        """``M`` of one axis (CSR, or dense ``(N, N)``), as the law built it."""
        check_bool("sparse", sparse)
        m = self._matrices[self._axis(axis)]
        return m if sparse else m.toarray()

    def _form(self, axis: int):
        k = self._axis(axis)
        key = ("form", k)
        if key not in self._cache:
            self._cache[key] = self.law.symmetric_form(self.topology, self._x_f(k), self.pinning)
        return self._cache[key]

    def symmetric_form(self, axis: int = 0):
        """Sparse symmetric ``S`` with ``M = diag(t) S diag(t)^-1`` (the law's
        :meth:`~optform.formation.FormationLaw.symmetric_form`), or None."""
        form = self._form(axis)
        return None if form is None else sp.csr_array(form[0])

    def scaling(self, axis: int = 0):
        """The positive scaling ``t`` ``(N,)`` of the symmetric form, or None."""
        form = self._form(axis)
        return None if form is None else np.asarray(form[1], dtype=float)

    def lyapunov_matrix(self, axis: int = 0) -> sp.csr_array:
        """The law's ``Q`` (``V = 1/2 e^T Q e``) of one axis; raises
        :class:`~optform.errors.FormationError` where the law has no sound ``V``."""
        k = self._axis(axis)
        return self.law.lyapunov_matrix(self.topology, self._x_f(k), self.pinning)

    @property
    def symmetric(self) -> bool:
        """Real spectrum through a symmetric form on every axis."""
        return all(self._form(k) is not None for k in range(self.axes))

    @property
    def normal(self) -> bool:
        """``M`` is normal on every axis (``|e(t)|`` never exceeds its spectral bound).

        True when the symmetric form has a constant scaling (then ``M = S``); else
        checked exactly as ``M M^T = M^T M`` (relative tolerance 1e-12), reported
        False when that product is too large to form."""
        for k in range(self.axes):
            t = self.scaling(k)
            if t is not None and np.ptp(t) <= 1e-12 * t.max():
                continue
            m = self._matrices[k]
            work = m.nnz * max(1, int(np.diff(m.indptr).max()))
            if work > _NORMAL_CHECK_WORK:
                return False
            diff = m @ m.T - m.T @ m
            scale = max(1.0, float(abs(m).max()) ** 2)
            if diff.nnz and float(abs(diff).max()) > 1e-12 * scale:
                return False
        return True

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
        free (a law with ``shares_laplacian_spectrum`` and uniform pinning, so
        ``eig M = eig(L) + a``), the algebraic connectivity of ``L`` (else NaN)."""
        s = self.symmetric_form(axis)
        if s is None:
            raise FormationError("no symmetric form: use eigenvalues()")
        a0 = self.pinning
        free = self.law.shares_laplacian_spectrum and bool(np.all(a0 == a0[0]))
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

    # ---------------------------------------------------------------- export
    def to_statespace(self, gain: float = 1.0, axis: int | None = None):
        """The closed loop as a python-control :class:`control.StateSpace`.

        .. math:: e' = A e + B w, \\qquad y = C e + D w

        with ``A = -K M`` (one axis) or ``blockdiag(-K M_0, ..., -K M_{d-1})`` over the
        ``d`` formation axes (``axis=None``; states ordered axis by axis: vehicle
        ``0..N-1`` of axis 0, then of axis 1, ...), ``B = I`` (``w``: an additive
        velocity disturbance on each vehicle, ``u = -K M e + w``), ``C = I``
        (``y = e``, every error measured) and ``D = 0``. Unpinned loops keep their
        zero pole (the consensus / scaled-formation mode). python-control is
        imported here (it is slow to import).

        Parameters
        ----------
        gain : float
            ``K > 0``.
        axis : int or None
            One formation axis, or all of them (block-diagonal).

        Returns
        -------
        control.StateSpace
            ``N d`` states (``N`` for one axis), named ``e<i>`` (``e<i>_<x|y|z>`` for
            several axes), inputs ``w...``, outputs ``y...``.

        Examples
        --------
        >>> import control
        >>> from optform.graphs import path
        >>> sys = closed_loop(path(2)).to_statespace(gain=0.5)
        >>> sorted(control.poles(sys).real.round(12).tolist())
        [-1.5, -0.5]
        """
        from .._validation import check_positive

        gain = check_positive("gain", gain)
        if axis is None:
            ks = list(range(self.dims))
        else:
            self._axis(axis)
            ks = [int(axis)]
        size = self.n * len(ks)
        if size > DENSE_LIMIT:
            raise FormationError(
                f"{size} states > {DENSE_LIMIT}: python-control works with dense matrices; "
                "export one axis (axis=0) or use the sparse matrix (ClosedLoop.matrix)")
        import control

        blocks = [-gain * self.matrix(k, sparse=False) for k in ks]
        a = sla.block_diag(*blocks)
        eye = np.eye(size)
        if len(ks) == 1:
            suffix = [""]
        else:
            suffix = ["_" + "xyz"[k] for k in ks]
        names = [f"{{}}{i}{s}" for s in suffix for i in range(self.n)]
        return control.ss(a, eye, eye, np.zeros((size, size)),
                          states=[f.format("e") for f in names],
                          inputs=[f.format("w") for f in names],
                          outputs=[f.format("y") for f in names],
                          name=f"{self.law.name} on {self.topology.name}")


def _sparse_extremes(s, a0: np.ndarray, unpinned: bool) -> tuple[float, float, float]:
    n = s.shape[0]
    absrow = np.asarray(abs(s).sum(axis=1)).ravel()
    gersh = float(absrow.max())
    lmax = sparse_top_eigenvalue(s, gersh)
    uniform = np.all(a0 == a0[0])
    if uniform:
        # S = S0 + a I with S0 singular (zero pinning form): shift its spectrum exactly
        vals = sparse_bottom_pair(s - sp.diags_array(a0), gersh)
        lmin = float(vals[1]) if unpinned else float(a0[0] + max(vals[0], 0.0))
        return lmin, lmax, float(vals[1])
    # non-uniform pinning: the bottom of L + A0 can be tightly clustered (a 10^4 ring
    # with every 5th vehicle pinned: 8.3 s with ncv=20, 2.9 s with ncv=60)
    vals = spla.eigsh(s.tocsc(), k=1, sigma=-1e-3 * max(gersh, 1.0), which="LM",
                      return_eigenvectors=False, tol=1e-8, ncv=min(n - 1, 60))
    return float(vals[0]), lmax, float("nan")


def closed_loop(topology, law="displacement", formation=None, pinning=None) -> ClosedLoop:
    """Validate a topology, law, formation and pinning into a :class:`ClosedLoop`.

    Parameters
    ----------
    topology : Topology, networkx graph or (N, N) adjacency matrix
        Coerced by :func:`optform.graphs.as_topology`.
    law : str or FormationLaw
        A name (``"displacement"``, ``"transformed"``, ``"weighted"``) or a law
        object, including a user's own subclass of
        :class:`~optform.formation.FormationLaw`.
    formation : Formation or (N,) / (N, d) array_like, optional
        Needed by laws that use ``c = x_f / |x_f|`` (``law.uses_direction``).
    pinning : float or (N,) array_like, optional
        ``a0 >= 0``; default ones, or zeros for laws with ``default_pinned = False``.

    Raises
    ------
    DisconnectedGraphError
        Unpinned and the graph has no (directed) spanning tree; or pinned and some
        vehicle receives no information from a pinned vehicle.
    FormationError
        Whatever the law refuses when it builds its matrices (e.g. the transformed
        law with a zero formation coordinate, naming the vehicle; the weighted law
        with ``sum(c) = 0`` or an unstable or marginal formation), or a law that
        needs the formation called without one.
    """
    topology = as_topology(topology, argument="topology")
    law_obj = law_from_name(law)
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
    if law_obj.uses_direction and pts is None:
        raise FormationError(
            f"law={law_obj.name!r} needs the formation (its matrix depends on c = x_f/|x_f|): "
            "pass formation=Formation(...) or an (N,) / (N, d) array")
    x = pts if pts is not None else np.zeros((n, 1))
    mats = law_obj.matrices(topology, x, a0)
    if not law_obj.uses_direction:
        mats = mats[:1]
    directions = kappa = None
    if law_obj.uses_direction:
        directions = [law_obj.direction(x[:, k]) for k in range(x.shape[1])]
        kappa = 0.0
        for c in directions:
            lo = float(np.abs(c).min())
            kappa = max(kappa, float(np.abs(c).max()) / lo if lo > 0 else np.inf)
    return ClosedLoop(law_obj, topology, a0, bool(unpinned), pts, directions, kappa,
                      tuple(mats))
