"""Linear algebra whose sums run in one fixed order, the same on every x86-64 CPU.

NumPy's ``@``, ``np.dot``, ``np.linalg.norm``, ``inv`` and ``solve`` call
OpenBLAS / LAPACK, which picks its kernel for the CPU it finds (Prescott,
Haswell, SkylakeX, Zen ...).  The kernels sum in different orders and some
fuse multiply and add, so the last bit of a product depends on the machine;
the adaptive loop amplifies such a bit to about 1 % of max |e| (docs/spread.md).
Everything that feeds the loop (the robot's frames, the trajectory's speed
scaling, Theta(q_0), the default identifier's settings) goes through these
functions instead: plain loops, compiled by numba without ``fastmath`` (so no
reassociation and no contraction into fused multiply-adds), each sum taken
from index 0 upwards.  docs/plant.md "The same bits on every machine" lists
what is covered and what is not.
"""

from __future__ import annotations

import math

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
        out[i] = np.sin(x[i])


@njit(cache=True)
def _cos_into(x, out):
    for i in range(x.size):
        out[i] = np.cos(x[i])


def sin(x) -> np.ndarray:
    """Elementwise sine by the C library's ``sin`` (NumPy's own loops switch to other code on AVX-512 CPUs)."""
    x = np.ascontiguousarray(x, dtype=float)
    out = np.empty_like(x)
    _sin_into(x.reshape(-1), out.reshape(-1))
    return out


def cos(x) -> np.ndarray:
    """Elementwise cosine by the C library's ``cos`` (as :func:`sin`)."""
    x = np.ascontiguousarray(x, dtype=float)
    out = np.empty_like(x)
    _cos_into(x.reshape(-1), out.reshape(-1))
    return out


def geomspace(start: float, stop: float, num: int) -> np.ndarray:
    """``num`` points from ``start`` to ``stop`` in geometric progression, by the C library's ``pow``.

    ``start * (stop / start) ** (i / (num - 1))``; the ends are exact.
    """
    if num == 1:
        return np.array([float(start)])
    ratio = float(stop) / float(start)
    pts = [float(start) * math.pow(ratio, i / (num - 1)) for i in range(num)]
    pts[0], pts[-1] = float(start), float(stop)
    return np.array(pts)
