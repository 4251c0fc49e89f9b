"""The engine's state: the information hub and the closed-loop data (SPEC 3, 8).

Between surfacings every reference vehicle holds its velocity, so the whole
state is the hub's record of each vehicle, ``(t_k, x(t_k), v)``, and the exact
position of vehicle ``i`` at any later time is ``x_i(t_k) + v_i (t - t_k)``
until its next surfacing. Communication models read this object to choose the
next surfacing times; only the engine writes it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["EngineState"]


class EngineState:
    """Records of the information hub plus what a surfacing vehicle needs.

    Attributes
    ----------
    n, dim : int
        Vehicles and axes.
    gain : float
        ``K``.
    topology : Topology
    indptr, indices : CSR pattern of the closed-loop matrices (diagonal included)
    data : (nnz, dim) array
        ``M_d`` values on the pattern, one column per axis (``e' = -K M e``).
    t_rec : (N,) array
        Time of each vehicle's last record (its last surfacing).
    x_rec : (N, dim) array
        Position at that time.
    u : (N, dim) array
        Held velocity since then (the record's ``v``).
    offsets : (N, dim) array, path : Path
        The formation, ``x_f(t) = path.center(t) + offsets``.
    extrapolate : bool
        Whether downloads are extrapolated ([P] eq 24).
    """

    def __init__(self, scenario, matrices, lyapunov_matrices=None):
        topo = scenario.topology
        self.scenario = scenario
        self.n = topo.n
        self.dim = scenario.initial.shape[1]
        self.gain = float(scenario.gain)
        self.topology = topo
        self.pinning = scenario.pinning
        pattern = sp.identity(self.n, format="csr") + topo.adjacency_sparse
        for m in matrices:
            pattern = pattern + abs(m)
        pattern = sp.csr_array(pattern)
        pattern.sort_indices()
        self.indptr = pattern.indptr.astype(np.int64)
        self.indices = pattern.indices.astype(np.int64)
        rows = np.repeat(np.arange(self.n), np.diff(self.indptr))
        self.data = np.column_stack(
            [np.asarray(sp.csr_array(m)[rows, self.indices]).ravel() for m in matrices])
        self.matrices = [sp.csr_array(m) for m in matrices]
        self.offsets = scenario.formation.offsets
        self.path = scenario.formation.path
        self.stationary = scenario.formation.is_stationary
        self.extrapolate = bool(getattr(scenario.communication, "extrapolate", True))
        self.lyapunov_matrices = lyapunov_matrices
        self.t_rec = np.zeros(self.n)
        self.x_rec = np.array(scenario.initial, dtype=float)
        self.u = np.zeros((self.n, self.dim))

    # ---------------------------------------------------------------- reading
    def positions(self, t: float, idx=None) -> np.ndarray:
        """Exact positions at ``t`` (not before the vehicles' last records)."""
        if idx is None:
            return self.x_rec + self.u * (t - self.t_rec)[:, None]
        return self.x_rec[idx] + self.u[idx] * (t - self.t_rec[idx])[:, None]

    def reference(self, t: float, idx=None) -> np.ndarray:
        """``x_f(t)`` of all (or ``idx``) vehicles."""
        c = np.asarray(self.path.center(t), dtype=float)
        off = self.offsets if idx is None else self.offsets[idx]
        return off + c

    def feedforward(self, t: float) -> np.ndarray:
        """``x_f'(t)`` (the centre's velocity), shape ``(dim,)``."""
        return np.asarray(self.path.velocity(t), dtype=float)

    def errors(self, t: float, idx=None) -> np.ndarray:
        """Formation errors ``x(t) - x_f(t)``."""
        return self.positions(t, idx) - self.reference(t, idx)

    def neighbors(self, i: int) -> np.ndarray:
        """Vehicles ``j != i`` whose records ``i`` uses (pattern of ``M``)."""
        js = self.indices[self.indptr[i]:self.indptr[i + 1]]
        return js[js != i]

    def known_positions(self, i: int, t: float, js=None) -> np.ndarray:
        """Positions of ``js`` (default: ``i``'s neighbours) as ``i`` knows them at ``t``
        from the hub: extrapolated records, or stale ones."""
        js = self.neighbors(i) if js is None else js
        if self.extrapolate:
            return self.positions(t, js)
        return self.x_rec[js].copy()

    # ---------------------------------------------------------------- control law
    def controls(self, group: np.ndarray, t: float) -> np.ndarray:
        """Velocities the vehicles of ``group`` compute at ``t`` from the hub
        (they must already have uploaded, ``t_rec = t``):
        ``u_i = x_f'(t) - K sum_j M_ij (x_j - x_f,j(t))``. Shape ``(k, dim)``."""
        center = np.asarray(self.path.center(t), dtype=float)
        ff = np.asarray(self.path.velocity(t), dtype=float)
        starts, stops = self.indptr[group], self.indptr[group + 1]
        lens = stops - starts
        flat = np.repeat(starts - np.cumsum(lens) + lens, lens) + np.arange(lens.sum())
        js = self.indices[flat]
        if self.extrapolate:
            xj = self.x_rec[js] + self.u[js] * (t - self.t_rec[js])[:, None]
        else:
            xj = self.x_rec[js]
        ej = xj - (self.offsets[js] + center)
        contrib = self.data[flat] * ej
        row = np.repeat(np.arange(group.size), lens)
        acc = np.zeros((group.size, self.dim))
        np.add.at(acc, row, contrib)
        return ff - self.gain * acc

    def lyapunov_rate(self, t: float) -> float:
        """``V'(t) = sum_axes e^T Q (u - x_f')`` of the law's sound ``V`` (right derivative)."""
        if self.lyapunov_matrices is None:
            return float("nan")
        e = self.errors(t)
        de = self.u - self.feedforward(t)
        return float(sum(e[:, k] @ (q @ de[:, k]) for k, q in enumerate(self.lyapunov_matrices)))
