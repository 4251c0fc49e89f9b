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
           "z_and_rate", "error_at", "wake_time", "piecewise_linear_crossing"]

#: an idle vehicle (dead band) wakes when ``|z_i|`` may exceed this times ``epsilon``
DEADBAND_HYSTERESIS = 2.0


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
