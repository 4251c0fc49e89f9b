"""Pareto fronts of (surfacings, error) points and the saving between two fronts.

Pure functions on numbers, no simulation: :func:`pareto_front` keeps the points no
other point dominates, :class:`Front` is the staircase they span, and
:func:`front_saving` compares two staircases over the error range both cover.

A point ``(s, e)`` costs ``s`` surfacings and reaches the error ``e``; fewer is better
on both. ``q`` dominates ``p`` when ``s_q <= s_p`` and ``e_q <= e_p`` with one of them
strict. The front's value at an error level ``e`` is the fewest surfacings of a point
whose error is at most ``e``,

    S(e) = min { s_p : e_p <= e },

a non-increasing step function, right-continuous, that drops at the error of every
front point. It is defined from the front's smallest error ``lo`` up; above its largest
error ``hi`` (that of its cheapest point) it is flat only because nothing cheaper was
tried, so the range a front *covers* is ``[lo, hi]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Front", "pareto_front", "front_saving", "weighted_median"]


def pareto_front(points) -> list[int]:
    """Indices of the non-dominated points, by increasing error.

    Parameters
    ----------
    points : sequence of (surfacings, error)
        Points with a finite error (others are never on the front).

    Returns
    -------
    list of int
        Indices into ``points``; the errors increase and the surfacings strictly
        decrease along the list. Of identical points the first is kept.

    Examples
    --------
    >>> pareto_front([(10, 0.5), (20, 0.1), (15, 0.6), (20, 0.1), (5, 1.0)])
    [1, 0, 4]
    """
    order = sorted((k for k, (s, e) in enumerate(points) if math.isfinite(float(e))),
                   key=lambda k: (float(points[k][1]), float(points[k][0]), k))
    keep, best = [], math.inf
    for k in order:
        s = float(points[k][0])
        if s < best:
            keep.append(k)
            best = s
    return keep


@dataclass(frozen=True)
class Front:
    """The Pareto front of one family of schemes.

    Attributes
    ----------
    family : str
        The rule's name (``"hub"``), the schedule family's label, or ``"best schedule"``
        for the front of every schedule point pooled.
    kind : str
        ``"rule"``, ``"oracle"``, ``"schedule"`` or ``"best schedule"``.
    errors : tuple of float
        Increasing (m).
    surfacings : tuple of int
        Strictly decreasing, one per error.
    labels : tuple of str
        The point of each step (a row label of the comparison).
    certified : bool
        Built from the CERTIFIED points only.
    """

    family: str
    kind: str
    errors: tuple
    surfacings: tuple
    labels: tuple
    certified: bool = False

    @classmethod
    def of(cls, family: str, kind: str, points, labels, certified: bool = False) -> Front:
        """The front of ``points`` ((surfacings, error) pairs) labelled ``labels``."""
        keep = pareto_front(points)
        return cls(family, kind, tuple(float(points[k][1]) for k in keep),
                   tuple(int(points[k][0]) for k in keep), tuple(labels[k] for k in keep),
                   certified)

    @property
    def empty(self) -> bool:
        return not self.errors

    @property
    def lo(self) -> float:
        """The smallest error on the front (m; nan when empty)."""
        return self.errors[0] if self.errors else math.nan

    @property
    def hi(self) -> float:
        """The error of the cheapest point (m; nan when empty)."""
        return self.errors[-1] if self.errors else math.nan

    def at(self, error: float) -> float:
        """``S(e)``: the fewest surfacings of a front point with error ``<= e`` (inf below
        the front's smallest error)."""
        k = int(np.searchsorted(np.asarray(self.errors), float(error), side="right"))
        return math.inf if k == 0 else float(self.surfacings[k - 1])

    def to_dict(self) -> dict:
        return {"family": self.family, "kind": self.kind, "certified": self.certified,
                "errors": list(self.errors), "surfacings": list(self.surfacings),
                "labels": list(self.labels)}


def weighted_median(values, weights) -> float:
    """The median of ``values`` under ``weights`` (>= 0, not all 0): the smallest value
    whose cumulative weight reaches half the total (the lower median on a tie)."""
    v = np.asarray(values, dtype=float)
    w = np.asarray(weights, dtype=float)
    order = np.argsort(v, kind="stable")
    cum = np.cumsum(w[order])
    k = int(np.searchsorted(cum, 0.5 * cum[-1] * (1 - 1e-12)))
    return float(v[order][min(k, v.size - 1)])


def front_saving(rule: Front, schedule: Front, levels: dict | None = None) -> dict:
    """The saving ``S_schedule(e) / S_rule(e)`` over the error range both fronts cover.

    The range is ``[lo, hi]`` with ``lo = max(lo_rule, lo_schedule)`` and
    ``hi = min(hi_rule, hi_schedule)``. Both fronts are step functions that change only at
    their points' errors, so the ratio is constant between consecutive breakpoints; the
    range is measured in ``log e`` (the fronts' natural axis), which makes the median and
    the fraction below exact weighted statistics of those pieces.

    Parameters
    ----------
    rule, schedule : Front
    levels : dict name -> error (m), optional
        Error levels at which to report the ratio (None outside the common range).

    Returns
    -------
    dict
        ``error_range`` ([lo, hi] or None when the fronts do not overlap), ``median``,
        ``min``, ``max`` (of the ratio over the range), ``below_fraction`` (the part of
        the range, in ``log e``, where the rule's front needs fewer surfacings),
        ``below`` (those sub-ranges, [[a, b], ...]), ``levels`` (name -> ratio or None).
        On a range of one point (``lo == hi``) the statistics are the ratio there.
    """
    levels = dict(levels or {})
    out = {"error_range": None, "median": None, "min": None, "max": None,
           "below_fraction": None, "below": [], "levels": {k: None for k in levels}}
    if rule.empty or schedule.empty:
        return out
    lo, hi = max(rule.lo, schedule.lo), min(rule.hi, schedule.hi)
    if not lo <= hi:
        return out
    cuts = sorted({lo, hi} | {e for e in rule.errors + schedule.errors if lo < e < hi})
    ratios = [schedule.at(e) / rule.at(e) for e in cuts]  # piece k: [cuts[k], cuts[k+1])
    if len(cuts) == 1:
        weights = [1.0]
        below = [[lo, hi]] if ratios[0] > 1 else []
        fraction = 1.0 if ratios[0] > 1 else 0.0
        pieces = ratios
    else:
        pieces = ratios[:-1]
        weights = [math.log(cuts[k + 1] / cuts[k]) for k in range(len(cuts) - 1)]
        if sum(weights) == 0.0:  # lo and hi equal within rounding
            weights = [1.0] * len(pieces)
        below, fraction = [], 0.0
        for k, r in enumerate(pieces):
            if r > 1:
                fraction += weights[k]
                if below and below[-1][1] == cuts[k]:
                    below[-1][1] = cuts[k + 1]
                else:
                    below.append([cuts[k], cuts[k + 1]])
        fraction /= sum(weights)
    out.update(error_range=[lo, hi], median=weighted_median(pieces, weights),
               min=float(min(ratios)), max=float(max(ratios)), below_fraction=float(fraction),
               below=below)
    out["levels"] = {k: (schedule.at(e) / rule.at(e) if lo <= e <= hi else None)
                     for k, e in levels.items()}
    return out
