"""Symbolic Lyapunov functions with CasADi and a worst-case search on the unit sphere.

For each law the sound ``V`` of SPEC 2 is built as a CasADi expression of the
error ``e = x - x_f`` (one axis), its derivative along ``e' = -K M e`` is formed
symbolically, ``V' = grad V . (-K M e)``, and a multi-start ``nlpsol`` (IPOPT)
maximises ``V'`` on the unit sphere ``|e| = 1``: a maximum below zero certifies
``V' < 0`` (numerically; for these quadratic ``V'`` the global maximum is also
the top eigenvalue of the Hessian / 2, which is reported next to it), otherwise
the maximiser is a counterexample.

The paper's ``V`` (eq 16) for the transformed law is available as ``v="paper"``:
``V = 1/2 x^T P x + 1/2 sum a0_k (x_k - x_f,k)^2`` with ``x = x_f + e``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import check_choice, check_positive, make_rng
from ..errors import FormationError, SolverError
from ._closed_loop import closed_loop

__all__ = ["SymbolicLyapunov", "SphereExtremum", "symbolic_lyapunov", "sphere_extremum",
           "certify_decrease", "quadratic_form_extremum"]


@dataclass(frozen=True, eq=False)
class SymbolicLyapunov:
    """``V`` and ``V'`` as CasADi expressions of the symbol ``e`` (``(N,)`` SX) and as
    compiled :class:`casadi.Function` objects ``v_function(e)``, ``vdot_function(e)``."""

    e: object
    v: object
    vdot: object
    v_function: object
    vdot_function: object
    law: str
    kind: str


@dataclass(frozen=True, eq=False)
class SphereExtremum:
    """Result of a sphere search: ``value`` (best found), ``point`` (unit vector),
    ``exact`` (eigenvalue bound for quadratic expressions, else NaN), ``starts``."""

    value: float
    point: np.ndarray
    exact: float
    starts: int
    certified: bool | None = None

    @property
    def counterexample(self) -> np.ndarray | None:
        """The maximiser when the search did not certify ``V' < 0``."""
        return None if self.certified in (None, True) else self.point


def _dense_x_f(formation, n, axis):
    from ._closed_loop import _formation_points

    pts = _formation_points(formation, n)
    return None if pts is None else pts[:, axis]


def symbolic_lyapunov(topology, gain=1.0, pinning=None, law="displacement", formation=None,
                      v="sound", matrix=None, axis=0) -> SymbolicLyapunov:
    """CasADi ``V(e)`` and ``V'(e)`` for a law ([P] eqs 16, 21, 44; SPEC 2).

    Parameters
    ----------
    topology, gain, pinning, law, formation, axis
        As in :func:`optform.analysis.margins`.
    v : {"sound", "paper", "matrix"}
        ``sound``: displacement ``1/2 |e|^2``; transformed ``1/2 sum e_k^2 / c_k^2``;
        weighted (``c > 0``) ``1/2 sum_edges a_ij (c_j e_i - c_i e_j)^2 / (c_i c_j)
        + 1/2 sum a0_k e_k^2 / c_k``. ``paper``: eq 16 (transformed law only).
        ``matrix``: ``e^T P e`` with ``P`` given by ``matrix`` (e.g. from
        :func:`lyapunov_certificate`).

    Examples
    --------
    >>> from optform.graphs import path
    >>> s = symbolic_lyapunov(path(2), gain=1.0)
    >>> float(s.vdot_function([1.0, 0.0]))    # -K e^T (L + I) e
    -2.0
    """
    import casadi as ca

    gain = check_positive("gain", gain)
    check_choice("v", v, ("sound", "paper", "matrix"))
    loop = closed_loop(topology, law, formation, pinning)
    n = loop.n
    m = loop.matrix(axis, sparse=False)
    e = ca.SX.sym("e", n)
    a0 = loop.pinning
    if v == "matrix":
        if matrix is None:
            raise FormationError("v='matrix' needs matrix=P, an (N, N) array")
        p = np.asarray(matrix, dtype=float)
        if p.shape != (n, n):
            raise FormationError(f"matrix has shape {p.shape}: expected ({n}, {n})")
        expr = ca.mtimes([e.T, ca.DM(p), e])
    elif v == "paper":
        if loop.law != "transformed":
            raise FormationError(
                "v='paper' is eq 16 of the transformed law: pass law='transformed'")
        x_f = _dense_x_f(formation, n, axis)
        x = e + ca.DM(x_f)
        p = m - np.diag(a0)  # P = R L R^-1
        expr = 0.5 * ca.mtimes([x.T, ca.DM(p), x]) + 0.5 * ca.sum1(ca.DM(a0) * e ** 2)
    else:
        if topology.directed:
            raise FormationError(
                "the sound V of SPEC 2 is for undirected graphs: for a directed graph use "
                "lyapunov_certificate() or sdp_decay_rate() and v='matrix'")
        if loop.law == "displacement":
            expr = 0.5 * ca.dot(e, e)
        elif loop.law == "transformed":
            c = loop.directions[axis]
            expr = 0.5 * ca.sum1(e ** 2 / ca.DM(c ** 2))
        else:
            c = loop.directions[axis]
            if np.any(c <= 0):
                raise FormationError("the sound V of the weighted law needs c > 0 (SPEC 2)")
            edges = topology.edges
            w = np.asarray(topology.adjacency_sparse[edges[:, 0], edges[:, 1]]).ravel()
            expr = 0
            for (i, j), wij in zip(edges, w, strict=True):
                expr = expr + 0.5 * wij * (c[j] * e[int(i)] - c[i] * e[int(j)]) ** 2 / (c[i] * c[j])
            expr = expr + 0.5 * ca.sum1(ca.DM(a0 / c) * e ** 2)
    flow = -gain * ca.mtimes(ca.DM(m), e)
    vdot = ca.mtimes(ca.jacobian(expr, e), flow)
    vf = ca.Function("V", [e], [expr])
    vdf = ca.Function("Vdot", [e], [vdot])
    return SymbolicLyapunov(e, expr, vdot, vf, vdf, loop.law, v)


def sphere_extremum(expr, e, sense="max", starts=8, rng=None) -> SphereExtremum:
    """Maximise (or minimise) a CasADi expression of ``e`` on ``|e| = 1`` (IPOPT, multi-start).

    For a quadratic ``expr`` the global value is an eigenvalue of its Hessian / 2,
    returned as ``exact`` so the local search can be checked.
    """
    import casadi as ca

    check_choice("sense", sense, ("max", "min"))
    sign = -1.0 if sense == "max" else 1.0
    n = e.shape[0]
    nlp = {"x": e, "f": sign * expr, "g": ca.dot(e, e)}
    opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes",
            "ipopt.tol": 1e-12}
    solver = ca.nlpsol("sphere", "ipopt", nlp, opts)
    gen = make_rng(rng)
    best_val, best_x = np.inf, None
    for _ in range(int(starts)):
        x0 = gen.standard_normal(n)
        x0 /= np.linalg.norm(x0)
        sol = solver(x0=x0, lbg=1.0, ubg=1.0)
        val = float(sol["f"])
        if val < best_val:
            best_val, best_x = val, np.asarray(sol["x"]).ravel()
    if best_x is None:
        raise SolverError("the sphere search returned no point")
    hess = np.asarray(ca.evalf(ca.hessian(expr, e)[0]))
    exact = float("nan")
    if np.all(np.isfinite(hess)) and ca.depends_on(expr, e):
        w = np.linalg.eigvalsh(0.5 * (hess + hess.T) / 2)
        # quadratic forms only: the linear/constant part vanishes at e = 0
        lin = np.asarray(ca.evalf(ca.substitute(ca.gradient(expr, e), e, ca.DM.zeros(n))))
        if np.allclose(lin, 0):
            exact = float(w.max() if sense == "max" else w.min())
    return SphereExtremum(sign * best_val, best_x / np.linalg.norm(best_x), exact, int(starts))


def certify_decrease(sym: SymbolicLyapunov, starts=8, rng=None, tol=1e-9) -> SphereExtremum:
    """Worst case of ``V'`` on the unit sphere: ``certified`` if its maximum is below
    ``-tol``; otherwise :attr:`SphereExtremum.counterexample` is a unit ``e`` with
    ``V'(e) >= -tol``.

    Examples
    --------
    >>> from optform.graphs import complete
    >>> s = symbolic_lyapunov(complete(3), law="transformed", formation=[2, 3, 6])
    >>> r = certify_decrease(s, starts=4, rng=0)
    >>> r.certified, bool(r.value < 0)
    (True, True)
    """
    res = sphere_extremum(sym.vdot, sym.e, "max", starts, rng)
    ok = res.value < -tol and (np.isnan(res.exact) or res.exact < -tol)
    return SphereExtremum(res.value, res.point, res.exact, res.starts, bool(ok))


def quadratic_form_extremum(matrix, sense="min", starts=8, rng=None) -> SphereExtremum:
    """Extremum of ``x^T P x`` on ``|x| = 1`` by the CasADi search; a negative minimum
    is a witness that ``P`` (e.g. the paper's ``P = R L R^-1``) is indefinite.

    Examples
    --------
    [P] eq 15 (``c = [2, 3, 6]``): ``x^T P x`` reaches ``-0.683`` (SPEC 2):

    >>> from optform.formation import transformed_laplacian
    >>> import numpy as np
    >>> p = transformed_laplacian(3 * np.eye(3) - np.ones((3, 3)), [2, 3, 6])
    >>> round(quadratic_form_extremum(p, starts=4, rng=0).value, 3)
    -0.683
    """
    import casadi as ca

    p = np.asarray(matrix, dtype=float)
    x = ca.SX.sym("x", p.shape[0])
    return sphere_extremum(ca.mtimes([x.T, ca.DM(p), x]), x, sense, starts, rng)
