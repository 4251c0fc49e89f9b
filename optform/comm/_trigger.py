"""First time a quadratic trigger condition stops holding ([P] eqs 43, 49; docs/corrections.md, D3).

Every self-triggered rule of :mod:`optform.comm._self_triggered` reduces, for
one vehicle, to a quadratic in the time ``xi`` since its update,

.. math:: f(\\xi) = A \\xi^2 + B \\xi + C ,

with the condition holding while ``f <= 0``. The next trigger is the first
``xi >= 0`` at which ``f`` turns positive.

Two entry points share one scalar algorithm:

* :func:`first_crossing` ``(a: float, b: float, c: float) -> float``, a scalar
  ``numba.njit(cache=True, nogil=True, error_model="numpy")`` function that
  compiled event loops call from inside numba code (a plain Python function
  when numba is absent); it returns ``nan`` for a non-finite coefficient;
* :func:`next_trigger_time`, the vectorised wrapper over broadcast arrays, which
  refuses non-finite coefficients with :class:`~optform.errors.NonFiniteError`.

Without numba the wrapper runs a numpy transcription of the same operations in
the same order (``_crossings_numpy``); both give bit-identical results (tested).
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import describe
from ..errors import InvalidParameterError, NonFiniteError, ShapeMismatchError

try:  # numba is a core dependency (the engine's kernel uses it); numpy fallback below
    from .._jit import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False

__all__ = ["first_crossing", "next_trigger_time"]

#: coefficients with ``|A|, |C|`` in ``[FAST_LO, FAST_HI]`` and ``|B| <= FAST_HI`` are
#: solved unscaled: then ``B^2``, ``4AC``, Dekker's split products and the root itself
#: (within ``[2^-802, 2^802]``) can neither overflow nor underflow
FAST_LO = 2.0 ** -400
FAST_HI = 2.0 ** 400
#: documented relative accuracy of a crossing in the normal range (``8 u``, ``u = 2^-53``;
#: the error analysis gives about ``5 u``: Kahan's discriminant 2 ulp, then a square
#: root, one addition of positive numbers and one division)
ROOT_RTOL = 8 * 2.0 ** -53
#: Veltkamp's splitting constant ``2^27 + 1`` (Dekker's exact product, float64)
_SPLIT = 134217729.0
#: ``2 e_B - e_A - e_C`` (binary exponents) above which ``B^2 > 8 |A C|`` is certain and
#: the two roots are separated: the scaling then targets the root that is the crossing
_GAP = 4


def _jit(fn):
    # error_model="numpy": no zero-division checks (no division below can see a zero
    # divisor on a path whose result is used; the plain Python version never divides by 0)
    return njit(cache=True, nogil=True, error_model="numpy")(fn) if HAVE_NUMBA else fn


@_jit
def _product_error(x, y, p):  # pragma: no cover - compiled
    """``x*y - p`` exactly, for ``p = fl(x*y)`` (Dekker 1971; Veltkamp's split)."""
    t = _SPLIT * x
    xh = t - (t - x)
    xl = x - xh
    t = _SPLIT * y
    yh = t - (t - y)
    yl = y - yh
    return ((xh * yh - p) + xh * yl + xl * yh) + xl * yl


@_jit
def _crossing_root(a, b, c):  # pragma: no cover - compiled
    """The crossing for ``c < 0 != a`` with coefficients in the safe range: the
    positive root if ``a > 0``, the smaller root if ``a < 0 < b`` and
    ``b^2 > 4ac``, else ``inf`` (no crossing; a touching root included).

    The discriminant is Kahan's: ``b^2 - 4ac`` in plain arithmetic unless it cancels
    (``3 |d| < b^2 + 4ac``), then ``(p - q) + (dp - dq)`` with the exact product
    errors ``dp, dq``; within 2 ulp of the exact value (Boldo, Daumas, Kahan &
    Melquiond 2006), so its sign, which decides whether a crossing exists, is exact.
    The choice of formula is made with selects rather than branches (random signs
    would mispredict them).
    """
    p = b * b
    a4 = 4.0 * a
    q = a4 * c
    d = p - q
    if 3.0 * abs(d) < p + q:  # only a < 0 < b, c < 0 gets here; then p - q is exact
        d = (p - q) + (_product_error(b, b, p) - _product_error(a4, c, q))
    s = math.sqrt(max(d, 0.0))
    up = (b > 0.0) | (a < 0.0)  # C/q = -2c / (b + s); else b <= 0 < a: q/A = (s - b) / 2a
    num = -2.0 * c if up else s - b
    den = b + s if up else 2.0 * a
    # a < 0: a crossing needs b > 0 and d > 0 (a < 0 with b' = 0: b underflowed in scaling)
    never = (a < 0.0) & ((b <= 0.0) | (d <= 0.0))
    return math.inf if never else num / den


@_jit
def _rescaled_root(a, b, c):  # pragma: no cover - compiled
    """:func:`_crossing_root` after exact power-of-two scaling (any finite magnitudes).

    With ``xi = 2^k y`` and the equation divided by ``2^m``, the coefficients
    ``a 2^(2k-m), b 2^(k-m), c 2^-m`` are exact scalings, chosen from the binary
    exponents so that the two dominant terms are of order 1: ``a', c'`` when the
    roots are of the size ``sqrt|c/a|``, else ``b', c'`` (crossing ``~ |c/b|``) or
    ``a', b'`` (crossing ``~ |b/a|``). The third coefficient may underflow; it then
    moves the root by far less than an ulp. ``2^k y`` is rounded once (subnormal
    results) or is ``inf`` when it exceeds the largest double.
    """
    ea = math.frexp(a)[1]
    ec = math.frexp(c)[1]
    eb = math.frexp(b)[1]
    k = (ec - ea) // 2  # balanced: a', c' of order 1, |b'| <= 2^(_GAP/2 + 1)
    m = ec
    if b != 0.0 and 2 * eb - ea - ec > _GAP:
        if b > 0.0:  # crossing is the small root ~ |c/b|: b', c' of order 1
            k = ec - eb
        else:  # b < 0 < a: crossing is the large root ~ |b/a|: a', b' of order 1
            k = eb - ea
            m = 2 * eb - ea
    y = _crossing_root(math.ldexp(a, 2 * k - m), math.ldexp(b, k - m), math.ldexp(c, -m))
    if y == math.inf or math.frexp(y)[1] + k > 1024:  # no crossing, or beyond 1.8e308
        return math.inf
    return math.ldexp(y, k)


@_jit
def first_crossing(a, b, c):  # pragma: no cover - compiled; its .py_func is tested
    """First ``xi >= 0`` at which ``a xi^2 + b xi + c`` turns positive (scalar).

    The per-element algorithm of :func:`next_trigger_time`, as a scalar
    ``numba.njit(cache=True, nogil=True, error_model="numpy")`` function that
    other compiled kernels may call (``from optform.comm._trigger import
    first_crossing``). Returns ``nan`` if a coefficient is not finite (the vectorised
    wrapper raises instead); every finite input gives a number (``0``, a
    positive root or ``inf``) and never raises.

    Parameters
    ----------
    a, b, c : float
        The coefficients ``A, B, C``.

    Returns
    -------
    float
        As :func:`next_trigger_time` for one element.
    """
    if -FAST_HI <= c <= -FAST_LO and FAST_LO <= abs(a) <= FAST_HI and abs(b) <= FAST_HI:
        return _crossing_root(a, b, c)  # the common case first (nan fails these tests)
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return math.nan
    if c > 0.0:
        return 0.0
    if c == 0.0:  # f = xi (a xi + b)
        if b > 0.0 or (b == 0.0 and a > 0.0):
            return 0.0
        if b < 0.0 and a > 0.0:
            return -b / a
        return math.inf
    if a == 0.0:
        return -c / b if b > 0.0 else math.inf
    if a < 0.0 and b <= 0.0:  # both roots (if any) negative
        return math.inf
    return _rescaled_root(a, b, c)


@_jit
def _crossings_into(a, b, c, out):  # pragma: no cover - compiled
    """``out[k] = first_crossing(a[k], b[k], c[k])``; the first index whose result is
    nan (a non-finite coefficient), or -1."""
    bad = -1
    for k in range(a.size):
        r = first_crossing(a[k], b[k], c[k])
        out[k] = r
        if r != r and bad < 0:
            bad = k
    return bad


def _as_coefficient(name, value):
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise InvalidParameterError(
            f"{name}={describe(value)} is invalid: expected real numbers (int or float "
            f"array_like), got dtype {arr.dtype}")
    return arr.astype(float, copy=False)


def next_trigger_time(A, B, C):
    """First ``xi >= 0`` at which ``A xi^2 + B xi + C`` turns positive (docs/corrections.md, D3).

    The trigger time of the quadratic self-triggered rules ([P] eqs 43 and 49,
    and the z-drift rules of :mod:`optform.comm._self_triggered`): the condition
    holds while ``f(xi) = A xi^2 + B xi + C <= 0``.

    Parameters
    ----------
    A, B, C : array_like of float
        Coefficients (units of ``f`` per s^2, per s, and of ``f``); broadcast
        together to a common shape ``S``. Every element must be finite.

    Returns
    -------
    xi : ndarray of float, shape ``S`` (a float for scalar input)
        Time since the update, in s:

        * ``0`` where ``f(0) = C > 0`` (the condition already fails), and where
          ``C = 0`` and ``f`` is positive right after 0 (``B > 0``, or ``B = 0 < A``);
        * ``inf`` where ``f`` never turns positive for ``xi > 0``;
        * otherwise the crossing (below), or ``inf`` if it exceeds the largest
          double (1.8e308).

    Raises
    ------
    NonFiniteError
        If a coefficient is nan or infinite; the message names the argument, the
        first bad (broadcast) index and the three values there. A non-finite
        trigger coefficient means the rule's state is corrupt, so the whole call
        fails rather than return a time that means nothing.
    InvalidParameterError
        If a coefficient is not real (strings, complex, bool, objects).
    ShapeMismatchError
        If the shapes do not broadcast.

    Notes
    -----
    **Cases** (decided exactly on the float inputs). ``C = 0``: see above; if
    ``B < 0 < A``, ``f`` dips below zero and crosses at ``-B/A``; otherwise
    never. ``C < 0``: ``A = 0`` crosses at ``-C/B`` iff ``B > 0``. ``A > 0``:
    the roots have opposite signs; the crossing is the positive one. ``A < 0``:
    a crossing exists iff ``B > 0`` and ``B^2 > 4AC`` (two positive roots; the
    first is the crossing); a touching root (``B^2 = 4AC`` exactly) leaves
    ``f <= 0`` and gives ``inf``.

    **Formulas** (the stable pair ``q = -(B + sign(B) sqrt(D)) / 2``, roots
    ``q/A`` and ``C/q``, with ``D = B^2 - 4AC``): for ``B > 0`` the crossing is
    ``C/q = -2C / (B + sqrt(D))``; for ``B <= 0 < A`` it is
    ``q/A = (sqrt(D) - B) / (2A)``. Both add two non-negative numbers: no
    cancellation. ``D`` is Kahan's discriminant: when ``B^2`` and ``4AC`` nearly
    cancel it adds the exact rounding errors of both products (Dekker's
    product), so ``D`` is within 2 ulp of its exact value and its sign exact.
    Coefficients beyond ``[2^-400, 2^400]`` are first scaled by powers of two
    (``xi = 2^k y``, equation divided by ``2^m``; exact) so that the two dominant
    terms are of order 1, and ``2^k y`` is rounded once at the end.

    **Accuracy** (for every finite ``A, B, C`` in float64, subnormals included;
    tested against exact rational case decisions and a decimal root with at
    least 60 correct digits): the case, hence ``0`` and ``inf`` versus a
    crossing, is always exact, near-double roots included; a crossing in the
    normal range ``[2.2e-308, 1.8e308]`` has relative error at most
    :data:`ROOT_RTOL` ``= 8 u = 8.9e-16`` (``u = 2^-53``; largest measured 2.5 u
    over 4e5 cases of every kind). No condition number enters, even at a
    near-double root: ``D`` is computed to 2 ulp and the rest is a square root,
    one addition of non-negative numbers and one division. A crossing below
    ``2^-1022`` has absolute error below ``2^-1074`` (one subnormal step; below
    ``2^-1075`` it rounds to ``0``); one above the largest double is ``inf``.
    The linear crossings ``-C/B`` and ``-B/A`` are correctly rounded.

    **Cost** (``python benchmarks/bench_trigger.py --roots-only``): that of the
    plain formula it replaced, about 10-13 ns per element compiled on
    coefficients of order 1; about 2.4 times that when every element needs the
    power-of-two scaling (magnitudes 1e-300..1e300).

    Examples
    --------
    >>> next_trigger_time(1.0, 0.0, -4.0)        # xi^2 - 4: crosses at 2
    2.0
    >>> next_trigger_time(0.0, 2.0, -1.0)        # linear 2 xi - 1
    0.5
    >>> next_trigger_time(-1.0, 2.0, -1.0)       # -(xi - 1)^2 touches 0: never positive
    inf
    >>> next_trigger_time(1e-20, -1.0, -1.0)     # crossing near 1e20, no cancellation
    1e+20
    >>> next_trigger_time([1.0, 0.0], [0.0, 0.0], [1.0, -1.0]).tolist()
    [0.0, inf]
    """
    coeffs = [_as_coefficient(name, v) for name, v in zip("ABC", (A, B, C), strict=True)]
    try:
        a, b, c = np.broadcast_arrays(*coeffs)
    except ValueError:
        raise ShapeMismatchError(
            "A, B, C have shapes " + ", ".join(str(v.shape) for v in coeffs)
            + ": expected shapes that broadcast together") from None
    shape = a.shape
    flat = [np.ascontiguousarray(v).ravel() for v in (a, b, c)]
    if HAVE_NUMBA:
        out = np.empty(flat[0].size)
        bad = _crossings_into(flat[0], flat[1], flat[2], out)
    else:  # pragma: no cover - exercised only without numba
        out = _crossings_numpy(*flat)
        nan = np.flatnonzero(np.isnan(out))
        bad = int(nan[0]) if nan.size else -1
    if bad >= 0:
        _raise_non_finite(shape, flat, bad)
    return float(out[0]) if len(shape) == 0 else out.reshape(shape)


def _raise_non_finite(shape, flat, bad):
    idx = tuple(int(i) for i in np.unravel_index(bad, shape))
    vals = {name: float(v[bad]) for name, v in zip("ABC", flat, strict=True)}
    name = next(n for n, v in vals.items() if not math.isfinite(v))
    others = ", ".join(f"{n}={v!r}" for n, v in vals.items() if n != name)
    raise NonFiniteError(
        f"{name} contains a non-finite value {vals[name]!r} at index {idx} ({others} there): "
        "expected finite trigger coefficients")


# ---------------------------------------------------------------------- numpy path
def _product_error_numpy(x, y, p):
    """Vectorised :func:`_product_error` (same operations, same order)."""
    t = _SPLIT * x
    xh = t - (t - x)
    xl = x - xh
    t = _SPLIT * y
    yh = t - (t - y)
    yl = y - yh
    return ((xh * yh - p) + xh * yl + xl * yh) + xl * yl


def _crossing_root_numpy(a, b, c):
    """Vectorised :func:`_crossing_root`."""
    p = b * b
    a4 = 4.0 * a
    q = a4 * c
    d = p - q
    hard = 3.0 * np.abs(d) < p + q
    if hard.any():
        d[hard] = (p[hard] - q[hard]) + (_product_error_numpy(b[hard], b[hard], p[hard])
                                         - _product_error_numpy(a4[hard], c[hard], q[hard]))
    s = np.sqrt(np.maximum(d, 0.0))
    up = (b > 0.0) | (a < 0.0)
    num = np.where(up, -2.0 * c, s - b)
    den = np.where(up, b + s, 2.0 * a)
    never = (a < 0.0) & ((b <= 0.0) | (d <= 0.0))
    return np.where(never, np.inf, num / den)


def _rescaled_root_numpy(a, b, c):
    """Vectorised :func:`_rescaled_root`."""
    ea = np.frexp(a)[1].astype(np.int64)
    eb = np.frexp(b)[1].astype(np.int64)
    ec = np.frexp(c)[1].astype(np.int64)
    k = (ec - ea) // 2
    m = ec.copy()
    wide = (b != 0.0) & (2 * eb - ea - ec > _GAP)
    small = wide & (b > 0.0)
    large = wide & (b < 0.0)
    k[small] = (ec - eb)[small]
    k[large] = (eb - ea)[large]
    m[large] = (2 * eb - ea)[large]
    y = _crossing_root_numpy(np.ldexp(a, 2 * k - m), np.ldexp(b, k - m), np.ldexp(c, -m))
    over = (y == np.inf) | (np.frexp(y)[1] + k > 1024)
    return np.where(over, np.inf, np.ldexp(np.where(over, 1.0, y), k))


def _crossings_numpy(a, b, c):
    """:func:`first_crossing` on 1-D float arrays, vectorised with numpy (the path
    used without numba; bit-identical to the compiled one)."""
    out = np.full(a.shape, np.inf)
    with np.errstate(all="ignore"):
        fin = np.isfinite(a) & np.isfinite(b) & np.isfinite(c)
        out[~fin] = np.nan
        out[fin & (c > 0.0)] = 0.0
        zero = fin & (c == 0.0)
        out[zero & ((b > 0.0) | ((b == 0.0) & (a > 0.0)))] = 0.0
        dip = zero & (b < 0.0) & (a > 0.0)
        out[dip] = -b[dip] / a[dip]
        neg = fin & (c < 0.0)
        lin = neg & (a == 0.0) & (b > 0.0)
        out[lin] = -c[lin] / b[lin]
        quad = neg & ((a > 0.0) | ((a < 0.0) & (b > 0.0)))
        fast = quad & (FAST_LO <= np.abs(a)) & (np.abs(a) <= FAST_HI) & (FAST_LO <= -c) & (
            -c <= FAST_HI) & (np.abs(b) <= FAST_HI)
        out[fast] = _crossing_root_numpy(a[fast], b[fast], c[fast])
        slow = quad & ~fast
        if slow.any():
            out[slow] = _rescaled_root_numpy(a[slow], b[slow], c[slow])
    return out
