"""Compiled pieces shared by the trigger rules and both event loops.

Every rule's next-time computation is one scalar ``@njit`` function with the
signature of :data:`KERNEL_ARGS`::

    fn(i, t, K, indptr, indices, data, t_rec, x_rec, u, t_hat, e_hat, zhat, idle,
       next_t, extra, offsets, center, ff, vp, gp) -> xi >= 0 (inf: never)

reading the engine's arrays (CSR pattern of ``M`` with one data column per axis,
the hub records ``(t_rec, x_rec, u)``, the broadcast records ``(t_hat, e_hat)``,
the held corrections ``zhat``, the idle flags of the dead band, the scheduled
times ``next_t`` (the hub rule's promises), the rule's own per-vehicle state
``extra``) and the rule's constants ``vp (N, P)``, ``gp (G,)``. The reference
loop calls it through :func:`schedule_many`, the compiled loop directly, so the
rule's mathematics lives in exactly one place; the loops' bookkeeping differs.

Axes: up to three, carried as scalar triples (no allocation in the hot path).

The condition, checked at every call (the protocol of :mod:`optform.sim._accumulation`):
a kernel that returns ``xi`` also evaluates its own condition directly at ``tau = 0`` and
at ``tau = (t + xi) - t`` (its crossing on the float64 time grid), as ``P <= N`` with
``P, N >= 0`` and first-order bounds ``dP, dN`` on their round-off (built from the
magnitudes of every term, :data:`NOISE_UNIT`). When ``P + dP - max(N - dN, 0)`` exceeds
``CONDITION_RTOL (P + N)`` (the condition is broken there, or float64 cannot decide it;
at ``tau = 0`` only the latter, :func:`condition_undecidable`: a listener whose condition
is clearly broken there triggers at once, which is the rule's own business), it returns
``-1 - xi < 0`` instead of ``xi`` (:func:`report`); the event loops then stop the run at
the current event (or, where tau_min holds that vehicle anyway, use ``xi``).
A value computed as exactly zero carries no round-off (exact symmetric data stay
decidable).
"""

from __future__ import annotations

import math

from .._trigger import first_crossing

try:
    from ..._jit import njit
except ImportError:  # pragma: no cover - numba is a core dependency
    def njit(*args, **kwargs):
        def wrap(fn):
            return fn

        return wrap(args[0]) if args and callable(args[0]) else wrap

__all__ = ["DEADBAND_HYSTERESIS", "schedule_many", "first_crossing", "cubic_first_crossing",
           "z_and_rate", "z_rate_size", "error_at", "wake_time", "piecewise_linear_crossing",
           "CONDITION_RTOL", "NOISE_UNIT", "condition_breach", "crossing_tau", "sq_noise",
           "report", "reported_time", "condition_undecidable"]

#: an idle vehicle (dead band) wakes when ``|z_i|`` may exceed this times ``epsilon``
DEADBAND_HYSTERESIS = 2.0
#: a rule's condition ``P <= N`` counts as broken, or as undecidable in float64, when
#: ``P + dP - max(N - dN, 0) > CONDITION_RTOL (P + N)`` at a point a kernel checks
CONDITION_RTOL = 1e-3
#: round-off of a sum, per unit of the sum of its terms' magnitudes (64 u: generous for
#: the few operations of each term)
NOISE_UNIT = 64.0 * 2.0 ** -53


@njit(cache=True, nogil=True)
def error_at(j, k, t, x_rec, t_rec, u, offsets, center):
    """``e_jk(t) = x_jk(t) - x_f,jk(t)`` from the hub record of ``j`` (exact while it holds)."""
    return (x_rec[j, k] + u[j, k] * (t - t_rec[j])) - (offsets[j, k] + center[k])


@njit(cache=True, nogil=True)
def z_and_rate(i, t, indptr, indices, data, x_rec, t_rec, u, offsets, center, ff):
    """``z_i(t) = sum_j M_ij e_j(t)`` and ``z_i' = sum_j M_ij (u_j - x_f')`` (held
    velocities), as two triples (unused axes 0)."""
    d = x_rec.shape[1]
    z0 = z1 = z2 = 0.0
    r0 = r1 = r2 = 0.0
    for p in range(indptr[i], indptr[i + 1]):
        j = indices[p]
        m = data[p, 0]
        z0 += m * error_at(j, 0, t, x_rec, t_rec, u, offsets, center)
        r0 += m * (u[j, 0] - ff[0])
        if d > 1:
            m = data[p, 1]
            z1 += m * error_at(j, 1, t, x_rec, t_rec, u, offsets, center)
            r1 += m * (u[j, 1] - ff[1])
        if d > 2:
            m = data[p, 2]
            z2 += m * error_at(j, 2, t, x_rec, t_rec, u, offsets, center)
            r2 += m * (u[j, 2] - ff[2])
    return (z0, z1, z2), (r0, r1, r2)


@njit(cache=True, nogil=True)
def z_rate_size(i, t, indptr, indices, data, x_rec, t_rec, u, offsets, center, ff):
    """As :func:`z_and_rate`, plus the triple ``s`` of magnitude sums
    ``s_k = sum_j |M_ij| (|x_jk| + |u_jk (t - t_j)| + |x_f,jk|)`` that bounds the
    round-off of ``z_ik`` (times :data:`NOISE_UNIT`) and ``r`` of ``sum_j |M_ij| |u_jk - x_f'|``
    (that of ``z_i'``)."""
    d = x_rec.shape[1]
    z0 = z1 = z2 = 0.0
    q0 = q1 = q2 = 0.0
    s0 = s1 = s2 = 0.0
    r0 = r1 = r2 = 0.0
    for p in range(indptr[i], indptr[i + 1]):
        j = indices[p]
        age = t - t_rec[j]
        m = data[p, 0]
        v = u[j, 0] - ff[0]
        z0 += m * error_at(j, 0, t, x_rec, t_rec, u, offsets, center)
        q0 += m * v
        s0 += abs(m) * (abs(x_rec[j, 0]) + abs(u[j, 0] * age) + abs(offsets[j, 0] + center[0]))
        r0 += abs(m * v)
        if d > 1:
            m = data[p, 1]
            v = u[j, 1] - ff[1]
            z1 += m * error_at(j, 1, t, x_rec, t_rec, u, offsets, center)
            q1 += m * v
            s1 += abs(m) * (abs(x_rec[j, 1]) + abs(u[j, 1] * age) + abs(offsets[j, 1] + center[1]))
            r1 += abs(m * v)
        if d > 2:
            m = data[p, 2]
            v = u[j, 2] - ff[2]
            z2 += m * error_at(j, 2, t, x_rec, t_rec, u, offsets, center)
            q2 += m * v
            s2 += abs(m) * (abs(x_rec[j, 2]) + abs(u[j, 2] * age) + abs(offsets[j, 2] + center[2]))
            r2 += abs(m * v)
    return (z0, z1, z2), (q0, q1, q2), (s0, s1, s2), (r0, r1, r2)


@njit(cache=True, nogil=True)
def sq_noise(x0, x1, x2, d0, d1, d2):
    """First-order round-off bound of ``x0^2 + x1^2 + x2^2`` from bounds ``d_k`` on ``x_k``."""
    return 2.0 * (abs(x0) * d0 + abs(x1) * d1 + abs(x2) * d2)


@njit(cache=True, nogil=True)
def condition_breach(p, n, dp, dn):
    """0.0 when the condition ``P <= N`` is honoured at a point (decided in float64), else
    the relative breach ``(P + dP - max(N - dN, 0)) / (P + N) > CONDITION_RTOL``."""
    scale = p + n
    hi = p + dp - max(n - dn, 0.0)
    if hi <= CONDITION_RTOL * scale or math.isnan(hi):
        return 0.0
    return hi / scale if scale > 0.0 else 1.0


@njit(cache=True, nogil=True)
def condition_undecidable(p, n, dp, dn):
    """0.0 unless float64 cannot decide ``P <= N`` at a point: its round-off ``dP + dN``
    exceeds ``|P - N|`` and ``CONDITION_RTOL (P + N)``; then that relative round-off. (At
    the end of a listener's interval, where a clearly broken condition is the rule's own
    business: it triggers at once.)"""
    noise = dp + dn
    scale = p + n
    if noise < abs(p - n) or noise <= CONDITION_RTOL * scale:
        return 0.0
    return noise / scale if scale > 0.0 else 1.0


@njit(cache=True, nogil=True)
def report(xi, bad):
    """What a kernel returns: ``xi`` when its condition is honoured (``bad == 0``), else
    ``-1 - xi < 0`` (the breach flag; the loops recover ``xi`` with :func:`reported_time`
    where the clamp holds the vehicle anyway)."""
    return -1.0 - xi if bad > 0.0 else xi


@njit(cache=True, nogil=True)
def reported_time(r):
    """The ``xi`` of a kernel's return ``r`` (:func:`report`)."""
    return -1.0 - r if r < 0.0 else r


@njit(cache=True, nogil=True)
def crossing_tau(t, xi):
    """``tau`` of the time the loops will use for a crossing ``xi`` (``(t + xi) - t``, the
    float64 time grid); ``-1`` for ``inf`` or ``nan`` (nothing to check)."""
    if not (xi < math.inf):
        return -1.0
    return (t + xi) - t


@njit(cache=True, nogil=True)
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, nogil=True)
def wake_time(z, dz, eps):
    """First time ``|z + xi z'|`` exceeds ``DEADBAND_HYSTERESIS * eps`` (an idle vehicle
    with an exact prediction of its ``z_i``)."""
    lim = DEADBAND_HYSTERESIS * eps
    return first_crossing(_dot(dz, dz), 2.0 * _dot(z, dz), _dot(z, z) - lim * lim)


@njit(cache=True, nogil=True)
def cubic_first_crossing(c3, c2, c1, c0):
    """First ``xi >= 0`` at which ``c3 xi^3 + c2 xi^2 + c1 xi + c0`` turns positive
    (``inf`` if never). Monotone pieces between the critical points, then bisection
    to the last bit."""
    f0 = c0
    if f0 > 0.0:
        return 0.0
    # critical points: 3 c3 x^2 + 2 c2 x + c1 = 0 (stable quadratic formula)
    a, b, c = 3.0 * c3, 2.0 * c2, c1
    crit0 = math.inf
    crit1 = math.inf
    if a == 0.0:
        if b != 0.0:
            r = -c / b
            if r > 0.0:
                crit0 = r
    else:
        disc = b * b - 4.0 * a * c
        if disc > 0.0:
            q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
            ra = q / a
            rb = c / q if q != 0.0 else math.inf
            lo_r = min(ra, rb)
            hi_r = max(ra, rb)
            if lo_r > 0.0:
                crit0, crit1 = lo_r, hi_r
            elif hi_r > 0.0:
                crit0 = hi_r
    left = 0.0
    for piece in range(3):
        right = crit0 if piece == 0 else (crit1 if piece == 1 else math.inf)
        if right <= left:
            continue
        if math.isinf(right):
            # the last piece: positive eventually iff the leading coefficient says so
            lead = c3 if c3 != 0.0 else (c2 if c2 != 0.0 else c1)
            if lead <= 0.0:
                return math.inf
            right = max(1.0, 2.0 * left)
            for _ in range(2100):
                if ((c3 * right + c2) * right + c1) * right + c0 > 0.0:
                    break
                right *= 2.0
                if math.isinf(right):
                    return math.inf
        fr = ((c3 * right + c2) * right + c1) * right + c0
        if fr > 0.0:
            lo, hi = left, right
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                if mid <= lo or mid >= hi:
                    break
                if ((c3 * mid + c2) * mid + c1) * mid + c0 > 0.0:
                    hi = mid
                else:
                    lo = mid
            return hi
        left = right
        if piece == 0 and math.isinf(crit0):
            return math.inf
        if piece == 1 and math.isinf(crit1):
            return math.inf
    return math.inf


@njit(cache=True, nogil=True)
def piecewise_linear_crossing(offset, slope0, pos, dslope, m, target):
    """First ``xi >= 0`` with ``G(xi) > target`` for the increasing piecewise-linear
    ``G(xi) = offset + slope0 xi + sum_k dslope_k (xi - pos_k)^+`` (the ``m`` breakpoints
    ``pos[:m] >= 0`` need not be sorted and are sorted in place with ``dslope``;
    ``dslope >= 0``)."""
    if offset > target:
        return 0.0
    # insertion sort of the breakpoints (a handful per vehicle), in place
    for a in range(1, m):
        pa, da = pos[a], dslope[a]
        b = a - 1
        while b >= 0 and pos[b] > pa:
            pos[b + 1] = pos[b]
            dslope[b + 1] = dslope[b]
            b -= 1
        pos[b + 1] = pa
        dslope[b + 1] = da
    x = 0.0
    g = offset
    s = slope0
    for k in range(m):
        p = pos[k]
        if p > x:
            g_next = g + s * (p - x)
            if g_next > target:
                return x + (target - g) / s if s > 0.0 else p
            g = g_next
            x = p
        s += dslope[k]
    if s <= 0.0:
        return math.inf
    return x + (target - g) / s


@njit(nogil=True)  # not cached: numba cannot cache a function taking a function argument
def schedule_many(kernel, vehicles, t, K, indptr, indices, data, t_rec, x_rec, u, t_hat, e_hat,
                  zhat, idle, next_t, extra, offsets, center, ff, vp, gp, out):
    """Call a rule's kernel for every vehicle of ``vehicles`` (the reference loop's
    path into the compiled mathematics)."""
    for q in range(vehicles.size):
        out[q] = kernel(vehicles[q], t, K, indptr, indices, data, t_rec, x_rec, u, t_hat, e_hat,
                        zhat, idle, next_t, extra, offsets, center, ff, vp, gp)
