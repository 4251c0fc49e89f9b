"""[P]'s own self-triggered conditions, as printed (eqs 43 and 49) and corrected.

[P] 4.3 derives, for the hub model (only the triggering vehicle surfaces), the
condition (43)

.. math:: |\\rho_i \\xi_i|^2 \\le \\beta (P_i \\xi_i + \\Phi_i)^2
          - \\frac{\\sigma_i}{2 |N_i|} \\sum_{j \\in N_i} \\frac{1}{2a} \\gamma_j^2 ,
          \\qquad \\beta_i = \\frac{\\sigma_i a (1 - \\frac32 a |N_i|)}{|N_i|}  \\;(33),

with ``rho_i = -sum_j (x_i - x_j)(t_k^i)``, ``rho_j = -sum_l (x_j - x_l)(t_k^j)``,
``P_i = -|N_i| rho_i + sum_j rho_j``, ``Phi_i = sum_j rho_j (t_k^i - t_k^j) + |N_i| x_i(t_k^i)
- sum_j x_j(t_k^j)`` (40) and ``gamma_j = xdot_j(t_k^j)(t_k^i - t_k^j)``; 4.4 gives the
weighted-law version (49), per axis with ``C_i = sum_j c_j``. :class:`PaperRule`
implements them exactly as printed (on ``e = x - x_f`` for eq 43, on ``x`` for eq 49).

Audit (reproduced by the tests and ``optform study audit_trigger_rules``): the
bound after (31) is ``a < 2/(3 n_i)``, not ``2 n_i / 3``; (34) counts ``1/(2a)``
twice; (40) has a sign error (``z_i(t_k + xi) = Phi_i + P_i xi`` with
``Phi_i = z_i(t_k)``); the ``gamma`` term does not depend on ``xi``, so the condition
is often violated at ``xi = 0`` and without ``tau_min`` the rule re-triggers for
ever (the engine stops at that accumulation of events, ``stats["accumulation"]``);
and the prediction assumes no neighbour surfaces meanwhile, so ``V`` can increase.
:class:`CorrectedRule` fixes the algebra (``Phi_i = z_i(t_k)``, ``P_i = z_i'``, the
``gamma`` term counted once, ``a < 2/(3 n_i)``); the last two objections remain, so
neither rule claims
anything: both are measured, and both default to the clamp
``Clamp("auto", "auto")`` on which their convergence rests.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..._validation import check_positive, describe
from ...errors import InvalidParameterError
from ._base import Condition, Guarantee, LoopData, RuleData, TriggerRule
from ._clamp import Clamp
from ._kernels import (
    NOISE_UNIT,
    condition_breach,
    crossing_tau,
    error_at,
    first_crossing,
    njit,
    report,
    wake_time,
    z_and_rate,
    z_rate_size,
)

__all__ = ["PaperRule", "CorrectedRule"]

_SOURCE = "[P] 4.3 eq 43 (consensus) and 4.4 eq 49 (weighted formation law), as printed"


@njit(cache=True, nogil=True)
def _neighbour_sums(i, t, K, indptr, indices, t_rec, x_rec, u, offsets, center, ff, on_x, d):
    """Sums over the neighbours ``j != i`` used by eqs 40-43 (triples): ``sum now_j``,
    ``sum rho_j``, ``sum (rho_j age_j - rec_j)``, ``sum |gamma_j|^2`` and, per axis,
    ``sum 2 (v_j age_j)^2``; then, summed over the axes, the magnitude sums that bound the
    round-off of the first three (:mod:`._kernels`)."""
    s_now = [0.0, 0.0, 0.0]
    s_rho = [0.0, 0.0, 0.0]
    s_phi = [0.0, 0.0, 0.0]
    s_g = [0.0, 0.0, 0.0]
    g2 = 0.0
    m_now = m_rho = m_phi = 0.0
    for p in range(indptr[i], indptr[i + 1]):
        j = indices[p]
        if j == i:
            continue
        age = t - t_rec[j]
        for k in range(d):
            vel = u[j, k] - ff[k]
            if on_x:
                now = x_rec[j, k] + u[j, k] * (t - t_rec[j])
                rec = x_rec[j, k]
                ref = 0.0
            else:
                now = error_at(j, k, t, x_rec, t_rec, u, offsets, center)
                rec = x_rec[j, k] - (offsets[j, k] + center[k])
                ref = abs(offsets[j, k] + center[k])
            s_now[k] += now
            s_rho[k] += vel / K
            s_phi[k] += vel / K * age - rec
            g = vel * age
            g2 += g * g
            s_g[k] += 2.0 * g * g
            m_now += abs(x_rec[j, k]) + abs(u[j, k] * age) + ref
            m_rho += abs(u[j, k]) + abs(ff[k])
            m_phi += abs(vel / K * age) + abs(x_rec[j, k]) + ref
    return s_now, s_rho, s_phi, g2, s_g, (m_now, m_rho / K, m_phi)


@njit(cache=True, nogil=True)
def _printed_breach(i, t, K, xi, x_rec, t_rec, u, offsets, center, vp, n_i, s_now, s_rho, s_phi,
                    mags, gam, on_x):
    """The check of :mod:`._kernels` for eqs 43/49, ``|rho xi|^2 + gamma <= sum_k beta_k
    (P_k xi + Phi_k)^2``, at the crossing (the kernels run only for a vehicle that has just
    surfaced: at ``tau = 0`` the condition is the rule's fresh decision)."""
    d = x_rec.shape[1]
    tau = crossing_tau(t, xi)
    if not tau > 0.0:
        return 0.0
    p = gam
    n = dn = dp = 0.0
    for k in range(d):
        m_now, m_rho, m_phi = mags  # summed over the axes (a bound for each)
        if on_x:
            own = x_rec[i, k] + u[i, k] * (t - t_rec[i])
            ref = 0.0
            phi = s_phi[k] + n_i * x_rec[i, k]
            beta = vp[i, 3 + k]
        else:
            own = error_at(i, k, t, x_rec, t_rec, u, offsets, center)
            ref = abs(offsets[i, k] + center[k])
            phi = s_phi[k] + n_i * x_rec[i, k] - n_i * (offsets[i, k] + center[k])
            beta = vp[i, 3]
        rho_i = -(n_i * own - s_now[k])
        pp = -n_i * rho_i + s_rho[k]
        dr = NOISE_UNIT * (n_i * (abs(x_rec[i, k]) + abs(u[i, k] * (t - t_rec[i])) + ref) + m_now)
        dpp = n_i * dr + NOISE_UNIT * m_rho
        dph = NOISE_UNIT * (m_phi + n_i * abs(x_rec[i, k]) + n_i * ref)
        a = rho_i * tau
        y = pp * tau + phi
        p += a * a
        n += beta * y * y
        dp += 2.0 * abs(a) * dr * tau
        dn += beta * 2.0 * abs(y) * (dpp * tau + dph)
    return condition_breach(p, n, dp + NOISE_UNIT * gam, dn)


@njit(cache=True, nogil=True)
def paper43_kernel(i, t, K, indptr, indices, data, t_rec, x_rec, u, t_hat, e_hat, zhat, idle,
                   next_t, extra, offsets, center, ff, vp, gp):
    """[P] eq 43 as printed; ``vp[i] = (epsilon, n_i, a_i, beta_i)``, ``gp = (V(t), sigma)``."""
    if idle[i]:
        z, dz = z_and_rate(i, t, indptr, indices, data, x_rec, t_rec, u, offsets, center, ff)
        return wake_time(z, dz, vp[i, 0])
    d = x_rec.shape[1]
    n_i = vp[i, 1]
    a = vp[i, 2]
    beta = vp[i, 3]
    s_now, s_rho, s_phi, g2, s_g, mags = _neighbour_sums(i, t, K, indptr, indices, t_rec, x_rec,
                                                         u, offsets, center, ff, False, d)
    aa = 0.0
    bb = 0.0
    cc = 0.0
    for k in range(d):
        own = error_at(i, k, t, x_rec, t_rec, u, offsets, center)
        rho_i = -(n_i * own - s_now[k])
        pp = -n_i * rho_i + s_rho[k]
        phi = s_phi[k] + n_i * x_rec[i, k] - n_i * (offsets[i, k] + center[k])
        aa += rho_i * rho_i - beta * pp * pp
        bb += -2.0 * beta * pp * phi
        cc += -beta * phi * phi
    gam = gp[1] / (2.0 * n_i) / (2.0 * a) * g2
    cc += gam
    xi = first_crossing(aa, bb, cc)
    bad = _printed_breach(i, t, K, xi, x_rec, t_rec, u, offsets, center, vp, n_i, s_now, s_rho,
                          s_phi, mags, gam, False)
    return report(xi, bad)


@njit(cache=True, nogil=True)
def paper49_kernel(i, t, K, indptr, indices, data, t_rec, x_rec, u, t_hat, e_hat, zhat, idle,
                   next_t, extra, offsets, center, ff, vp, gp):
    """[P] eq 49 as printed (on ``x``), summed over axes as eq 50;
    ``vp[i] = (epsilon, n_i, a_i, beta49 x3, C49 x3)``."""
    if idle[i]:
        z, dz = z_and_rate(i, t, indptr, indices, data, x_rec, t_rec, u, offsets, center, ff)
        return wake_time(z, dz, vp[i, 0])
    d = x_rec.shape[1]
    n_i = vp[i, 1]
    s_now, s_rho, s_phi, g2, s_g, mags = _neighbour_sums(i, t, K, indptr, indices, t_rec, x_rec,
                                                         u, offsets, center, ff, True, d)
    aa = 0.0
    bb = 0.0
    cc = 0.0
    gam = 0.0
    for k in range(d):
        own = x_rec[i, k] + u[i, k] * (t - t_rec[i])
        rho_i = -(n_i * own - s_now[k])
        pp = -n_i * rho_i + s_rho[k]
        phi = s_phi[k] + n_i * x_rec[i, k]
        beta = vp[i, 3 + k]
        aa += rho_i * rho_i - beta * pp * pp
        bb += -2.0 * beta * pp * phi
        g = gp[1] / vp[i, 6 + k] * s_g[k]
        cc += -beta * phi * phi + g
        gam += g
    xi = first_crossing(aa, bb, cc)
    bad = _printed_breach(i, t, K, xi, x_rec, t_rec, u, offsets, center, vp, n_i, s_now, s_rho,
                          s_phi, mags, gam, True)
    return report(xi, bad)


@njit(cache=True, nogil=True)
def corrected_kernel(i, t, K, indptr, indices, data, t_rec, x_rec, u, t_hat, e_hat, zhat, idle,
                     next_t, extra, offsets, center, ff, vp, gp):
    """Eq 43 with the algebra fixed; ``vp[i] = (epsilon, n_i, a_i, beta_i)``; checked at
    ``tau = 0`` and at the crossing (:mod:`._kernels`)."""
    z, dz, s, r = z_rate_size(i, t, indptr, indices, data, x_rec, t_rec, u, offsets, center, ff)
    if idle[i]:
        return wake_time(z, dz, vp[i, 0])
    d = x_rec.shape[1]
    n_i = vp[i, 1]
    beta = vp[i, 3]
    g2 = 0.0
    for p in range(indptr[i], indptr[i + 1]):
        j = indices[p]
        if j == i:
            continue
        age = t - t_rec[j]
        for k in range(d):
            g = (u[j, k] - ff[k]) * age
            g2 += g * g
    aa = 0.0
    bb = 0.0
    cc = 0.0
    vv = 0.0
    for k in range(d):
        v = u[i, k] - ff[k]
        vv += v * v
        aa += v * v - beta * dz[k] * dz[k]
        bb += -2.0 * beta * zhat[i, k] * dz[k]
        cc += -beta * zhat[i, k] * zhat[i, k]
    gam = gp[1] / (2.0 * n_i) * g2
    cc += gam
    xi = first_crossing(aa, bb, cc)
    # at the crossing: |v xi|^2 + gamma <= beta |zhat + z' xi|^2 (zhat and v are stored,
    # z' has round-off; run only at the vehicle's own surfacing)
    bad = 0.0
    tau = crossing_tau(t, xi)
    if tau > 0.0:
        n = 0.0
        dn = 0.0
        for k in range(d):
            y = zhat[i, k] + dz[k] * tau
            n += beta * y * y
            dn += beta * 2.0 * abs(y) * NOISE_UNIT * r[k] * tau
        p = vv * tau * tau + gam
        bad = condition_breach(p, n, NOISE_UNIT * p, dn)
    return report(xi, bad)


def _eq49_constants(state, nbrs, a, sigma):
    """``C_i = sum_j c_j`` and ``beta_i`` of [P] 4.4 per axis (``c = x_f/|x_f|``)."""
    from ...formation import formation_direction

    pts = np.asarray(state.scenario.formation.points, dtype=float).reshape(state.n, -1)
    adj = state.topology.adjacency
    c49 = np.full((state.n, 3), np.inf)
    b49 = np.zeros((state.n, 3))
    for d in range(pts.shape[1]):
        c = formation_direction(pts[:, d])
        c = c * (np.sign(c.sum()) or 1.0)
        ci = (adj != 0) @ c
        c49[:, d] = np.where(ci != 0, ci, np.inf)
        b49[:, d] = sigma * 2 * a / c49[:, d] * (1 - a / 2 * (ci - nbrs * c ** 2 + 1))
    return b49, c49


@dataclass(frozen=True)
class PaperRule(TriggerRule):
    """[P]'s condition as printed (module docstring): ``equation=43`` (consensus, on
    ``e = x - x_f``) or ``49`` (weighted formation law, on ``x``).

    Parameters
    ----------
    equation : {43, 49}
    a : float > 0, optional
        Default ``1/(3 n_i)`` per vehicle (it maximises ``beta_i`` of eq 33); any
        ``a > 0`` is accepted, as printed.
    clamp : Clamp
        Default ``Clamp("auto", "auto")``: ``tau_max_i = 0.99/(K M_ii)``,
        ``tau_min = 0.01 tau_max_i`` (without it the rule re-triggers at once for ever:
        an accumulation of events, where the engine stops).
    """

    equation: int = 43
    a: float | None = None
    clamp: Clamp = field(default_factory=lambda: Clamp("auto", "auto"))

    rule_name = "paper"
    source = _SOURCE

    def __post_init__(self):
        super().__post_init__()
        if isinstance(self.equation, bool) or self.equation not in (43, 49):
            raise InvalidParameterError(
                f"equation={describe(self.equation)} is invalid: expected 43 or 49")
        if self.a is not None:
            object.__setattr__(self, "a", check_positive("a", self.a))

    @property
    def kernel(self):
        return paper49_kernel if self.equation == 49 else paper43_kernel

    def _young(self, loop: LoopData) -> tuple[np.ndarray, np.ndarray]:
        nbrs = loop.neighbours
        safe = np.maximum(nbrs, 1.0)
        a = 1.0 / (3.0 * safe) if self.a is None else np.full(loop.n, self.a)
        return nbrs, a

    def constants(self, loop: LoopData, state=None) -> RuleData:
        nbrs, a = self._young(loop)
        safe = np.maximum(nbrs, 1.0)
        beta = self.sigma * a * (1.0 - 1.5 * a * nbrs) / safe  # eq 33
        eps = self._epsilon(loop.n)
        if self.equation == 49:
            if state is None:
                b49 = np.zeros((loop.n, 3))
                c49 = np.full((loop.n, 3), np.inf)
            else:
                b49, c49 = _eq49_constants(state, nbrs, a, self.sigma)
            vp = np.column_stack([eps, safe, a, b49, c49])
        else:
            vp = np.column_stack([eps, safe, a, beta])
        return RuleData(vp=vp, gp=np.array([0.0, self.sigma]))

    def guarantee(self) -> Guarantee:
        return Guarantee(
            claim="V non-increasing", lyapunov="V = 1/2 x^T L x ([P] eq 28)",
            assumptions=("as printed; see the audit in the module docstring",),
            source=_SOURCE + ": [P] claims 'the control guarantees convergence due to the "
            "decreasing potential'; audited: no valid proof (sign error in (40), gamma term "
            "independent of xi, neighbours' surfacings unpredicted)", proven=False)

    def conditions(self, loop: LoopData) -> list[Condition]:
        conds = self._common_conditions(loop)
        nbrs, a = self._young(loop)
        printed = 2.0 * nbrs / 3.0
        bound = 2.0 / (3.0 * np.maximum(nbrs, 1.0))
        k = int(np.argmax(a / bound))
        met = "met" if np.all(a < printed) else "not met"
        conds.append(Condition(
            "printed bound a < 2 n_i / 3", None, float(a[k]), float(printed[k]), "<",
            "[P] after eq 31 (wrong: 1 - 3 n_i a / 2 > 0 needs a < 2/(3 n_i))",
            f"informational ({met}): the printed bound is not the right one", k))
        conds.append(Condition(
            "a < 2/(3 n_i)", bool(np.all(a < bound)), float(a[k]), float(bound[k]), "<",
            "beta_i > 0 in eq 33", f"vehicle {k}", k))
        return conds


@dataclass(frozen=True)
class CorrectedRule(PaperRule):
    """Eq 43 with [P]'s algebra fixed (module docstring); needs ``a < 2/(3 n_i)``."""

    rule_name = "corrected"
    source = "[P] eq 43 with the algebra fixed (optform audit)"

    def __post_init__(self):
        super().__post_init__()
        if self.equation != 43:
            raise InvalidParameterError(
                f"equation={self.equation!r} is invalid for rule 'corrected': expected 43")

    @property
    def kernel(self):
        return corrected_kernel

    def constants(self, loop: LoopData, state=None) -> RuleData:
        nbrs, a = self._young(loop)
        bad = (1.5 * a * nbrs >= 1.0) & (nbrs > 0)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise InvalidParameterError(
                f"a={self.a!r} is invalid for rule 'corrected': vehicle {k} needs "
                f"a < 2/(3 n_i) = {2 / (3 * nbrs[k]):.6g} (the bound after [P] eq 31; "
                "the printed 2 n_i / 3 is wrong)")
        return super().constants(loop, state)

    def guarantee(self) -> Guarantee:
        return Guarantee(
            claim="V non-increasing", lyapunov="V = 1/2 sum_axes e^T M e",
            assumptions=("the prediction assumes no neighbour surfaces meanwhile",),
            source=self.source + " (intended by the derivation; not proven)", proven=False)
