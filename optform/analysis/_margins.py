"""Spectral stability margins of a formation law on a topology (docs/corrections.md, C9 and D6).

For ``e' = -K M e`` with (nonzero) eigenvalues ``lambda = |lambda| e^{i phi}``,
``Re lambda > 0``, the margins follow mode by mode (``M`` is triangularised by
its Schur form, so they are exact for any ``M``, normal or not, diagonalisable
or not):

* common sampling period (zero-order hold, ``e_{k+1} = (I - tau K M) e_k``):
  ``|1 - tau K lambda| < 1``  <=>  ``tau < 2 Re(lambda) / (K |lambda|^2)``, so
  ``tau* = min_lambda 2 Re(lambda) / (K |lambda|^2)``; ``= 2 / (K lambda_max)`` for
  real spectra;
* uniform delay ``e'(t) = -K M e(t - d)``: the mode ``z' = -K lambda z(t - d)`` first
  has a root on the imaginary axis at ``d = (pi/2 - |phi|) / (K |lambda|)``, so
  ``d* = min_lambda (pi/2 - |arg lambda|) / (K |lambda|)``; ``= pi / (2 K lambda_max)``
  for real spectra;
* continuous convergence rate of the slowest mode: ``K min Re(lambda)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._results import ResultRecord
from .._validation import check_bool, check_choice, check_positive
from ..graphs import SPARSE_THRESHOLD, algebraic_connectivity, sparse_bottom_pair
from ._closed_loop import ClosedLoop, closed_loop

__all__ = ["Margins", "margins", "sampling_period_limit", "delay_limit"]


def sampling_period_limit(eigenvalues, gain: float) -> float:
    """``tau* = min 2 Re(lambda) / (K |lambda|^2)`` over the given (nonzero) eigenvalues.

    Parameters
    ----------
    eigenvalues : array_like of complex
        Nonzero eigenvalues of ``M`` (the zero consensus mode removed).
    gain : float
        ``K > 0``.

    Returns
    -------
    float
        The supremum of common periods ``tau`` with ``|1 - tau K lambda| < 1`` for every
        eigenvalue; ``0.0`` if some ``Re(lambda) <= 0`` (unstable even continuously).

    Examples
    --------
    >>> sampling_period_limit([1.0, 4.0], gain=0.5)   # 2 / (0.5 * 4)
    1.0
    """
    w = np.asarray(eigenvalues, dtype=complex)
    if w.size == 0:
        return float("inf")
    if np.any(w.real <= 0):
        return 0.0
    return float(np.min(2 * w.real / (gain * np.abs(w) ** 2)))


def delay_limit(eigenvalues, gain: float) -> float:
    """``d* = min (pi/2 - |arg lambda|) / (K |lambda|)``: the uniform-delay margin.

    Examples
    --------
    >>> round(delay_limit([2.0], gain=1.0), 6)   # pi / 4
    0.785398
    """
    w = np.asarray(eigenvalues, dtype=complex)
    if w.size == 0:
        return float("inf")
    if np.any(w.real <= 0):
        return 0.0
    return float(np.min((np.pi / 2 - np.abs(np.angle(w))) / (gain * np.abs(w))))


@dataclass(frozen=True)
class Margins(ResultRecord):
    """Stability margins of ``e' = -K M e`` (one law on one topology).

    Follows the result protocol of :mod:`optform._results` (``to_dict``, ``summary``,
    ``plot``, ``save``/``load``).

    Attributes
    ----------
    law : str
        The law's name (``FormationLaw.name``).
    gain : float
        ``K``.
    n : int
    directed : bool
    real_spectrum : bool
        The law gives a symmetric form, ``M = diag(t) S diag(t)^-1`` (undirected graph;
        weighted law with ``c > 0``): the closed forms ``2/(K lambda_max)``,
        ``pi/(2 K lambda_max)`` hold.
    normal : bool
        ``M`` is normal, so ``|e(t)|`` never exceeds its spectral bound (transient gain 1).
    unpinned : bool
        Zero pinning: the zero eigenvalue (consensus, or a scaled formation for the
        weighted law) is excluded from every margin.
    lambda_2 : float
        Algebraic connectivity of the graph Laplacian ``L`` ([P] 2.1; smallest nonzero
        real part for digraphs).
    lambda_min : float
        Smallest real part of the nonzero spectrum of ``M`` (``L + A0``, ``P + A0``, ...).
    lambda_max : float
        Largest modulus of the spectrum of ``M``.
    convergence_rate : float
        ``K lambda_min``: asymptotic exponential rate (1/s) of ``|e|`` in continuous time.
    max_sampling_period : float
        ``tau*`` (s): a common zero-order-hold period is stable iff ``tau < tau*``.
    delay_margin : float
        ``d*`` (s): a uniform delay is stable iff ``d < d*``.
    condition_number : float or None
        ``kappa(R)`` for the laws that use ``R = diag(c)`` (worst axis), else None.
    notes : tuple of str
        What each number assumes.
    check : MarginCheck or None
        The simulation check (``check=True``).
    """

    law: str
    gain: float
    n: int
    directed: bool
    real_spectrum: bool
    normal: bool
    unpinned: bool
    lambda_2: float
    lambda_min: float
    lambda_max: float
    convergence_rate: float
    max_sampling_period: float
    delay_margin: float
    condition_number: float | None
    notes: tuple = field(default=())
    check: object = field(default=None, repr=False)

    NESTED = {"check": "optform.analysis._check:MarginCheck"}
    _TYPES = {"law": str, "gain": float, "n": int, "directed": bool, "real_spectrum": bool,
              "normal": bool, "unpinned": bool, "lambda_2": float, "lambda_min": float,
              "lambda_max": float, "convergence_rate": float, "max_sampling_period": float,
              "delay_margin": float, "condition_number": (float, type(None))}

    # -- result protocol --------------------------------------------------------------
    def _record(self) -> dict:
        return {**{k: getattr(self, k) for k in self._TYPES}, "notes": list(self.notes),
                "check": self.check}

    def summary(self) -> dict:
        """The numbers (without the notes); ``check_agrees`` is None without a check."""
        return {**{k: getattr(self, k) for k in self._TYPES},
                "check_agrees": None if self.check is None else bool(self.check.agrees)}

    @classmethod
    def _from_record(cls, record: dict, reader) -> Margins:
        """Rebuild, checking the types and the identities between the numbers:
        ``convergence_rate = K lambda_min`` and, for a real spectrum, ``tau*`` and ``d*``
        from ``lambda_min``, ``lambda_max`` (:func:`sampling_period_limit`,
        :func:`delay_limit`)."""
        from ._check import MarginCheck

        vals = {k: reader.field(record, k, t) for k, t in cls._TYPES.items()}
        notes = reader.field(record, "notes", list)
        if not all(isinstance(x, str) for x in notes):
            raise reader.error("data.notes must be a list of strings")
        check = reader.field(record, "check", (MarginCheck, type(None)))
        g = vals["gain"]
        if not (g > 0 and np.isfinite(g)) or vals["n"] < 1:
            raise reader.error(f"gain={g!r}, n={vals['n']!r}: expected K > 0 and n >= 1")
        expect = {"convergence_rate": g * vals["lambda_min"]}
        if vals["real_spectrum"]:
            w = [vals["lambda_min"], vals["lambda_max"]]
            expect |= {"max_sampling_period": sampling_period_limit(w, g),
                       "delay_margin": delay_limit(w, g)}
        for k, v in expect.items():
            if not np.isclose(vals[k], v, rtol=1e-9, atol=0.0) and not vals[k] == v:
                raise reader.error(f"{k} = {vals[k]!r} but the stored spectrum gives {v!r}: "
                                   "the numbers were edited")
        return cls(**vals, notes=tuple(notes), check=check)

    def plot(self, ax=None, gains=None, marks=None, **kwargs):
        """The margins against the gain, from the stored numbers alone (no eigen-solve).

        ``tau*`` and ``d*`` are spectral quantities over ``K``, so ``tau*(K') = tau* K / K'``
        exactly; the region below ``tau*`` (common periods that are stable) is shaded,
        the stored gain is marked, and so are the simulation checks when present.

        Parameters
        ----------
        ax : matplotlib Axes, optional
        gains : (G,) array_like, optional
            Gains of the curves (default ``K/10 .. 10 K``).
        marks : dict, optional
            ``{label: gain}`` drawn as vertical lines (e.g. the largest stable gain of
            individual periods).

        Returns
        -------
        matplotlib Axes
        """
        from ..plot._plots import plot_margins

        return plot_margins(self, ax=ax, gains=gains, marks=marks, **kwargs)


def _closed_form(loop: ClosedLoop):
    """``(family, eig M, eig L)`` in closed form, or None: a law with
    ``shares_laplacian_spectrum`` (``eig M = eig(L + A0)``) and uniform pinning ``A0 = a I``
    (``eig M = eig L + a``, the zero mode dropped when unpinned) on a graph of a named
    family (:func:`optform.graphs._spectrum.family_spectrum`)."""
    from ..graphs._spectrum import family_spectrum

    a0 = loop.pinning
    if not loop.law.shares_laplacian_spectrum or loop.topology.directed \
            or not np.all(a0 == a0[0]):
        return None
    fam = family_spectrum(loop.topology)
    if fam is None:
        return None
    name, lam = fam
    w = lam[1:] if loop.unpinned else lam + a0[0]
    return name, w, lam


def _spectrum(loop: ClosedLoop, method: str, closed=None):
    """Per-axis (lambda_min, lambda_max, tau*, d*) reduced to the worst axis, and
    lambda_2 of L when the symmetric solve gives it (else NaN); from ``closed``
    (:func:`_closed_form`) when given."""
    if closed is not None:
        _, w, lam = closed
        ends = np.array([w[0], w[-1]])
        return (float(w[0]), float(w[-1]), sampling_period_limit(ends, 1.0),
                delay_limit(ends, 1.0), float(lam[1]) if lam.size > 1 else 0.0)
    lmin, lmax, taus, delays, lam2 = np.inf, 0.0, np.inf, np.inf, float("nan")
    for axis in range(loop.axes):
        if loop.symmetric_form(axis) is not None:
            lo, hi, lam2 = loop.extremes(axis, method)
            w = np.array([lo, hi])
        else:
            w = loop.eigenvalues(axis)
            lo, hi = float(np.min(w.real)), float(np.max(np.abs(w)))
        lmin, lmax = min(lmin, lo), max(lmax, hi)
        taus = min(taus, sampling_period_limit(w, 1.0))
        delays = min(delays, delay_limit(w, 1.0))
    return lmin, lmax, taus, delays, lam2


def _eigen_guard(loop: ClosedLoop, method: str, allow_large: bool):
    """The closed-form spectrum where it replaces an iterative (or oversized dense)
    solve; otherwise refuse the sparse solve above ``EIGEN_LIMIT`` vehicles unless
    ``allow_large`` (:class:`~optform.errors.SizeLimitError` naming the size, the limit and
    the override)."""
    from ..sim._guards import EIGEN_LIMIT, check_size
    from ._closed_loop import DENSE_LIMIT

    if not isinstance(allow_large, bool | np.bool_):
        from ..errors import InvalidParameterError

        raise InvalidParameterError(
            f"allow_large={allow_large!r} is invalid: expected True or False")
    n = loop.n
    sparse = method == "sparse" or (method == "auto" and n > SPARSE_THRESHOLD)
    if not (sparse or n > DENSE_LIMIT):
        return None
    closed = _closed_form(loop)
    if closed is None and sparse:
        check_size("vehicles", n, EIGEN_LIMIT, "vehicles",
                   f"margins of N = {n} vehicles on topology {loop.topology.name!r} need a "
                   "sparse (ARPACK) eigen-solve, which can take minutes at this size on graphs "
                   "whose spectrum clusters (no closed form: not a ring, path, complete graph, "
                   "star or grid with uniform pinning)", bool(allow_large))
    return closed


def margins(topology, gain=1.0, pinning=None, law="displacement", formation=None,
            check=False, method="auto", rng=None, allow_large=False) -> Margins:
    """Stability margins of a formation law on a topology ([P] 2.1, 4.2; docs/corrections.md, C9
    and D6).

    Parameters
    ----------
    topology : Topology, networkx graph or (N, N) adjacency matrix
        Coerced by :func:`optform.graphs.as_topology`.
    gain : float
        ``K > 0`` ([P] eq 21).
    pinning : float or (N,) array_like, optional
        ``a0``; default ones (displacement, transformed) or zeros (weighted). With
        all zeros the zero eigenvalue is excluded from the margins.
    law : {"displacement", "transformed", "weighted"} or FormationLaw
        A law name, or a law object (a user's own :class:`~optform.formation.FormationLaw`
        subclass works: the margins only use its matrices and symmetric form).
    formation : Formation or (N,) / (N, d) array_like, optional
        Needed by the laws that use ``c = x_f / |x_f|``.
    check : bool
        Simulate at 0.98x and 1.02x of ``tau*`` (engine, :func:`optform.simulate`) and
        of ``d*`` (method-of-steps integrator) and record whether the simulation agrees
        (:class:`MarginCheck`; a disagreement also warns).
    method : {"auto", "dense", "sparse"}
        Eigensolver for real spectra: dense ``eigh`` or ARPACK shift-invert
        (``auto``: sparse above 1500 vehicles). Complex spectra are always dense.
    rng : Generator, int or None
        Initial conditions of the check.
    allow_large : bool
        Run the sparse eigen-solve above ``EIGEN_LIMIT`` vehicles
        (:mod:`optform.sim._guards`; default False: refuse). Graphs of a named family
        (ring, path, complete, star, grid: :func:`optform.graphs._spectrum.family_spectrum`)
        with a law that shares the Laplacian's spectrum and uniform pinning never need it:
        their spectrum is known in closed form and used wherever the sparse solver (or a
        dense one beyond its size limit) would run.

    Returns
    -------
    Margins

    Raises
    ------
    SizeLimitError
        More than ``EIGEN_LIMIT`` vehicles, no closed form and ``allow_large`` not set.
    InvalidParameterError
        ``gain`` not a positive finite number.
    ShapeMismatchError
        ``pinning`` or ``formation`` of the wrong length.
    DisconnectedGraphError
        No directed spanning tree (or a component without a pinned vehicle).
    SingularFormationError
        A zero formation coordinate under ``law="transformed"``.

    Examples
    --------
    Ring of 4 with pinning ones: ``eig(L + I) = {1, 3, 3, 5}``, so
    ``tau* = 2 / (K 5)`` and ``d* = pi / (2 K 5)``:

    >>> from optform.graphs import ring
    >>> m = margins(ring(4), gain=0.5)
    >>> round(m.lambda_max, 12), round(m.max_sampling_period, 12)
    (5.0, 0.8)
    >>> round(m.delay_margin, 6), round(m.convergence_rate, 12)
    (0.628319, 0.5)
    """
    gain = check_positive("gain", gain)
    check_choice("method", method, ("auto", "dense", "sparse"))
    check_bool("check", check)
    loop = closed_loop(topology, law, formation, pinning)
    topology = loop.topology
    closed = _eigen_guard(loop, method, allow_large)
    lmin, lmax, taus, delays, lam2 = _spectrum(loop, method, closed)
    if not np.isfinite(lam2):
        sparse = method == "sparse" or (method == "auto" and topology.n > SPARSE_THRESHOLD)
        if sparse and not topology.directed and topology.n >= 4:
            lam2 = float(max(sparse_bottom_pair(topology.laplacian(sparse=True))[1], 0.0))
        else:
            lam2 = algebraic_connectivity(topology, method=method)
    real = loop.symmetric
    normal = loop.normal
    notes = []
    kind = "directed" if topology.directed else "undirected"
    notes.append(
        f"{kind} graph; closed loop e' = -K M e with M = {loop.law.equation}")
    if loop.unpinned:
        notes.append(f"zero pinning: the zero eigenvalue ({loop.law.zero_mode}) is excluded; "
                     "the margins are for the error relative to it")
    if real:
        notes.append("real spectrum: tau* = 2/(K lambda_max), d* = pi/(2 K lambda_max) exactly")
    else:
        notes.append("complex spectrum: tau* = min 2 Re(l)/(K |l|^2), "
                     "d* = min (pi/2 - |arg l|)/(K |l|) over eigenvalues l (exact, dense)")
    if normal:
        notes.append("normal closed loop: |e(t)| <= |e(0)| exp(-rate t), no transient growth")
    else:
        extra = (f"; transient gain up to kappa(R) = {loop.condition_number:.3g}"
                 if loop.condition_number is not None else "")
        notes.append("non-normal closed loop: the rate is asymptotic, |e| can grow "
                     "transiently" + extra)
    if topology.directed and not loop.unpinned:
        notes.append("directed graph: stability needs every vehicle reached by a pinned one "
                     "(checked); lambda_2 is the smallest nonzero Re eig of L")
    notes.append("lambda_2 is the graph's algebraic connectivity; lambda_min, lambda_max and "
                 "the margins are of M (with pinning)")
    if closed is not None:
        notes.append(f"spectrum in closed form: the graph is a {closed[0]} (eig M = eig L + a0, "
                     "exact at any N; no eigen-solve)")
    result = Margins(
        law=loop.law.name, gain=gain, n=topology.n, directed=topology.directed,
        real_spectrum=bool(real), normal=bool(normal), unpinned=loop.unpinned,
        lambda_2=float(lam2), lambda_min=float(lmin), lambda_max=float(lmax),
        convergence_rate=float(gain * lmin), max_sampling_period=float(taus / gain),
        delay_margin=float(delays / gain), condition_number=loop.condition_number,
        notes=tuple(notes))
    if check:
        from ._check import check_margins

        report = check_margins(result, loop, formation, rng=rng)
        notes.append(report.table())
        result = Margins(**{**{k: getattr(result, k) for k in result.__dataclass_fields__},
                            "notes": tuple(notes), "check": report})
    return result
