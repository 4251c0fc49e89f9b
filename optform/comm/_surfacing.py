"""Who knows what, and when: last-surfacing times and the knowledge of each vehicle
under individual surfacing periods ([P] 1.1, eqs 1-2, Fig 2; docs/corrections.md, C1
and C2).

[P] eqs (1)-(2) as printed, ``t_surf = mod(t, tau)`` and
``t_known = floor(t_surf / tau) tau``, always give 0 because ``mod(t, tau) < tau``;
they are kept as :func:`paper_known_time` for the record. The correct last
surfacing time of vehicle ``n`` at time ``s`` is

.. math:: T_n(s) = \\phi_n + \\tau_n \\lfloor (s - \\phi_n) / \\tau_n \\rfloor ,

and what vehicle ``i`` knows of ``n`` at time ``t`` is stamped ``T_n(T_i(t))``:
``i`` downloaded ``n``'s record at its own last surfacing.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .._validation import as_float_array, check_bool
from ..errors import InvalidParameterError, ShapeMismatchError

__all__ = ["last_surfacing_time", "knowledge_times", "paper_known_time", "as_ticks"]


#: relative tolerance of the float path of :func:`last_surfacing_time`: a time within
#: this fraction of ``(|s| + |offset|) / period`` periods of a surfacing is at it (the
#: same tolerance as :func:`as_ticks`)
SURFACING_REL_TOL = 1e-12


def last_surfacing_time(s, period, offset=0):
    """``T(s) = offset + period * floor((s - offset) / period)`` (docs/corrections.md, C1).

    Works elementwise on floats (numpy broadcasting) and exactly on
    :class:`fractions.Fraction` or int scalars. Before the first surfacing
    (``s < offset``) the value is ``-inf`` for floats (no record yet).

    On the float path the quotient is rounded: ``0.3 / 0.1`` is
    ``2.9999999999999996`` in floating point, and a plain floor would put the
    surfacing at ``s = 0.3`` one period early. A quotient within
    ``SURFACING_REL_TOL * max(1, (|s| + |offset|) / period)`` below an integer counts
    as that integer (the rounding error of the quotient is a few ulp of that size),
    and a time at a surfacing returns ``s`` itself, so ``T(s) <= s`` always and the
    float path agrees with the exact one on decimal inputs.

    Examples
    --------
    >>> float(last_surfacing_time(0.3, 0.1))
    0.3
    >>> float(last_surfacing_time(0.35, 0.1)), float(last_surfacing_time(0.05, 0.1, 0.1))
    (0.30000000000000004, -inf)
    """
    if all(isinstance(v, int | Fraction) for v in (s, period, offset)):
        if period <= 0:
            raise InvalidParameterError(f"period={period!r} is invalid: expected > 0")
        if s < offset:
            return -math.inf
        return offset + period * math.floor((s - offset) / period)
    s = np.asarray(s, dtype=float)
    period = np.asarray(period, dtype=float)
    offset = np.asarray(offset, dtype=float)
    if np.any(period <= 0):
        raise InvalidParameterError(f"period={period!r} is invalid: expected > 0")
    q = (s - offset) / period
    tol = SURFACING_REL_TOL * np.maximum(1.0, (np.abs(s) + np.abs(offset)) / period)
    k = np.floor(q)
    up = np.ceil(q)
    at = (up - q) <= tol  # at a surfacing, up to the rounding of the quotient
    k = np.where(at, up, k)
    out = np.where(at, np.minimum(offset + period * k, s), offset + period * k)
    return np.where(k < 0, -np.inf, out)


def knowledge_times(t, periods, offsets=None, exact: bool = True):
    """Stamp of what each vehicle knows of every other at time ``t``.

    Parameters
    ----------
    t : float or Fraction
    periods, offsets : (N,) sequences
        Surfacing period and first surfacing time of each vehicle.
    exact : bool
        Use exact rational arithmetic (``Fraction``) for the floors.

    Returns
    -------
    K : (N, N) ndarray of float
        ``K[i, n] = T_n(T_i(t))``; ``K[i, i] = T_i(t)``. ``-inf`` where no record.

    Examples
    --------
    [P] Fig 2 prints ``V2(6), V3(5)`` for vehicle 1 at ``t = 9``; those values come
    out with periods ``(4, 3, 5)``, not the stated ``(3, 4, 5)``:

    >>> knowledge_times(9, [4, 3, 5])[0].tolist()
    [8.0, 6.0, 5.0]
    >>> knowledge_times(9, [3, 4, 5])[0].tolist()
    [9.0, 8.0, 5.0]
    """
    check_bool("exact", exact)
    periods = list(periods)
    n = len(periods)
    offsets = [0] * n if offsets is None else list(offsets)
    if len(offsets) != n:
        raise ShapeMismatchError(f"offsets has length {len(offsets)}: expected {n}")
    as_float_array("periods", periods, ndim=1)
    if exact:
        conv = lambda v: Fraction(v).limit_denominator(10**9)  # noqa: E731
        tt, per, off = conv(t), [conv(p) for p in periods], [conv(o) for o in offsets]
    else:
        tt, per, off = float(t), [float(p) for p in periods], [float(o) for o in offsets]
    out = np.full((n, n), -np.inf)
    for i in range(n):
        ti = last_surfacing_time(tt, per[i], off[i])
        if ti == -math.inf:
            continue
        for m in range(n):
            out[i, m] = float(ti) if m == i else float(last_surfacing_time(ti, per[m], off[m]))
    return out


def paper_known_time(t, period):
    """[P] eqs (1)-(2) exactly as printed: ``floor(mod(t, tau) / tau) * tau``.

    Always 0 for ``t >= 0`` (``mod(t, tau) < tau``): kept only to show the erratum.
    """
    t = np.asarray(t, dtype=float)
    period = np.asarray(period, dtype=float)
    t_surf = np.mod(t, period)  # eq (1)
    return np.floor(t_surf / period) * period  # eq (2)


def as_ticks(values, max_denominator: int = 10**6, rel_tol: float = 1e-12):
    """Express positive times as integer multiples of a common unit, if they are
    commensurate (rational with denominators up to ``max_denominator``).

    Returns ``(ticks (k,) int64, unit float)`` or ``None`` if they are not
    commensurate. Event times are then ``tick * unit``: equal ticks give
    bit-identical floats, so simultaneous surfacings are detected exactly.
    """
    arr = np.asarray(values, dtype=float).ravel()
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64), 1.0
    uniq, inverse = np.unique(arr, return_inverse=True)
    if uniq.size < arr.size:  # one Fraction per distinct value (the gcd/lcm are the same)
        got = as_ticks(uniq, max_denominator, rel_tol)
        return None if got is None else (got[0][inverse], got[1])
    vals = [float(v) for v in arr]
    fracs = []
    for v in vals:
        f = Fraction(v).limit_denominator(max_denominator)
        if abs(float(f) - v) > rel_tol * max(1.0, abs(v)):
            return None
        fracs.append(f)
    nonzero = [f for f in fracs if f != 0]
    if not nonzero:
        return np.zeros(len(vals), dtype=np.int64), 1.0
    den = 1
    for f in nonzero:
        den = den * f.denominator // math.gcd(den, f.denominator)
    num = 0
    for f in nonzero:
        num = math.gcd(num, int(f * den))
    unit = Fraction(num, den)
    ticks = [int(f / unit) for f in fracs]
    if max(ticks) > 2**40:
        return None
    return np.asarray(ticks, dtype=np.int64), float(unit)
