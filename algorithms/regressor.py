"""The regressor of the ACTC model (4.14), (4.19).

``y_c`` holds the n(n+1)/2 products ``y_i y_j`` (i <= j) in the order of (4.14):
``y1^2, y1 y2, ..., y1 yn, y2^2, ..., yn^2``.  The regressor is
``psi(k) = [y(k-1); U(k-1); -1; -y_c(k-1)]`` (4.19), of length
``p = 2n + 1 + n(n+1)/2`` (34 for n = 6).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from archsim.algorithms.dims import n_params, n_products  # noqa: F401 (the sizes, imported from here too)


def product_pairs(n: int) -> list[tuple[int, int]]:
    """(i, j) with i <= j in the order of (4.14)."""
    return [(i, j) for i in range(n) for j in range(i, n)]


@njit(cache=True)
def products(y: np.ndarray, out: np.ndarray) -> None:
    """y_c of (4.14) into ``out``."""
    n = y.shape[0]
    m = 0
    for i in range(n):
        for j in range(i, n):
            out[m] = y[i] * y[j]
            m += 1


@njit(cache=True)
def regressor(y_prev: np.ndarray, u_prev: np.ndarray, out: np.ndarray) -> None:
    """psi(k) of (4.19) from y(k-1) and U(k-1) into ``out`` (length p)."""
    n = y_prev.shape[0]
    for i in range(n):
        out[i] = y_prev[i]
        out[n + i] = u_prev[i]
    out[2 * n] = -1.0
    m = 2 * n + 1
    for i in range(n):
        for j in range(i, n):
            out[m] = -y_prev[i] * y_prev[j]
            m += 1


def products_ref(y: np.ndarray) -> np.ndarray:
    """NumPy reference of :func:`products`."""
    iu = np.triu_indices(len(y))
    return np.outer(y, y)[iu]


def regressor_ref(y_prev: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
    """NumPy reference of :func:`regressor`."""
    return np.concatenate([y_prev, u_prev, [-1.0], -products_ref(y_prev)])
