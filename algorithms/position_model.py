"""The model with joint positions as output (thesis Sect. 4.2, (4.22)-(4.35)).

The arm's dynamics (4.1) solved for the acceleration, ``qdd = A u - B - C v``
with ``A = D^-1``, ``B = D^-1 G``, ``C = D^-1 H1`` (4.22) and ``v`` the
n(n+1)/2 velocity products of (4.2), discretised by forward Euler twice
((4.23)-(4.24)), gives (4.25) and, with ``A' = T^2 A``, ``B' = -T^2 B``,
``C' = -T^2 C`` ((4.28)-(4.30)), the linear-in-parameters model (4.31)::

    Y(k) = 2 Y(k-1) - Y(k-2) + A' U(k-2) + B' + C' V(k-2) + e(k)
         = Theta^T psi(k) + e(k)                                        (4.32)
    Theta^T = [2I | I | A' | B' | C'],
    psi(k)  = [Y(k-1); -Y(k-2); U(k-2); 1; V(k-2)]                     (4.33), (4.34)

V(k-2) holds the products of the forward-Euler velocities ``(Y(k-1) - Y(k-2)) / T``
(4.23), (4.26)-(4.27): ``V_ij = (Y_i(k-1) - Y_i(k-2)) (Y_j(k-1) - Y_j(k-2)) / T^2``
in the order of (4.14).  The printed (4.33)-(4.34) are garbled in the scan; the
block order above is derived from (4.31) (the sign of the ``Y(k-2)`` block sits in
psi, as the printed ``-Y^T(k-2)`` of (4.34) shows).  p = 3n + 1 + n(n+1)/2 (16 for the
three-joint PUMA 560).

The true parameters are the arm's own (Pinocchio: D by CRBA, G, H1 by
:func:`archsim.algorithms.actc.coriolis_columns`); the thesis plots elements of D,
``Q = D^-1 G`` (4.37) and ``P = D^-1 H1`` (4.36) against their identified
counterparts (Fig. 4.3, 4.4): :func:`physical` turns Theta into them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from archsim.algorithms.actc import coriolis_columns
from archsim.algorithms.dims import n_products
from archsim.dynamics import fastdyn, portable


def n_position_params(n: int) -> int:
    """p = 3n + 1 + n(n+1)/2: Y(k-1), Y(k-2), U(k-2), the constant 1 and V(k-2) (4.34)."""
    return 3 * n + 1 + n_products(n)


@njit(cache=True)
def position_regressor(y1, y2, u2, inv_t, v, out):
    """psi(k) of (4.34) from Y(k-1), Y(k-2), U(k-2) and ``inv_t`` = 1 / T into ``out`` (length p).

    ``v`` (n) receives the forward-Euler velocities (Y(k-1) - Y(k-2)) / T (4.23); V(k-2) holds
    their products (4.26).  Cost (:func:`archsim.algorithms.position_graph.regressor_ops`):
    n differences, n negations, n scalings by 1/T and n(n+1)/2 products.
    """
    n = y1.shape[0]
    for i in range(n):
        out[i] = y1[i]
        out[n + i] = -y2[i]
        out[2 * n + i] = u2[i]
        v[i] = (y1[i] - y2[i]) * inv_t
    out[3 * n] = 1.0
    m = 3 * n + 1
    for i in range(n):
        for j in range(i, n):
            out[m] = v[i] * v[j]
            m += 1


def position_regressor_ref(y1, y2, u2, period_s: float) -> np.ndarray:
    """NumPy reference of :func:`position_regressor` (velocities first, then their products)."""
    v = (np.asarray(y1) - np.asarray(y2)) / period_s
    iu = np.triu_indices(len(v))
    return np.concatenate([y1, -np.asarray(y2), u2, [1.0], np.outer(v, v)[iu]])


def dynamics_terms(arm: fastdyn.Arm, q: np.ndarray):
    """(D, G, H1) of the arm at q: inertia matrix, gravity torque, Coriolis/centrifugal columns (4.1)-(4.2).

    From the compiled dynamics (``arm`` from :func:`archsim.dynamics.fastdyn.pack`): the same bits on every CPU.
    """
    q = np.ascontiguousarray(q, dtype=float)
    return fastdyn.mass_matrix(arm, q), fastdyn.bias(arm, q, np.zeros(q.shape[0])), coriolis_columns(arm, q)


def theta_from_blocks(a_p, b_p, c_p) -> np.ndarray:
    """Theta (p x n) with ``Theta^T = [2I | I | A' | B' | C']`` (4.33)."""
    n = a_p.shape[0]
    return np.vstack([2.0 * np.eye(n), np.eye(n), a_p.T, b_p[None, :], c_p.T])


def true_theta(arm: fastdyn.Arm, q: np.ndarray, period_s: float) -> np.ndarray:
    """Theta of (4.33) of the arm at q: A' = T^2 D^-1, B' = -T^2 D^-1 G, C' = -T^2 D^-1 H1 (4.28)-(4.30)."""
    mass, g, h1 = dynamics_terms(arm, q)
    dinv = portable.inv(mass)
    t2 = period_s * period_s
    return theta_from_blocks(t2 * dinv, portable.matvec(-t2 * dinv, g), portable.matmul(-t2 * dinv, h1))


def physical(theta: np.ndarray, n: int, period_s: float) -> dict[str, np.ndarray]:
    """D, Q = D^-1 G and P = D^-1 H1 (4.36)-(4.37) that a Theta of (4.33) stands for."""
    t2 = period_s * period_s
    a_p = theta[2 * n:3 * n].T
    return {"D": t2 * portable.inv(a_p), "Q": -theta[3 * n] / t2, "P": -theta[3 * n + 1:].T / t2}


def physical_true(arm: fastdyn.Arm, q: np.ndarray) -> dict[str, np.ndarray]:
    """D, Q, P of the arm at q, straight from its dynamics (no Theta in between)."""
    mass, g, h1 = dynamics_terms(arm, q)
    dinv = portable.inv(mass)
    return {"D": mass, "Q": portable.matvec(dinv, g), "P": portable.matmul(dinv, h1)}
