"""Compiled event loop for state-dependent (self-triggered) rules.

The same event semantics as :func:`optform.sim._engine._run_reference`, fused
into one numba function that is generic over the rule: the rule's compiled
next-time kernel (:mod:`optform.comm._rules._kernels`) is passed in as a
first-class function, and who takes part in an event comes from the rule's
flags, so this loop never knows which rule it runs. An indexed binary heap holds
each vehicle's next time once (no stale entries). Path centres are evaluated
from the path's piecewise-linear description (breaks, centres, velocities).

Measured against the reference loop in ``benchmarks/bench_trigger.py``; the
tests compare both loops event by event.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..comm._rules._kernels import njit, reported_time
from ._accumulation import extrapolate, note_trigger
from ._vcheck import NOISE, audit_ball, audit_interval, audit_monotone, is_increase, vdot_at

__all__ = ["run_triggered", "CACHED_LOOPS", "FLAG_UPLOAD", "FLAG_UPDATE", "FLAG_RESCHEDULE", "FLAG_BROADCAST",
           "FLAG_NEEDS_V", "FLAG_CHECK_V", "FLAG_MONOTONE_W", "FLAG_BALL", "FLAG_MIN_INTERVAL"]

(FLAG_UPLOAD, FLAG_UPDATE, FLAG_RESCHEDULE, FLAG_BROADCAST, FLAG_NEEDS_V, FLAG_CHECK_V,
 FLAG_MONOTONE_W, FLAG_BALL, FLAG_MIN_INTERVAL) = range(9)


# ------------------------------------------------------------------ indexed heap
@njit(cache=True, nogil=True)
def _less(key, a, b):
    return key[a] < key[b] or (key[a] == key[b] and a < b)


@njit(cache=True, nogil=True)
def _sift_up(heap, pos, key, k):
    v = heap[k]
    while k > 0:
        parent = (k - 1) // 2
        w = heap[parent]
        if _less(key, v, w):
            heap[k] = w
            pos[w] = k
            k = parent
        else:
            break
    heap[k] = v
    pos[v] = k


@njit(cache=True, nogil=True)
def _sift_down(heap, pos, key, k, size):
    v = heap[k]
    while True:
        c = 2 * k + 1
        if c >= size:
            break
        if c + 1 < size and _less(key, heap[c + 1], heap[c]):
            c += 1
        w = heap[c]
        if _less(key, w, v):
            heap[k] = w
            pos[w] = k
            k = c
        else:
            break
    heap[k] = v
    pos[v] = k


@njit(cache=True, nogil=True)
def _heap_set(heap, pos, key, size, v, value):
    """Set ``key[v] = value`` (inf removes ``v``); returns the new heap size."""
    if pos[v] < 0:
        if math.isinf(value):
            key[v] = value
            return size
        key[v] = value
        heap[size] = v
        pos[v] = size
        _sift_up(heap, pos, key, size)
        return size + 1
    k = pos[v]
    if math.isinf(value):
        last = heap[size - 1]
        size -= 1
        key[v] = value
        pos[v] = -1
        if k < size:
            heap[k] = last
            pos[last] = k
            _sift_up(heap, pos, key, k)
            _sift_down(heap, pos, key, pos[last], size)
        return size
    old = key[v]
    key[v] = value
    if value < old:
        _sift_up(heap, pos, key, k)
    else:
        _sift_down(heap, pos, key, k, size)
    return size


@njit(cache=True, nogil=True)
def _heap_pop(heap, pos, key, size):
    v = heap[0]
    last = heap[size - 1]
    size -= 1
    pos[v] = -1
    if size > 0:
        heap[0] = last
        pos[last] = 0
        _sift_down(heap, pos, key, 0, size)
    return v, size


# ------------------------------------------------------------------ helpers
@njit(cache=True, nogil=True)
def _segment(tb, t):
    """Index of the path segment holding ``t`` (``tb[k] <= t < tb[k+1]``)."""
    lo = 0
    hi = tb.size
    while lo < hi:
        mid = (lo + hi) // 2
        if tb[mid] <= t:
            lo = mid + 1
        else:
            hi = mid
    return max(lo - 1, 0)


@njit(cache=True, nogil=True)
def _path_at(tb, cb, vb, t, center, ff, left=False):
    """Centre and velocity at ``t``; ``left``: the velocity of the segment ending at ``t``."""
    k = _segment(tb, t)
    if left and k > 0 and tb[k] == t:
        k -= 1
    for d in range(cb.shape[1]):
        center[d] = cb[k, d] + vb[k, d] * (t - tb[k])
        ff[d] = vb[k, d]


@njit(cache=True, nogil=True)
def _grow(arr, need):
    if need <= arr.shape[0]:
        return arr
    cap = max(need, 2 * arr.shape[0])
    if arr.ndim == 1:
        out = np.empty(cap, arr.dtype)
        out[: arr.shape[0]] = arr
    else:
        out = np.empty((cap, arr.shape[1]), arr.dtype)
        out[: arr.shape[0]] = arr
    return out


@njit(cache=True, nogil=True)
def _sort_prefix(a, m):
    """Sort ``a[:m]`` in place (insertion sort for the small sets of an event)."""
    if m > 32:
        a[:m] = np.sort(a[:m])
        return
    for i in range(1, m):
        v = a[i]
        j = i - 1
        while j >= 0 and a[j] > v:
            a[j + 1] = a[j]
            j -= 1
        a[j + 1] = v


@njit(cache=True, nogil=True)
def _mark_union(src, n_src, with_nbrs, indptr, indices, stamp, tag, out, n_out):
    """Append to ``out`` every vehicle of ``src`` (and its pattern neighbours) not yet
    stamped with ``tag``; returns the new count."""
    for q in range(n_src):
        v = src[q]
        if stamp[v] != tag:
            stamp[v] = tag
            out[n_out] = v
            n_out += 1
        if with_nbrs:
            for p in range(indptr[v], indptr[v + 1]):
                j = indices[p]
                if stamp[j] != tag:
                    stamp[j] = tag
                    out[n_out] = j
                    n_out += 1
    return n_out


# ------------------------------------------------------------------ tracked V(t)
@njit(cache=True, nogil=True)
def _qe_qde(k, t, cp, ci, cd, axis, x_rec, t_rec, u, offsets, center, ff):
    """``(C e)_k`` and ``(C edot)_k`` on one axis."""
    qe = 0.0
    qde = 0.0
    for p in range(cp[k], cp[k + 1]):
        j = ci[p]
        ej = (x_rec[j, axis] + u[j, axis] * (t - t_rec[j])) - (offsets[j, axis] + center[axis])
        qe += cd[p, axis] * ej
        qde += cd[p, axis] * (u[j, axis] - ff[axis])
    return qe, qde


@njit(cache=True, nogil=True)
def _v_exact(t, cp, ci, cd, consensus, x_rec, t_rec, u, offsets, center, ff):
    """``(V, V', sum_axes edot^T C edot)`` at ``t`` from scratch (O(nnz))."""
    n, d = x_rec.shape
    vd, v, _ = vdot_at(t, cp, ci, cd, consensus, x_rec, t_rec, u, offsets, center, ff)
    s2 = 0.0
    for k in range(d):
        for i in range(n):
            acc = 0.0
            for p in range(cp[i], cp[i + 1]):
                acc += cd[p, k] * (u[ci[p], k] - ff[k])
            s2 += (u[i, k] - ff[k]) * acc
    return v, vd, s2


# ------------------------------------------------------------------ the loop
@njit(cache=True, nogil=True)
def _run_triggered(kernel, flags, horizon, K, indptr, indices, data, t_rec, x_rec, u, t_hat, e_hat,
                  zhat, idle, next_t, extra, offsets, tb, cb, vb, vp, gp, deadband, tmin, tmax,
                  breaks, qp, qi, qd, q_consensus, q_rmax, cp, ci, cd, c_consensus, c_rmax,
                  acc_prm, det, slack, radius, h_min, travel, aud, capacity, track_min,
                  state_limit, max_rows):
    """Run a self-triggered rule from the deployment at ``t = 0`` to ``horizon``.

    Returns ``(n_rows, time, vehicle, position, velocity, interval, clamp, oldest, role,
    n_increase, first_increase, acc_cause, acc_time, acc_vehicles, status, status_time,
    status_vehicle, t_end)``.
    ``(qp, qi, qd)`` is the audited ``Q``; ``(cp, ci, cd)`` the claimed ``M`` whose
    ``V(t)`` rules with ``needs_lyapunov`` read in ``gp[0]``.

    Accumulations (:mod:`optform.sim._accumulation`): ``det (N, 6)`` is the detector's
    state, ``acc_prm`` its parameters; a kernel that returns a negative time reports
    that its condition cannot be honoured in float64 (cause 3). ``acc_cause`` 0 (none),
    1, 2 or 3, ``acc_time`` the extrapolated ``t*``, ``acc_vehicles (N,)`` a mask.
    The run stops before recording an event at or after ``t*``.

    Audits of the guarantee's parts, written at the end in ``aud (3, 5)``
    (:func:`optform.sim._vcheck.audit_note`):
    the monotone part at every check of ``V'`` (``V' <= K sum_active slack_i``, or with
    ``FLAG_MONOTONE_W`` only ``V <= V(0)``), the ball ``|z_i| <= radius_i`` of every idle
    vehicle whose ``z_i`` changes slope (flag ``FLAG_BALL``), the minimum interval at
    every own trigger whose interval the rule chose (clamp 0 or 1; ``FLAG_MIN_INTERVAL``):
    ``interval >= max(h_min_i, travel_i / s_i)`` with ``s_i`` the largest ``|u_i - x_f'|``
    held since the vehicle's last broadcast.

    ``status`` is 0 (ran to the horizon or deadlocked), 1 (a vehicle's position or
    velocity left ``|x|, |u| <= state_limit`` at ``status_time``: one comparison per axis
    of every updated vehicle per event; the failing event's rows are written) or 2 (the
    next event would take the events table beyond ``max_rows`` rows; it is not written,
    ``status_time`` is its time).
    """
    n, d = x_rec.shape
    upload = flags[FLAG_UPLOAD]
    update = flags[FLAG_UPDATE]
    resched = flags[FLAG_RESCHEDULE]
    from_bc = flags[FLAG_BROADCAST]
    needs_v = flags[FLAG_NEEDS_V]
    check_v = flags[FLAG_CHECK_V]
    mono_w = flags[FLAG_MONOTONE_W]
    do_ball = flags[FLAG_BALL]
    do_mini = flags[FLAG_MIN_INTERVAL]
    center = np.zeros(d)
    ff = np.zeros(d)
    # outputs
    o_time = np.empty(capacity)
    o_veh = np.empty(capacity, np.int64)
    o_pos = np.empty((capacity, d))
    o_vel = np.empty((capacity, d))
    o_int = np.empty(capacity)
    o_clamp = np.empty(capacity, np.int8)
    o_old = np.empty(capacity)
    o_role = np.empty(capacity, np.int8)
    rows = 0
    # sets
    stamp_b = np.full(n, -1, np.int64)
    stamp_r = np.full(n, -1, np.int64)
    stamp_s = np.full(n, -1, np.int64)
    set_t = np.empty(n, np.int64)
    set_b = np.empty(n, np.int64)
    set_r = np.empty(n, np.int64)
    set_s = np.empty(n, np.int64)
    corr = np.zeros((n, d))
    xi = np.empty(n)
    last_row = np.zeros(n)
    clamp_now = np.zeros(n, np.int8)
    heap = np.empty(n, np.int64)
    pos = np.full(n, -1, np.int64)
    key = np.full(n, math.inf)
    size = 0
    n_inc = 0
    first_inc = -1.0
    acc_cause = 0
    acc_time = -1.0
    acc_veh = np.zeros(n, np.bool_)
    stamp_z = np.full(n, -1, np.int64)
    set_z = np.empty(n, np.int64)
    was_idle = np.zeros(n, np.bool_)
    speed = np.zeros(n)
    slack_act = 0.0
    n_idle = 0
    nz = 0
    ball_set = False
    for v in range(n):
        if idle[v]:
            n_idle += 1
        else:
            slack_act += slack[v]
    v_start = -1.0
    a_mono = (0.0, 0.0, -1.0, -math.inf, -1.0)  # the parts' accumulators (_vcheck.ACC0)
    a_ball = a_mono
    a_mini = a_mono
    w_int = 0.0
    t_slack = 0.0
    # without a slack the monotone part is the V' test that counts n_inc
    mono_plain = not mono_w
    for v in range(n):
        if slack[v] != 0.0:
            mono_plain = False
    m_chk = 0
    m_worst = -math.inf
    status = 0
    st_time = -1.0
    st_veh = -1
    # V(t) of the claimed M for rules that read it: exact at every event for small N or
    # moving formations, else tracked as V(t_ref) + dt V' + dt^2/2 S2 with O(deg) updates
    # per changed velocity and an exact refresh after N of them
    tracked = needs_v and n > track_min and tb.size == 1
    v_ref = 0.0
    s1 = 0.0
    s2 = 0.0
    t_ref = 0.0
    v_floor = 0.0
    since_refresh = 0
    old_u = np.zeros((n, d))
    qe_buf = np.zeros((n, d))
    t = 0.0
    n_t = n
    for v in range(n):
        set_t[v] = v
    ev_id = 0
    first = True
    while True:
        _path_at(tb, cb, vb, t, center, ff)
        # ---- an accumulation of the triggered vehicles' own intervals stops the run
        # before this event is recorded
        if not first:
            for q in range(n_t):
                v = set_t[q]
                c, ts = note_trigger(v, t, det, acc_prm)
                if c > 0:
                    acc_veh[v] = True
                    if acc_cause == 0 or c < acc_cause:
                        acc_cause = c
                    if ts > acc_time:
                        acc_time = ts
            if acc_cause > 0:
                break
        # ---- who takes part
        tag = ev_id
        nb = _mark_union(set_t, n_t, upload, indptr, indices, stamp_b, tag, set_b, 0)
        nr = _mark_union(set_b, nb, False, indptr, indices, stamp_r, tag, set_r, 0)
        if update:
            nr = _mark_union(set_t, n_t, True, indptr, indices, stamp_r, tag, set_r, nr)
        ns = _mark_union(set_r, nr, resched, indptr, indices, stamp_s, tag, set_s, 0)
        _sort_prefix(set_r, nr)
        _sort_prefix(set_s, ns)
        # ---- V' just before (with the path velocity of the segment ending at t)
        w_int += K * slack_act * (t - t_slack)
        t_slack = t
        if check_v and not first:
            if tb.size > 1:
                _path_at(tb, cb, vb, t, center, ff, True)
            vd, vv, noise = vdot_at(t, qp, qi, qd, q_consensus, x_rec, t_rec, u, offsets, center, ff)
            if tb.size > 1:
                _path_at(tb, cb, vb, t, center, ff)
            inc = is_increase(vd, vv, noise, K, q_rmax)
            if inc:
                n_inc += 1
                if first_inc < 0:
                    first_inc = t
            if mono_plain:  # the monotone part is the V' test itself: only its worst excess
                m_chk, m_worst = _plain_note(m_chk, m_worst, vd, vv, noise, K, q_rmax)
            else:
                a_mono = audit_monotone(a_mono, t, vd, vv, noise, K, q_rmax, slack_act, mono_w,
                                        v_start, w_int, inc)
        # ---- minimum interval at every own trigger whose interval the rule chose
        if do_mini and not first:
            for q in range(n_t):
                v = set_t[q]
                if clamp_now[v] <= 1:
                    a_mini = audit_interval(a_mini, v, t, t - t_hat[v], h_min[v], travel[v],
                                            math.sqrt(speed[v]))
        # ---- rows (before the update: interval and oldest broadcast used)
        if rows + nr > max_rows:
            status = 2
            st_time = t
            break
        if rows + nr > o_time.shape[0]:  # every output has the same capacity
            o_time = _grow(o_time, rows + nr)
            o_veh = _grow(o_veh, rows + nr)
            o_pos = _grow(o_pos, rows + nr)
            o_vel = _grow(o_vel, rows + nr)
            o_int = _grow(o_int, rows + nr)
            o_clamp = _grow(o_clamp, rows + nr)
            o_old = _grow(o_old, rows + nr)
            o_role = _grow(o_role, rows + nr)
        for q in range(nr):
            v = set_r[q]
            r = rows + q
            o_time[r] = t
            o_veh[r] = v
            o_int[r] = math.nan if first else t - last_row[v]
            o_clamp[r] = clamp_now[v]
            oldest = math.inf
            for p in range(indptr[v], indptr[v + 1]):
                j = indices[p]
                if j != v and t_hat[j] < oldest:
                    oldest = t_hat[j]
            o_old[r] = t - oldest if oldest < math.inf else 0.0
            o_role[r] = 0 if stamp_b[v] == tag else 1
        # ---- upload (broadcast records), then corrections of every updater
        for q in range(nb):
            v = set_b[q]
            for k in range(d):
                e_hat[v, k] = (x_rec[v, k] + u[v, k] * (t - t_rec[v])) - (offsets[v, k] + center[k])
            t_hat[v] = t
        for q in range(nr):
            v = set_r[q]
            for k in range(d):
                acc = 0.0
                for p in range(indptr[v], indptr[v + 1]):
                    j = indices[p]
                    if from_bc:
                        ej = e_hat[j, k]
                    else:
                        ej = (x_rec[j, k] + u[j, k] * (t - t_rec[j])) - (offsets[j, k] + center[k])
                    acc += data[p, k] * ej
                corr[v, k] = acc
        # ---- tracked V: advance to t, remember the old velocities of the updaters
        if tracked and not first:
            dt = t - t_ref
            v_ref += dt * s1 + 0.5 * dt * dt * s2
            s1 += dt * s2
            t_ref = t
            for q in range(nr):
                v = set_r[q]
                for k in range(d):
                    old_u[v, k] = u[v, k]
                    qe_buf[v, k], _ = _qe_qde(v, t, cp, ci, cd, k, x_rec, t_rec, u, offsets,
                                              center, ff)
        # ---- switch
        ball_set = do_ball and n_idle > 0  # idle vehicles whose z changes slope here
        if ball_set:
            nz = _mark_union(set_r, nr, True, indptr, indices, stamp_z, tag, set_z, 0)
            for q in range(nr):
                was_idle[set_r[q]] = idle[set_r[q]]
        for q in range(nr):
            v = set_r[q]
            for k in range(d):
                x_rec[v, k] = x_rec[v, k] + u[v, k] * (t - t_rec[v])
            t_rec[v] = t
            nrm = 0.0
            for k in range(d):
                nrm += corr[v, k] * corr[v, k]
            nrm = math.sqrt(nrm)
            inside = deadband[v] > 0.0 and nrm <= deadband[v]
            if stamp_b[v] == tag:
                new_idle = inside
            else:
                new_idle = idle[v] and inside
            if stamp_b[v] == tag or not new_idle:
                for k in range(d):
                    zhat[v, k] = corr[v, k]
                    u[v, k] = ff[k] if new_idle else ff[k] - K * corr[v, k]
            if new_idle != idle[v]:
                slack_act += -slack[v] if new_idle else slack[v]
                n_idle += 1 if new_idle else -1
            idle[v] = new_idle
            last_row[v] = t
            for k in range(d):
                o_pos[rows + q, k] = x_rec[v, k]
                o_vel[rows + q, k] = u[v, k]
                if st_veh < 0 and not (abs(x_rec[v, k]) <= state_limit
                                       and abs(u[v, k]) <= state_limit):
                    st_veh = v
        rows += nr
        if st_veh >= 0:
            status = 1
            st_time = t
            break
        # ---- the largest squared speed |u - x_f'|^2 held since each updater's broadcast
        if do_mini:
            for q in range(nr):
                v = set_r[q]
                s2 = 0.0
                for k in range(d):
                    dv = u[v, k] - ff[k]
                    s2 += dv * dv
                if stamp_b[v] == tag or s2 > speed[v]:
                    speed[v] = s2
        # ---- the ball of every idle vehicle whose z changes slope here
        if do_ball and (ball_set or n_idle > 0):
            # with none idle before, only updaters can have turned idle here
            m_b = nz if ball_set else nr
            for q in range(m_b):
                v = set_z[q] if ball_set else set_r[q]
                if idle[v] or (ball_set and stamp_r[v] == tag and was_idle[v]):
                    a_ball = audit_ball(a_ball, v, t, indptr, indices, data, x_rec, t_rec, u,
                                        offsets, center, radius[v])
        # ---- V' just after
        if check_v:
            vd, vv, noise = vdot_at(t, qp, qi, qd, q_consensus, x_rec, t_rec, u, offsets, center, ff)
            inc = is_increase(vd, vv, noise, K, q_rmax)
            if inc:
                n_inc += 1
                if first_inc < 0:
                    first_inc = t
            if first:
                v_start = vv
            if mono_plain:
                m_chk, m_worst = _plain_note(m_chk, m_worst, vd, vv, noise, K, q_rmax)
            else:
                a_mono = audit_monotone(a_mono, t, vd, vv, noise, K, q_rmax, slack_act, mono_w,
                                        v_start, w_int, inc)
        # ---- next times
        if needs_v:
            if tracked:
                since_refresh += nr
                if first or since_refresh >= n:
                    v_ref, s1, s2 = _v_exact(t, cp, ci, cd, c_consensus, x_rec, t_rec, u,
                                             offsets, center, ff)
                    t_ref = t
                    v_floor = 1e-12 * v_ref
                    since_refresh = 0
                else:
                    for q in range(nr):
                        v = set_r[q]
                        for k in range(d):
                            s1 += qe_buf[v, k] * (u[v, k] - old_u[v, k])
                            for p in range(cp[v], cp[v + 1]):
                                j = ci[p]
                                dej = u[j, k] - ff[k]
                                dej_old = (old_u[j, k] if stamp_r[j] == tag else u[j, k]) - ff[k]
                                dek = u[v, k] - ff[k]
                                dek_old = old_u[v, k] - ff[k]
                                mult = 1.0 if stamp_r[j] == tag else 2.0
                                s2 += mult * cd[p, k] * (dek * dej - dek_old * dej_old)
                vv = v_ref + v_floor
            else:
                _, vv, _ = vdot_at(t, cp, ci, cd, c_consensus, x_rec, t_rec, u, offsets, center,
                                   ff)
            gp[0] = max(vv, 0.0) * (1.0 + 1e-9)
        for q in range(ns):
            v = set_s[q]
            xi[q] = kernel(v, t, K, indptr, indices, data, t_rec, x_rec, u, t_hat, e_hat, zhat,
                           idle, next_t, extra, offsets, center, ff, vp, gp)
        # next path break after t
        kb = 0
        lo_b = 0
        hi_b = breaks.size
        while lo_b < hi_b:
            mid = (lo_b + hi_b) // 2
            if breaks[mid] > t:
                hi_b = mid
            else:
                lo_b = mid + 1
        kb = lo_b
        nbreak = breaks[kb] if kb < breaks.size else math.inf
        # a negative time: the kernel cannot honour its condition in float64 from here
        for q in range(ns):
            if xi[q] < 0.0:
                v = set_s[q]
                if tmin[v] > 0.0 and (t_hat[v] == t or clamp_now[v] == 1):
                    # tau_min holds it (or will): its condition is broken by design there
                    xi[q] = reported_time(xi[q])
                    continue
                acc_veh[v] = True
                acc_cause = 3
                acc_time = max(acc_time, extrapolate(v, t, det))
        if acc_cause > 0:
            break
        for q in range(ns):
            v = set_s[q]
            tn = t + xi[q]
            lo_t = t_hat[v] + tmin[v]
            hi_t = t_hat[v] + tmax[v]
            c = 0
            if tn < lo_t:
                c = 1
            if tn > hi_t:
                c = 2
            tn = min(max(tn, lo_t), hi_t)
            if tn > nbreak:
                tn = nbreak
                c = 3
            clamp_now[v] = c
            next_t[v] = tn
            size = _heap_set(heap, pos, key, size, v, tn)
        # ---- next event
        first = False
        if size == 0:
            break
        t_next = key[heap[0]]
        if t_next > horizon:
            break
        n_t = 0
        while size > 0 and key[heap[0]] == t_next:
            v, size = _heap_pop(heap, pos, key, size)
            key[v] = math.inf
            set_t[n_t] = v
            n_t += 1
        _sort_prefix(set_t, n_t)
        t = t_next
        ev_id += 1
    # the end of the run: the horizon, t* of an accumulation (its last interval runs on
    # the held velocities), or the time of a failure / of the row limit
    t_end = horizon
    if acc_cause > 0:
        t_end = min(max(acc_time, t_slack), horizon)
    elif status != 0:
        t_end = st_time
    if status == 0 and t_end > t_slack:
        # V' is linear between events and |z_i| convex: the last interval's far end decides
        for k in range(d):
            center[k] = 0.0
        _path_at(tb, cb, vb, t_end, center, ff, True)
        if check_v and acc_cause != 3:
            vd, vv, noise = vdot_at(t_end, qp, qi, qd, q_consensus, x_rec, t_rec, u, offsets,
                                    center, ff)
            inc = is_increase(vd, vv, noise, K, q_rmax)
            if inc:
                n_inc += 1
                if first_inc < 0:
                    first_inc = t_end
            if mono_plain:
                m_chk, m_worst = _plain_note(m_chk, m_worst, vd, vv, noise, K, q_rmax)
            else:
                a_mono = audit_monotone(a_mono, t_end, vd, vv, noise, K, q_rmax, slack_act,
                                        mono_w, v_start, w_int + K * slack_act * (t_end - t_slack),
                                        inc)
        if do_ball:
            for v in range(n):
                if idle[v]:
                    a_ball = audit_ball(a_ball, v, t_end, indptr, indices, data, x_rec, t_rec,
                                        u, offsets, center, radius[v])
    if mono_plain:
        a_mono = (float(m_chk), float(n_inc), first_inc if n_inc else -1.0, m_worst, -1.0)
    for k in range(5):
        aud[0, k] = a_mono[k]
        aud[1, k] = a_ball[k]
        aud[2, k] = a_mini[k]
    return (rows, o_time[:rows], o_veh[:rows], o_pos[:rows], o_vel[:rows], o_int[:rows],
            o_clamp[:rows], o_old[:rows], o_role[:rows], n_inc, first_inc, acc_cause, acc_time,
            acc_veh, status, st_time, st_veh, t_end)


@njit(cache=True, nogil=True)
def _plain_note(m_chk, m_worst, vd, vv, noise, K, rmax):
    """One more check of a monotone part that is the V' test itself (no slack): the count
    and the worst excess of :func:`optform.sim._vcheck.is_increase`'s test."""
    return m_chk + 1, max(m_worst, (vd - NOISE * noise) / (K * rmax * max(vv, 1e-300)))


# numba caches a function that takes a compiled function as an *argument* under a key
# that changes with every process, so each built-in rule gets a cached wrapper that
# names its kernel as a global; a user's kernel runs the generic loop (compiled once
# per process).
from ..comm._rules import _dfj, _drift, _hub, _paper  # noqa: E402


@njit(cache=True, nogil=True)
def _loop_dfj(*args):
    return _run_triggered(_dfj.dfj_kernel, *args)


@njit(cache=True, nogil=True)
def _loop_dynamic_dfj(*args):
    return _run_triggered(_dfj.dynamic_dfj_kernel, *args)


@njit(cache=True, nogil=True)
def _loop_drift(*args):
    return _run_triggered(_drift.drift_kernel, *args)


@njit(cache=True, nogil=True)
def _loop_hub(*args):
    return _run_triggered(_hub.hub_kernel, *args)


@njit(cache=True, nogil=True)
def _loop_paper43(*args):
    return _run_triggered(_paper.paper43_kernel, *args)


@njit(cache=True, nogil=True)
def _loop_paper49(*args):
    return _run_triggered(_paper.paper49_kernel, *args)


@njit(cache=True, nogil=True)
def _loop_corrected(*args):
    return _run_triggered(_paper.corrected_kernel, *args)


#: cached loops of the built-in kernels
CACHED_LOOPS = {
    _dfj.dfj_kernel: _loop_dfj, _dfj.dynamic_dfj_kernel: _loop_dynamic_dfj,
    _drift.drift_kernel: _loop_drift, _hub.hub_kernel: _loop_hub,
    _paper.paper43_kernel: _loop_paper43, _paper.paper49_kernel: _loop_paper49,
    _paper.corrected_kernel: _loop_corrected,
}


def run_triggered(kernel, *args):
    """Run the compiled loop for ``kernel`` (see :func:`_run_triggered` for the
    arguments and results)."""
    from numba.core.errors import NumbaExperimentalFeatureWarning

    loop = CACHED_LOOPS.get(kernel)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)
        if loop is not None:
            return loop(*args)
        return _run_triggered(kernel, *args)
