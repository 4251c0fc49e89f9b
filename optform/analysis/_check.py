"""Simulation checks on both sides of a margin: a margin that simulation contradicts
is a bug (docs/corrections.md, D6).

Each check runs just inside (0.98x) and just outside (1.02x) a margin and
compares the envelope of the error (with the zero mode projected out when
unpinned) over the last fifth of the run with that over the middle fifth:
inside it must shrink, outside it must grow.

* ``tau*``: the engine, :func:`optform.simulate` with ``CommonPeriod``.
* ``d*``: :func:`optform.analysis.simulate_delay` (method of steps); the engine
  has no delayed channel.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .._results import ResultRecord
from .._validation import make_rng
from ..errors import OptformWarning
from ._closed_loop import ClosedLoop
from ._delay import simulate_delay

__all__ = ["MarginCheck", "SideCheck", "check_margins", "envelope_ratio", "zero_mode_projector"]

#: margins are checked by simulation only up to this many vehicles
CHECK_LIMIT = 2000


@dataclass(frozen=True)
class SideCheck:
    """One simulation: ``margin`` name, ``factor`` (0.98 or 1.02), the value used,
    the envelope ratio (late/middle), whether the theory predicts stability and
    whether the simulation agrees."""

    margin: str
    factor: float
    value: float
    envelope_ratio: float
    predicted_stable: bool
    agrees: bool

    _TYPES = {"margin": str, "factor": float, "value": float, "envelope_ratio": float,
              "predicted_stable": bool, "agrees": bool}

    def to_dict(self) -> dict:
        """The fields, JSON-ready."""
        from .._json import json_ready

        return json_ready({k: getattr(self, k) for k in self._TYPES})


@dataclass(frozen=True)
class MarginCheck(ResultRecord):
    """All side checks of one :class:`Margins` (``sides``) and whether all agree.

    Follows the result protocol of :mod:`optform._results`; :meth:`table` (also
    ``str(check)``) is the one-paragraph text.
    """

    sides: tuple
    skipped: tuple = ()

    @property
    def agrees(self) -> bool:
        return all(s.agrees for s in self.sides)

    def table(self) -> str:
        """The checks as text: one clause per side, and the verdict first."""
        if not self.sides:
            return "check skipped: " + "; ".join(self.skipped)
        parts = [f"{s.margin} x{s.factor:g}: ratio {s.envelope_ratio:.3g} "
                 f"({'stable' if s.predicted_stable else 'unstable'} predicted, "
                 f"{'agrees' if s.agrees else 'DISAGREES'})" for s in self.sides]
        head = "simulation agrees with every margin" if self.agrees else \
            "SIMULATION DISAGREES WITH A MARGIN"
        return head + ": " + "; ".join(parts) + (
            " (skipped: " + "; ".join(self.skipped) + ")" if self.skipped else "")

    __str__ = table

    # -- result protocol --------------------------------------------------------------
    def summary(self) -> dict:
        """``agrees``, the counts, and the envelope ratio of each side as
        ``<margin>_x<factor>_ratio``."""
        out = {"agrees": bool(self.agrees), "checks": len(self.sides),
               "disagreements": sum(not s.agrees for s in self.sides),
               "skipped": "; ".join(self.skipped) or None}
        out.update({f"{s.margin}_x{s.factor:g}_ratio": s.envelope_ratio for s in self.sides})
        return out

    def _rows(self):
        """One row per side check."""
        return [{k: getattr(s, k) for k in SideCheck._TYPES} for s in self.sides]

    def _record(self) -> dict:
        return {"agrees": bool(self.agrees),
                "sides": [{k: getattr(s, k) for k in SideCheck._TYPES} for s in self.sides],
                "skipped": list(self.skipped)}

    @classmethod
    def _from_record(cls, record: dict, reader) -> MarginCheck:
        """Rebuild, checking that each side's verdict follows from its ratio
        (``agrees == ((ratio < 1) == predicted_stable)``) and ``agrees`` from the sides."""
        sides = []
        for k, side in enumerate(reader.field(record, "sides", list)):
            vals = {f: reader.field(side, f, t, f"data.sides[{k}]")
                    for f, t in SideCheck._TYPES.items()}
            if vals["agrees"] != ((vals["envelope_ratio"] < 1) == vals["predicted_stable"]):
                raise reader.error(f"data.sides[{k}].agrees = {vals['agrees']} does not follow "
                                   "from its envelope ratio and prediction: the file was edited")
            sides.append(SideCheck(**vals))
        skipped = reader.field(record, "skipped", list)
        if not all(isinstance(x, str) for x in skipped):
            raise reader.error("data.skipped must be a list of strings")
        out = cls(tuple(sides), tuple(skipped))
        if reader.field(record, "agrees", bool) != out.agrees:
            raise reader.error("data.agrees does not follow from its sides: the file was edited")
        return out

    def plot(self, ax=None, **kwargs):
        """Envelope ratio (late / middle error, log scale) of each side check against the
        line ratio = 1 that separates decay from growth; returns the axes."""
        from ..plot._plots import plot_margin_check

        return plot_margin_check(self, ax=ax, **kwargs)


def zero_mode_projector(matrix: np.ndarray):
    """``Pi = I - v w^T / (w^T v)`` removing the simple zero mode of ``M`` (right null
    vector ``v``, left ``w``); ``Pi`` commutes with ``M``. Returns a function of
    ``e (..., N)``."""
    m = np.asarray(matrix, dtype=float)
    u, s, vt = np.linalg.svd(m)
    v = vt[-1]
    w = u[:, -1]
    scale = float(w @ v)

    def project(e):
        e = np.asarray(e, dtype=float)
        return e - np.multiply.outer(e @ w / scale, v)

    return project


def envelope_ratio(t, err) -> float:
    """``max |err|`` over the last fifth of ``t`` divided by that over ``[0.4, 0.6] T``.

    ``err`` : (T,) norms of the error. Below 1: decaying; above 1: growing.
    """
    t = np.asarray(t, dtype=float)
    err = np.asarray(err, dtype=float)
    tmax = t[-1]
    mid = err[(t >= 0.4 * tmax) & (t <= 0.6 * tmax)].max()
    late = err[t >= 0.8 * tmax].max()
    return float(late / mid) if mid > 0 else float("inf")


def _axis_matrix(loop: ClosedLoop, k: int, sparse: bool = True):
    """``M`` of axis ``k`` (the laws without ``c`` share one ``M`` on every axis)."""
    return loop.matrix(k if loop.directions is not None else 0, sparse=sparse)


def _initial_error(loop: ClosedLoop, dims: int, rng) -> np.ndarray:
    gen = make_rng(rng)
    e0 = gen.standard_normal((loop.n, dims))
    return e0 / np.linalg.norm(e0)


def _check_sampling(margins, loop: ClosedLoop, points, e0, projectors, factor):
    import optform
    from optform.comm import CommonPeriod
    from optform.formation import Formation

    tau = factor * margins.max_sampling_period
    steps = 300
    sc = optform.Scenario(
        topology=loop.topology, formation=Formation(points), initial=points + e0,
        law=loop.law, gain=margins.gain, pinning=loop.pinning,
        communication=CommonPeriod(tau), horizon=steps * tau, samples=601)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OptformWarning)
        res = optform.simulate(sc)
    err = np.asarray(res.positions) - np.asarray(res.references)  # (T, N, d)
    norms = np.sqrt(sum(np.sum(projectors[k](err[:, :, k]) ** 2, axis=-1)
                        for k in range(len(projectors))))
    return np.asarray(res.t), norms, tau


def _check_delay(margins, loop: ClosedLoop, e0, projectors, factor):
    d = factor * margins.delay_margin
    horizon = 250 * margins.delay_margin
    total = 0.0
    t_out = None
    for k in range(len(projectors)):
        t, e = simulate_delay(_axis_matrix(loop, k), margins.gain, d, e0[:, k], horizon,
                              steps_per_delay=32, every=8)
        total = total + np.sum(projectors[k](e) ** 2, axis=-1)
        t_out = t
    return t_out, np.sqrt(total), d


def check_margins(margins, loop: ClosedLoop, formation=None, rng=None) -> MarginCheck:
    """Simulate at 0.98x and 1.02x of ``tau*`` and ``d*``; warn loudly on disagreement."""
    if loop.n > CHECK_LIMIT:
        return MarginCheck((), (f"N = {loop.n} > {CHECK_LIMIT}: too large to simulate",))
    points = np.zeros((loop.n, 1))
    if formation is not None:
        from ._closed_loop import _formation_points

        points = _formation_points(formation, loop.n)
    rng = make_rng(rng)
    dims = points.shape[1]
    e0 = _initial_error(loop, dims, rng)
    if loop.unpinned:
        projectors = [zero_mode_projector(_axis_matrix(loop, k, sparse=False))
                      for k in range(dims)]
    else:
        projectors = [lambda e: np.asarray(e, dtype=float)] * dims
    sides, skipped = [], []
    for factor in (0.98, 1.02):
        stable = factor < 1
        if np.isfinite(margins.max_sampling_period) and margins.max_sampling_period > 0:
            t, err, tau = _check_sampling(margins, loop, points, e0, projectors, factor)
            r = envelope_ratio(t, err)
            sides.append(SideCheck("max_sampling_period", factor, tau, r, stable,
                                   bool((r < 1) == stable)))
        else:
            skipped.append("max_sampling_period is not finite and positive")
        if np.isfinite(margins.delay_margin) and margins.delay_margin > 0:
            t, err, d = _check_delay(margins, loop, e0, projectors, factor)
            r = envelope_ratio(t, err)
            sides.append(SideCheck("delay_margin", factor, d, r, stable,
                                   bool((r < 1) == stable)))
        else:
            skipped.append("delay_margin is not finite and positive")
    report = MarginCheck(tuple(sides), tuple(dict.fromkeys(skipped)))
    if not report.agrees:
        warnings.warn(report.table(), OptformWarning, stacklevel=3)
    return report
