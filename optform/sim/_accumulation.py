"""Accumulation points of events (Zeno): detected from each vehicle's own intervals.

A self-triggered rule may demand infinitely many events before a finite time ``t*``
(DFJ's single-agent Zeno behaviour where ``z_i`` crosses zero while its neighbours
move; a relative threshold with ``zhat_i = 0``). An exact solution of the rule stops
there, and a float64 run that steps past ``t*`` records a trajectory that is not a
solution of the rule. Both event loops call :func:`note_trigger` at every vehicle's own
trigger (the time the rule chose for it, listeners excluded) and stop the run, before
recording that event, when

* **shrinking intervals**: its last ``ACC_MIN_SHRINKS`` intervals each shrank by a
  ratio ``r <= ACC_RATIO`` (geometric decay) and the extrapolated remainder of the
  geometric series, ``d r / (1 - r)`` with the largest ratio of the run, is at most
  ``ACC_RTOL * max(|t|, T)``. Then ``t* = t + d r / (1 - r)`` with the last ratio: a
  run that stops there misses at most that much time of the exact solution;
* **intervals below the resolution of t**: ``ACC_MAX_ZERO`` consecutive intervals of
  at most ``RESOLUTION * max(|t|, T)`` (exact re-triggers at ``xi = 0`` included);
  ``t* = t``;

with ``T = 1 / (K r_max)`` the fastest time constant of the closed loop (so that the
tests keep their meaning when time is rescaled). A third cause is reported by the
rules themselves: a kernel whose own condition cannot be honoured in float64 at the
time it chose returns a negative number
(:data:`optform.comm._rules._kernels.CONDITION_RTOL`); the loops then stop at the
current event, ``t*`` extrapolated from the vehicle's intervals when at least two of
them shrank in a row (:func:`extrapolate`), else the current time.

The run's ``stats["accumulation"]`` is ``{"time": t*, "vehicles": [...], "ratio": r,
"events": k, "cause": ...}`` (``ratio`` None where no ratio was measured, ``events`` the
number of shrinking or sub-resolution intervals seen); ``stats["deadlock"]`` is the
same dict with the older keys ``vehicle`` and ``zero_intervals``.
"""

from __future__ import annotations

import math

import numpy as np

from ._vcheck import njit

__all__ = ["ACC_RATIO", "ACC_MIN_SHRINKS", "ACC_RTOL", "RESOLUTION", "ACC_MAX_ZERO",
           "CAUSES", "detector_params", "detector_state", "note_trigger", "extrapolate",
           "accumulation_stats", "deadlock_alias"]

#: an interval counts as shrinking when it is at most this times the previous one
ACC_RATIO = 0.9
#: consecutive shrinking intervals before an accumulation can be declared
ACC_MIN_SHRINKS = 4
#: the geometric remainder at which the run stops, relative to max(|t|, 1/(K r_max))
ACC_RTOL = 1e-9
#: an interval at most this relative to max(|t|, 1/(K r_max)) is below the resolution of t
RESOLUTION = 1e-12
#: consecutive intervals below the resolution before the run stops
ACC_MAX_ZERO = 8
#: ``cause`` codes of the loops and their names in ``stats["accumulation"]``
CAUSES = {1: "shrinking intervals", 2: "intervals below the resolution of t",
          3: "condition not honoured in float64"}

# columns of the per-vehicle detector state
_LAST, _D, _NSHRINK, _RATIO, _RMAX, _NZERO = range(6)


def detector_params(gain: float, rmax: float, max_zero: int = ACC_MAX_ZERO) -> np.ndarray:
    """``(ratio, min_shrinks, rtol, resolution, max_zero, T)`` for :func:`note_trigger`."""
    t_scale = 1.0 / (gain * rmax) if gain > 0 and rmax > 0 else 1.0
    return np.array([ACC_RATIO, ACC_MIN_SHRINKS, ACC_RTOL, RESOLUTION, float(max_zero),
                     t_scale])


def detector_state(n: int) -> np.ndarray:
    """Per-vehicle state after the deployment at ``t = 0`` (every vehicle triggered)."""
    st = np.zeros((n, 6))
    st[:, _D] = -1.0
    return st


@njit(cache=True, nogil=True)
def note_trigger(v, t, st, prm):
    """Record vehicle ``v``'s own trigger at ``t``; returns ``(cause, t_star)``
    (cause 0: none, 1: shrinking intervals, 2: below the resolution of t)."""
    d = t - st[v, 0]
    scale = max(abs(t), prm[5])
    st[v, 0] = t
    if d <= prm[3] * scale:
        st[v, 5] += 1.0
        if st[v, 5] >= prm[4]:
            return 2, t
        return 0, t
    st[v, 5] = 0.0
    dprev = st[v, 1]
    if dprev > 0.0 and d <= prm[0] * dprev:
        r = d / dprev
        st[v, 2] += 1.0
        st[v, 3] = r
        if r > st[v, 4]:
            st[v, 4] = r
    else:
        st[v, 2] = 0.0
        st[v, 4] = 0.0
    st[v, 1] = d
    if st[v, 2] >= prm[1]:
        rmax = st[v, 4]
        if d * rmax / (1.0 - rmax) <= prm[2] * scale:
            r = st[v, 3]
            return 1, t + d * r / (1.0 - r)
    return 0, t


@njit(cache=True, nogil=True)
def extrapolate(v, t, st):
    """``t*`` for vehicle ``v`` whose condition cannot be honoured at ``t`` (cause 3): the
    limit of its geometric intervals when at least two shrank in a row, else ``t``."""
    r = st[v, 3]
    if st[v, 2] >= 2.0 and 0.0 < r < 1.0 and st[v, 0] == t:
        return t + st[v, 1] * r / (1.0 - r)
    return t


def accumulation_stats(cause: int, t_star: float, vehicles, st: np.ndarray) -> dict:
    """``stats["accumulation"]`` from the detector state of the vehicles that stopped
    the run."""
    vehicles = sorted(int(v) for v in vehicles)
    v0 = vehicles[0]
    ratio = float(st[v0, _RATIO]) if st[v0, _NSHRINK] > 0 else None
    events = int(st[v0, _NZERO] if cause == 2 else st[v0, _NSHRINK])
    if ratio is not None and not math.isfinite(ratio):
        ratio = None
    return {"time": float(t_star), "vehicles": vehicles, "ratio": ratio, "events": events,
            "cause": CAUSES[int(cause)]}


def deadlock_alias(acc: dict | None) -> dict | None:
    """``stats["deadlock"]``: the accumulation with the keys of optform < 0.3."""
    if acc is None:
        return None
    return dict(acc, vehicle=acc["vehicles"][0], zero_intervals=acc["events"])
