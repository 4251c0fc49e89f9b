"""Rules that bound the drift of ``z_i`` since the vehicle's update.

A vehicle that updated at ``t_k`` holds ``u_i = x_f' - K zhat_i`` with
``zhat_i = z_i(t_k)``. With ``V = 1/2 e^T M e`` (``M`` symmetric, stationary
formation) the exact identity

.. math:: V' = -K \\sum_i z_i(t) \\cdot \\hat z_i

holds, so keeping ``|z_i(t) - zhat_i| <= sigma |z_i(t)|`` for every vehicle gives
``z_i . zhat_i >= (1 - sigma) |z_i|^2`` and ``V' <= -K (1 - sigma) sum |z_i|^2``,
*provided every vehicle's prediction of its own ``z_i(t)`` is right*.

:class:`ZDrift` makes the predictions right by listening: when a vehicle
triggers, its neighbours surface and update too, and every vehicle within two
hops re-predicts from exact data. This is the rule optform called ``"dfj"``
before version 0.2 (with ``sigma`` there equal to ``sigma_old a r_i (2 - a r_i)``
squared-rooted here); it is sound but it is not DFJ's condition. Without a dead band it is not
Zeno-free: a vehicle with ``zhat_i = 0`` (or ``z_i`` near zero while its
neighbours move) must update again at once, so six vehicles on a ring from
``x0 = 0, 1, ..., 5`` stop at an accumulation of events at t = 0.44 s (the engine
detects it, ``stats["accumulation"]``); with ``epsilon = 0.01`` the same run reaches
25 s with 204 surfacings and the guarantee names a minimum interval.

:class:`Relative` uses the same condition without listening (only the
triggering vehicle surfaces; [P]'s premise). A neighbour that surfaces
mid-interval changes its velocity unannounced and the prediction is broken,
so ``V`` can increase; its convergence rests on the clamp ``tau_max < 1/(K M_ii)``,
which is a property of the schedule, not of the rule. In 1-D its next time is
``xi* = sigma |z_k| / ((1 +- sigma) |z'|)`` (``+`` when ``z_k z' < 0``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._base import Condition, Guarantee, LoopData, QuadraticCondition, RuleData, TriggerRule
from ._clamp import Clamp
from ._kernels import (
    DEADBAND_HYSTERESIS,
    NOISE_UNIT,
    condition_breach,
    condition_undecidable,
    crossing_tau,
    first_crossing,
    njit,
    report,
    sq_noise,
    wake_time,
    z_rate_size,
)

__all__ = ["ZDrift", "Relative"]


@njit(cache=True, nogil=True)
def _drift_sides(tau, zh, z, dz, s, r, mu, lim, idle):
    """``(P, N, dP, dN)`` of ``|zhat_i - z_i|^2 <= mu |z_i|^2`` (active) or of
    ``|z_i|^2 <= lim^2`` (idle) at ``tau`` (:mod:`._kernels`)."""
    y0 = z[0] + dz[0] * tau
    y1 = z[1] + dz[1] * tau
    y2 = z[2] + dz[2] * tau
    d0 = NOISE_UNIT * (s[0] + r[0] * tau)
    d1 = NOISE_UNIT * (s[1] + r[1] * tau)
    d2 = NOISE_UNIT * (s[2] + r[2] * tau)
    zz = y0 * y0 + y1 * y1 + y2 * y2
    dzz = sq_noise(y0, y1, y2, d0, d1, d2)
    if idle:
        return zz, lim * lim, dzz, 0.0
    w0 = zh[0] - y0
    w1 = zh[1] - y1
    w2 = zh[2] - y2
    return w0 * w0 + w1 * w1 + w2 * w2, mu * zz, sq_noise(w0, w1, w2, d0, d1, d2), mu * dzz


@njit(cache=True, nogil=True)
def drift_kernel(i, t, K, indptr, indices, data, t_rec, x_rec, u, t_hat, e_hat, zhat, idle,
                 next_t, extra, offsets, center, ff, vp, gp):
    """First time ``|zhat_i - z_i(t + xi)|^2 > mu |z_i(t + xi)|^2`` (``mu = sigma^2``),
    ``z_i`` predicted linearly with the held velocities; checked at ``tau = 0`` and at the
    crossing (:mod:`._kernels`)."""
    z, dz, s, r = z_rate_size(i, t, indptr, indices, data, x_rec, t_rec, u, offsets, center, ff)
    mu = vp[i, 1]
    lim = DEADBAND_HYSTERESIS * vp[i, 0]
    zh = (zhat[i, 0], zhat[i, 1] if zhat.shape[1] > 1 else 0.0,
          zhat[i, 2] if zhat.shape[1] > 2 else 0.0)
    if idle[i]:
        xi = wake_time(z, dz, vp[i, 0])
    else:
        d = x_rec.shape[1]
        a = 0.0
        b = 0.0
        c = 0.0
        for k in range(d):
            w = zhat[i, k] - z[k]
            a += (1.0 - mu) * dz[k] * dz[k]
            b += -2.0 * (w * dz[k] + mu * z[k] * dz[k])
            c += w * w - mu * z[k] * z[k]
        xi = first_crossing(a, b, c)
    bad = 0.0
    if t_hat[i] < t:  # not updated here: tau = 0 ends its previous interval
        p, n, dp, dn = _drift_sides(0.0, zh, z, dz, s, r, mu, lim, idle[i])
        bad = condition_undecidable(p, n, dp, dn)
    tau = crossing_tau(t, xi)
    if tau > 0.0:
        p, n, dp, dn = _drift_sides(tau, zh, z, dz, s, r, mu, lim, idle[i])
        bad = max(bad, condition_breach(p, n, dp, dn))
    return report(xi, bad)


@dataclass(frozen=True)
class ZDrift(TriggerRule):
    """Listening rule: ``|z_i(t) - zhat_i| <= sigma |z_i(t)|`` with neighbours that
    surface and update at every trigger (module docstring).

    Parameters
    ----------
    sigma : float in (0, 1)
    epsilon : float >= 0
        Dead band.
    clamp : Clamp
        Default ``Clamp()`` (the proof needs neither bound).
    """

    rule_name = "zdrift"
    listening = True
    neighbours_upload = True
    neighbours_update = True
    reschedule_neighbours = True
    source = ("optform: exact identity V' = -K sum z_i . zhat_i with listening (the "
              "'dfj' rule of optform 0.1)")

    @property
    def kernel(self):
        return drift_kernel

    def constants(self, loop: LoopData, state=None) -> RuleData:
        vp = np.column_stack([self._epsilon(loop.n), np.full(loop.n, self.sigma ** 2)])
        return RuleData(vp=vp, gp=np.zeros(1))

    def quadratic_condition(self, loop: LoopData) -> QuadraticCondition | None:
        """``|zhat_i - z_i|^2 <= sigma^2 |z_i|^2`` (``e' = -K (M e + w)``, ``w = zhat - z``),
        kept by listening; None with a dead band."""
        if self.epsilon > 0:
            return None
        n = loop.n
        q = np.column_stack([np.full(n, -self.sigma ** 2), np.zeros(n), np.ones(n)])
        return QuadraticCondition("correction", q, self.source)

    def guarantee(self) -> Guarantee:
        return Guarantee(
            claim="V non-increasing", lyapunov="V = 1/2 sum_axes e^T M e",
            assumptions=("M symmetric", "listening: neighbours surface and update at every "
                         "trigger; vehicles within two hops re-predict",
                         "tau_min = 0", "stationary formation, or surfacing at every path break"),
            source=self.source,
            ball=(f"idle vehicles keep |z_i| <= {2 * self.epsilon:g}" if self.epsilon else None),
            min_interval=("sigma epsilon / ((1 + sigma) K r_i Z), Z = sqrt(2 r_max V(0)): an "
                          "active vehicle keeps |z_i| >= |zhat_i| / (1 + sigma) > epsilon / (1 + "
                          "sigma)" if self.epsilon else None),
            proven=True)

    def ball_radius(self, loop: LoopData) -> np.ndarray:
        """``2 epsilon_i`` (``DEADBAND_HYSTERESIS epsilon_i``; inf without a dead band): an
        idle vehicle wakes, listening, before its exactly predicted ``|z_i|`` exceeds it."""
        eps = self._epsilon(loop.n)
        return np.where(eps > 0, DEADBAND_HYSTERESIS * eps, np.inf)

    def minimum_interval(self, loop: LoopData, v0: float) -> np.ndarray:
        """``sigma epsilon_i / ((1 + sigma) K r_i Z)``, ``Z = sqrt(2 r_max v0)`` (s)."""
        eps = self._epsilon(loop.n)
        z = np.sqrt(2.0 * float(loop.row_sum.max()) * max(float(v0), 0.0))
        if z == 0:
            return np.zeros(loop.n)
        return self.sigma * eps / ((1.0 + self.sigma) * loop.gain * loop.row_sum * z)


@dataclass(frozen=True)
class Relative(ZDrift):
    """Hub rule without listening: the condition of :class:`ZDrift` evaluated only by
    the vehicle that surfaces (``rule="relative"``, docs/corrections.md, D3). No proof: measured, not
    certified. Default clamp ``Clamp("auto", "auto")`` (``tau_max_i = 0.99/(K M_ii)``),
    on which its convergence rests."""

    clamp: Clamp = field(default_factory=lambda: Clamp("auto", "auto"))

    rule_name = "relative"
    listening = False
    neighbours_upload = False
    neighbours_update = False
    reschedule_neighbours = False
    source = ("optform (relative threshold on the hub's prediction); no proof: a neighbour's "
              "surfacing breaks the prediction")

    def guarantee(self) -> Guarantee:
        return Guarantee(
            claim="V non-increasing", lyapunov="V = 1/2 sum_axes e^T M e",
            assumptions=("predictions assume no neighbour surfaces meanwhile, which the hub "
                         "model does not ensure",),
            source=self.source + " (the claim holds only while the predictions hold: not proven)",
            proven=False)

    def quadratic_condition(self, loop: LoopData) -> QuadraticCondition | None:
        """None: without listening the condition is not kept (no proof)."""
        return None

    def conditions(self, loop: LoopData) -> list[Condition]:
        return self._common_conditions(loop)
