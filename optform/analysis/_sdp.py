"""The best quadratic decay rate by semidefinite programming (cvxpy + CLARABEL).

For ``e' = A e`` (``A = -K M``, possibly non-symmetric) the largest ``alpha`` with
some ``P >= I`` and

.. math:: A^T P + P A + 2 \\alpha P \\preceq 0

is found by bisection on ``alpha`` (each step a feasibility SDP, linear in ``P``).
Its supremum is ``-max Re eig(A) = K min Re eig(M)``: a quadratic certificate can
prove the spectral rate. The rate returned is recomputed from the final ``P``
(``lambda_min(-(A^T P + P A), 2P)``), so it is what that ``P`` proves, whatever
the solver tolerance.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .._validation import check_positive
from ..errors import SolverError
from ._closed_loop import closed_loop
from ._lyapunov import deflated_matrix

__all__ = ["SDPCertificate", "sdp_decay_rate", "certified_rate"]


def certified_rate(a: np.ndarray, p: np.ndarray) -> float:
    """The rate ``alpha`` that ``V = e^T P e`` proves for ``e' = A e``:
    ``V' <= -2 alpha V`` with ``alpha = lambda_min(-(A^T P + P A), 2P)``."""
    p = 0.5 * (p + p.T)
    lhs = -(a.T @ p + p @ a)
    return float(sla.eigh(0.5 * (lhs + lhs.T), 2 * p, eigvals_only=True).min())


@dataclass(frozen=True, eq=False)
class SDPCertificate:
    """Result of :func:`sdp_decay_rate`: ``decay_rate`` (1/s, proved by ``matrix``),
    ``spectral_rate`` (``K min Re eig M``, the supremum), ``iterations``, ``solver``."""

    decay_rate: float
    spectral_rate: float
    matrix: np.ndarray
    iterations: int
    solver: str


def _feasible(a, alpha, solver):
    import cvxpy as cp

    n = a.shape[0]
    p = cp.Variable((n, n), symmetric=True)
    lmi = a.T @ p + p @ a + 2 * alpha * p
    cons = [p >> np.eye(n), 0.5 * (lmi + lmi.T) << 0]
    prob = cp.Problem(cp.Minimize(cp.trace(p)), cons)
    try:
        with warnings.catch_warnings():
            # "optimal_inaccurate" near the boundary: harmless, the rate is recomputed
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            prob.solve(solver=solver)
    except cp.error.SolverError:
        # near the boundary CLARABEL may stop without a certificate either way: count the
        # step as infeasible (the rate returned is recomputed from a verified P)
        return None
    if prob.status in ("optimal", "optimal_inaccurate") and p.value is not None:
        pv = 0.5 * (np.asarray(p.value) + np.asarray(p.value).T)
        if np.linalg.eigvalsh(pv).min() > 0:
            return pv
    return None


def sdp_decay_rate(topology, gain=1.0, pinning=None, law="displacement", formation=None,
                   axis=0, solver="CLARABEL", rel_tol=1e-4, max_iter=40) -> SDPCertificate:
    """Search a Lyapunov matrix for ``e' = -K M e`` that proves the largest decay rate.

    Parameters
    ----------
    topology, gain, pinning, law, formation, axis
        As in :func:`optform.analysis.margins` (zero mode removed when unpinned).
    solver : str
        cvxpy solver (CLARABEL: interior point, handles the SDP cone).
    rel_tol : float
        Bisection stops when the bracket is below ``rel_tol`` times the spectral rate.

    Examples
    --------
    The paper's transformed law on ``K_3`` with ``c = [2, 3, 6]/7`` ([P] eqs 13-15) is
    non-symmetric, yet a quadratic ``V`` proves ``K lambda_min(L + A0) = 1``:

    >>> from optform.graphs import complete
    >>> cert = sdp_decay_rate(complete(3), law="transformed", formation=[2, 3, 6])
    >>> bool(abs(cert.decay_rate - 1.0) < 1e-3)
    True
    """
    gain = check_positive("gain", gain)
    loop = closed_loop(topology, law, formation, pinning)
    m = loop.matrix(axis, sparse=False)
    if loop.unpinned:
        m = deflated_matrix(m)
    a = -gain * m
    spectral = float(-np.linalg.eigvals(a).real.max())
    lo, hi = 0.0, max(spectral, 0.0) * 1.05 + 1e-12
    best = _feasible(a, 0.0, solver)
    if best is None:
        raise SolverError(f"solver {solver} found no Lyapunov matrix even for alpha = 0 "
                          f"(max Re eig(-K M) = {-spectral:.3g}; not Hurwitz if >= 0)")
    it = 0
    while hi - lo > rel_tol * max(spectral, 1e-12) and it < max_iter:
        mid = 0.5 * (lo + hi)
        p = _feasible(a, mid, solver)
        if p is not None and certified_rate(a, p) > lo:
            best, lo = p, mid
        else:
            hi = mid
        it += 1
    return SDPCertificate(certified_rate(a, best), spectral, best, it, solver)
