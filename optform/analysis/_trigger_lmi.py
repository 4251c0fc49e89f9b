"""LMI certificates for sampled and self-triggered formations (cvxpy + CLARABEL).

Per axis the formation error ``e = x - x_f`` (stationary formation) obeys
``e' = u`` with every vehicle holding its velocity between its surfacings, so the
closed loop is a linear system with one sample-and-hold per vehicle. Three
certificates are posed as semidefinite programmes, solved with cvxpy and
CLARABEL, and then **re-checked with numpy eigenvalues** in the full
coordinates (never trusting the solver status alone); each gives a matrix
``P`` and a decay rate ``alpha`` such that ``e(t)^T P e(t) <= exp(-2 alpha t) e(0)^T P e(0)``
for every admissible behaviour.

Asynchronous sampling (:func:`asynchronous_lmi`), the input-delay approach
    Vehicle ``i`` surfaces at least every ``h_i`` (any offsets, any interleaving,
    intervals in ``(0, h_i]``). With ``t_k^i`` its last surfacing the hub model gives
    ``e_i' = -K (M e)_i(t_k^i)``: a system with one sawtooth input delay
    ``tau_i(t) = t - t_k^i < h_i`` per vehicle (Fridman, Seuret & Richard, "Robust
    sampled-data stabilization of linear systems: an input delay approach",
    Automatica 40(8) 2004). With ``delta_i = (M e)_i(t) - (M e)_i(t_k^i)`` and
    ``zeta = (e, delta)``, ``e' = -K M e + K delta``, and ``w_i = (M e')_i`` the
    time-dependent Lyapunov-Krasovskii functional of Fridman's refined approach
    ("A refined input delay approach to sampled-data control", Automatica 46(2) 2010)

    .. math:: V = e^T P e + \\sum_i (h_i - \\tau_i) \\int_{t_k^i}^t e^{2\\alpha(s-t)} r_i w_i^2(s)\\,ds

    does not increase at surfacings (vehicle ``i``'s term restarts from 0) and, with the
    free-weighting bound ``-r \\int w^2 \\le -2 (T^T\\zeta) \\delta + \\tau (T^T\\zeta)^2 / r``
    (Fridman, "Tutorial on Lyapunov-based methods for time-delay systems", Eur. J.
    Control 20(6) 2014), satisfies ``V' + 2 alpha V <= zeta^T Phi(tau) zeta`` with ``Phi``
    affine in each ``tau_i``:
    ``Phi = He(E_e^T P G) + 2 alpha E_e^T P E_e + sum_i [ -c_i He(T_i d_i^T)
    + (h_i - tau_i) r_i g_i g_i^T + c_i tau_i T_i T_i^T / r_i ]``, ``c_i = exp(-2 alpha h_i)``,
    ``e' = G zeta``, ``w_i = g_i^T zeta``. Its ``2^N`` vertices are replaced by one slack
    ``S_i`` per vehicle, ``S_i >= h_i r_i g_i g_i^T`` and ``S_i >= c_i h_i T_i T_i^T / r_i``
    (a Schur complement), with ``Phi_0 + sum_i S_i < 0`` (optform's relaxation; on every
    graph tried it gives the same ``h`` as the ``2^N`` vertex LMIs). The model
    ``e' = G zeta`` enters in descriptor form (Fridman, "New Lyapunov-Krasovskii
    functionals for stability of linear retarded and neutral type systems", Syst.
    Control Lett. 43(4) 2001): ``e'`` is a coordinate and ``2 (P2 e + P3 e')^T (G zeta - e')
    = 0`` is added, so ``w_i`` touches the one-hop neighbours' ``e'`` only, ``S_i`` and
    ``T_i`` live on those and ``delta_i``, and ``P, P2, P3`` on the two-hop pattern of
    ``M`` (one hop above ``HOPS2_MAX_N`` vehicles): with two hops no loss on the graphs
    tried (path, ring, star, complete, random geometric, against dense ``P`` and full
    slacks), small per-vehicle blocks and a sparse derivative LMI that CLARABEL's
    chordal decomposition splits. DFJ-type rules whose control uses the
    neighbours' last *broadcast* states (``control_from_broadcast``) have one delay per
    column instead: ``e' = -K M (e - delta)``, ``delta_j = e_j(t) - e_j(t_k^j)``,
    ``w_j = e_j'`` (``sampling="broadcast"``).

Synchronous (common period) sampling (:func:`synchronous_lmi`)
    Every vehicle surfaces together with intervals ``h_k in (0, h]`` (aperiodic
    allowed): ``e <- A(s) e``, ``A(s) = I - s K M`` for ``s in [0, h]`` between
    samples. ``A(s)^T P A(s) - (1 - 2 alpha s) P`` is matrix-convex in ``s`` and 0
    at ``s = 0``, so the one vertex LMI at ``s = h`` certifies the whole interval
    (polytopic in the one parameter; ``1 - 2 alpha s <= exp(-2 alpha s)``). For
    symmetric ``M`` it is reduced exactly in the eigenbasis of ``M`` (``P`` a
    function of ``M``): it then reaches the exact bound ``2 / (K lambda_max)``.

Trigger conditions (:func:`trigger_lmi`), S-procedure
    A rule that keeps a quadratic inequality ``q_i(z_i, w_i) <= 0`` for every
    vehicle between its events (:meth:`optform.comm.TriggerRule.quadratic_condition`:
    DFJ, the z-drift and the hub rule; ``e' = -K (M e + F w)``) gets a rate from
    ``V' + 2 alpha V - sum_i lambda_i q_i <= 0``, ``lambda_i >= 0``: the continuous-time
    counterpart of the PETC LMIs of Heemels, Donkers & Teel, "Periodic event-triggered
    control for linear systems", IEEE TAC 58(4) 2013, with one multiplier per vehicle.

Structure. Vehicles that are *twins* (swapping them leaves every ``M`` and the box
unchanged: the leaves of a star, all vertices of a complete graph) are
interchangeable, so the LMI has a solution invariant under those swaps (average
any solution over the group). optform parametrises the variables by orbits and
block-diagonalises every LMI in a basis of class means and Helmert contrasts
(one small block per class instead of a copy per vehicle), so a star or a complete
graph of 50 vehicles costs as much as one of 4. The numpy re-check always runs on
the full, unreduced matrices.

Consensus (zero pinning): ``M v = 0`` makes ``v`` an invariant direction; ``P v = 0``
is imposed and every LMI is required (and re-checked) on the complement of
``(v, 0)`` only: the certificate is for the disagreement.

Bisection: on the scale ``s`` of a box ``h_i = s h0_i`` (:func:`max_tau_lmi`) and on
the rate ``alpha``; the problem is compiled once (cvxpy parameters) and re-solved.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .._results import ArraySpec, ResultRecord, axes_for, frozen
from .._validation import check_bool, check_choice, check_positive, describe
from ..errors import InvalidParameterError, ShapeMismatchError

__all__ = ["LMICertificate", "TauMaxCertificate", "asynchronous_lmi", "synchronous_lmi",
           "trigger_lmi", "max_tau_lmi", "twin_classes", "SAMPLINGS", "SOLVER"]

#: cvxpy solver of every LMI here (interior point, PSD cones, chordal decomposition)
SOLVER = "CLARABEL"
#: hub model (rows: vehicle i samples (M e)_i) or broadcast model (columns: e_j broadcast)
SAMPLINGS = ("hub", "broadcast")
#: strictness of the derivative LMI, relative to the normalisation P >= Nrm (dimensionless)
_EPS = 1e-7
#: the re-checked derivative margin must exceed this times the matrix norm
_VERIFY_RTOL = 1e-11
#: smallest ``rel_tol`` of :func:`max_tau_lmi` (a bisection to float64's resolution of
#: 2.2e-16 would never end; each step is one LMI solve)
MIN_REL_TOL = 1e-12
#: dense LMIs are refused above this many rows (CLARABEL factors svec(k)^2 dense blocks)
MAX_DENSE_ROWS = 400
#: up to this many vehicles P, P2, P3 live on the two-hop pattern of M; above, on the
#: one-hop pattern (a sparser LMI: ring of 50 as fast, random geometric of 50 4x faster;
#: the certified box shrinks by a few percent, e.g. ring of 8: 1.20 -> 1.15 x 1/(K M_ii))
HOPS2_MAX_N = 20


# ====================================================================== results
def _psd_refusal(p: np.ndarray, name: str, reader):
    """A ResultFileError unless every ``p[k]`` is symmetric positive semidefinite (to
    round-off: a Lyapunov matrix ``P >= 0``, singular in consensus)."""
    scale = max(float(np.abs(p).max(initial=0.0)), 1e-300)
    if np.abs(p - p.transpose(0, 2, 1)).max(initial=0.0) > 1e-9 * scale or any(
            np.linalg.eigvalsh(0.5 * (m + m.T)).min() < -1e-8 * scale for m in p):
        return reader.error(f"array {name!r} is not symmetric positive semidefinite: not a "
                            "Lyapunov matrix (the file was edited)")
    return None


@dataclass(frozen=True, eq=False)
class LMICertificate(ResultRecord):
    """One LMI certificate, re-checked with numpy.

    Follows the result protocol of :mod:`optform._results` (``to_dict``, ``summary``,
    ``plot``: the margin of every LMI, ``save``/``load``; ``to_pandas``: one row per
    LMI margin).

    Attributes
    ----------
    kind : str
        ``"asynchronous"``, ``"synchronous"`` or ``"trigger"``.
    verified : bool
        Every LMI holds on the re-checked (full, unreduced) matrices.
    status : str
        The solver's status of the final solve (``"optimal"``, ``"infeasible"``, ...),
        or why no solve was possible.
    decay_rate : float
        ``alpha`` (1/s): ``e^T P e <= exp(-2 alpha t) e(0)^T P e(0)``; 0 for stability only.
    lyapunov : tuple of (N, N) ndarray
        ``P`` per distinct axis matrix (``P v = 0`` in consensus); read-only; empty
        without a feasible solve.
    tau_max : (N,) ndarray or None
        The box certified (asynchronous: per vehicle; synchronous: the common bound);
        read-only.
    margins : dict
        Smallest eigenvalue of every LMI (as ``>= 0`` form) after solving, re-checked with
        numpy; ``"derivative"`` must be > 0 (strict), the others >= 0.
    size : dict
        ``rows`` of the largest LMI solved, ``lmis`` (count), ``variables``,
        ``full_rows`` (before the twin reduction), ``classes`` (twin classes).
    time_s : float
        Wall time of this certificate (all solves).
    solves : int
    formulation : str
    notes : tuple of str
    """

    kind: str
    verified: bool
    status: str
    decay_rate: float
    lyapunov: tuple
    tau_max: np.ndarray | None
    margins: dict
    size: dict
    time_s: float
    solves: int
    formulation: str
    notes: tuple = field(default=())

    ARRAYS = {"tau_max": ArraySpec("float64", ("H",), optional=True),
              "lyapunov": ArraySpec("float64", ("A", "N", "N"), optional=True)}
    _TYPES = {"kind": str, "verified": bool, "status": str, "decay_rate": float,
              "time_s": float, "solves": int, "formulation": str}

    def __post_init__(self):
        object.__setattr__(self, "lyapunov", tuple(frozen(np.asarray(p, dtype=float))
                                                   for p in self.lyapunov))
        if self.tau_max is not None:
            object.__setattr__(self, "tau_max",
                               frozen(np.atleast_1d(np.asarray(self.tau_max, dtype=float))))
        object.__setattr__(self, "notes", tuple(self.notes))

    # -- result protocol --------------------------------------------------------------
    def _record(self) -> dict:
        return {"kind": self.kind, "verified": bool(self.verified), "status": self.status,
                "decay_rate": float(self.decay_rate), "margins": dict(self.margins),
                "size": dict(self.size), "time_s": float(self.time_s),
                "solves": int(self.solves), "formulation": self.formulation,
                "notes": list(self.notes), "tau_max": self.tau_max,
                "lyapunov": np.stack(self.lyapunov) if self.lyapunov else None}

    def to_dict(self, matrices: bool = True) -> dict:
        """JSON-ready dictionary (the Lyapunov matrices as nested lists if ``matrices``)."""
        check_bool("matrices", matrices)
        out = super().to_dict()
        if not matrices:
            out.pop("lyapunov")
        elif out["lyapunov"] is None:
            out["lyapunov"] = []
        return out

    @classmethod
    def _from_record(cls, record: dict, reader) -> LMICertificate:
        """Rebuild, refusing a verified certificate without a Lyapunov matrix, with a
        negative margin or a ``P`` that is not symmetric positive semidefinite."""
        vals = {k: reader.field(record, k, t) for k, t in cls._TYPES.items()}
        margins = reader.field(record, "margins", dict)
        size = reader.field(record, "size", dict)
        notes = reader.field(record, "notes", list)
        if not all(isinstance(x, str) for x in notes):
            raise reader.error("data.notes must be a list of strings")
        for k, v in margins.items():
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise reader.error(f"data.margins.{k} is {describe(v)}: expected a number")
        p = record.get("lyapunov")
        if vals["verified"]:
            if p is None:
                raise reader.error("data.verified is true without a Lyapunov matrix: the "
                                   "file was edited")
            if any(v < 0 for v in margins.values()):
                raise reader.error(f"data.verified is true with a negative margin {margins}: "
                                   "the file was edited")
        if p is not None:
            bad = _psd_refusal(p, "lyapunov", reader)
            if bad is not None:
                raise bad
        return cls(**vals, lyapunov=() if p is None else tuple(p), tau_max=record.get("tau_max"),
                   margins=margins, size=size, notes=tuple(notes))

    def summary(self) -> dict:
        """Verdict, rate, the smallest margin, the LMI size, time, the box's range."""
        tau = self.tau_max
        return {"kind": self.kind, "verified": bool(self.verified), "status": self.status,
                "decay_rate": float(self.decay_rate),
                "min_margin": float(min(self.margins.values())) if self.margins else None,
                "lmis": self.size.get("lmis"), "rows": self.size.get("rows"),
                "variables": self.size.get("variables"), "solves": int(self.solves),
                "time_s": float(self.time_s),
                "n": int(self.lyapunov[0].shape[0]) if self.lyapunov else None,
                "tau_max_min": None if tau is None or not tau.size else float(tau.min()),
                "tau_max_max": None if tau is None or not tau.size else float(tau.max())}

    def _rows(self):
        """One row per LMI: its name and smallest eigenvalue (re-checked)."""
        return [{"lmi": k, "margin": float(v)} for k, v in self.margins.items()]

    def plot(self, ax=None, **kwargs):
        """The smallest eigenvalue of every LMI (symmetric log scale): a certificate
        holds where every bar is >= 0 (``derivative`` > 0); returns the axes."""
        ax = axes_for(ax, (6.4, 0.35 * max(len(self.margins), 1) + 1.8))
        names = list(self.margins)
        vals = np.array([float(self.margins[k]) for k in names], dtype=float)
        y = np.arange(len(names))[::-1]
        ax.barh(y, vals, color=["tab:green" if v >= 0 else "tab:red" for v in vals], **kwargs)
        ax.set_yticks(y)
        ax.set_yticklabels(names, fontsize=8)
        finite = np.abs(vals[np.isfinite(vals) & (vals != 0)])
        ax.set_xscale("symlog", linthresh=float(finite.min()) if finite.size else 1e-12)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel("smallest eigenvalue of the LMI (>= 0 holds)")
        ax.set_ylabel("LMI")
        ax.set_title(f"{self.kind} LMI: {'verified' if self.verified else 'NOT verified'} "
                     f"[{self.status}], rate {self.decay_rate:.3g} 1/s", fontsize=9)
        if not names:
            ax.text(0.5, 0.5, "no LMI solved", ha="center", va="center", transform=ax.transAxes)
        return ax


@dataclass(frozen=True, eq=False)
class TauMaxCertificate(ResultRecord):
    """The largest certified interval bound for a sampling pattern.

    Follows the result protocol of :mod:`optform._results` (``to_dict``, ``summary``,
    ``plot``: the bisection, ``save``/``load``; ``to_pandas``: one row per bisection
    step).

    Attributes
    ----------
    kind : {"asynchronous", "synchronous"}
    tau_max : (N,) ndarray
        Certified per-vehicle bound (synchronous: the same value for every vehicle);
        read-only.
    scale : float
        The certified factor on the box shape (default shape ``1 / (K M_ii)``
        (asynchronous) or ``1 / (K max_i M_ii)`` (synchronous), so that it equals
        ``ratio_sufficient``).
    ratio_sufficient : float
        How far beyond the sufficient bound: ``min_i tau_max_i K M_ii`` for a box,
        ``tau K max_i M_ii`` for a common period (> 1: beyond ``1/(K M_ii)``).
    ratio_exact : float
        ``min_i tau_max_i / (2 / (K lambda_max))``: at most 1, since synchronous sampling at
        ``min_i tau_max_i`` is admissible (for non-symmetric ``M`` the exact common-period
        bound of :func:`optform.analysis.sampling_period_limit`).
    exact_common_period : float
        ``2 / (K lambda_max)`` (symmetric ``M``).
    certificate : LMICertificate
        At ``tau_max``.
    bisection : list of (scale, verified)
    """

    kind: str
    tau_max: np.ndarray
    scale: float
    ratio_sufficient: float
    ratio_exact: float
    exact_common_period: float
    certificate: LMICertificate
    bisection: list

    ARRAYS = {"tau_max": ArraySpec("float64", ("N",))}
    NESTED = {"certificate": "optform.analysis._trigger_lmi:LMICertificate"}
    _TYPES = {"kind": str, "scale": float, "ratio_sufficient": float, "ratio_exact": float,
              "exact_common_period": float}

    def __post_init__(self):
        object.__setattr__(self, "tau_max",
                           frozen(np.atleast_1d(np.asarray(self.tau_max, dtype=float))))
        object.__setattr__(self, "bisection",
                           [(float(s), bool(v)) for s, v in self.bisection])

    # -- result protocol --------------------------------------------------------------
    def _record(self) -> dict:
        return {"kind": self.kind, "tau_max": self.tau_max, "scale": float(self.scale),
                "ratio_sufficient": float(self.ratio_sufficient),
                "ratio_exact": float(self.ratio_exact),
                "exact_common_period": float(self.exact_common_period),
                "certificate": self.certificate,
                "bisection": [[s, v] for s, v in self.bisection]}

    @classmethod
    def _from_record(cls, record: dict, reader) -> TauMaxCertificate:
        """Rebuild, checking ``ratio_exact = min tau_max / exact_common_period``, that
        the certificate is for ``tau_max`` and that ``scale`` is the largest verified
        step of the bisection."""
        vals = {k: reader.field(record, k, t) for k, t in cls._TYPES.items()}
        cert = reader.field(record, "certificate", LMICertificate)
        steps = []
        for k, step in enumerate(reader.field(record, "bisection", list)):
            if not (isinstance(step, list) and len(step) == 2 and isinstance(step[1], bool)
                    and isinstance(step[0], int | float) and not isinstance(step[0], bool)):
                raise reader.error(f"data.bisection[{k}] is {describe(step)}: expected "
                                   "[scale, verified]")
            steps.append((float(step[0]), step[1]))
        tau = record["tau_max"]
        exact = vals["exact_common_period"]
        if vals["scale"] > 0:
            if math.isfinite(exact) and exact > 0 and not math.isclose(
                    vals["ratio_exact"], float(tau.min()) / exact, rel_tol=1e-9):
                raise reader.error(f"ratio_exact = {vals['ratio_exact']!r} is not min tau_max "
                                   f"/ exact_common_period = {float(tau.min()) / exact!r}: the "
                                   "numbers were edited")
            if cert.tau_max is None or cert.tau_max.shape != tau.shape or not np.allclose(
                    cert.tau_max, tau, rtol=1e-12, atol=0.0):
                raise reader.error("data.certificate is not for data.tau_max: the files do not "
                                   "belong together")
            best = max((s for s, ok in steps if ok), default=None)
            if best is None or not math.isclose(best, vals["scale"], rel_tol=1e-12):
                raise reader.error(f"scale = {vals['scale']!r} is not the largest verified step "
                                   f"of the bisection ({best!r}): the numbers were edited")
        return cls(**vals, tau_max=tau, certificate=cert, bisection=steps)

    def summary(self) -> dict:
        """The bound, its ratios, and the certificate's verdict and rate."""
        return {"kind": self.kind, "tau_max_min": float(self.tau_max.min()),
                "tau_max_max": float(self.tau_max.max()), "scale": float(self.scale),
                "ratio_sufficient": float(self.ratio_sufficient),
                "ratio_exact": float(self.ratio_exact),
                "exact_common_period": float(self.exact_common_period),
                "verified": bool(self.certificate.verified),
                "decay_rate": float(self.certificate.decay_rate),
                "bisection_steps": len(self.bisection), "time_s": float(self.certificate.time_s)}

    def _rows(self):
        """One row per bisection step."""
        return [{"step": k, "scale": s, "verified": v} for k, (s, v) in enumerate(self.bisection)]

    def plot(self, ax=None, **kwargs):
        """The bisection: each scale tried (green verified, red not) in order, the
        certified scale and, for reference, the exact common-period bound on the same
        scale; returns the axes."""
        ax = axes_for(ax)
        if self.bisection:
            s = np.array([b[0] for b in self.bisection])
            ok = np.array([b[1] for b in self.bisection])
            k = np.arange(1, s.size + 1)
            ax.plot(k, s, "-", color="0.7", lw=0.8)
            ax.plot(k[ok], s[ok], "o", color="tab:green", label="LMI verified", **kwargs)
            ax.plot(k[~ok], s[~ok], "x", color="tab:red", label="not verified", **kwargs)
        ax.axhline(self.scale, color="tab:green", ls="--", lw=1,
                   label=f"certified scale {self.scale:.4g} (tau_max up to "
                         f"{float(self.tau_max.max()):.4g} s)")
        if self.ratio_exact > 0 and self.scale > 0:
            ax.axhline(self.scale / self.ratio_exact, color="k", ls=":", lw=1,
                       label="exact common-period bound 2/(K lambda_max)")
        ax.set_xlabel("bisection step")
        ax.set_ylabel("scale of the box (x the sufficient bound)")
        ax.set_title(f"largest certified {self.kind} box", fontsize=9)
        ax.legend(fontsize=7, loc="best")
        return ax


# ====================================================================== structure
def twin_classes(matrices, extra=()) -> np.ndarray:
    """Class label per vehicle: vehicles ``a, b`` are in one class when swapping them
    leaves every matrix of ``matrices`` (and every per-vehicle array of ``extra``)
    unchanged. Classes are orbits of a product of symmetric groups (the
    transpositions with the class's first vehicle generate it), ``(N,)`` int.

    Examples
    --------
    >>> from optform.graphs import named
    >>> twin_classes([named("star", 5).laplacian()]).tolist()
    [0, 1, 1, 1, 1]
    """
    mats = [np.asarray(sp.csr_array(m).toarray() if sp.issparse(m) else m, dtype=float)
            for m in matrices]
    n = mats[0].shape[0]
    extra = [np.asarray(x, dtype=float).ravel() for x in extra]
    scale = max(float(np.abs(m).max()) for m in mats) or 1.0
    tol = 1e-12 * scale

    def signature(a):
        parts = []
        for m in mats:
            row = np.delete(m[a], a)
            col = np.delete(m[:, a], a)
            parts += [round(m[a, a] / scale, 9), tuple(np.sort(np.round(row / scale, 9))),
                      tuple(np.sort(np.round(col / scale, 9)))]
        parts += [round(float(x[a]), 12) for x in extra]
        return tuple(parts)

    def swappable(a, b):
        if any(abs(x[a] - x[b]) > 1e-12 * max(abs(x[a]), 1.0) for x in extra):
            return False
        others = np.ones(n, bool)
        others[[a, b]] = False
        for m in mats:
            if (abs(m[a, a] - m[b, b]) > tol or abs(m[a, b] - m[b, a]) > tol
                    or np.abs(m[a, others] - m[b, others]).max(initial=0) > tol
                    or np.abs(m[others, a] - m[others, b]).max(initial=0) > tol):
                return False
        return True

    labels = -np.ones(n, dtype=np.int64)
    groups: dict = {}
    for a in range(n):
        groups.setdefault(signature(a), []).append(a)
    nxt = 0
    for a in range(n):
        if labels[a] >= 0:
            continue
        labels[a] = nxt
        for b in groups[signature(a)]:
            if labels[b] < 0 and swappable(a, b):
                labels[b] = nxt
        nxt += 1
    # relabel by first appearance
    _, first = np.unique(labels, return_index=True)
    order = np.argsort(first)
    remap = np.empty_like(order)
    remap[order] = np.arange(order.size)
    return remap[labels]


class _Vars:
    """Scalar decision variables keyed by orbit: a raw key (kind, vertices, types) is
    mapped to its orbit under the twin group (vertex -> (class, first occurrence))."""

    def __init__(self, labels):
        self.labels = np.asarray(labels)
        self.index: dict = {}

    def _canon(self, kind, verts, types):
        lab = self.labels
        seen: dict = {}
        out = []
        for v in verts:
            if v not in seen:
                seen[v] = len(seen)
            out.append((int(lab[v]), seen[v]))
        return (kind, tuple(types), tuple(out))

    def get(self, kind, verts, types=(), symmetric=None) -> int:
        """Index of a variable; ``symmetric=(p, q)`` marks two (vertex, type) slots of
        ``verts``/``types`` as an unordered pair (a symmetric matrix entry)."""
        key = self._canon(kind, verts, types)
        if symmetric is not None:
            p, q = symmetric
            v2, t2 = list(verts), list(types)
            v2[p], v2[q] = v2[q], v2[p]
            t2[p], t2[q] = t2[q], t2[p]
            key = min(key, self._canon(kind, tuple(v2), tuple(t2)))
        if key not in self.index:
            self.index[key] = len(self.index)
        return self.index[key]

    @property
    def n(self) -> int:
        return len(self.index)


class _Mat:
    """A symmetric matrix affine in the variables: ``sum_p param_p F_p(x) + F(x)``.

    Coordinates are labelled ``(type, vertex)``; ``vertex = -1`` for a scalar slot.
    """

    def __init__(self, coords, labels):
        self.coords = list(coords)
        self.pos = {c: k for k, c in enumerate(self.coords)}
        self.labels = labels  # per-vertex class labels of the symmetry acting on it
        self.terms: dict = {}  # param -> [rows, cols, vars, coefs]; var -1 = constant

    @property
    def k(self) -> int:
        return len(self.coords)

    def add(self, r, c, var, coef, param=None):
        """Add ``coef * x[var]`` at ``(r, c)`` and ``(c, r)`` (once on the diagonal);
        ``r, c`` are positions, arrays allowed; ``var = -1`` adds a constant."""
        r = np.atleast_1d(np.asarray(r, dtype=np.int64))
        c = np.atleast_1d(np.asarray(c, dtype=np.int64))
        var = np.broadcast_to(np.asarray(var, dtype=np.int64), r.shape)
        coef = np.broadcast_to(np.asarray(coef, dtype=float), r.shape)
        t = self.terms.setdefault(param, [[], [], [], []])
        off = r != c
        for rr, cc in ((r, c), (c[off], r[off])):
            t[0].append(rr)
            t[1].append(cc)
        t[2] += [var, var[off]]
        t[3] += [coef, coef[off]]

    def sparse_terms(self, nvar):
        """``{param: (A (k^2, nvar), b (k^2,))}`` in column-major ``vec``."""
        k = self.k
        out = {}
        for p, (rows, cols, var, coef) in self.terms.items():
            if not rows:
                continue
            rows, cols = np.concatenate(rows), np.concatenate(cols)
            var, coef = np.concatenate(var), np.concatenate(coef)
            lin = var >= 0
            a = sp.csr_array((coef[lin], (cols[lin] * k + rows[lin], var[lin])),
                             shape=(k * k, nvar))
            b = np.zeros(k * k)
            np.add.at(b, cols[~lin] * k + rows[~lin], coef[~lin])
            out[p] = (a, b)
        return out

    # ------------------------------------------------------------ twin reduction
    def blocks(self):
        """Bases of the invariant blocks that must be PSD: the class means (one block),
        and for each class of two or more the first Helmert contrast of every type
        present (the other ``c - 2`` contrasts give identical blocks). ``None`` without
        twins (the identity; the sparsity is kept)."""
        groups: dict = {}
        for j, (t, v) in enumerate(self.coords):
            key = (t, int(self.labels[v])) if v >= 0 else (t, ("s", j))
            groups.setdefault(key, []).append(j)
        if all(len(g) == 1 for g in groups.values()):
            return None
        k = self.k
        rows, cols, vals = [], [], []
        ncol = 0
        std: dict = {}
        for (_t, lab), idx in groups.items():
            c = len(idx)
            rows += idx
            cols += [ncol] * c
            vals += [1.0 / math.sqrt(c)] * c
            ncol += 1
            if c >= 2:
                std.setdefault(lab, []).append(idx)
        spans = [(0, ncol)]
        for per_type in std.values():
            s0 = ncol
            for idx in per_type:  # first contrast (x_a - x_b) / sqrt(2)
                rows += [idx[0], idx[1]]
                cols += [ncol, ncol]
                vals += [1.0 / math.sqrt(2.0), -1.0 / math.sqrt(2.0)]
                ncol += 1
            spans.append((s0, ncol))
        u = sp.csr_array((vals, (rows, cols)), shape=(k, ncol))
        return u, spans


def _reduce(mat: _Mat, nvar: int):
    """Blocks ``[(kb, {param: (A, b)})]`` whose PSD-ness is that of ``mat`` when the
    variables are orbit-parametrised; the full matrix if there are no twins or the
    coupling between blocks does not vanish (a safety net: the numpy re-check runs
    on the full matrices anyway)."""
    full = mat.sparse_terms(nvar)
    red = mat.blocks()
    if red is None:
        return [(mat.k, full)], mat.k
    u, spans = red
    kb_all = u.shape[1]
    kron = sp.csr_array(sp.kron(u, u).T)  # vec(U^T F U) = (U kron U)^T vec(F), column-major
    inblock = np.zeros((kb_all, kb_all), bool)
    for s0, s1 in spans:
        inblock[s0:s1, s0:s1] = True
    off = np.flatnonzero(~inblock.ravel(order="F"))
    trans = {}
    for p, (a, b) in full.items():
        ta = sp.csr_array(kron @ a)
        tb = kron @ b
        scale = max(float(abs(a).max()) if a.nnz else 0.0, float(np.abs(b).max(initial=0)),
                    1e-300)
        oa = ta[off]
        resid = max(float(abs(oa).max()) if oa.nnz else 0.0, float(np.abs(tb[off]).max(initial=0)))
        if resid > 1e-9 * scale:
            return [(mat.k, full)], mat.k
        trans[p] = (ta, tb, scale)
    kept = []
    for s0, s1 in spans:
        kb = s1 - s0
        sel = np.array([c * kb_all + r for c in range(s0, s1) for r in range(s0, s1)])
        terms = {}
        for p, (ta, tb, scale) in trans.items():
            blk = sp.csr_array(ta[sel])
            blk.data[np.abs(blk.data) < 1e-14 * scale] = 0.0
            blk.eliminate_zeros()
            terms[p] = (blk, tb[sel])
        kept.append((kb, terms))
    return kept, mat.k


# ====================================================================== solving
class _SDP:
    """LMIs ``F(x) >= 0`` (and linear equalities, nonnegativities) compiled once."""

    def __init__(self, nvar: int, param_names):
        self.nvar = nvar
        self.params = {p: None for p in param_names}
        self.mats: list = []
        self.nonneg: list = []
        self.eq: list = []  # (A, b): A x + b = 0

    def psd(self, mat: _Mat):
        self.mats.append(mat)

    def compile(self):
        import cvxpy as cp

        self.x = cp.Variable(self.nvar)
        self.cp_params = {p: cp.Parameter(nonneg=True, name=str(p)) for p in self.params}
        cons = []
        rows = 0
        full_rows = 0
        nlmi = 0
        for mat in self.mats:
            blocks, k = _reduce(mat, self.nvar)
            full_rows = max(full_rows, k)
            for kb, terms in blocks:
                expr = 0
                for p, (a, b) in terms.items():
                    piece = a @ self.x + b
                    expr = expr + (piece if p is None else self.cp_params[p] * piece)
                cons.append(cp.reshape(expr, (kb, kb), order="F") >> 0)
                rows = max(rows, kb)
                nlmi += 1
        if self.nonneg:
            cons.append(self.x[np.asarray(self.nonneg, dtype=np.int64)] >= 0)
        for a, b in self.eq:
            cons.append(a @ self.x + b == 0)
        self.problem = cp.Problem(cp.Minimize(0), cons)
        self.size = {"rows": int(rows), "lmis": int(nlmi), "variables": int(self.nvar),
                     "full_rows": int(full_rows)}
        return self

    def solve(self, values: dict) -> tuple[str, np.ndarray | None]:
        import cvxpy as cp

        for p, v in values.items():
            self.cp_params[p].value = float(v)
        try:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                self.problem.solve(solver=SOLVER)
        except cp.error.SolverError as exc:
            return f"solver_error: {str(exc).splitlines()[0]}", None
        except Exception as exc:  # noqa: BLE001 - a numerical failure is a status, not a crash
            return f"solver_error: {type(exc).__name__}: {exc}", None
        status = str(self.problem.status)
        x = self.x.value
        if status not in ("optimal", "optimal_inaccurate") or x is None:
            return status, None
        return status, np.asarray(x, dtype=float)


# ====================================================================== helpers
def _dense(m) -> np.ndarray:
    return np.asarray(sp.csr_array(m).toarray() if sp.issparse(m) else m, dtype=float)


def _distinct_axes(loop) -> list[np.ndarray]:
    out: list = []
    for m in loop.matrices:
        d = _dense(m)
        if not any(d.shape == o.shape and np.array_equal(d, o) for o in out):
            out.append(d)
    return out


def _kernel(m: np.ndarray) -> np.ndarray | None:
    """Unit right null vector of ``M`` if ``M`` is singular (consensus), else None."""
    n = m.shape[0]
    if n == 1:
        return None if abs(m[0, 0]) > 0 else np.ones(1)
    _, s, vt = np.linalg.svd(m)
    if s[-1] > 1e-9 * max(s[0], 1e-300):
        return None
    if n > 1 and s[-2] <= 1e-9 * max(s[0], 1e-300):
        raise InvalidParameterError(
            "M has a null space of dimension > 1 (a disconnected graph without pinning): "
            "no LMI certificate can converge; pin a vehicle in every component")
    v = vt[-1]
    return v / np.linalg.norm(v)


def _complement(v: np.ndarray | None, n: int) -> np.ndarray:
    """Orthonormal ``(n, n-1)`` basis of ``v^perp`` (or the identity)."""
    if v is None:
        return np.eye(n)
    q, _ = np.linalg.qr(np.c_[v, np.eye(n)])
    return q[:, 1:n]


def _normaliser(m: np.ndarray, v: np.ndarray | None) -> np.ndarray:
    """A sparse-patterned ``Nrm`` positive on ``v^perp`` with ``Nrm v = 0`` (``P >= Nrm``)."""
    n = m.shape[0]
    if v is None:
        return np.eye(n)
    a = ((np.abs(m) + np.abs(m.T)) > 0).astype(float)
    np.fill_diagonal(a, 0.0)
    lap = np.diag(a.sum(1)) - a
    if np.all(np.abs(v) > 1e-12):
        d = np.diag(1.0 / v)
        out = d @ lap @ d
        return out / max(float(np.linalg.eigvalsh(out).max()), 1e-300)
    pi = np.eye(n) - np.outer(v, v)
    return pi


def _two_hop(m: np.ndarray, hops: int = 2) -> np.ndarray:
    """Pattern of the vehicles within ``hops`` of each other (``hops`` = 1 or 2)."""
    a = (np.abs(m) + np.abs(m.T) + np.eye(m.shape[0])) > 0
    if hops == 1:
        return a
    a = a.astype(float)
    return (a @ a) > 0


def _exact_common_period(m: np.ndarray, gain: float) -> float:
    from ._margins import sampling_period_limit

    w = np.linalg.eigvals(m)
    w = w[np.abs(w) > 1e-9 * max(np.abs(w).max(), 1e-300)]
    return sampling_period_limit(w, gain)


def _lam_min_pos(m: np.ndarray) -> float:
    w = np.linalg.eigvals(m).real
    w = w[np.abs(w) > 1e-9 * max(np.abs(w).max(), 1e-300)]
    return float(w.min()) if w.size else 0.0


def _bisect_alpha(prob, hn, upper: float, steps: int, best: tuple) -> tuple[tuple, int]:
    """Bisection on the decay rate ``alpha`` in ``[0, max(upper, 0)]``: ``steps`` solves of
    ``prob.certify(hn, alpha)``; returns the best certified ``(alpha, status, margins,
    P)`` (``best`` when none above 0 is) and the number of solves."""
    lo, hi = 0.0, max(upper, 0.0)
    for _ in range(int(steps)):
        mid = 0.5 * (lo + hi)
        ok, status, margins, p = prob.certify(hn, mid)
        if ok:
            lo, best = mid, (mid, status, margins, p)
        else:
            hi = mid
    return best, int(steps)


def _check_box(name, h, n):
    arr = np.asarray(h, dtype=float).ravel()
    if arr.size == 1:
        arr = np.full(n, float(arr[0]))
    if arr.size != n:
        raise ShapeMismatchError(f"{name} has {arr.size} values: expected 1 or one per vehicle "
                                 f"({n})")
    for k, v in enumerate(arr):
        if not (v > 0) or math.isnan(v):
            raise InvalidParameterError(f"{name}[{k}]={v!r} is invalid: expected > 0")
    return arr


def _eig_margin(mat: np.ndarray, basis: np.ndarray | None = None) -> float:
    m = 0.5 * (mat + mat.T)
    if basis is not None:
        m = basis.T @ m @ basis
    if m.size == 0:
        return float("inf")
    return float(np.linalg.eigvalsh(m).min())


def _add_he_pg(mat: _Mat, a: int, b: int, idx: int, g: np.ndarray) -> None:
    """Add ``-He(E_e^T P G)`` for the variable ``P_ab = P_ba = x[idx]``: the entry
    ``(x, c)`` of ``E_e^T P G`` gains ``P_xy G_yc``; ``He`` doubles its diagonal."""
    for (x, y) in ((a, b), (b, a)) if a != b else ((a, b),):
        cols = np.flatnonzero(g[y])
        coef = -g[y, cols] * np.where(cols == x, 2.0, 1.0)
        mat.add(np.full(cols.size, x), cols, idx, coef)


# ====================================================================== asynchronous
class _LKF:
    """The input-delay LMI of one axis in descriptor form (module docstring), compiled
    once: ``zeta = (e, delta, e')`` with the model ``e' = G_e e + G_d delta`` imposed by
    free multipliers ``P2, P3`` (Finsler / Fridman's descriptor method), so that
    ``w_i = c_i^T e'`` touches one hop only and every per-vehicle block is small."""

    def __init__(self, m: np.ndarray, gain: float, labels, sampling: str, hops: int = 2):
        n = m.shape[0]
        self.n, self.m, self.gain, self.sampling = n, m, gain, sampling
        self.v = _kernel(m)
        self.nrm = _normaliser(m, self.v)
        k = gain
        eye = np.eye(n)
        # e' = Ge e + Gd delta; w_i = Cw[i] . e'
        self.Ge = -k * m
        self.Gd = k * eye if sampling == "hub" else k * m
        self.Cw = m if sampling == "hub" else eye
        # the model row block [Ge, Gd, -I] over the coordinates (e, d, v)
        self.Gz = np.hstack([self.Ge, self.Gd, -eye])
        self.pattern = _two_hop(m, hops)
        labels = np.asarray(labels)
        self.labels = labels
        vars_ = _Vars(labels)
        self.vars = vars_
        coords = ([("e", a) for a in range(n)] + [("d", a) for a in range(n)]
                  + [("v", a) for a in range(n)])
        pairs = [(a, b) for a in range(n) for b in range(n) if self.pattern[a, b]]
        self.p_idx = {(a, b): vars_.get("P", (a, b), ("e", "e"), symmetric=(0, 1))
                      for a, b in pairs if a <= b}
        self.p2_idx = {(a, b): vars_.get("P2", (a, b)) for a, b in pairs}
        self.p3_idx = {(a, b): vars_.get("P3", (a, b)) for a, b in pairs}
        self.r_idx = [vars_.get("r", (i,)) for i in range(n)]
        # local coordinates of vehicle i: e'_j with Cw[i, j] != 0, and delta_i
        self.supp = []
        for i in range(n):
            js = np.flatnonzero(np.abs(self.Cw[i]) > 0)
            self.supp.append(sorted([2 * n + j for j in js] + [n + i]))
        self.t_idx, self.z_idx = [], []
        for i in range(n):
            cs = [coords[j] for j in self.supp[i]]
            self.t_idx.append([vars_.get("T", (i, v), (t,)) for t, v in cs])
            zi = {}
            for p1, (t1, a1) in enumerate(cs):
                for p2 in range(p1, len(cs)):
                    t2, a2 = cs[p2]
                    zi[(p1, p2)] = vars_.get("Z", (i, a1, a2), ("", t1, t2), symmetric=(1, 2))
            self.z_idx.append(zi)
        nvar = vars_.n
        ncls = int(labels.max()) + 1
        params = ["alpha"] + [f"h{c}" for c in range(ncls)] + [f"b{c}" for c in range(ncls)]
        sdp = _SDP(nvar, params)
        # P - Nrm >= 0
        pm = _Mat([("e", a) for a in range(n)], labels)
        for (a, b), idx in self.p_idx.items():
            pm.add(a, b, idx, 1.0)
        rr, cc = np.nonzero(np.triu(self.nrm))
        pm.add(rr, cc, -1, -self.nrm[rr, cc])
        sdp.psd(pm)
        if self.v is not None:  # P v = 0 and P2 v = 0: the consensus direction decouples
            for table, sym in ((self.p_idx, True), (self.p2_idx, False)):
                rows, cols, vals = [], [], []
                for (a, b), idx in table.items():
                    rows.append(a)
                    cols.append(idx)
                    vals.append(self.v[b])
                    if sym and a != b:
                        rows.append(b)
                        cols.append(idx)
                        vals.append(self.v[a])
                sdp.eq.append((sp.csr_array((vals, (rows, cols)), shape=(n, nvar)), np.zeros(n)))
        sdp.nonneg.extend(sorted(set(self.r_idx)))
        # derivative: -Phi - eps Xi >= 0
        big = _Mat(coords, labels)
        for (a, b), idx in self.p_idx.items():
            # He(E_e^T P E_v): entries (e_a, v_b) and (e_b, v_a)
            big.add(a, 2 * n + b, idx, -1.0)
            if a != b:
                big.add(b, 2 * n + a, idx, -1.0)
            big.add(a, b, idx, -2.0, param="alpha")  # 2 alpha P
        gz = self.Gz
        for (b, a), idx in self.p2_idx.items():  # He(E_e^T P2^T Gz): row e_a gains P2_ba Gz[b]
            _add_he_row(big, a, gz[b], idx)
        for (b, a), idx in self.p3_idx.items():  # He(E_v^T P3^T Gz): row v_a gains P3_ba Gz[b]
            _add_he_row(big, 2 * n + a, gz[b], idx)
        xi = np.zeros((3 * n, 3 * n))
        xi[:n, :n] = self.nrm
        xi[n:, n:] = np.eye(2 * n)
        rr, cc = np.nonzero(np.triu(xi))
        big.add(rr, cc, -1, -_EPS * xi[rr, cc])
        reps = set()
        for i in range(n):
            sup = np.asarray(self.supp[i])
            gi = np.array([self.Cw[i, c - 2 * n] if c >= 2 * n else 0.0 for c in sup])
            di = sup.tolist().index(n + i)
            for (p1, p2), idx in self.z_idx[i].items():
                big.add(sup[p1], sup[p2], idx, -1.0)
            ii, jj = np.triu_indices(sup.size)
            big.add(sup[ii], sup[jj], self.r_idx[i], -np.outer(gi, gi)[ii, jj],
                    param=f"h{labels[i]}")
            for p, idx in enumerate(self.t_idx[i]):  # + He(T~ d^T)
                big.add(sup[p], sup[di], idx, 2.0 if p == di else 1.0)
            if int(labels[i]) in reps:
                continue  # equivalent to its class representative's by symmetry
            reps.add(int(labels[i]))
            lab_i = labels.copy()
            lab_i[i] = labels.max() + 1
            cs = [coords[j] for j in sup]
            z = _Mat(cs, lab_i)
            sm = _Mat(cs + [("s", -1)], lab_i)
            for (p1, p2), idx in self.z_idx[i].items():
                z.add(p1, p2, idx, 1.0)
                sm.add(p1, p2, idx, 1.0)
            sm.add(ii, jj, self.r_idx[i], np.outer(gi, gi)[ii, jj], param=f"h{labels[i]}")
            kk = sup.size
            for p, idx in enumerate(self.t_idx[i]):
                sm.add(p, kk, idx, 1.0)
            sm.add(kk, kk, self.r_idx[i], 1.0, param=f"b{labels[i]}")
            sdp.psd(z)
            sdp.psd(sm)
        sdp.psd(big)
        self.sdp = sdp.compile()
        self.classes = ncls

    def values(self, h, alpha):
        c = np.exp(-2.0 * alpha * h)
        out = {"alpha": alpha}
        for i in range(self.n):
            lab = int(self.labels[i])
            out[f"h{lab}"] = h[i]
            out[f"b{lab}"] = c[i] / h[i]
        return out

    def _matrices(self, x):
        n = self.n
        p = np.zeros((n, n))
        p2 = np.zeros((n, n))
        p3 = np.zeros((n, n))
        for (a, b), idx in self.p_idx.items():
            p[a, b] = p[b, a] = x[idx]
        for (a, b), idx in self.p2_idx.items():
            p2[a, b] = x[idx]
        for (a, b), idx in self.p3_idx.items():
            p3[a, b] = x[idx]
        if self.v is not None:  # exact P v = 0, P2 v = 0 (the solver's are approximate)
            pi = np.eye(n) - np.outer(self.v, self.v)
            p = pi @ p @ pi
            p2 = p2 @ pi
        return 0.5 * (p + p.T), p2, p3

    def verify(self, x, h, alpha):
        """Margins of every LMI on the full matrices, built here with numpy from the
        formulas (not from the solver's data), after the repair of the slacks: ``S_i`` is
        raised by the smallest multiple of ``I`` that satisfies both vertex inequalities."""
        n = self.n
        p, p2, p3 = self._matrices(x)
        q = _complement(self.v, n)
        margins = {"lyapunov_positive": _eig_margin(p, q)}
        c = np.exp(-2.0 * alpha * h)
        r = np.array([x[j] for j in self.r_idx])
        r = np.maximum(r, 1e-14 * max(r.max(initial=0.0), 1e-300))
        ee = np.zeros((n, 3 * n))
        ee[:, :n] = np.eye(n)
        ev = np.zeros((n, 3 * n))
        ev[:, 2 * n:] = np.eye(n)
        x1 = ee.T @ p @ ev + (ee.T @ p2.T + ev.T @ p3.T) @ self.Gz
        phi = x1 + x1.T + 2.0 * alpha * ee.T @ p @ ee
        worst_a, worst_b, repair = np.inf, np.inf, 0.0
        for i in range(n):
            sup = np.asarray(self.supp[i])
            kk = sup.size
            t = np.array([x[j] for j in self.t_idx[i]]) / c[i]   # T from T~ = c T
            zm = np.zeros((kk, kk))
            for (p1, q1), idx in self.z_idx[i].items():
                zm[p1, q1] = zm[q1, p1] = x[idx]
            gi = np.array([self.Cw[i, cc - 2 * n] if cc >= 2 * n else 0.0 for cc in sup])
            a_i = h[i] * r[i] * np.outer(gi, gi)
            b_i = c[i] * h[i] * np.outer(t, t) / r[i]
            s_i = zm + a_i
            ma, mb = _eig_margin(s_i - a_i), _eig_margin(s_i - b_i)
            worst_a, worst_b = min(worst_a, ma), min(worst_b, mb)
            eta = max(0.0, -ma, -mb)
            if eta > 0:
                eta += 1e-13 * max(float(np.abs(s_i).max()), 1e-300)
            repair = max(repair, eta)
            s_i = s_i + eta * np.eye(kk)
            dvec = np.zeros(kk)
            dvec[sup.tolist().index(n + i)] = 1.0
            phi[np.ix_(sup, sup)] += s_i - c[i] * (np.outer(t, dvec) + np.outer(dvec, t))
        qt = np.zeros((3 * n, q.shape[1] + 2 * n))
        qt[:n, :q.shape[1]] = q
        qt[n:, q.shape[1]:] = np.eye(2 * n)
        margins.update(vertex_tau0=worst_a, vertex_tauh=worst_b, slack_repair=repair,
                       derivative=_eig_margin(-phi, qt))
        ok = (margins["lyapunov_positive"] > 0
              and margins["derivative"] > _VERIFY_RTOL * max(float(np.abs(phi).max()), 1.0))
        return ok, margins, p

    def certify(self, h, alpha):
        status, x = self.sdp.solve(self.values(h, alpha))
        if x is None:
            return False, status, None, None
        ok, margins, p = self.verify(x, h, alpha)
        return ok, status, margins, p


def _add_he_row(mat: _Mat, row: int, vec: np.ndarray, idx: int) -> None:
    """Add ``-He(e_row vec^T) x[idx]`` (the diagonal entry doubled)."""
    cols = np.flatnonzero(vec)
    coef = -vec[cols] * np.where(cols == row, 2.0, 1.0)
    mat.add(np.full(cols.size, row), cols, idx, coef)


def _normalise(loop):
    """Dimensionless data: ``M / m_s``, gain 1, time unit ``1 / (K m_s)``."""
    mats = _distinct_axes(loop)
    ms = max(float(np.abs(np.diag(m)).max()) for m in mats) or 1.0
    t_unit = 1.0 / (loop.gain * ms)
    return [m / ms for m in mats], ms, t_unit


def asynchronous_lmi(loop, tau_max, *, sampling: str = "hub", rate: bool = True,
                     rate_steps: int = 8, _cache=None) -> LMICertificate:
    """Certify every schedule in which vehicle ``i`` surfaces at least every ``tau_max_i``
    (arbitrary offsets and interleavings) by the input-delay LMI (module docstring).

    Parameters
    ----------
    loop : optform.comm.LoopData
        ``M`` per axis and ``K``.
    tau_max : float or (N,) array_like
        ``h_i`` (s), finite.
    sampling : {"hub", "broadcast"}
        What a surfacing samples: the vehicle's own ``(M e)_i`` (hub model, [P] eq 24) or
        its own state, used by the others until its next broadcast (DFJ-type rules).
    rate : bool
        Bisect on the decay rate (``rate_steps`` halvings of ``[0, K lambda_min(M)]``);
        otherwise certify stability (``alpha = 0``) only.

    Returns
    -------
    LMICertificate
        ``verified`` False with the solver's status when the LMI is infeasible or the
        solver fails; ``decay_rate`` is what the returned ``P`` proves.

    Examples
    --------
    A path of 3 (``M = L + I``, diagonal 2, 3, 2): every schedule with intervals up to
    1.2 times the sufficient bound ``1 / (K M_ii)`` is certified:

    >>> import numpy as np
    >>> from optform.comm import LoopData
    >>> from optform.graphs import named
    >>> m = named("path", 3).laplacian() + np.eye(3)
    >>> cert = asynchronous_lmi(LoopData([m], 1.0), 1.2 / np.diag(m), rate=False)
    >>> cert.verified, cert.margins["derivative"] > 0
    (True, True)
    """
    check_choice("sampling", sampling, SAMPLINGS)
    _validate_loop(loop)
    check_bool("rate", rate)
    t0 = time.perf_counter()
    if loop.n > MAX_DENSE_ROWS:  # before the dense copies of M
        return _refused("asynchronous", f"N = {loop.n} is above the LMI size limit "
                        f"({MAX_DENSE_ROWS})", loop.n, None, t0)
    mats, ms, unit = _normalise(loop)
    n = mats[0].shape[0]
    h = _check_box("tau_max", tau_max, n)
    if not np.all(np.isfinite(h)):
        k = int(np.flatnonzero(~np.isfinite(h))[0])
        return _refused("asynchronous", f"tau_max[{k}] = inf: an unbounded interval cannot be "
                        "certified by a sampled-data LMI", n, h, t0)
    hn = h / unit
    probs = []
    for m in mats:
        if m.shape[0] > MAX_DENSE_ROWS:
            return _refused("asynchronous", f"N = {n} is above the LMI size limit "
                            f"({MAX_DENSE_ROWS})", n, h, t0)
        labels = twin_classes([m], extra=(hn,))
        key = (m.tobytes(), sampling, labels.tobytes())
        if _cache is not None and key in _cache:
            probs.append(_cache[key])
        else:
            try:
                prob = _LKF(m, 1.0, labels, sampling, hops=2 if n <= HOPS2_MAX_N else 1)
            except InvalidParameterError as exc:
                return _refused("asynchronous", str(exc), n, h, t0)
            probs.append(prob)
            if _cache is not None:
                _cache[key] = prob
    return _bisect_rate("asynchronous", probs, hn, mats, rate, rate_steps, ms, unit, h, t0,
                        _FORMULATION_ASYNC + f" ({sampling} sampling)")


_FORMULATION_ASYNC = ("input-delay Lyapunov-Krasovskii functional with time-dependent terms "
                      "(Fridman 2010), free-weighting bound, per-vehicle vertex slacks")
_FORMULATION_SYNC = ("common quadratic Lyapunov function for A(s) = I - s K M, s in (0, h] "
                     "(vertex s = h, matrix convexity)")
_FORMULATION_TRIG = ("S-procedure on the rule's quadratic condition, one multiplier per "
                     "vehicle (continuous-time analogue of Heemels, Donkers & Teel 2013)")


def _refused(kind, why, n, h, t0) -> LMICertificate:
    return LMICertificate(kind, False, why, 0.0, (), None if h is None else np.asarray(h),
                          {}, {"rows": 0, "lmis": 0, "variables": 0, "full_rows": 0},
                          time.perf_counter() - t0, 0, "", (why,))


def _bisect_rate(kind, probs, hn, mats, rate, steps, ms, unit, h, t0, formulation):
    """Feasibility at alpha = 0, then bisection on alpha; alpha in the problem's units."""
    solves = 0
    results = []
    for prob in probs:
        ok, status, margins, p = prob.certify(hn, 0.0)
        solves += 1
        if not ok:
            reason = status if margins is None else (
                f"{status}, but the re-check failed (derivative margin "
                f"{margins['derivative']:.3g})")
            size = dict(prob.sdp.size, classes=prob.classes)
            return LMICertificate(kind, False, reason, 0.0, (), np.asarray(h),
                                  margins or {}, size, time.perf_counter() - t0, solves,
                                  formulation, ("infeasible at alpha = 0",))
        best = (0.0, status, margins, p)
        if rate:
            best, n_solves = _bisect_alpha(prob, hn, _lam_min_pos(prob.m), steps, best)
            solves += n_solves
        results.append((prob, best))
    alpha = min(b[0] for _, b in results)
    size = dict(results[0][0].sdp.size, classes=results[0][0].classes)
    margins = {}
    for _, b in results:
        for k, v in b[2].items():
            margins[k] = min(margins.get(k, np.inf), v) if k != "slack_repair" else max(
                margins.get(k, 0.0), v)
    notes = [f"time unit 1/(K max M_ii) = {unit:.6g} s"]
    if any(pr.v is not None for pr, _ in results):
        notes.append("zero pinning: certified for the disagreement (P v = 0, M v = 0)")
    return LMICertificate(kind, True, results[0][1][1], alpha / unit,
                          tuple(b[3] for _, b in results), np.asarray(h), margins, size,
                          time.perf_counter() - t0, solves, formulation, tuple(notes))


# ====================================================================== synchronous
def synchronous_lmi(loop, tau_max, *, rate: bool = True, rate_steps: int = 12) -> LMICertificate:
    """Certify synchronous sampling with every interval in ``(0, tau_max]`` (module
    docstring): one vertex LMI, exactly reduced in the eigenbasis of a symmetric ``M``.

    Examples
    --------
    Ring of 6 with pinning (``lambda_max(L + I) = 5``): certified just below ``2/5``,
    refused just above.

    >>> import numpy as np
    >>> from optform.comm import LoopData
    >>> from optform.graphs import named
    >>> loop = LoopData([named("ring", 6).laplacian() + np.eye(6)], 1.0)
    >>> synchronous_lmi(loop, 0.399, rate=False).verified, synchronous_lmi(loop, 0.401).verified
    (True, False)
    """
    _validate_loop(loop)
    check_bool("rate", rate)
    t0 = time.perf_counter()
    if loop.n > MAX_DENSE_ROWS:  # before the dense copies of M
        return _refused("synchronous", f"N = {loop.n} is above the LMI size limit "
                        f"({MAX_DENSE_ROWS})", loop.n, None, t0)
    mats, ms, unit = _normalise(loop)
    n = mats[0].shape[0]
    h = float(np.max(_check_box("tau_max", tau_max, n)))
    if not math.isfinite(h):
        return _refused("synchronous", "tau_max = inf cannot be certified", n, None, t0)
    hn = h / unit
    results = []
    solves = 0
    size = {"rows": 0, "lmis": 0, "variables": 0, "full_rows": n, "classes": 0}
    status = "optimal"
    for m in mats:
        v = _kernel(m)
        q = _complement(v, n)
        sym = np.allclose(m, m.T, atol=1e-12 * max(np.abs(m).max(), 1e-300))
        if sym:
            # exact reduction: P = U diag(p) U^T, each mode its own 1x1 LMI; the largest
            # rate of mode lambda is (1 - (1 - s lambda)^2) / (2 s), minimised over s in (0, h]
            lam, u = np.linalg.eigh(m)
            keep = np.abs(lam) > 1e-9 * max(np.abs(lam).max(), 1e-300)
            lam, u = lam[keep], u[:, keep]
            if np.any(lam * hn >= 2.0) or np.any(lam <= 0):
                results.append((False, "infeasible", None, 0.0))
                continue
            a_lam = (1.0 - (1.0 - hn * lam) ** 2) / (2.0 * hn) if rate else 0.0 * lam
            alpha = float(np.min(a_lam)) if rate else 0.0
            alpha = max(alpha * (1.0 - 1e-6), 0.0)  # a strict margin for the re-check
            p = u @ u.T if v is not None else np.eye(n)
            size["lmis"] += int(lam.size)
            size["rows"] = max(size["rows"], 1)
            ok, margins = _sync_verify(m, p, q, hn, alpha)
            results.append((ok, "optimal (closed-form in the eigenbasis)", margins, alpha, p))
            continue
        prob = _SyncSDP(m, v)
        solves += 1
        ok, st, margins, p = prob.certify(hn, 0.0)
        size.update(prob.sdp.size)
        if not ok:
            results.append((False, st, margins, 0.0))
            continue
        best = (0.0, st, margins, p)
        if rate:
            best, n_solves = _bisect_alpha(prob, hn, _lam_min_pos(m), rate_steps, best)
            solves += n_solves
        results.append((True, best[1], best[2], best[0], best[3]))
    if not all(r[0] for r in results):
        bad = next(r for r in results if not r[0])
        return LMICertificate("synchronous", False, bad[1], 0.0, (), np.full(n, h),
                              bad[2] or {}, size, time.perf_counter() - t0, solves,
                              _FORMULATION_SYNC, ())
    margins = {}
    for r in results:
        for k, val in r[2].items():
            margins[k] = min(margins.get(k, np.inf), val)
    status = results[0][1]
    return LMICertificate("synchronous", True, status, min(r[3] for r in results) / unit,
                          tuple(r[4] for r in results), np.full(n, h), margins, size,
                          time.perf_counter() - t0, solves, _FORMULATION_SYNC,
                          (f"time unit 1/(K max M_ii) = {unit:.6g} s",))


def _sync_verify(m, p, q, hn, alpha):
    n = m.shape[0]
    a = np.eye(n) - hn * m
    lhs = (1.0 - 2.0 * alpha * hn) * p - a.T @ p @ a
    margins = {"lyapunov_positive": _eig_margin(p, q), "derivative": _eig_margin(lhs, q)}
    ok = margins["lyapunov_positive"] > 0 and margins["derivative"] > _VERIFY_RTOL * max(
        float(np.abs(lhs).max()), 1.0)
    return ok, margins


class _SyncSDP:
    """``(1 - 2 alpha h) P - A^T P A >= eps Nrm`` on ``v^perp`` (non-symmetric ``M``)."""

    def __init__(self, m, v):
        n = m.shape[0]
        self.m, self.v = m, v
        self.q = _complement(v, n)
        q = self.q
        k = q.shape[1]
        labels = np.arange(k)
        vars_ = _Vars(labels)
        self.p_idx = {(a, b): vars_.get("P", (a, b), ("e", "e"), symmetric=(0, 1))
                      for a in range(k) for b in range(a, k)}
        sdp = _SDP(vars_.n, ["h", "h2", "ah"])
        coords = [("e", a) for a in range(k)]
        pm = _Mat(coords, labels)
        for (a, b), idx in self.p_idx.items():
            pm.add(a, b, idx, 1.0)
        pm.add(np.arange(k), np.arange(k), -1, -1.0)
        sdp.psd(pm)
        # reduced B = Q^T M Q (Q^T M v = 0 since M v = 0): A = I - h B
        bm = q.T @ m @ q
        self.bm = bm
        lm = _Mat(coords, labels)
        # (1 - 2 alpha h) P - (I - hB)^T P (I - hB) = h (B^T P + P B) - h^2 B^T P B - 2 alpha h P
        for (a, b), idx in self.p_idx.items():
            e = np.zeros((k, k))
            e[a, b] = e[b, a] = 1.0
            he = bm.T @ e + e @ bm
            bpb = bm.T @ e @ bm
            ii, jj = np.nonzero(np.triu(np.abs(he) > 0))
            lm.add(ii, jj, idx, he[ii, jj], param="h")
            ii, jj = np.nonzero(np.triu(np.abs(bpb) > 0))
            lm.add(ii, jj, idx, -bpb[ii, jj], param="h2")
            ii, jj = np.nonzero(np.triu(e))
            lm.add(ii, jj, idx, -2.0 * e[ii, jj], param="ah")
        lm.add(np.arange(k), np.arange(k), -1, -_EPS)
        sdp.psd(lm)
        self.sdp = sdp.compile()
        self.k = k

    def certify(self, hn, alpha):
        status, x = self.sdp.solve({"h": hn, "h2": hn * hn, "ah": alpha * hn})
        if x is None:
            return False, status, None, None
        k = self.k
        pr = np.zeros((k, k))
        for (a, b), idx in self.p_idx.items():
            pr[a, b] = pr[b, a] = x[idx]
        p = self.q @ pr @ self.q.T
        ok, margins = _sync_verify(self.m, p, self.q, hn, alpha)
        return ok, status, margins, p


# ====================================================================== trigger
class _Trigger:
    """``-(V' + 2 alpha V - sum lambda_i q_i) - eps Xi >= 0`` on ``(e, w)``."""

    def __init__(self, m, labels, feedback: str, q: np.ndarray):
        n = m.shape[0]
        self.n, self.m, self.q = n, m, q
        self.v = _kernel(m)
        self.nrm = _normaliser(m, self.v)
        self.f = m if feedback == "state" else np.eye(n)
        self.pattern = _two_hop(m)
        vars_ = _Vars(labels)
        labels = np.asarray(labels)
        self.p_idx = {}
        for a in range(n):
            for b in range(a, n):
                if self.pattern[a, b]:
                    self.p_idx[(a, b)] = vars_.get("P", (a, b), ("e", "e"), symmetric=(0, 1))
        self.l_idx = [vars_.get("l", (i,)) for i in range(n)]
        sdp = _SDP(vars_.n, ["alpha"])
        pm = _Mat([("e", a) for a in range(n)], labels)
        for (a, b), idx in self.p_idx.items():
            pm.add(a, b, idx, 1.0)
        rr, cc = np.nonzero(np.triu(self.nrm))
        pm.add(rr, cc, -1, -self.nrm[rr, cc])
        sdp.psd(pm)
        if self.v is not None:
            rows, cols, vals = [], [], []
            for (a, b), idx in self.p_idx.items():
                rows.append(a)
                cols.append(idx)
                vals.append(self.v[b])
                if a != b:
                    rows.append(b)
                    cols.append(idx)
                    vals.append(self.v[a])
            sdp.eq.append((sp.csr_array((vals, (rows, cols)), shape=(n, vars_.n)), np.zeros(n)))
        sdp.nonneg.extend(sorted(set(self.l_idx)))
        coords = [("e", a) for a in range(n)] + [("w", a) for a in range(n)]
        big = _Mat(coords, labels)
        # e' = -K (M e + F w), K = 1 (normalised): G = [-M, -F]
        self.G = np.hstack([-m, -self.f])
        for (a, b), idx in self.p_idx.items():
            _add_he_pg(big, a, b, idx, self.G)
            big.add(a, b, idx, -2.0, param="alpha")
        for i in range(n):
            qt = self._qtilde(i)
            ii, jj = np.nonzero(np.triu(np.abs(qt) > 0))
            big.add(ii, jj, self.l_idx[i], qt[ii, jj])
        xi = np.zeros((2 * n, 2 * n))
        xi[:n, :n] = self.nrm
        xi[n:, n:] = np.eye(n)
        rr, cc = np.nonzero(np.triu(xi))
        big.add(rr, cc, -1, -_EPS * xi[rr, cc])
        sdp.psd(big)
        self.sdp = sdp.compile()
        self.classes = int(labels.max() + 1)

    def _qtilde(self, i):
        n = self.n
        zz, zw, ww = self.q[i]
        mi = self.m[i]
        out = np.zeros((2 * n, 2 * n))
        out[:n, :n] = zz * np.outer(mi, mi)
        out[:n, n + i] += zw * mi
        out[n + i, :n] += zw * mi
        out[n + i, n + i] += ww
        return out

    def certify(self, hn, alpha):
        status, x = self.sdp.solve({"alpha": alpha})
        if x is None:
            return False, status, None, None
        n = self.n
        p = np.zeros((n, n))
        for (a, b), idx in self.p_idx.items():
            p[a, b] = p[b, a] = x[idx]
        if self.v is not None:
            pi = np.eye(n) - np.outer(self.v, self.v)
            p = pi @ p @ pi
        lam = np.maximum(np.array([x[j] for j in self.l_idx]), 0.0)
        phi = np.zeros((2 * n, 2 * n))
        phi[:n] += p @ self.G
        phi[:, :n] += self.G.T @ p
        phi[:n, :n] += 2.0 * alpha * p
        for i in range(n):
            phi -= lam[i] * self._qtilde(i)
        q = _complement(self.v, n)
        qt = np.zeros((2 * n, q.shape[1] + n))
        qt[:n, :q.shape[1]] = q
        qt[n:, q.shape[1]:] = np.eye(n)
        margins = {"lyapunov_positive": _eig_margin(p, q), "derivative": _eig_margin(-phi, qt),
                   "multipliers": float(lam.min())}
        ok = margins["lyapunov_positive"] > 0 and margins["derivative"] > _VERIFY_RTOL * max(
            float(np.abs(phi).max()), 1.0)
        return ok, status, margins, p


def trigger_lmi(loop, condition, *, rate: bool = True, rate_steps: int = 10) -> LMICertificate:
    """Decay rate of ``V = e^T P e`` for a rule that keeps its quadratic condition
    (:meth:`optform.comm.TriggerRule.quadratic_condition`) at all times (module docstring).

    Parameters
    ----------
    loop : optform.comm.LoopData
    condition : QuadraticCondition
        ``feedback`` ("state": ``e' = -K M (e + w)``; "correction": ``e' = -K (M e + w)``)
        and ``q (N, 3)``: ``q_zz z_i^2 + 2 q_zw z_i w_i + q_ww w_i^2 <= 0``.

    Examples
    --------
    The hub rule's condition on a path of 4 (consensus): a positive rate.

    >>> from optform.comm import HubPromise, LoopData
    >>> from optform.graphs import named
    >>> loop = LoopData([named("path", 4).laplacian()], 1.0)
    >>> cert = trigger_lmi(loop, HubPromise(sigma=0.5).quadratic_condition(loop))
    >>> cert.verified and cert.decay_rate > 0
    True
    """
    _validate_loop(loop)
    check_bool("rate", rate)
    t0 = time.perf_counter()
    if loop.n > MAX_DENSE_ROWS:  # before the dense copies of M
        return _refused("trigger", f"N = {loop.n} is above the LMI size limit", loop.n, None,
                        t0)
    mats, ms, unit = _normalise(loop)
    n = mats[0].shape[0]
    q = np.asarray(condition.q, dtype=float)
    if q.shape != (n, 3):
        raise ShapeMismatchError(f"condition.q has shape {q.shape}: expected ({n}, 3)")
    # q is homogeneous in (z, w) except for the scale of w relative to z: both scale with M
    if condition.feedback == "state":
        # w is a state error (units of e) while z = M e: normalising M by m_s scales z
        q = q * np.array([ms * ms, ms, 1.0])
    probs = []
    for m in mats:
        if m.shape[0] > MAX_DENSE_ROWS:
            return _refused("trigger", f"N = {n} is above the LMI size limit", n, None, t0)
        labels = twin_classes([m], extra=(q[:, 0], q[:, 1], q[:, 2]))
        try:
            probs.append(_Trigger(m, labels, condition.feedback, q))
        except InvalidParameterError as exc:
            return _refused("trigger", str(exc), n, None, t0)
    return _bisect_rate("trigger", probs, np.ones(n), mats, rate, rate_steps, ms, unit, None,
                        t0, _FORMULATION_TRIG)


# ====================================================================== largest box
def max_tau_lmi(loop, *, kind: str = "asynchronous", sampling: str = "hub", shape=None,
                rel_tol: float = 2e-3, rate: bool = True) -> TauMaxCertificate:
    """The largest certified interval bound, by bisection on the scale of a box.

    Parameters
    ----------
    loop : optform.comm.LoopData
    kind : {"asynchronous", "synchronous"}
        Individual periods with arbitrary offsets and interleavings (box
        ``h_i = scale * shape_i``), or a common period.
    shape : (N,) array_like, optional
        Shape of the asynchronous box; default ``1 / (K M_ii)`` (the sufficient bound),
        so that ``scale`` is the ratio to it.
    rel_tol : float
        Bisection stops when the bracket is below ``rel_tol`` (relative).

    Returns
    -------
    TauMaxCertificate

    Examples
    --------
    >>> import numpy as np
    >>> from optform.comm import LoopData
    >>> from optform.graphs import named
    >>> loop = LoopData([named("ring", 6).laplacian() + np.eye(6)], 1.0)
    >>> res = max_tau_lmi(loop, kind="synchronous", rate=False)
    >>> round(float(res.tau_max[0]), 2), round(res.ratio_sufficient, 2)   # 2/5 and 3 * 2/5
    (0.4, 1.2)
    """
    check_choice("kind", kind, ("asynchronous", "synchronous"))
    _validate_loop(loop)
    rel_tol = check_positive("rel_tol", rel_tol)
    if not MIN_REL_TOL <= rel_tol < 1:  # the bisection halves the bracket until it is below
        # rel_tol * hi: below float64's resolution it would never end
        raise InvalidParameterError(f"rel_tol={rel_tol!r} is invalid: expected a relative "
                                    f"tolerance in [{MIN_REL_TOL:g}, 1)")
    check_bool("rate", rate)
    if loop.n > MAX_DENSE_ROWS:  # before the dense copies of M
        n = loop.n
        cert = _refused(kind, f"N = {n} is above the LMI size limit ({MAX_DENSE_ROWS})", n,
                        None, time.perf_counter())
        return TauMaxCertificate(kind, np.zeros(n), 0.0, 0.0, 0.0, float("nan"), cert, [])
    mats = _distinct_axes(loop)
    n = mats[0].shape[0]
    diag = np.max([np.abs(np.diag(m)) for m in mats], axis=0)
    gain = loop.gain
    exact = min(_exact_common_period(m, gain) for m in mats)
    if kind == "synchronous":
        shape_v = np.full(n, 1.0 / (gain * diag.max()))
    else:
        shape_v = (1.0 / (gain * diag)) if shape is None else _check_box("shape", shape, n)
    # synchronous sampling at min_i h_i is admissible: h_i <= exact for the smallest
    hi = exact / float(shape_v.min()) if math.isfinite(exact) else 4.0
    lo = 0.0
    cache: dict = {}
    history = []

    def test(s):
        if kind == "synchronous":
            c = synchronous_lmi(loop, s * shape_v, rate=False)
        else:
            c = asynchronous_lmi(loop, s * shape_v, sampling=sampling, rate=False, _cache=cache)
        history.append((s, c.verified))
        return c.verified

    # the sufficient bound first (it is usually certified), then bisection
    for s0 in (1.0, 0.5, 0.25):
        if s0 < hi and test(s0 * (1 - 1e-9)):
            lo = s0 * (1 - 1e-9)
            break
    while hi - lo > rel_tol * max(hi, 1e-12):
        mid = 0.5 * (lo + hi)
        if test(mid):
            lo = mid
        else:
            hi = mid
    if lo <= 0:
        cert = _refused(kind, "no box was certified", n, shape_v * 0, time.perf_counter())
        return TauMaxCertificate(kind, np.zeros(n), 0.0, 0.0, 0.0, exact, cert, history)
    box = lo * shape_v
    if kind == "synchronous":
        cert = synchronous_lmi(loop, box, rate=rate)
    else:
        cert = asynchronous_lmi(loop, box, sampling=sampling, rate=rate, _cache=cache)
    # beyond the sufficient bound by this factor: per vehicle for a box, against the
    # common period 1/(K max_i M_ii) that the bound allows for synchronous sampling
    ratio_suff = (float(np.min(box * gain * diag)) if kind == "asynchronous"
                  else float(box[0] * gain * diag.max()))
    ratio_exact = float(np.min(box) / exact) if math.isfinite(exact) and exact > 0 else 0.0
    return TauMaxCertificate(kind, box, float(lo), ratio_suff, ratio_exact, exact, cert, history)


def _validate_loop(loop):
    from ..comm import LoopData

    if not isinstance(loop, LoopData):
        raise InvalidParameterError(f"loop={describe(loop)} is invalid: expected an "
                                    "optform.comm.LoopData")
    return loop
