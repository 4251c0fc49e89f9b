"""Compiled fast path of the event engine for state-independent timetables.

numba is used here because the target (5e5 surfacings per second at N = 1e4)
is out of reach of a Python-level loop (measured 3e4 to 7e4 per second) and the
events are inherently sequential. :func:`optform.sim._engine._run_reference`
is the plain reference the tests compare this kernel with, event by event.
"""

from __future__ import annotations

import numpy as np

try:  # numba is a core dependency; the reference path still works without it
    from .._jit import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False

    def njit(*args, **kwargs):
        def wrap(fn):
            return fn

        return wrap(args[0]) if args and callable(args[0]) else wrap

__all__ = ["run_timetable", "HAVE_NUMBA"]


@njit(cache=True, nogil=True)
def _emit_samples(sample_times, s_idx, upto, x_rec, t_rec, u, out_samples, out_sample_vel):
    """Write the exact state at every sample time <= ``upto``; return the next index."""
    n, d = x_rec.shape
    while s_idx < sample_times.size and sample_times[s_idx] <= upto:
        ts = sample_times[s_idx]
        for i in range(n):
            for k in range(d):
                out_samples[s_idx, i, k] = x_rec[i, k] + u[i, k] * (ts - t_rec[i])
                out_sample_vel[s_idx, i, k] = u[i, k]
        s_idx += 1
    return s_idx


@njit(cache=True, nogil=True)
def _vdot_terms(i, x_rec, t_rec, u, offsets, center, qdiag):
    """Vehicle ``i``'s share ``(a, b)`` of ``V'(t) = A + B t`` for diagonal ``Q`` and a
    stationary formation: ``e_i(t) = (x_rec_i - x_f,i - u_i t_rec_i) + u_i t``."""
    a = 0.0
    b = 0.0
    for k in range(x_rec.shape[1]):
        e0 = x_rec[i, k] - offsets[i, k] - center[k] - u[i, k] * t_rec[i]
        a += qdiag[i, k] * e0 * u[i, k]
        b += qdiag[i, k] * u[i, k] * u[i, k]
    return a, b


@njit(cache=True, nogil=True)
def run_timetable(ev_time, ev_vehicle, group_start, grp_center, grp_vel, offsets,
                  indptr, indices, data, gain, x_rec, t_rec, u, extrapolate,
                  sample_times, out_samples, out_sample_vel,
                  out_pos, out_vel, out_interval, out_oldest, qdiag, use_q,
                  g_begin, g_end, carry, state_limit):
    """Run groups ``g_begin .. g_end - 1`` of a sorted timetable of surfacings; see the
    module docstring. Called in chunks (progress between them); the state
    (``x_rec, t_rec, u``) and ``carry`` go from one call to the next.

    Groups are runs of equal times (``group_start``, length G+1). For each group:
    every member uploads (position at ``t``), then every member computes its
    velocity from the hub, then all switch.

    Health: after the switch every member's position and velocity must satisfy
    ``|x|, |u| <= state_limit`` (one comparison per axis: NaN fails it too); the first
    group where one does not ends the run.

    Parameters
    ----------
    carry : (5,) float64
        ``[A, B, n_increase, first_increase, s_idx]``: ``V'(t) = A + B t`` for diagonal
        ``Q`` (set at ``g_begin = 0``), the Lyapunov increases counted so far and the time
        of the first one (``-1`` if none), the next sample to write. The last call
        (``g_end = G``) also writes the samples after the last event.

    Returns
    -------
    (fail_group, fail_vehicle) : (int, int)
        ``(-1, -1)`` when healthy; else the group and the first vehicle of it whose
        state failed the check (samples are written up to that group's time).
    """
    n, d = x_rec.shape
    n_groups = group_start.size - 1
    s_idx = int(carry[4])
    max_group = 0
    for g in range(g_begin, g_end):
        size = group_start[g + 1] - group_start[g]
        if size > max_group:
            max_group = size
    unew = np.zeros((max_group, d))
    # V'(t) = A + B t for diagonal Q and a stationary formation
    center0 = grp_center[0]
    acc_a = carry[0]
    acc_b = carry[1]
    if use_q and g_begin == 0:
        acc_a = 0.0
        acc_b = 0.0
        for i in range(n):
            da, db = _vdot_terms(i, x_rec, t_rec, u, offsets, center0, qdiag)
            acc_a += da
            acc_b += db
    n_increase = int(carry[2])
    first_increase = carry[3]
    fail_group = -1
    fail_vehicle = -1
    for g in range(g_begin, g_end):
        g0 = group_start[g]
        g1 = group_start[g + 1]
        t = ev_time[g0]
        # samples up to this event time (at it too: positions are continuous)
        s_idx = _emit_samples(sample_times, s_idx, t, x_rec, t_rec, u, out_samples,
                              out_sample_vel)
        if use_q:
            vminus = acc_a + acc_b * t
            scale = abs(acc_a) + abs(acc_b * t)
            if vminus > 1e-9 * scale + 1e-300 and g > 0:
                n_increase += 1
                if first_increase < 0:
                    first_increase = t
        # upload
        for e in range(g0, g1):
            i = ev_vehicle[e]
            dt = t - t_rec[i]
            out_interval[e] = dt if g > 0 else np.nan
            if use_q:
                da, db = _vdot_terms(i, x_rec, t_rec, u, offsets, center0, qdiag)
                acc_a -= da
                acc_b -= db
            for k in range(d):
                x_rec[i, k] = x_rec[i, k] + u[i, k] * dt
            t_rec[i] = t
        # compute from the hub
        for e in range(g0, g1):
            i = ev_vehicle[e]
            oldest = 0.0
            for k in range(d):
                unew[e - g0, k] = grp_vel[g, k]
            for p in range(indptr[i], indptr[i + 1]):
                j = indices[p]
                age = t - t_rec[j]
                if age > oldest:
                    oldest = age
                for k in range(d):
                    if extrapolate:
                        xj = x_rec[j, k] + u[j, k] * age
                    else:
                        xj = x_rec[j, k]
                    unew[e - g0, k] -= gain * data[p, k] * (xj - offsets[j, k] - grp_center[g, k])
            out_oldest[e] = oldest
        # switch
        for e in range(g0, g1):
            i = ev_vehicle[e]
            for k in range(d):
                u[i, k] = unew[e - g0, k]
                out_pos[e, k] = x_rec[i, k]
                out_vel[e, k] = u[i, k]
                if fail_vehicle < 0 and not (abs(x_rec[i, k]) <= state_limit
                                             and abs(u[i, k]) <= state_limit):
                    fail_vehicle = i
            if use_q:
                da, db = _vdot_terms(i, x_rec, t_rec, u, offsets, center0, qdiag)
                acc_a += da
                acc_b += db
        if fail_vehicle >= 0:
            fail_group = g
            break
        if use_q:
            vplus = acc_a + acc_b * t
            scale = abs(acc_a) + abs(acc_b * t)
            if vplus > 1e-9 * scale + 1e-300:
                n_increase += 1
                if first_increase < 0:
                    first_increase = t
    if fail_group < 0 and g_end == n_groups:
        s_idx = _emit_samples(sample_times, s_idx, np.inf, x_rec, t_rec, u, out_samples,
                              out_sample_vel)
    carry[0] = acc_a
    carry[1] = acc_b
    carry[2] = n_increase
    carry[3] = first_increase
    carry[4] = s_idx
    return fail_group, fail_vehicle
