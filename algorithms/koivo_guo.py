"""The Koivo-Guo model (thesis (3.7), Sect. 3.4 and 4.4), as the thesis identified it open loop on the PUMA 560.

``y(k) = a0 + A1 y(k-1) + A2 y(k-2) + B1 u(k-1) + B2 u(k-2) + e(k)`` (3.7), positions out,
torques in.  Sect. 4.4 compares it with the position-output model (4.31): ``a0 = B'``,
``A1 = 2I``, ``A2 = -I``, ``B2 = A'``, and the equation error ``e(k) = C' V(k-1)``: (3.7)
neglects the Coriolis and centrifugal terms.  As the thesis ran it: "B1 is assumed to be
zero", "A1, A2 are initialized to 2I and -I", "a0 and B2 ... using known values of gravity
vector and inertia matrix" at the start.  So ``Theta^T = [A1 | A2 | B2 | a0]`` and
``psi(k) = [y(k-1); y(k-2); u(k-2); 1]`` (p = 3n + 1), and the identified inertia matrix is
``D = T^2 B2^-1`` (B2 "will completely represent the inertia terms").
"""

from __future__ import annotations

import numpy as np

from archsim.algorithms.position_model import dynamics_terms
from archsim.dynamics import portable


def n_koivo_guo_params(n: int) -> int:
    """3n + 1: Y(k-1), Y(k-2), U(k-2) and the constant 1, the length of psi in (3.7) with B1 = 0."""
    return 3 * n + 1


def regressor(y1, y2, u2) -> np.ndarray:
    """psi(k) of (3.7) with B1 = 0: no arithmetic, the measurements and the torque as they are."""
    return np.concatenate([y1, y2, u2, [1.0]])


def initial_theta(arm, q0: np.ndarray, period_s: float) -> np.ndarray:
    """Theta(0) as Sect. 4.4: A1 = 2I, A2 = -I, B2 = T^2 D^-1(q0), a0 = -T^2 D^-1 G(q0)."""
    mass, g, _ = dynamics_terms(arm, q0)
    n = len(q0)
    dinv = portable.inv(mass)
    t2 = period_s * period_s
    return np.vstack([2.0 * np.eye(n), -np.eye(n), (t2 * dinv).T, portable.matvec(-t2 * dinv, g)])


def inertia(theta: np.ndarray, n: int, period_s: float) -> np.ndarray:
    """The inertia matrix D = T^2 B2^-1 a Theta of (3.7) stands for."""
    return period_s * period_s * portable.inv(theta[2 * n:3 * n].T)
