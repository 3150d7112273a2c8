"""Arithmetic that gives the same bits on every x86-64 CPU: sums in one fixed order, our own sine and cosine.

NumPy's ``@``, ``np.dot``, ``np.linalg.norm``, ``inv`` and ``solve`` call
OpenBLAS / LAPACK, which picks its kernel for the CPU it finds (Prescott,
Haswell, SkylakeX, Zen ...).  The kernels sum in different orders and some
fuse multiply and add, so the last bit of a product depends on the machine;
the adaptive loop amplifies such a bit to about 1 % of max |e| (docs/spread.md).
Everything that feeds the loop (the robot's frames, the trajectory's speed
scaling, Theta(q_0), the default identifier's settings) goes through these
functions instead: plain loops, compiled by numba without ``fastmath`` (so no
reassociation and no contraction into fused multiply-adds), each sum taken
from index 0 upwards.  The C library's sine and cosine switch code by CPU too
(glibc's FMA variants), so the dynamics take theirs from :func:`sincos1`.
docs/plant.md "The same bits on every machine" lists what is covered and what
is not.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def matmul(a, b):
    """``a @ b`` for 2-D arrays, each entry summed over k = 0, 1, ... in order."""
    n, m = a.shape
    p = b.shape[1]
    out = np.empty((n, p))
    for i in range(n):
        for j in range(p):
            acc = 0.0
            for k in range(m):
                acc += a[i, k] * b[k, j]
            out[i, j] = acc
    return out


@njit(cache=True)
def matvec(a, x):
    """``a @ x`` for a 2-D ``a`` and a 1-D ``x``, each row summed in order."""
    n, m = a.shape
    out = np.empty(n)
    for i in range(n):
        acc = 0.0
        for k in range(m):
            acc += a[i, k] * x[k]
        out[i] = acc
    return out


@njit(cache=True)
def dot(x, y):
    """``x @ y`` of two 1-D arrays, summed in order."""
    acc = 0.0
    for k in range(x.shape[0]):
        acc += x[k] * y[k]
    return acc


@njit(cache=True)
def solve(a, b):
    """X with ``a X = b`` (``b`` 2-D): Gaussian elimination with partial pivoting, in a fixed order.

    The pivot of column c is the first row of largest magnitude at or below c
    (ties go to the lower index, so the choice is reproducible too).  Raises
    ``ValueError`` on an exactly singular ``a``.
    """
    n = a.shape[0]
    p = b.shape[1]
    w = np.empty((n, n + p))
    for i in range(n):
        for j in range(n):
            w[i, j] = a[i, j]
        for j in range(p):
            w[i, n + j] = b[i, j]
    for c in range(n):
        piv = c
        big = abs(w[c, c])
        for r in range(c + 1, n):
            if abs(w[r, c]) > big:
                big = abs(w[r, c])
                piv = r
        if big == 0.0:
            raise ValueError("singular matrix")
        if piv != c:
            for j in range(n + p):
                tmp = w[c, j]
                w[c, j] = w[piv, j]
                w[piv, j] = tmp
        for r in range(c + 1, n):
            f = w[r, c] / w[c, c]
            for j in range(c, n + p):
                w[r, j] -= f * w[c, j]
    out = np.empty((n, p))
    for j in range(p):
        for i in range(n - 1, -1, -1):
            acc = w[i, n + j]
            for k in range(i + 1, n):
                acc -= w[i, k] * out[k, j]
            out[i, j] = acc / w[i, i]
    return out


def inv(a: np.ndarray) -> np.ndarray:
    """``a^-1`` by :func:`solve` against the identity."""
    a = np.ascontiguousarray(a, dtype=float)
    return solve(a, np.eye(a.shape[0]))


@njit(cache=True)
def sum_rows(x):
    """The sum over axis 0 of a 2-D array, each column summed from row 0 down."""
    k, m = x.shape
    out = np.zeros(m)
    for i in range(k):
        for j in range(m):
            out[j] += x[i, j]
    return out


def mean_axis0(x: np.ndarray) -> np.ndarray:
    """The mean over the first axis of an array of any trailing shape (:func:`sum_rows` / count)."""
    x = np.ascontiguousarray(x, dtype=float)
    return (sum_rows(x.reshape(x.shape[0], -1)) / x.shape[0]).reshape(x.shape[1:])


def total(x: np.ndarray) -> float:
    """The sum of every entry, in C order."""
    return float(sum_rows(np.ascontiguousarray(x, dtype=float).reshape(-1, 1))[0])


def norm(x: np.ndarray) -> float:
    """The Euclidean norm of a 1-D array: the square root of :func:`dot` (sqrt is exact in IEEE 754)."""
    x = np.ascontiguousarray(x, dtype=float)
    return float(np.sqrt(dot(x, x)))


def chain(*arrays: np.ndarray) -> np.ndarray:
    """``a @ b @ ...`` left to right (as Python's ``@`` associates), by :func:`matmul` / :func:`matvec`.

    Every operand but the last is 2-D; the last may be 1-D (then the result is 1-D).
    """
    out = np.asarray(arrays[0], dtype=float)
    for b in arrays[1:]:
        b = np.asarray(b, dtype=float)
        out = matvec(out, b) if b.ndim == 1 else matmul(out, b)
    return out


@njit(cache=True)
def _sin_into(x, out):
    for i in range(x.size):
        out[i] = sin1(x[i])


@njit(cache=True)
def _cos_into(x, out):
    for i in range(x.size):
        out[i] = cos1(x[i])


def sin(x) -> np.ndarray:
    """Elementwise :func:`sin1` (NumPy's own loops, and the C library, switch to other code by CPU)."""
    x = np.ascontiguousarray(x, dtype=float)
    out = np.empty_like(x)
    _sin_into(x.reshape(-1), out.reshape(-1))
    return out


def cos(x) -> np.ndarray:
    """Elementwise :func:`cos1` (as :func:`sin`)."""
    x = np.ascontiguousarray(x, dtype=float)
    out = np.empty_like(x)
    _cos_into(x.reshape(-1), out.reshape(-1))
    return out


def _newton_root(c: float, k: int, r: float) -> float:
    """The k-th root of ``c`` > 0 by Newton's iteration on ``r^k = c`` from ``r`` (IEEE arithmetic alone)."""
    for _ in range(200):
        p = 1.0
        for _ in range(k - 1):
            p *= r
        step = (p * r - c) / (k * p)
        if not abs(step) > 4e-16 * abs(r):
            break
        r -= step
    return r


def geometric_mean(values) -> float:
    """The geometric mean of positive numbers, by IEEE arithmetic alone (:func:`geometric_mean_columns`)."""
    return float(geometric_mean_columns(np.asarray([float(v) for v in values], dtype=float).reshape(-1, 1))[0])


def geometric_mean_columns(x) -> np.ndarray:
    """The geometric mean of each column of positive numbers (k, m) -> (m,), by IEEE arithmetic alone.

    No ``log``, ``exp`` or ``pow``: NumPy's ``log`` and ``exp`` take SIMD code by CPU (AVX-512 or not),
    libm's differ by FMA.  The mean comes instead from the product of the mantissas and the sum of
    the exponents (exact ``frexp``, so nothing overflows), the exponent's remainder folded into the
    product, and Newton's k-th root of that (from 2, above every root of a number below 2^k), each
    column stopping where :func:`_newton_root` would.  Element-wise products and quotients are
    correctly rounded whatever SIMD code NumPy picks, so the bits do not depend on the CPU.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[0] == 0 or not np.all(x > 0.0):
        raise ValueError("geometric_mean needs one or more positive numbers (in each column)")
    k, m = x.shape
    if k == 1:
        return x[0].copy()
    prod, exp = np.ones(m), np.zeros(m, dtype=np.int64)
    for j in range(k):
        mant, e = np.frexp(x[j])
        prod, e2 = np.frexp(prod * mant)  # the product stays in [1/2, 1): no underflow
        exp += e + e2
    q, rem = np.divmod(exp, k)            # 2^exp = 2^(k q) 2^rem, 0 <= rem < k
    c = np.ldexp(prod, rem)               # in [1/2, 2^(k-1))
    r, active = np.full(m, 2.0), np.ones(m, dtype=bool)
    for _ in range(200):
        p = np.ones(m)
        for _ in range(k - 1):
            p = p * r
        step = (p * r - c) / (k * p)
        active &= np.abs(step) > 4e-16 * np.abs(r)
        if not active.any():
            break
        r = np.where(active, r - step, r)
    return np.ldexp(r, q)


def geomspace(start: float, stop: float, num: int) -> np.ndarray:
    """``num`` points from ``start`` to ``stop`` in geometric progression, by IEEE arithmetic alone.

    The ratio ``r = (stop / start)^(1 / (num - 1))`` is Newton's root of ``r^(num-1) = stop / start``
    (libm's ``pow`` differs by CPU in its last bit); point i is ``start * r^i`` by repeated
    multiplication, the last one ``stop`` exactly.  Within a few tens of ulps of ``np.geomspace``.
    """
    start, stop = float(start), float(stop)
    if num == 1:
        return np.array([start])
    m = num - 1
    ratio = stop / start
    r = _newton_root(ratio, m, 1.0 + (ratio - 1.0) / m)  # above the root for ratio > 1 (Bernoulli)
    pts = [start]
    for _ in range(m - 1):
        pts.append(pts[-1] * r)
    pts.append(stop)
    return np.array(pts)


# --- sine and cosine by fixed arithmetic ------------------------------------------------------
# glibc's libm runs FMA-compiled sin and cos on CPUs with FMA and other code on CPUs without it,
# so their last bits depend on the machine.  These are FreeBSD's msun (fdlibm) kernels, k_sin.c
# and k_cos.c, with e_rem_pio2.c's reduction for |x| < 2^20 pi/2: only IEEE + - * / in a fixed
# order, so the same bits everywhere; error < 1 ulp, as libm's.

_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11
_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00   # first 33 bits of pi/2
_PIO2_1T = 6.07710050650619224932e-11  # pi/2 - _PIO2_1
_PIO2_2 = 6.07710050630396597660e-11   # second 33 bits
_PIO2_2T = 2.02226624879595063154e-21
_PIO2_3 = 2.02226624871116645580e-21   # third 33 bits
_PIO2_3T = 8.47842766036889956997e-32
_PIO4 = 7.85398163397448278999e-01
_MEDIUM = 1.64713e6                    # below 2^20 pi/2: the three-part reduction is exact enough


@njit(cache=True)
def _ksin(x, y, iy):
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    if iy == 0:
        return x + v * (_S1 + z * r)
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@njit(cache=True)
def _kcos(x, y):
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@njit(cache=True)
def _rem_pio2(x):
    """``(n, y0, y1)`` with ``x = n pi/2 + y0 + y1``, |y0| <= ~pi/4 (e_rem_pio2.c, medium arguments)."""
    fn = np.floor(x * _INVPIO2 + 0.5)
    r = x - fn * _PIO2_1
    w = fn * _PIO2_1T
    y0 = r - w
    # fdlibm takes a second round when x's exponent exceeds y0's by more than 16, a third past 49; these
    # tests hold whenever those do (and sometimes besides, which only adds accuracy), without frexp.
    ax = abs(x)
    if abs(y0) < ax * 3.0517578125e-05:  # 2^-15: cancellation, a second round, good to 118 bits
        t = r
        w = fn * _PIO2_2
        r = t - w
        w = fn * _PIO2_2T - ((t - r) - w)
        y0 = r - w
        if abs(y0) < ax * 3.552713678800501e-15:  # 2^-48: a third, 151 bits
            t = r
            w = fn * _PIO2_3
            r = t - w
            w = fn * _PIO2_3T - ((t - r) - w)
            y0 = r - w
    y1 = (r - y0) - w
    return int(fn), y0, y1


@njit(cache=True)
def sin1(x):
    """sin x, the same bits on every CPU (above); |x| >= 2^20 pi/2 falls back to the C library."""
    if abs(x) < 7.450580596923828e-09:  # 2^-27: sin x rounds to x (and keeps the sign of a zero)
        return x
    if abs(x) <= _PIO4:
        return _ksin(x, 0.0, 0)
    if not abs(x) < _MEDIUM:
        return np.sin(x)  # non-finite (nan), or far beyond any joint angle
    n, y0, y1 = _rem_pio2(x)
    k = n & 3
    if k == 0:
        return _ksin(y0, y1, 1)
    if k == 1:
        return _kcos(y0, y1)
    if k == 2:
        return -_ksin(y0, y1, 1)
    return -_kcos(y0, y1)


@njit(cache=True)
def cos1(x):
    """cos x, the same bits on every CPU (as :func:`sin1`)."""
    if abs(x) <= _PIO4:
        return _kcos(x, 0.0)
    if not abs(x) < _MEDIUM:
        return np.cos(x)
    n, y0, y1 = _rem_pio2(x)
    k = n & 3
    if k == 0:
        return _kcos(y0, y1)
    if k == 1:
        return -_ksin(y0, y1, 1)
    if k == 2:
        return -_kcos(y0, y1)
    return _ksin(y0, y1, 1)


@njit(cache=True)
def sincos1(x):
    """``(sin x, cos x)`` as :func:`sin1` and :func:`cos1` give them, sharing one reduction."""
    if abs(x) <= _PIO4:
        return sin1(x), _kcos(x, 0.0)
    if not abs(x) < _MEDIUM:
        return np.sin(x), np.cos(x)
    n, y0, y1 = _rem_pio2(x)
    s = _ksin(y0, y1, 1)
    c = _kcos(y0, y1)
    k = n & 3
    if k == 0:
        return s, c
    if k == 1:
        return c, -s
    if k == 2:
        return -s, -c
    return -c, s
