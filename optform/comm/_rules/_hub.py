"""A self-triggered rule for the information hub that needs no listening.

[P]'s premise: a submerged vehicle hears nothing; it learns of its neighbours
only when it surfaces itself and downloads their records from the hub
(satellite). Listening rules (DFJ, :class:`ZDrift`) do not fit it, and rules that
predict as if neighbours held their velocities ([P] eq 43, :class:`Relative`)
are broken by a neighbour that surfaces unannounced.

:class:`HubPromise` is optform's own rule for this setting. It borrows the idea
of *promises* from Bowman, Nowzari & Pappas, "Coordination of multi-agent
systems via asynchronous cloud communication" (CDC 2016, arXiv 1701.03508)
and from Nowzari & Cortés' team-triggered coordination, and the cloud-access
model of Adaldo, Liuzza, Dimarogonas & Johansson (ECC 2015; CDC 2016), but it
is *not* the condition of any of those papers (their texts were not available
to check constants against; the rule is named for what it does).

What each vehicle uploads at a surfacing ``t_k`` (all of it is its own data):
its position and held velocity (the record of [P] eq 24), its held correction
``zhat_i = z_i(t_k)``, and its *promise*: the time ``T_i`` of its next surfacing,
until which it holds its velocity.

What vehicle ``i`` knows, from its download at ``t_k``, about neighbour ``j``:
``j`` holds until ``T_j``. At ``T_j`` its velocity changes by at most ``D1_j``,
because ``j`` obeys the same rule (its own condition bounds how far its next
correction can be from ``zhat_j``); after ``j``'s *following* surfacing, no sooner
than ``T_j + h_j``, by at most ``D2_j``, a bound that holds at all times:

* ``D1_j = K sigma |zhat_j|`` (active ``j``; ``K |zhat_j|`` if it may go idle,
  ``(1 - sigma) |zhat_j| <= epsilon_j``; ``K Z`` for an idle ``j``, which may wake to
  any correction);
* ``D2_j = K Z + |u_j - x_f'|`` with ``Z = sqrt(2 r_max V(t_k))`` (every future ``|z_j|``,
  since ``V`` does not increase; ``r_max`` bounds ``lambda_max(M)``). The hub holds every
  record, each exact until its owner's promised time, so it can give a surfacing
  vehicle the current ``V(t_k)``: one number it computes, not information that a
  submerged vehicle would have had to hear;
* ``h_j = min(sigma, kappa - 1) epsilon_j / (3 K r_j Z)`` (a minimum interval of
  the rule; 0 without dead band), cut by ``tau_max_j`` and the next path break.

Hence, with ``xi = t - t_k``,
``|z_i(t) - zhat_i| <= G_i(xi) = xi |z_i'| + sum_j |M_ij| B_j(t)``, where ``z_i'`` uses the
held velocities and ``B_j`` integrates those bounds past ``T_j`` (piecewise linear),
and ``i`` schedules its next surfacing at the first ``xi`` with
``G_i(xi) = sigma |zhat_i|``. An idle vehicle wakes at the first ``xi`` with
``|z_i(t_k)| + G_i(xi) = kappa epsilon_i``, spaced out by ``IDLE_BACKOFF ** k`` after
``k`` consecutive idle wake-ups: it adds nothing to ``V'``, so its wake time bears
on how soon it corrects, not on the claim, and a converged fleet surfaces ever
more rarely (each wake-up costs one surfacing; without listening nothing tells a
vehicle that its neighbours have all settled).
Simultaneous surfacers (a common path break, the deployment) cannot know each
other's new promises; each takes the worst case ``T_j = t + min(h_j, tau_max_j,
next break)``.

Guarantee (``M`` symmetric, ``tau_min = 0``, stationary formation or surfacing at
every path break): for every active vehicle ``z_i(t) . zhat_i >= (1 - sigma) |zhat_i|^2``
and idle vehicles add nothing, so with ``V = 1/2 e^T M e``

.. math:: V' = -K \\sum_{i\\,\\mathrm{active}} z_i \\cdot \\hat z_i
          \\le -K (1 - \\sigma) \\sum_{i\\,\\mathrm{active}} |\\hat z_i|^2 \\le 0,

by induction over the events (the bounds use ``V <= V(0)``, which the inequality
keeps). With ``epsilon > 0`` every interval of the rule is at least ``h_i`` (no
Zeno: ``G_i(xi) <= 3 K r_i Z xi``), and a vehicle that wakes above the band
corrects: the fleet is driven into ``{|z_i| <= 2 epsilon at every wake-up}``.
The price of not listening: near a neighbour's promised time the bound grows
fast, so intervals cluster after neighbours' surfacings.

Without a dead band no minimum interval is proven, and runs do reach an
accumulation of events: six vehicles on a ring from ``x0 = 0, 1, ..., 5`` stop at
t* = 0.44 s, intervals halving, after 94 surfacings (the engine detects it and stops
there, ``stats["accumulation"]``);
with ``epsilon = 0.01`` the same run reaches 25 s with 569. Use a dead band.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._base import (
    DEADBAND_HYSTERESIS,
    Condition,
    Guarantee,
    LoopData,
    QuadraticCondition,
    RuleData,
    TriggerRule,
)
from ._kernels import (
    NOISE_UNIT,
    condition_breach,
    crossing_tau,
    njit,
    piecewise_linear_crossing,
    report,
    z_rate_size,
)

#: factor by which consecutive idle wake-ups of a vehicle are spaced out
IDLE_BACKOFF = 2.0

__all__ = ["HubPromise"]

_SOURCE = ("optform (this module); promise idea after Bowman, Nowzari & Pappas, CDC 2016 "
           "(arXiv 1701.03508), cloud-access model after Adaldo et al., ECC 2015 / CDC 2016")


@njit(cache=True, nogil=True)
def _next_break(gp, t):
    """First path break strictly after ``t`` (``gp[3]`` breaks, sorted, from ``gp[4]``)."""
    nb = int(gp[3])
    lo = 0
    hi = nb
    while lo < hi:
        mid = (lo + hi) // 2
        if gp[4 + mid] > t:
            hi = mid
        else:
            lo = mid + 1
    return gp[4 + lo] if lo < nb else math.inf


@njit(cache=True, nogil=True)
def hub_kernel(i, t, K, indptr, indices, data, t_rec, x_rec, u, t_hat, e_hat, zhat, idle,
               next_t, extra, offsets, center, ff, vp, gp):
    """See the module docstring. ``vp[:, 0..2] = (epsilon, h_i Z, tau_max)``;
    ``gp = (V(t), sigma, r_max, n_breaks, breaks...)`` (``V(t)`` from the loop)."""
    sigma = gp[1]
    big_z = math.sqrt(2.0 * gp[2] * max(gp[0], 0.0))
    d = x_rec.shape[1]
    z, dz, zs, zr = z_rate_size(i, t, indptr, indices, data, x_rec, t_rec, u, offsets, center,
                                ff)
    g0 = math.sqrt(dz[0] * dz[0] + dz[1] * dz[1] + dz[2] * dz[2])
    zh = 0.0
    off = 0.0
    zn = 0.0
    for k in range(d):
        zh += zhat[i, k] * zhat[i, k]
        off += (z[k] - zhat[i, k]) * (z[k] - zhat[i, k])
        zn += z[k] * z[k]
    zh = math.sqrt(zh)
    if idle[i]:
        offset = math.sqrt(zn)
        target = DEADBAND_HYSTERESIS * vp[i, 0]
    else:
        offset = math.sqrt(off)
        target = sigma * zh
    start = indptr[i]
    m = indptr[i + 1] - start
    pos = np.empty(2 * m)
    dsl = np.empty(2 * m)
    nbk = 0
    nb_now = _next_break(gp, t)
    for p in range(start, indptr[i + 1]):
        j = indices[p]
        if j == i:
            continue
        w = 0.0
        for k in range(d):
            a = abs(data[p, k])
            if a > w:
                w = a
        if w == 0.0:
            continue
        hj = vp[j, 1] / big_z if big_z > 0.0 else 0.0
        tmax = vp[j, 2]
        if t_rec[j] < t:
            tj = next_t[j]
        else:  # surfaced with i just now: its new promise is unknown, take the earliest
            tj = t + min(hj, tmax, nb_now - t)
        if math.isinf(tj):
            continue
        wj = tj + min(hj, tmax, _next_break(gp, tj) - tj)
        zj = 0.0
        vj = 0.0
        for k in range(d):
            zj += zhat[j, k] * zhat[j, k]
            vj += (u[j, k] - ff[k]) * (u[j, k] - ff[k])
        zj = math.sqrt(zj)
        vj = math.sqrt(vj)
        if idle[j]:
            d1 = K * big_z  # an idle j may wake to any correction up to Z
        elif (1.0 - sigma) * zj <= vp[j, 0]:
            d1 = K * zj
        else:
            d1 = K * sigma * zj
        d2 = K * big_z + vj
        if d1 > d2:
            d1 = d2
        pos[nbk] = max(tj - t, 0.0)
        dsl[nbk] = w * d1
        nbk += 1
        pos[nbk] = max(wj - t, 0.0)
        dsl[nbk] = w * (d2 - d1)
        nbk += 1
    if target <= 0.0:
        return 0.0
    xi = piecewise_linear_crossing(offset, g0, pos, dsl, nbk, target)
    # the condition's check (optform.comm._rules._kernels): at the crossing the bound
    # |z_i - zhat_i| <= G_i = target must exceed the round-off of z_i
    tau = crossing_tau(t, xi)
    bad = 0.0
    if tau > 0.0:
        bad = condition_breach(target, target, NOISE_UNIT * (zs[0] + zs[1] + zs[2] + (
            zr[0] + zr[1] + zr[2]) * tau), 0.0)
    if idle[i]:
        # consecutive idle wakes back off (extra[i, 0] counts them): an idle vehicle adds
        # nothing to V', so its wake time bears on the practical ball, not on the claim
        xi *= IDLE_BACKOFF ** extra[i, 0]
        extra[i, 0] += 1.0
    else:
        extra[i, 0] = 0.0
    return report(xi, bad)


@dataclass(frozen=True)
class HubPromise(TriggerRule):
    """No-listening self-triggered rule with promises (module docstring).

    Parameters
    ----------
    sigma : float in (0, 1)
        Allowed drift ``|z_i - zhat_i| <= sigma |zhat_i|``.
    epsilon : float >= 0
        Dead band; > 0 also gives a proven minimum inter-event time.
    clamp : Clamp
        Default ``Clamp()`` (neither bound is needed; ``tau_min > 0`` voids the claim).
    """

    rule_name = "hub"
    listening = False
    source = _SOURCE

    @property
    def kernel(self):
        return hub_kernel

    needs_lyapunov = True

    def constants(self, loop: LoopData, state=None) -> RuleData:
        n = loop.n
        eps = self._epsilon(n)
        r = loop.row_sum
        breaks = np.zeros(0)
        if state is not None and self.clamp.at_path_breaks:
            breaks = state.path_breaks()
        _, tmax = self.clamp.resolve(n, loop.diag, loop.gain)
        h_z = min(self.sigma, DEADBAND_HYSTERESIS - 1.0) * eps / (3.0 * loop.gain * r)
        vp = np.column_stack([eps, h_z, tmax])
        gp = np.r_[0.0, self.sigma, float(r.max()), float(breaks.size), breaks]
        return RuleData(vp=vp, gp=gp, extra=1)

    def minimum_interval(self, loop: LoopData, v0: float) -> np.ndarray:
        """The proven ``h_i`` (s) for initial conditions with ``V(0) <= v0``, ``(N,)``."""
        eps = self._epsilon(loop.n)
        z = math.sqrt(2.0 * float(loop.row_sum.max()) * v0)  # Z can only shrink
        if z == 0:
            return np.full(loop.n, np.inf)
        return min(self.sigma, DEADBAND_HYSTERESIS - 1.0) * eps / (
            3.0 * loop.gain * loop.row_sum * z)

    def ball_radius(self, loop: LoopData) -> np.ndarray:
        """``2 epsilon_i`` (inf without a dead band): the ball its guarantee states."""
        eps = self._epsilon(loop.n)
        return np.where(eps > 0, DEADBAND_HYSTERESIS * eps, np.inf)

    def guarantee(self) -> Guarantee:
        return Guarantee(
            claim="V non-increasing", lyapunov="V = 1/2 sum_axes e^T M e",
            assumptions=("M symmetric", "no listening: each vehicle uses only what it "
                         "downloaded at its own surfacing (records, corrections, promises)",
                         "tau_min = 0", "stationary formation, or surfacing at every path break"),
            source=_SOURCE,
            ball=(f"idle vehicles keep |z_i| <= {2 * self.epsilon:g}" if self.epsilon else None),
            min_interval=("h_i = min(sigma, 1) epsilon_i / (3 K r_i sqrt(2 r_max V(0)))"
                          if self.epsilon else None),
            proven=True)

    def quadratic_condition(self, loop: LoopData) -> QuadraticCondition | None:
        """``|z_i - zhat_i| <= sigma |zhat_i|`` for every active vehicle (``w = zhat - z``,
        ``e' = -K (M e + w)``): ``(1 - sigma^2) w^2 - 2 sigma^2 z w - sigma^2 z^2 <= 0``;
        None with a dead band (idle vehicles do not correct)."""
        if self.epsilon > 0:
            return None
        s2 = self.sigma ** 2
        n = loop.n
        q = np.column_stack([np.full(n, -s2), np.full(n, -s2), np.full(n, 1.0 - s2)])
        return QuadraticCondition("correction", q, _SOURCE)

    def conditions(self, loop: LoopData) -> list[Condition]:
        conds = self._common_conditions(loop)
        conds.append(Condition(
            "epsilon > 0 (minimum interval)", self.epsilon > 0 or None, self.epsilon, 0.0, ">",
            "G_i(xi) <= 3 K r_i Z xi gives intervals >= h_i",
            "without a dead band no minimum interval is proven (Zeno is detected, not excluded)"))
        return conds
