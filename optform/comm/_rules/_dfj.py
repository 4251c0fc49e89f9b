"""Dimarogonas-Frazzoli-Johansson triggering and its dynamic variant (listening rules).

DFJ: D. V. Dimarogonas, E. Frazzoli, K. H. Johansson, "Distributed event-triggered
control for multi-agent systems", IEEE TAC 57(5), 2012 (Theorem 3, distributed
rule), and its self-triggered form in "Distributed self-triggered control for
multi-agent systems", CDC 2010. Each agent broadcasts its state at its events;
every agent applies ``u_i = -K sum_j L_ij xhat_j`` with the neighbours' last
*broadcast* states ``xhat`` (its own included). With the *state-measurement
error* ``eps_i = xhat_i - x_i(t)`` and ``z_i = (L x)_i`` (true states), agent ``i``
keeps its control while

.. math:: |\\varepsilon_i|^2 \\le \\sigma \\frac{a (1 - a n_i)}{n_i} |z_i|^2,
          \\qquad 0 < a < 1/n_i, \\; 0 < \\sigma < 1,

as printed (DFJ 2012 eq. (17)). Then ``V = 1/2 x^T L x`` never increases:
``V' <= -K sum_i (1 - sigma)(1 - a n_i) |z_i|^2``.

Where optform departs from the source, and why:

* Formations and pinning. The proof only uses ``M = M^T``: with ``e = x - x_f``,
  ``z = M e`` and ``r_i = sum_j |M_ij|`` (``2 n_i`` in consensus) the same Young
  split gives the condition ``|eps_i|^2 <= mu_i |z_i|^2`` with
  ``mu_i = sigma (2 a_i / r_i)(1 - a_i r_i / 2)``, which is DFJ's constant exactly
  when ``M = L`` (``r_i = 2 n_i``).
* Per-vehicle ``a_i``. DFJ use one ``a`` for all agents (``a < 1/max n_i``). A
  vector ``a`` is accepted with the Young split taken with ``j``'s constant on the
  ``z_i eps_j`` terms; then
  ``V' <= -K sum_i c_i |z_i|^2``,
  ``c_i = 1 - s_i/2 - sigma (1 - a_i r_i/2)``, ``s_i = M_ii a_i + sum_{j!=i} |M_ij| a_j``,
  and the claim needs every ``c_i > 0`` (:meth:`DFJ.conditions` checks it; with a
  common ``a`` it reduces to ``a < 2/r_i``).
* Self-triggered prediction. Agent ``i`` predicts its ``eps_i`` and ``z_i`` from its
  neighbours' states and controls; whenever one of those changes (a neighbour's
  broadcast changes the controls of that neighbour's neighbours) the prediction
  is redone. optform does this from exact data for every vehicle within two hops
  of a broadcast. This *listening* is what the proof needs and what submerged
  vehicles cannot do; under [P]'s premise every listener must surface, and the
  events table marks those rows (``role = 1``).
* Dead band (``epsilon > 0``), two parts. (i) The condition gets the offset of
  practical event-triggered consensus, ``|eps_i|^2 <= mu_i |z_i|^2 + epsilon^2``: then
  ``V' <= -K sum_active (c_i |z_i|^2 - w_i epsilon^2)`` (``w_i = r_i / (2 a_i)``), so ``V``
  decreases outside the ball ``sum c_i |z_i|^2 <= sum w_i epsilon^2``, and every interval
  is at least ``epsilon / |u_i - x_f'|`` (no Zeno; DFJ's own condition is Zeno where
  ``z_i`` crosses zero while the neighbours move). (ii) A vehicle goes idle at its own
  broadcast when ``|(M xhat)_i| <= epsilon`` (its measurement error is then zero and
  stays zero, since it holds the formation's velocity) and turns active when a
  broadcast it hears raises its correction above ``epsilon``; idle vehicles add
  nothing to ``V'`` and need no timer, so a fleet that is all idle stops
  communicating.
* Zeno. DFJ prove that not every agent is Zeno; a single agent can be (its
  ``z_i`` crossing zero while neighbours move). With ``tau_min = 0`` the engine
  detects an accumulation and stops the run there (``stats["accumulation"]``); a
  positive ``tau_min`` avoids it but voids the claim while it acts.

Dynamic variant (Girard, "Dynamic triggering mechanisms for event-triggered
control", IEEE TAC 60(7) 2015; Yi, Yang, Wu, Johansson, "Dynamic event-triggered
and self-triggered control for multi-agent systems", IEEE TAC 64(8) 2019): the
static slack ``s_i = w_i (mu_i |z_i|^2 - |eps_i|^2)``, ``w_i = r_i / (2 a_i)``, feeds an
internal variable ``eta_i' = K s_i`` (``eta_i(0) = 0``; the decay ``-beta eta`` of the
sources is taken as ``beta = 0``, which gives the longest intervals and keeps the
proof), and agent ``i`` broadcasts when ``eta_i + theta K s_i < 0``. Then
``eta_i >= 0`` and ``W = V + sum_i eta_i`` never increases
(``W' <= -K sum_i c_i |z_i|^2``), so ``V(t) <= V(0)`` and ``z -> 0``; ``V`` itself may
increase while credit ``eta`` is spent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..._validation import check_positive, describe
from ...errors import InvalidParameterError
from ._base import (
    Condition,
    Guarantee,
    GuaranteePart,
    LoopData,
    QuadraticCondition,
    RuleData,
    TriggerRule,
)
from ._kernels import (
    NOISE_UNIT,
    condition_breach,
    condition_undecidable,
    crossing_tau,
    cubic_first_crossing,
    error_at,
    first_crossing,
    njit,
    report,
    sq_noise,
    z_rate_size,
)

__all__ = ["DFJ", "DynamicDFJ"]

_SOURCE = ("Dimarogonas, Frazzoli, Johansson, IEEE TAC 57(5) 2012, Thm 3 and eq. (17); "
           "self-triggered form: CDC 2010")
_SOURCE_DYN = ("Girard, IEEE TAC 60(7) 2015 (dynamic triggering); Yi, Yang, Wu, Johansson, "
               "IEEE TAC 64(8) 2019 (dynamic self-triggered consensus)")


def _check_a(a):
    if a is None:
        return None
    if np.ndim(a) == 0:
        return check_positive("a", a)
    arr = np.asarray(a, dtype=float).ravel()
    for k, v in enumerate(arr):
        check_positive(f"a[{k}]", float(v))
    return tuple(arr.tolist())


@njit(cache=True, nogil=True)
def _dfj_terms(i, t, indptr, indices, data, t_rec, x_rec, u, e_hat, offsets, center, ff):
    """DFJ's terms per axis at ``t``: ``eps_i = xhat_i - x_i`` and its rate ``-v``
    (``v = u_i - x_f'``), ``z_i``, ``z_i'``, and the magnitude sums bounding their
    round-off (``me`` for ``eps_i``; ``s``, ``r`` of :func:`z_rate_size`)."""
    z, dz, s, r = z_rate_size(i, t, indptr, indices, data, x_rec, t_rec, u, offsets, center, ff)
    d = x_rec.shape[1]
    ev0 = ev1 = ev2 = 0.0
    v0 = v1 = v2 = 0.0
    m0 = m1 = m2 = 0.0
    for k in range(d):
        ev = e_hat[i, k] - error_at(i, k, t, x_rec, t_rec, u, offsets, center)
        v = u[i, k] - ff[k]
        me = (abs(e_hat[i, k]) + abs(x_rec[i, k]) + abs(u[i, k] * (t - t_rec[i]))
              + abs(offsets[i, k] + center[k]))
        if k == 0:
            ev0, v0, m0 = ev, v, me
        elif k == 1:
            ev1, v1, m1 = ev, v, me
        else:
            ev2, v2, m2 = ev, v, me
    return (ev0, ev1, ev2), (v0, v1, v2), (m0, m1, m2), z, dz, s, r


@njit(cache=True, nogil=True)
def _dfj_coefficients(ev, v, z, dz, mu, band):
    """``(A, B, C)`` of ``|eps_i(xi)|^2 - mu |z_i(xi)|^2 - band^2``."""
    a = b = c = 0.0
    for k in range(3):
        a += v[k] * v[k] - mu * dz[k] * dz[k]
        b += -2.0 * ev[k] * v[k] - 2.0 * mu * z[k] * dz[k]
        c += ev[k] * ev[k] - mu * z[k] * z[k]
    return a, b, c - band * band


@njit(cache=True, nogil=True)
def _dfj_sides(tau, ev, v, me, z, dz, s, r, mu, band):
    """``(P, N, dP, dN)`` of DFJ's condition ``|eps_i|^2 <= mu |z_i|^2 + band^2`` at
    ``tau`` after ``t`` (first-order round-off bounds, :mod:`._kernels`)."""
    e0 = ev[0] - v[0] * tau
    e1 = ev[1] - v[1] * tau
    e2 = ev[2] - v[2] * tau
    y0 = z[0] + dz[0] * tau
    y1 = z[1] + dz[1] * tau
    y2 = z[2] + dz[2] * tau
    p = e0 * e0 + e1 * e1 + e2 * e2
    n = mu * (y0 * y0 + y1 * y1 + y2 * y2) + band * band
    dp = NOISE_UNIT * sq_noise(e0, e1, e2, me[0] + abs(v[0]) * tau, me[1] + abs(v[1]) * tau,
                               me[2] + abs(v[2]) * tau)
    dn = NOISE_UNIT * mu * sq_noise(y0, y1, y2, s[0] + r[0] * tau, s[1] + r[1] * tau,
                                    s[2] + r[2] * tau)
    return p, n, dp, dn


@njit(cache=True, nogil=True)
def dfj_kernel(i, t, K, indptr, indices, data, t_rec, x_rec, u, t_hat, e_hat, zhat, idle,
               next_t, extra, offsets, center, ff, vp, gp):
    """DFJ's condition, predicted from exact data (see the module docstring), checked
    at ``tau = 0`` and at its crossing (:mod:`._kernels`)."""
    if idle[i]:
        return math.inf  # idle (dead band): its correction changes only with broadcasts it hears
    mu = vp[i, 1]
    band = vp[i, 0]
    ev, v, me, z, dz, s, r = _dfj_terms(i, t, indptr, indices, data, t_rec, x_rec, u, e_hat,
                                        offsets, center, ff)
    a, b, c = _dfj_coefficients(ev, v, z, dz, mu, band)
    xi = first_crossing(a, b, c)
    bad = 0.0
    if t_hat[i] < t:  # a listener: tau = 0 ends its previous interval
        p, n, dp, dn = _dfj_sides(0.0, ev, v, me, z, dz, s, r, mu, band)
        bad = condition_undecidable(p, n, dp, dn)
    tau = crossing_tau(t, xi)
    if tau > 0.0:
        p, n, dp, dn = _dfj_sides(tau, ev, v, me, z, dz, s, r, mu, band)
        bad = max(bad, condition_breach(p, n, dp, dn))
    return report(xi, bad)


@njit(cache=True, nogil=True)
def dynamic_dfj_kernel(i, t, K, indptr, indices, data, t_rec, x_rec, u, t_hat, e_hat, zhat, idle,
                       next_t, extra, offsets, center, ff, vp, gp):
    """Dynamic DFJ: advance ``eta_i`` exactly along the previous prediction, then find
    the first time ``eta_i + theta K s_i < 0`` (a cubic in ``xi``), checked at ``tau = 0``
    and at its crossing as ``theta K w P <= eta + theta K w N``."""
    w = vp[i, 2]
    theta = vp[i, 3]
    mu = vp[i, 1]
    band = vp[i, 0]
    # extra[i] = (eta at t_eta, t_eta, A, B, C): slack s(tau) = -w (A tau^2 + B tau + C)
    dt = t - extra[i, 1]
    eta = extra[i, 0] - K * w * (((extra[i, 2] / 3.0) * dt + extra[i, 3] / 2.0) * dt
                                 + extra[i, 4]) * dt
    if eta < 0.0:
        eta = 0.0  # round-off; the trigger keeps eta >= 0
    extra[i, 0] = eta
    extra[i, 1] = t
    if idle[i]:
        extra[i, 2] = 0.0
        extra[i, 3] = 0.0
        extra[i, 4] = 0.0
        return math.inf
    ev, v, me, z, dz, s, r = _dfj_terms(i, t, indptr, indices, data, t_rec, x_rec, u, e_hat,
                                        offsets, center, ff)
    a, b, c = _dfj_coefficients(ev, v, z, dz, mu, band)
    extra[i, 2] = a
    extra[i, 3] = b
    extra[i, 4] = c
    kw = K * w
    # f(xi) = -eta(xi) - theta K s(xi) > 0 triggers
    xi = cubic_first_crossing(kw * a / 3.0, kw * (b / 2.0 + theta * a),
                              kw * (c + theta * b), theta * kw * c - eta)
    tk = theta * kw
    p, n, dp, dn = _dfj_sides(0.0, ev, v, me, z, dz, s, r, mu, band)
    bad = 0.0
    if t_hat[i] < t:  # a listener: tau = 0 ends its previous interval
        bad = condition_undecidable(tk * p, eta + tk * n, tk * dp, tk * dn + NOISE_UNIT * eta)
    tau = crossing_tau(t, xi)
    if tau > 0.0:
        p1, n1, dp1, dn1 = _dfj_sides(tau, ev, v, me, z, dz, s, r, mu, band)
        eta1 = eta - kw * (((a / 3.0) * tau + b / 2.0) * tau + c) * tau
        deta = NOISE_UNIT * (eta + kw * tau * (p + n + p1 + n1))
        bad = max(bad, condition_breach(tk * p1, max(eta1, 0.0) + tk * n1, tk * dp1,
                                        tk * dn1 + deta))
    return report(xi, bad)


@dataclass(frozen=True)
class DFJ(TriggerRule):
    """Dimarogonas-Frazzoli-Johansson's distributed rule (listening); see the module
    docstring for the condition as printed and where optform departs.

    Parameters
    ----------
    sigma : float in (0, 1)
        DFJ's ``sigma_i`` (one value).
    a : float, (N,) sequence or None
        Young constant. Default: DFJ's common ``a = 1 / max_i r_i`` (``1/(2 n_max)``
        in consensus). A vector needs every ``c_i > 0`` (checked).
    epsilon : float >= 0
        Dead band (see :mod:`optform.comm._rules._base`); default 0 (the pure rule).
    clamp : Clamp
        Default ``Clamp()``: ``tau_min = 0``, ``tau_max = inf`` (the proof needs neither).

    Examples
    --------
    First trigger times predicted at the deployment on a path of 4 (consensus,
    ``x0 = [0, 1, 3, 6]``, ``sigma = 0.5``, ``a_i = 1/(2 n_i)``), from DFJ's inequality
    by hand: ``u = -L x0 = (1, 1, 1, -3)``, ``|eps_i| = |u_i| xi``,
    ``z(xi) = (-1, -1, -1 + 4 xi, 3 - 4 xi)``, so ``xi_0 = sqrt(1/8)``,
    ``xi_1 = sqrt(1/32)``, ``xi_2 = 1/(sqrt(32) + 4)``, ``xi_3 = 3/(sqrt(72) + 4)``:

    >>> import numpy as np, optform
    >>> from optform.comm import DFJ
    >>> rule = DFJ(sigma=0.5, a=[0.5, 0.25, 0.25, 0.5])
    >>> sc = optform.Scenario(topology=optform.graphs.named("path", 4), formation=np.zeros(4),
    ...                       pinning=0.0, initial=[0.0, 1.0, 3.0, 6.0], communication=rule)
    >>> rule.deployment_schedule(sc).times.round(4).tolist()
    [0.3536, 0.1768, 0.1036, 0.2403]
    """

    a: float | tuple | None = None

    rule_name = "dfj"
    listening = True
    neighbours_update = True
    reschedule_neighbours = True
    control_from_broadcast = True
    source = _SOURCE

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "a", _check_a(self.a))

    @property
    def kernel(self):
        return dfj_kernel

    def young_constants(self, loop: LoopData) -> np.ndarray:
        """``a_i`` per vehicle for this closed loop."""
        r = loop.row_sum
        if self.a is None:
            return np.full(loop.n, 1.0 / max(float(r.max()), 1e-300))
        a = np.asarray(self.a, dtype=float)
        return np.full(loop.n, float(a)) if a.ndim == 0 else a.copy()

    def _mu_and_margin(self, loop: LoopData):
        a = self.young_constants(loop)
        if a.size != loop.n:
            raise InvalidParameterError(
                f"a has {a.size} values: expected one value or one per vehicle ({loop.n})")
        r = loop.row_sum
        mu = self.sigma * (2.0 * a / np.maximum(r, 1e-300)) * (1.0 - a * r / 2.0)
        c = 1.0 - loop.cross_sum(a) / 2.0 - self.sigma * (1.0 - a * r / 2.0)
        return a, r, mu, c

    def constants(self, loop: LoopData, state=None) -> RuleData:
        a, r, mu, c = self._mu_and_margin(loop)
        bad = (a * r >= 2.0) & (r > 0)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise InvalidParameterError(
                f"a={describe(self.a)} is invalid for rule {self.rule_name!r}: vehicle {k} needs "
                f"a < 2/r_i = {2.0 / r[k]:.6g} (r_i = sum_j |M_ij|; a < 1/n_i in consensus, "
                "DFJ 2012 Thm 3)")
        vp = np.column_stack([self._epsilon(loop.n), mu])
        return RuleData(vp=vp, gp=np.zeros(1))

    def guarantee(self) -> Guarantee:
        ball = None
        claim = "V non-increasing"
        miet = None
        assumptions = ("M symmetric (undirected graph; consensus or displacement law)",
                       "listening: neighbours update at every broadcast and every vehicle "
                       "within two hops re-predicts",
                       "tau_min = 0 (a vehicle never holds past its condition)",
                       "stationary formation, or surfacing at every path break")
        lyap = "V = 1/2 sum_axes e^T M e (1/2 x^T L x in consensus)"
        mono = f"V non-increasing ({lyap})"
        parts = []
        if self.epsilon > 0:
            claim = "V non-increasing outside the ball"
            ball = ("sum_i c_i |z_i|^2 <= sum_i w_i epsilon^2 (w_i = r_i / (2 a_i)); "
                    "a fleet that is all idle stops surfacing")
            miet = "epsilon / max |u_i - x_f'| (measurement error grows from 0 at the held speed)"
            mono = (f"V' <= -K sum_active (c_i |z_i|^2 - w_i epsilon_i^2) ({lyap}): V decreases "
                    "outside the ball sum_active c_i |z_i|^2 <= sum_active w_i epsilon_i^2, and "
                    "V' <= K sum_active w_i epsilon_i^2 everywhere (w_i = r_i / (2 a_i))")
            parts.append(GuaranteePart(
                "min_interval", "every interval of vehicle i is at least epsilon_i / s_i, s_i "
                "the largest |u_i - x_f'| it held since its last broadcast (its measurement "
                "error grows from 0 at the held speed and must exceed epsilon_i)", True,
                _SOURCE + " (the dead band's offset: optform)", assumptions))
        parts.insert(0, GuaranteePart("monotone", mono, True, _SOURCE, assumptions))
        return Guarantee(claim=claim, lyapunov=lyap, assumptions=assumptions, source=_SOURCE,
                         ball=ball, min_interval=miet, proven=True, parts=tuple(parts))

    def monotone_slack(self, loop: LoopData) -> np.ndarray:
        """``w_i epsilon_i^2`` (``w_i = r_i / (2 a_i)``): ``V' <= K sum_active w_i
        epsilon_i^2`` with a dead band (zeros without)."""
        a = self.young_constants(loop)
        return loop.row_sum / (2.0 * a) * self._epsilon(loop.n) ** 2

    def minimum_travel(self, loop: LoopData) -> np.ndarray:
        """``epsilon_i``: an interval lasts at least ``epsilon_i / max |u_i - x_f'|``."""
        return self._epsilon(loop.n)

    def quadratic_condition(self, loop: LoopData) -> QuadraticCondition | None:
        """DFJ's condition ``|eps_i|^2 <= mu_i |z_i|^2`` on the state-measurement error
        (``e' = -K M (e + eps)``); None with a dead band."""
        if self.epsilon > 0:
            return None
        _, _, mu, _ = self._mu_and_margin(loop)
        q = np.column_stack([-mu, np.zeros(loop.n), np.ones(loop.n)])
        return QuadraticCondition("state", q, _SOURCE + " eq. (17)")

    def conditions(self, loop: LoopData) -> list[Condition]:
        conds = self._common_conditions(loop)
        a, r, mu, c = self._mu_and_margin(loop)
        k = int(np.argmax(a * r))
        conds.append(Condition(
            "a_i r_i < 2", bool(np.all(a * r < 2.0)), float(a[k] * r[k]), 2.0, "<",
            "Young split, DFJ 2012 Thm 3 (a < 1/n_i in consensus, r_i = 2 n_i)",
            f"a={a[k]:.4g}, r_i={r[k]:.4g} at vehicle {k}", k))
        k = int(np.argmin(c))
        conds.append(Condition(
            "c_i > 0", bool(np.all(c > 0)), float(c[k]), 0.0, ">",
            "V' <= -K sum_i c_i |z_i|^2, c_i = 1 - s_i/2 - sigma (1 - a_i r_i/2) "
            "(= (1-sigma)(1 - a r_i/2) for a common a)",
            f"smallest c_i = {c[k]:.4g} at vehicle {k}", k))
        return conds


@dataclass(frozen=True)
class DynamicDFJ(DFJ):
    """Dynamic version of :class:`DFJ` (Girard 2015; Yi et al. 2019): an internal
    variable ``eta_i`` banks the slack of DFJ's condition and spends it later, so
    intervals are longer; ``W = V + sum eta_i`` never increases (module docstring).

    Parameters
    ----------
    theta : float > 0
        Weight of the static slack in the trigger ``eta_i + theta K s_i < 0``
        (default 1; large ``theta`` approaches the static rule).
    """

    theta: float = 1.0

    rule_name = "dynamic_dfj"
    source = _SOURCE_DYN

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "theta", check_positive("theta", self.theta))

    def quadratic_condition(self, loop: LoopData) -> QuadraticCondition | None:
        """None: the dynamic rule lets the static condition fail while ``eta_i > 0``."""
        return None

    @property
    def kernel(self):
        return dynamic_dfj_kernel

    def constants(self, loop: LoopData, state=None) -> RuleData:
        base = super().constants(loop, state)
        a = self.young_constants(loop)
        w = loop.row_sum / (2.0 * a)
        vp = np.column_stack([base.vp, w, np.full(loop.n, self.theta)])
        return RuleData(vp=vp, gp=base.gp, extra=5)

    monotone_function = "W"

    def guarantee(self) -> Guarantee:
        g = super().guarantee()
        lyap = "W = V + sum_i eta_i, V = 1/2 sum_axes e^T M e, eta_i >= 0"
        source = _SOURCE_DYN + "; static part: " + _SOURCE
        mono = (f"W non-increasing ({lyap}); W(0) = V(0), so V(t) <= V(0)" if not self.epsilon
                else f"W' <= -K sum_active (c_i |z_i|^2 - w_i epsilon_i^2) ({lyap}), so "
                "V(t) <= V(0) + K int_0^t sum_active w_i epsilon_i^2")
        parts = (GuaranteePart("monotone", mono, True, source, g.assumptions),) + tuple(
            p for p in g.parts if p.kind != "monotone")
        return Guarantee(
            claim="W non-increasing" if not self.epsilon else "W non-increasing outside the ball",
            lyapunov=lyap, assumptions=g.assumptions, source=source,
            ball=g.ball, min_interval=g.min_interval, proven=True, parts=parts)
