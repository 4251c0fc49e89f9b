"""An exact-arithmetic event loop of DFJ's rule, independent of optform's engine.

Dimarogonas, Frazzoli, Johansson, IEEE TAC 57(5) 2012, eq. (17) in consensus on an
undirected graph (gain K): every agent holds ``u = -K L xhat`` (``xhat`` the last
broadcast states, every agent listening), ``x(t) = x(s) + u (t - s)`` between events, and
agent ``i`` broadcasts when ``|xhat_i - x_i|^2 <= mu_i |(L x)_i|^2`` stops holding,
``mu_i = sigma a_i (1 - a_i n_i) / n_i``. Every quantity is a ``decimal.Decimal`` with
``PREC`` digits; the next time of each agent is the first positive root of its quadratic,
taken in the cancellation-free form ``-2C / (B + sqrt(B^2 - 4AC))``.
"""

from __future__ import annotations

from decimal import Decimal, localcontext

PREC = 80


def _first_crossing(a, b, c):
    """First tau > 0 with a tau^2 + b tau + c > 0 (None: never); c <= 0 here."""
    if c > 0:
        return Decimal(0)
    disc = b * b - 4 * a * c
    if disc < 0:
        return None
    den = b + disc.sqrt()
    if den <= 0:
        return None
    return -2 * c / den


def dfj_events(adjacency, x0, a, sigma, gain=1, t_max=10, min_interval=Decimal("1e-45"),
               max_events=100_000):
    """Broadcasts ``[(t, i), ...]`` (Decimals) of DFJ's rule up to ``t_max``, or up to the
    first broadcast interval of one agent below ``min_interval`` (an accumulation)."""
    with localcontext() as ctx:
        ctx.prec = PREC
        n = len(x0)
        nbrs = [[j for j in range(n) if adjacency[i][j]] for i in range(n)]
        deg = [Decimal(len(nb)) for nb in nbrs]
        sig, k = Decimal(str(sigma)), Decimal(str(gain))
        mu = [sig * Decimal(str(a[i])) * (1 - Decimal(str(a[i])) * deg[i]) / deg[i]
              for i in range(n)]
        x = [Decimal(str(v)) for v in x0]
        xhat = list(x)
        t = Decimal(0)
        last = [Decimal(0)] * n
        events = []

        def lap(vec, i):
            return deg[i] * vec[i] - sum(vec[j] for j in nbrs[i])

        while len(events) < max_events:
            u = [-k * lap(xhat, i) for i in range(n)]
            du = [lap(u, i) for i in range(n)]
            best, who = None, None
            for i in range(n):
                eps = xhat[i] - x[i]
                z = lap(x, i)
                aa = u[i] * u[i] - mu[i] * du[i] * du[i]
                bb = -2 * eps * u[i] - 2 * mu[i] * z * du[i]
                cc = eps * eps - mu[i] * z * z
                tau = _first_crossing(aa, bb, cc)
                if tau is not None and (best is None or tau < best):
                    best, who = tau, i
            if best is None or t + best > t_max:
                break
            t += best
            x = [x[j] + u[j] * best for j in range(n)]
            xhat[who] = x[who]
            events.append((t, who))
            if len(events) > n and t - last[who] < min_interval:
                break
            last[who] = t
        return events


def accumulation_point(events, vehicle):
    """Aitken's extrapolation of ``vehicle``'s last three broadcast times (Decimal)."""
    with localcontext() as ctx:
        ctx.prec = PREC
        t1, t2, t3 = [t for t, i in events if i == vehicle][-3:]
        d1, d2 = t2 - t1, t3 - t2
        return t3 - d2 * d2 / (d2 - d1)
