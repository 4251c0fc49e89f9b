"""Each built-in rule's own condition, checked on a recorded run from its events table
alone (an independent statement of the rules: the sources' inequalities, not the
kernels).

Replay: every row sets its vehicle's hub record (time, position, held velocity); a
row of role 0 is also a broadcast (DFJ's ``xhat``, the time and position a vehicle's
own prediction starts from). Between events every velocity is held, so each vehicle's
condition is a polynomial in time on every inter-event interval; it is evaluated at
both ends of every interval (before the updates at the later end) for every vehicle
whose interval the clamp did not hold open (the row's clamp code 1 marks an interval
``tau_min`` lengthened past the condition), up to (not at) an accumulation point ``t*``
where the run stopped. A check fails when ``P > N + RTOL (P + N)`` for the rule's
condition ``P <= N``.

Conditions (``e = x - x_f``, ``z = M e`` with the true, extrapolated states, stationary
formations):

* DFJ (IEEE TAC 2012 eq. 17 with optform's dead band): ``|xhat_i - x_i|^2 <=
  mu_i |z_i|^2 + epsilon^2`` for every active vehicle, ``mu_i = sigma (2 a_i / r_i)
  (1 - a_i r_i / 2)``; idle vehicles (held velocity = the formation's) are exempt.
* dynamic DFJ (Girard 2015): ``eta_i + theta K s_i >= 0`` with ``s_i = w_i (mu_i |z_i|^2
  + epsilon^2 - |eps_i|^2)``, ``eta_i' = K s_i``, ``eta_i(0) = 0``, integrated exactly
  (``s_i`` is quadratic on each interval).
* z-drift (listening) and relative (hub): ``|z_i(t) - zhat_i|^2 <= sigma^2 |z_i(t)|^2``
  for active vehicles, ``zhat_i`` the correction at the vehicle's last update (its row);
  the relative rule predicts ``z_i`` linearly from its own surfacing with the velocities
  held then (it does not listen), so its ``z_i`` is that prediction.
* hub promise: ``|z_i(t) - zhat_i| <= sigma |zhat_i|`` for active vehicles, true ``z``
  (what its bounds guarantee).
* paper eq 43 as printed and corrected: the vehicle's own prediction from its surfacing
  (records then, neighbours held), ``|rho_i xi|^2 <= beta (P_i xi + Phi_i)^2 - gamma`` with
  the printed (43)/(40) terms, and the corrected form ``|u_i - x_f'|^2 xi^2 <=
  beta |zhat_i + z_i' xi|^2 - sigma/(2 n_i) sum_j |u_j age_j|^2``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

RTOL = 1e-2


class _Replay:
    def __init__(self, sc, rule, res):
        self.sc = sc.resolved()
        self.rule = rule
        mats = self.sc.law.matrices(self.sc.topology, self.sc.formation.points, self.sc.pinning)
        self.m = [np.asarray(sp.csr_array(m).toarray(), dtype=float) for m in mats]
        self.n, self.d = self.sc.initial.shape
        self.k = float(self.sc.gain)
        self.off = np.asarray(self.sc.formation.offsets, dtype=float)
        self.c = np.asarray(self.sc.formation.path.center(0.0), dtype=float).reshape(self.d)
        self.ff = np.asarray(self.sc.formation.path.velocity(0.0), dtype=float).reshape(self.d)
        self.ev = res.events
        self.end = float(res.stats["horizon_reached"])
        self.eps = np.broadcast_to(np.asarray(rule.epsilon, dtype=float), (self.n,))

    def z(self, x):
        e = x - self.off - self.c
        return np.column_stack([self.m[k] @ e[:, k] for k in range(self.d)])


def check_run(sc, rule, res):
    """``(checks, failures, worst relative excess)`` of the rule's condition on a run."""
    rp = _Replay(sc, rule, res)
    name = rule.rule_name
    n, d = rp.n, rp.d
    ev = rp.ev
    x_rec = np.array(rp.sc.initial, dtype=float)
    t_rec = np.zeros(n)
    u = np.zeros((n, d))
    xhat = x_rec.copy()          # broadcast positions (DFJ)
    zhat = np.zeros((n, d))      # correction at the last update
    held = np.zeros(n, bool)     # interval ending at the next row was held by tau_min
    pred = {}                    # per vehicle: coefficients of its own prediction
    lap = rp.m
    r_i = np.max([np.abs(m).sum(axis=1) for m in lap], axis=0)
    if name in ("dfj", "dynamic_dfj"):
        a = rule.young_constants(_loop(rp))
        mu = rule.sigma * (2 * a / r_i) * (1 - a * r_i / 2)
        w = r_i / (2 * a)
        eta = np.zeros(n)
    checks = fails = 0
    worst = -np.inf

    def positions(t):
        return x_rec + u * (t - t_rec)[:, None]

    def idle_of(i):
        return bool(rp.eps[i] > 0 and np.all(u[i] == rp.ff))

    def sides(i, t, x, zall):
        """``(P, N)`` of vehicle i's condition at time t (state x), or None (exempt)."""
        if idle_of(i) or held[i]:
            return None
        z = zall[i]
        if name == "dfj":
            e = xhat[i] - x[i]
            return e @ e, mu[i] * (z @ z) + rp.eps[i] ** 2
        if name == "dynamic_dfj":
            return None  # integrated separately (dyn_check)
        if name == "zdrift":
            dz = z - zhat[i]
            return dz @ dz, rule.sigma ** 2 * (z @ z)
        if name == "hub":
            dz = z - zhat[i]
            zh = np.sqrt(zhat[i] @ zhat[i])
            return np.sqrt(dz @ dz), rule.sigma * zh
        if name in ("relative", "paper", "corrected"):
            coef = pred.get(i)
            if coef is None:
                return None
            return coef(t)
        raise AssertionError(name)

    def note(pn):
        nonlocal checks, fails, worst
        if pn is None:
            return
        p, q = pn
        checks += 1
        ex = (p - q) / max(p + q, 1e-300)
        worst = max(worst, ex)
        if p - q > RTOL * (p + q):
            fails += 1

    times = np.unique(ev.time)
    bounds = np.r_[np.searchsorted(ev.time, times), ev.time.size]
    acc = res.stats.get("accumulation")
    t_acc = acc["time"] if acc else np.inf  # the rule fails at t* itself: checked before it
    # the clamp code of each vehicle's next row: 1 if tau_min held that interval open
    # (unknown for the last interval of the run: held if the rule has a tau_min)
    next_clamp = np.zeros(ev.time.size, np.int8)
    last = {}
    open_end = 1 if rule.clamp.acts_below else 0
    for r in range(ev.time.size - 1, -1, -1):
        i = int(ev.vehicle[r])
        next_clamp[r] = ev.clamp[last[i]] if i in last else open_end
        last[i] = r

    def check_all(t):
        if t >= t_acc:
            return
        x = positions(t)
        zall = rp.z(x)
        for i in range(n):
            if name == "dynamic_dfj":
                if not idle_of(i) and not held[i]:
                    note(_dyn_sides(rp, rule, i, x, zall, xhat, eta, mu, w))
            else:
                note(sides(i, t, x, zall))
    t_prev = 0.0
    for g, t in enumerate(times):
        if t > rp.end:
            break
        rows = np.arange(bounds[g], bounds[g + 1])
        if g > 0:
            if name == "dynamic_dfj":
                _dyn_advance(rp, rule, eta, mu, w, xhat, x_rec, t_rec, u, t_prev, t, idle_of)
            check_all(t)
        # apply the rows
        vs = ev.vehicle[rows]
        x_rec[vs] = ev.position[rows]
        t_rec[vs] = t
        u[vs] = ev.velocity[rows]
        x = positions(t)
        for r in rows:
            i = ev.vehicle[r]
            held[i] = next_clamp[r] == 1
            if ev.role[r] == 0:
                xhat[i] = x[i]
            if not idle_of(i):
                zhat[i] = (rp.ff - u[i]) / rp.k
            if name in ("relative", "paper", "corrected") and ev.role[r] == 0:
                pred[i] = _prediction(rp, rule, i, t, x_rec, t_rec, u)
        check_all(t)
        t_prev = t
    return checks, fails, worst


def _loop(rp):
    from optform.comm import LoopData

    return LoopData(tuple(rp.m), rp.k)


def _dyn_sides(rp, rule, i, x, zall, xhat, eta, mu, w):
    z = zall[i]
    e = xhat[i] - x[i]
    tk = rule.theta * rp.k * w[i]
    return tk * (e @ e), eta[i] + tk * (mu[i] * (z @ z) + rp.eps[i] ** 2)


def _dyn_advance(rp, rule, eta, mu, w, xhat, x_rec, t_rec, u, t0, t1, idle_of):
    """eta_i' = K w_i (mu |z|^2 + eps^2 - |xhat - x|^2), exact on [t0, t1] (Simpson's
    rule is exact for the quadratic integrand)."""
    h = t1 - t0
    vals = []
    for tt in (t0, 0.5 * (t0 + t1), t1):
        x = x_rec + u * (tt - t_rec)[:, None]
        z = rp.z(x)
        e = xhat - x
        vals.append(mu * np.sum(z * z, axis=1) + rp.eps ** 2 - np.sum(e * e, axis=1))
    integral = h / 6.0 * (vals[0] + 4 * vals[1] + vals[2])
    for i in range(rp.n):
        if not idle_of(i):
            eta[i] = max(eta[i] + rp.k * w[i] * integral[i], 0.0)


def _prediction(rp, rule, i, s, x_rec, t_rec, u):
    """The vehicle's own prediction from its surfacing at ``s`` (neighbours held), as a
    function ``t -> (P, N)``."""
    n, d, k = rp.n, rp.d, rp.k
    m = rp.m
    nb = [j for j in range(n) if j != i and any(abs(mm[i, j]) > 0 for mm in m)]
    e_rec = x_rec - rp.off - rp.c
    if rule.rule_name == "relative":
        xs = x_rec + u * (s - t_rec)[:, None]
        z0 = rp.z(xs)[i]
        dz = np.array([m[a][i] @ (u[:, a] - rp.ff[a]) for a in range(d)])
        zh = z0.copy()
        s2 = rule.sigma ** 2

        def f(t):
            z = z0 + dz * (t - s)
            q = z - zh
            return q @ q, s2 * (z @ z)
        return f
    n_i = max(float(len(nb)), 1.0)
    a = 1.0 / (3.0 * n_i) if rule.a is None else float(rule.a)
    beta = rule.sigma * a * (1.0 - 1.5 * a * len(nb)) / n_i  # [P] eq 33
    vel = u - rp.ff
    age = s - t_rec
    gam2 = sum(float((vel[j] * age[j]) @ (vel[j] * age[j])) for j in nb)
    if rule.rule_name == "corrected":
        xs = x_rec + u * (s - t_rec)[:, None]
        zh = rp.z(xs)[i]
        dz = np.array([m[a_][i] @ vel[:, a_] for a_ in range(d)])
        vi = vel[i]
        g = rule.sigma / (2.0 * n_i) * gam2

        def f(t):
            xi = t - s
            y = zh + dz * xi
            return (vi @ vi) * xi * xi + g, beta * (y @ y)
        return f
    # [P] eq 43 as printed, on e = x - x_f, with (40)'s terms as printed
    own = e_rec[i] + u[i] * (s - t_rec[i])
    now = [e_rec[j] + u[j] * (s - t_rec[j]) for j in nb]
    rho_i = -(n_i * own - sum(now))
    rho_j = [vel[j] / k for j in nb]
    pp = -n_i * rho_i + sum(rho_j)
    phi = sum(rho_j[q] * age[j] - e_rec[j] for q, j in enumerate(nb)) + n_i * e_rec[i]
    g = rule.sigma / (2.0 * n_i) / (2.0 * a) * gam2

    def f(t):
        xi = t - s
        lhs = rho_i * xi
        y = pp * xi + phi
        return lhs @ lhs + g, beta * (y @ y)
    return f
