"""Self-triggered surfacing rules ([P] 4.3-4.4, eqs 23-50; SPEC 4).

A vehicle that surfaces at ``t_k`` uploads its record, downloads its
neighbours' records (extrapolated, [P] eq 24) and holds

.. math:: u_i = x_f'(t_k) - K z_i(t_k), \\qquad z = M e, \\quad e = x - x_f,

where ``M`` is the law's closed-loop matrix (``L`` for consensus, ``L + A0`` for
the displacement formation law), per axis. It then predicts, from the hub's
records, how its trigger condition evolves while every neighbour keeps its
velocity, and picks the first time the condition fails (a quadratic in the time
``xi`` since the update, solved by :func:`next_trigger_time`), clamped to
``[tau_min, tau_max_i]``.

Exact identity used by the sound rules (symmetric ``M``, stationary formation,
``V = 1/2 e^T M e`` summed over axes)::

    V' = -K sum_i z_i(t) . z_i(t_k^i) = -K sum_i z_i . (z_i + w_i),   w_i = z_i(t_k^i) - z_i(t)

so any per-vehicle condition ``|w_i| <= s_i |z_i|`` with ``s_i < 1`` gives
``V' <= -K sum (1 - s_i) |z_i|^2 <= 0`` *while the predictions hold*.

Rules (``rule=``):

``"dfj"``
    Dimarogonas, Frazzoli & Johansson (IEEE TAC 2012): when a vehicle triggers,
    its neighbours surface and update too (:meth:`SelfTriggered.participants`).
    Condition ``|w_i|^2 <= mu_i |z_i|^2`` with DFJ's constant
    ``mu_i = sigma a r_i (2 - a r_i)`` (``r_i = sum_j |M_ij|``, i.e. ``2 n_i`` for
    consensus, so ``0 < a < 1/n_i`` as in DFJ; it is the bound of DFJ's Young
    split after Cauchy-Schwarz, ``|w_i|^2 <= r_i sum_j |M_ij| |delta_ij|^2``).
    Default ``a = 1/r_i`` per vehicle (``mu_i = sigma``). Because the
    neighbours change their velocities, the prediction of every vehicle next to
    them changes too: DFJ's agents hear their neighbours' broadcasts, so here
    every vehicle within two hops of the trigger has its next time recomputed
    from the hub's exact data (without surfacing). That idealisation is what the
    proof needs; with it ``V`` never increases (tested).
``"relative"``
    SPEC 4: the condition ``|z_i(t) - z_i(t_k)| <= sigma |z_i(t)|`` with ``z``
    predicted linearly; in 1-D ``xi* = sigma |z_k| / ((1 +- sigma)|z'|)``
    (``+`` when ``z_k z' < 0``). Only the triggering vehicle surfaces, so a
    neighbour that surfaces mid-interval breaks the prediction and ``V`` can
    increase; convergence rests on the clamp ``tau_max_i < 1/(K M_ii)``.
``"paper"``
    [P] eq 43 exactly as printed (``paper_equation=43``), or eq 49 for the
    weighted formation law (``paper_equation=49``, [P] 4.4, with the 2-D sum
    of eq 50). Its ``gamma`` term does not depend on ``xi`` and makes
    ``f(0) > 0`` as soon as a neighbour's record is old: without ``tau_min``
    the rule re-triggers at ``xi = 0`` for ever (the engine stops it and
    reports a deadlock).
``"corrected"``
    Eq 43 with the algebra fixed (SPEC 4): ``Phi_i = z_i(t_k)``,
    ``P_i = z_i'`` (``n_i rho_i - sum rho_j``, with ``K``), the ``gamma`` term
    counted once (``sigma / (2 n_i) sum_j gamma_j^2``), ``beta_i`` of eq 33 with
    ``a < 2/(3 n_i)``. Still a prediction that neighbours break; not monotone.

All quantities are vectors in 2-D (one trigger per vehicle, norms summed over
axes, as eq 50 adds the axes' potentials).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .._validation import (
    check_choice,
    check_nonnegative,
    check_positive,
    check_probability_open,
    describe,
)
from ..errors import InvalidParameterError, ShapeMismatchError
from ._models import (
    CLAMP_MAX,
    CLAMP_MIN,
    CLAMP_NONE,
    SampledModel,
    Schedule,
    check_interval_bounds,
    register_model,
)
from ._trigger import next_trigger_time

__all__ = ["SelfTriggered", "RULES", "trigger_lyapunov_audit", "next_trigger_time"]

RULES = ("dfj", "paper", "corrected", "relative")

#: default ``tau_max_i = TAU_MAX_FACTOR / (K M_ii)`` (``0.99 / (K n_i)`` for consensus)
TAU_MAX_FACTOR = 0.99


def _gather(state, idx):
    """Flat CSR positions, columns and local row of the rows ``idx``."""
    starts, stops = state.indptr[idx], state.indptr[idx + 1]
    lens = stops - starts
    flat = np.repeat(starts - np.cumsum(lens) + lens, lens) + np.arange(int(lens.sum()))
    return flat, state.indices[flat], np.repeat(np.arange(idx.size), lens)


def _rowsum(values, row, k):
    """Sum ``values (nnz, d)`` into ``(k, d)`` by ``row``."""
    out = np.empty((k, values.shape[1]))
    for d in range(values.shape[1]):
        out[:, d] = np.bincount(row, weights=values[:, d], minlength=k)
    return out


@dataclass(frozen=True)
class SelfTriggered(SampledModel):
    """Self-triggered surfacing ([P] 4.3-4.4; SPEC 4). See the module docstring.

    Parameters
    ----------
    rule : {"dfj", "paper", "corrected", "relative"}
        Trigger rule (default ``"dfj"``, the sound baseline).
    a : float > 0, optional
        Young's-inequality constant of ``dfj``, ``paper`` and ``corrected``.
        Default per vehicle: ``1/r_i`` for ``dfj`` (``1/(2 n_i)`` in consensus),
        ``1/(3 n_i)`` for ``paper`` and ``corrected`` (it maximises ``beta_i`` of
        eq 33). ``dfj`` needs ``a < 2/r_i``, ``corrected`` ``a < 2/(3 n_i)``
        (checked when the run starts); ``paper`` takes any ``a > 0`` (its printed
        bound ``a < 2 n_i / 3`` is wrong, see :func:`optform.analysis.certify_trigger`).
    sigma : float in (0, 1)
        Trigger margin (default 0.5).
    tau_min : float >= 0, optional
        Shortest interval. Default ``0.01 tau_max_i``. ``0`` gives the pure rule:
        every relative-threshold rule (``dfj`` included) is then Zeno where a
        ``z_i`` passes through zero while its neighbours move (the intervals shrink
        geometrically), and the paper's rule re-triggers at ``xi = 0``; the engine
        stops such runs and reports a deadlock.
    tau_max : float or (N,) sequence, optional
        Longest interval per vehicle; default ``0.99 / (K M_ii)``
        (``0.99/(K n_i)`` in consensus), inside the convergence bound
        ``tau_max_i < 1/(K M_ii)`` of the asynchronous scheme.
    paper_equation : {43, 49}
        Which printed condition ``rule="paper"`` uses: eq 43 (consensus, on
        ``e = x - x_f``) or eq 49 (weighted formation law, on ``x``).
    zeno_tol : float >= 0
        Predicted intervals up to ``zeno_tol * max(1, t)`` count as 0 (an
        accumulation of trigger times, Zeno, would otherwise run for ever with
        ever smaller positive intervals); default ``1e-9``.
    extrapolate : bool, keyword-only
        Downloads extrapolated with the neighbours' velocities ([P] eq 24).

    Examples
    --------
    >>> import optform
    >>> from optform.comm import SelfTriggered
    >>> def run(model):
    ...     sc = optform.Scenario(topology=optform.graphs.named("path", 4),
    ...                           formation=[0.0, 0.0, 0.0, 0.0], pinning=0.0,
    ...                           initial=[0.0, 1.0, 3.0, 6.0], horizon=5.0,
    ...                           communication=model)
    ...     res = optform.simulate(sc, progress=False)
    ...     return res.stats["zeno"], trigger_lyapunov_audit(sc, res)["increases"]
    >>> run(SelfTriggered("dfj", tau_min=0.0))   # pure rule: Zeno, V monotone until then
    (True, 0)
    >>> run(SelfTriggered("dfj"))                # default tau_min = 0.01 tau_max_i
    (False, 0)
    """

    rule: str = "dfj"
    a: float | None = None
    sigma: float = 0.5
    tau_min: float | None = None
    tau_max: float | tuple | None = None
    paper_equation: int = 43
    zeno_tol: float = 1e-9
    name = "self_triggered"

    def __post_init__(self):
        check_choice("rule", self.rule, RULES)
        object.__setattr__(self, "sigma", check_probability_open("sigma", self.sigma))
        if self.a is not None:
            object.__setattr__(self, "a", check_positive("a", self.a))
        if self.paper_equation not in (43, 49):
            raise InvalidParameterError(
                f"paper_equation={describe(self.paper_equation)} is invalid: expected 43 or 49")
        tmax = self.tau_max
        if tmax is not None:
            if np.ndim(tmax) == 0:
                tmax = check_positive("tau_max", tmax, allow_inf=True)
            else:
                tmax = tuple(float(v) for v in np.asarray(tmax, dtype=float).ravel())
            object.__setattr__(self, "tau_max", tmax)
        tmin = None if self.tau_min is None else check_nonnegative("tau_min", self.tau_min)
        if self.tau_max is not None and tmin is not None:
            check_interval_bounds(tmin, self.tau_max)
        object.__setattr__(self, "tau_min", tmin)
        object.__setattr__(self, "zeno_tol", check_nonnegative("zeno_tol", self.zeno_tol))

    def validate(self, n):
        if isinstance(self.tau_max, tuple) and len(self.tau_max) != n:
            raise ShapeMismatchError(
                f"tau_max has length {len(self.tau_max)}: expected one per vehicle ({n})")

    # ------------------------------------------------------------------ constants
    def constants(self, state) -> dict:
        """Per-vehicle constants of the rule for this run (cached on ``state``):
        ``neighbors n_i``, ``row_sum r_i``, ``diag M_ii``, ``tau_max``, ``a``,
        ``mu`` (dfj/relative) or ``beta`` (paper/corrected)."""
        cache = state.__dict__.setdefault("_self_triggered_cache", {})
        key = id(self)
        if key in cache:
            return cache[key]
        n = state.n
        rows = np.repeat(np.arange(n), np.diff(state.indptr))
        off = state.indices != rows
        nbrs = np.bincount(rows[off], minlength=n).astype(float)
        absd = np.abs(state.data).max(axis=1)
        rsum = np.bincount(rows, weights=absd, minlength=n)
        diag = np.zeros(n)
        diag[rows[~off]] = absd[~off]
        if self.tau_max is None:
            with np.errstate(divide="ignore"):
                tmax = np.where(diag > 0, TAU_MAX_FACTOR / (state.gain * diag), np.inf)
        else:
            tmax = np.broadcast_to(np.asarray(self.tau_max, dtype=float), (n,)).copy()
        tmin = 0.01 * np.where(np.isfinite(tmax), tmax, 1.0) if self.tau_min is None else \
            np.full(n, self.tau_min)
        if np.any(tmax < tmin):
            k = int(np.argmax(tmax < tmin))
            raise InvalidParameterError(
                f"tau_min={self.tau_min!r} > tau_max[{k}]={tmax[k]:.6g} (the default "
                "0.99/(K M_ii)): expected tau_min <= tau_max")
        safe_n = np.maximum(nbrs, 1.0)
        out = {"neighbors": nbrs, "row_sum": rsum, "diag": diag, "tau_max": tmax, "tau_min": tmin}
        if self.rule == "dfj":
            a = 1.0 / np.maximum(rsum, 1e-300) if self.a is None else np.full(n, self.a)
            bad = (a * rsum >= 2.0) & (rsum > 0)
            if np.any(bad):
                k = int(np.argmax(bad))
                raise InvalidParameterError(
                    f"a={self.a!r} is invalid for rule 'dfj': vehicle {k} needs "
                    f"a < 2/r_i = {2 / rsum[k]:.6g} (r_i = sum_j |M_ij|; 1/n_i in consensus)")
            out["a"] = a
            out["mu"] = self.sigma * a * rsum * (2.0 - a * rsum)
        elif self.rule == "relative":
            out["mu"] = np.full(n, self.sigma ** 2)
        else:
            a = 1.0 / (3.0 * safe_n) if self.a is None else np.full(n, self.a)
            if self.rule == "corrected":
                bad = (1.5 * a * nbrs >= 1.0) & (nbrs > 0)
                if np.any(bad):
                    k = int(np.argmax(bad))
                    raise InvalidParameterError(
                        f"a={self.a!r} is invalid for rule 'corrected': vehicle {k} needs "
                        f"a < 2/(3 n_i) = {2 / (3 * nbrs[k]):.6g} (the bound after [P] eq 31; "
                        "the printed 2 n_i / 3 is wrong)")
            out["a"] = a
            out["beta"] = self.sigma * a * (1.0 - 1.5 * a * nbrs) / safe_n  # eq 33
            if self.rule == "paper" and self.paper_equation == 49:
                out.update(_eq49_constants(state, nbrs, a, self.sigma))
        cache[key] = out
        return out

    # ------------------------------------------------------------------ engine hooks
    def participants(self, state, triggered, t):
        if self.rule != "dfj":
            return triggered
        _, js, _ = _gather(state, np.asarray(triggered, dtype=np.int64))
        return np.union1d(triggered, js)

    def schedule(self, state, surfaced, t):
        surfaced = np.asarray(surfaced, dtype=np.int64)
        const = self.constants(state)
        if self.rule in ("dfj", "relative"):
            idx = np.unique(surfaced)
            if self.rule == "dfj":
                _, js, _ = _gather(state, surfaced)
                idx = np.union1d(surfaced, js)  # everyone whose z_i' changed
            fresh = np.zeros(idx.size, bool)
            fresh[np.searchsorted(idx, surfaced)] = True  # idx is sorted and holds surfaced
            A, B, C = self._relative_coeffs(state, idx, fresh, t, const["mu"])
        else:
            idx = surfaced
            A, B, C = self._paper_coeffs(state, idx, t, const)
        xi = next_trigger_time(A, B, C)
        # an accumulation of events (Zeno) shrinks xi geometrically; below zeno_tol it is
        # reported as 0 so that the engine's zero-interval detection stops the run
        xi = np.where(xi <= self.zeno_tol * max(1.0, abs(t)), 0.0, xi)
        t_now = t + xi
        lo = state.t_rec[idx] + const["tau_min"][idx]
        hi = state.t_rec[idx] + const["tau_max"][idx]
        clamp = np.full(idx.size, CLAMP_NONE, np.int8)
        clamp[t_now < lo] = CLAMP_MIN
        clamp[t_now > hi] = CLAMP_MAX
        times = np.clip(t_now, lo, hi)
        return Schedule(idx, times, clamp)

    # ------------------------------------------------------------------ coefficients
    def _z(self, state, idx, t):
        """``z_i(t)``, ``z_i'`` (with held velocities) and the value ``z_i(t_k)`` used."""
        flat, js, row = _gather(state, idx)
        ff = state.feedforward(t)
        e = state.errors(t, js)
        v = state.u[js] - ff
        data = state.data[flat]
        z = _rowsum(data * e, row, idx.size)
        dz = _rowsum(data * v, row, idx.size)
        zk = (ff - state.u[idx]) / state.gain
        return z, dz, zk

    def _relative_coeffs(self, state, idx, fresh, t, mu):
        z, dz, zk = self._z(state, idx, t)
        w = np.where(fresh[:, None], 0.0, zk - z)  # exactly 0 for the vehicles just updated
        m = mu[idx]
        A = (1.0 - m) * np.sum(dz * dz, axis=1)
        B = -2.0 * (np.sum(w * dz, axis=1) + m * np.sum(z * dz, axis=1))
        C = np.sum(w * w, axis=1) - m * np.sum(z * z, axis=1)
        return A, B, C

    def _paper_coeffs(self, state, idx, t, const):
        """[P] eq 43 (printed or corrected) or eq 49 for the vehicles ``idx`` that
        have just updated at ``t`` (``t_k^i = t``)."""
        flat, js, row = _gather(state, idx)
        off = js != idx[row]
        k = idx.size
        n_i = const["neighbors"][idx][:, None]
        a = const["a"][idx]
        ff = state.feedforward(t)
        vel = state.u - ff                                     # xdot_j(t_k^j) of the records
        age = (t - state.t_rec[js])[:, None]                   # t_k^i - t_k^j
        gamma2 = np.bincount(row[off], weights=np.sum((vel[js] * age) ** 2, axis=1)[off],
                             minlength=k)                      # sum_j |gamma_j|^2
        if self.rule == "corrected":
            z, dz, zk = self._z(state, idx, t)
            beta = const["beta"][idx]
            v_i = vel[idx]
            A = np.sum(v_i * v_i, axis=1) - beta * np.sum(dz * dz, axis=1)
            B = -2.0 * beta * np.sum(zk * dz, axis=1)
            C = -beta * np.sum(zk * zk, axis=1) + self.sigma / (2.0 * n_i[:, 0]) * gamma2
            return A, B, C
        # as printed: rho_i = -sum_j (x_i - x_j)(t_k^i), rho_j = -sum_l (x_j - x_l)(t_k^j)
        if self.paper_equation == 49:
            now = state.positions(t, js)                       # on x ([P] 4.4)
            rec = state.x_rec[js]
        else:
            now = state.errors(t, js)                          # on e = x - x_f
            rec = state.x_rec[js] - state.reference(t, js)
        sign = np.where(off, -1.0, n_i[row, 0])[:, None]       # row of L: n_i, -1
        rho_i = -_rowsum(sign * now, row, k)
        rho_all = vel / state.gain                             # rho_j = u_j / K
        nb = np.zeros((k, state.dim))
        for d in range(state.dim):
            nb[:, d] = np.bincount(row[off], weights=rho_all[js[off], d], minlength=k)
        P = -n_i * rho_i + nb                                  # P_i as printed
        phi_terms = np.where(off[:, None], rho_all[js] * age - rec, 0.0)
        Phi = _rowsum(phi_terms, row, k) + n_i * state.x_rec[idx] - (
            0.0 if self.paper_equation == 49 else n_i * state.reference(t, idx))
        if self.paper_equation == 49:
            beta = const["beta49"][idx]                        # (k, d)
            coeff = self.sigma / const["C49"][idx]             # sigma / C_i per axis
            e_g = np.zeros((k, state.dim))
            for d in range(state.dim):
                # |e_j|^2 + |gamma_j|^2 with e_j = -gamma_j (what i can know at t_k^i)
                g2 = (2.0 * (vel[js, d] * age[:, 0]) ** 2)[off]
                e_g[:, d] = np.bincount(row[off], weights=g2, minlength=k)
            A = np.sum(rho_i ** 2 - beta * P ** 2, axis=1)
            B = np.sum(-2.0 * beta * P * Phi, axis=1)
            C = np.sum(-beta * Phi ** 2 + coeff * e_g, axis=1)
            return A, B, C
        beta = const["beta"][idx]
        A = np.sum(rho_i ** 2, axis=1) - beta * np.sum(P ** 2, axis=1)
        B = -2.0 * beta * np.sum(P * Phi, axis=1)
        C = -beta * np.sum(Phi ** 2, axis=1) + self.sigma / (2.0 * n_i[:, 0]) / (2.0 * a) * gamma2
        return A, B, C

    def lyapunov_matrices(self, closed_loop, law_matrices):
        """dfj is proven with ``V = 1/2 e^T M e`` (DFJ 2012; ``1/2 x^T L x`` in
        consensus): the engine checks and samples that ``V`` when ``M`` is
        symmetric. Other rules keep the law's ``V``."""
        if self.rule != "dfj":
            return law_matrices
        mats = [sp.csr_array(m) for m in closed_loop]
        if any(abs(m - m.T).max() > 0 for m in mats if m.nnz):
            return law_matrices
        return mats


def _eq49_constants(state, nbrs, a, sigma):
    """``C_i = sum_j c_j`` and ``beta_i`` of [P] 4.4 per axis (``c = x_f/|x_f|``)."""
    from ..formation import formation_direction

    pts = np.asarray(state.scenario.formation.points, dtype=float).reshape(state.n, -1)
    adj = state.topology.adjacency
    c49, b49 = np.empty_like(pts), np.empty_like(pts)
    for d in range(pts.shape[1]):
        c = formation_direction(pts[:, d])
        c = c * (np.sign(c.sum()) or 1.0)
        ci = (adj != 0) @ c
        c49[:, d] = np.where(ci != 0, ci, np.inf)
        b49[:, d] = sigma * 2 * a / c49[:, d] * (1 - a / 2 * (ci - nbrs * c ** 2 + 1))
    return {"C49": c49, "beta49": b49}


def trigger_lyapunov_audit(scenario, result, rtol: float = 1e-9) -> dict:
    """Exact check of ``V = 1/2 sum_axes e^T M_s e`` (``M_s`` the symmetric part of
    the law's ``M``; ``1/2 x^T L x`` in consensus, DFJ's function) over a run.

    Between events ``V`` is quadratic in ``t``, so ``V'`` is linear and its sign on
    an interval is decided by its two ends: ``V'(t_a^+)`` and ``V'(t_{a+1}^-)``.

    Returns
    -------
    dict
        ``intervals``, ``increases`` (intervals where ``V' > rtol * K r V`` at an
        end), ``first_increase`` (time or None), ``max_rate`` (largest ``V'``),
        ``V0``, ``V_end``.
    """
    import scipy.sparse as sp

    mats = scenario.law.matrices(scenario.topology, scenario.formation.points, scenario.pinning)
    mats = [sp.csr_array(0.5 * (m + m.T)) for m in mats]
    ev_t = np.unique(result.events.time)
    end = result.stats.get("horizon_reached", scenario.horizon)
    ev_t = ev_t[ev_t <= end]
    grid = np.r_[ev_t, end] if ev_t[-1] < end else ev_t
    if grid.size < 2:
        return {"intervals": 0, "increases": 0, "first_increase": None, "max_rate": 0.0}
    x = result.positions_at(grid)                       # (T, N, d)
    u = result.velocities_at(grid[:-1])                 # held on [t_a, t_{a+1})
    ref = scenario.formation.positions(grid)
    ff = scenario.formation.velocities(grid[:-1])
    e = x - ref
    de = u - ff
    v = np.zeros(grid.size)
    r0 = np.zeros(grid.size - 1)
    r1 = np.zeros(grid.size - 1)
    for k, m in enumerate(mats):
        me = (m @ e[:, :, k].T).T
        v += 0.5 * np.sum(e[:, :, k] * me, axis=1)
        r0 += np.sum(me[:-1] * de[:, :, k], axis=1)
        r1 += np.sum(me[1:] * de[:, :, k], axis=1)
    rmax = max(float(abs(m).sum(axis=1).max()) for m in mats)
    scale = rtol * scenario.gain * rmax * np.maximum(v[:-1], v[1:]) + 1e-300
    bad = (np.maximum(r0, r1) > scale) & (v[:-1] > 1e-20 * max(v[0], 1e-300))
    first = float(grid[:-1][bad][0]) if bad.any() else None
    return {"intervals": int(grid.size - 1), "increases": int(bad.sum()),
            "first_increase": first, "max_rate": float(np.maximum(r0, r1).max()),
            "V0": float(v[0]), "V_end": float(v[-1])}


register_model("self_triggered", SelfTriggered)
