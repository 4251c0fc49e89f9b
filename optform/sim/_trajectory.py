"""Exact trajectories behind a Result: piecewise linear from the event log, or the
closed-form matrix exponential for continuous communication."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["PiecewiseLinear", "ContinuousTrajectory"]


class PiecewiseLinear:
    """Exact positions and velocities from an event log (right-continuous velocity)."""

    def __init__(self, events: EventTable, initial: np.ndarray):
        self.n, self.dim = initial.shape
        order = np.lexsort((events.time, events.vehicle))
        self.time = events.time[order]
        self.vehicle = events.vehicle[order]
        self.position = events.position[order]
        self.velocity = events.velocity[order]
        self.starts = np.searchsorted(self.vehicle, np.arange(self.n + 1))
        self.initial = initial

    def _last(self, t):
        idx = np.empty(self.n, np.int64)
        for i in range(self.n):
            a, b = self.starts[i], self.starts[i + 1]
            k = a + np.searchsorted(self.time[a:b], t, side="right") - 1
            idx[i] = k if k >= a else -1
        return idx

    def positions(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((t.size, self.n, self.dim))
        for m, s in enumerate(t):
            k = self._last(s)
            ok = k >= 0
            out[m] = self.initial
            out[m, ok] = self.position[k[ok]] + self.velocity[k[ok]] * (s - self.time[k[ok]])[:, None]
        return out

    def velocities(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((t.size, self.n, self.dim))
        for m, s in enumerate(t):
            k = self._last(s)
            ok = k >= 0
            out[m, ok] = self.velocity[k[ok]]
        return out


class ContinuousTrajectory:
    """``x(t) = x_f(t) + expm(-K M_d t) e0`` per axis (continuous communication)."""

    def __init__(self, matrices, gain, formation, initial):
        self.mats = [-float(gain) * sp.csr_array(m) for m in matrices]
        self.formation = formation
        self.e0 = np.asarray(initial, dtype=float) - formation.positions(0.0)

    def _err(self, s):
        return np.column_stack([spla.expm_multiply(a * s, self.e0[:, k])
                                for k, a in enumerate(self.mats)])

    def positions(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.stack([self.formation.positions(s) + self._err(s) for s in t])

    def velocities(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = []
        for s in t:
            e = self._err(s)
            de = np.column_stack([a @ e[:, k] for k, a in enumerate(self.mats)])
            out.append(self.formation.velocities(s) + de)
        return np.stack(out)
