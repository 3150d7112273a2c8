"""The ACTC law of Sect. 5.2 on the arm/wrist decomposition (Sect. 4.1.4): one three-joint law per joint group.

On the decomposed model (``--identifier kalman-split``, :mod:`archsim.algorithms.kalman_split`) A' is
block-diagonal and C' holds no product of an arm and a wrist velocity, so the
law ``A' U = T (qdd_d + K1 e' + K2 e) + B' + C' y_c`` falls apart into one
system per group, ``A'_g U_g = T (...)_g + B'_g + C'_g y_c,g``: two 3 x 3
eliminations where :func:`archsim.algorithms.actc.actc_step` eliminates 6 x 6,
and the group's own products only.  On the decomposed Theta it gives the torque
of ``actc`` (``tests/test_kalman_split.py``).  On another identifier's Theta it
reads only the groups' blocks and ignores the arm-wrist entries: the decomposed
law, not the full model's.  Each group's system is tested for singularity as
``actc`` tests its whole one (the smallest pivot relative to the largest entry).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from archsim.algorithms.actc import commanded_path, critically_damped_gains, gauss_solve, servo_term
from archsim.algorithms.kalman_split_graph import groups
from archsim.contract import FAIL_SINGULAR, OK
from archsim.contract import ControllerSetup


def state_size(n: int) -> int:
    """The law's state: per group A'_g (n_g n_g) and its elimination work (n_g (n_g + 1)); b, servo, rhs (n each),
    y_c of a group (largest n_g (n_g + 1) / 2)."""
    parts = [g1 - g0 for g0, g1 in groups(n)]
    return sum(k * k + k * (k + 1) for k in parts) + 3 * n + max(k * (k + 1) // 2 for k in parts)


@njit(cache=True)
def group_model_terms(theta, qd, g0, g1, a_out, b_out, yc_work):
    """From Theta (p x n): the group's block ``A'_g`` and ``B'_g + C'_g y_c,g`` (its own products, in (4.14)'s order)."""
    n = theta.shape[1]
    m = 0
    for i in range(g0, g1):
        for j in range(i, g1):
            yc_work[m] = qd[i] * qd[j]
            m += 1
    for i in range(g0, g1):
        for j in range(g0, g1):
            a_out[i - g0, j - g0] = theta[n + j, i]
        acc = theta[2 * n, i]
        r = 0
        for a in range(g0, g1):
            for b in range(a, g1):
                acc += theta[2 * n + 1 + a * n - a * (a - 1) // 2 + (b - a), i] * yc_work[r]
                r += 1
        b_out[i] = acc


@njit(cache=True)
def actc_split_step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u):
    """The compiled law (module docstring).  consts = [K1 (n), K2 (n), G, (g0, g1) per group]."""
    n = qm.shape[0]
    ng = int(consts[2 * n])
    o = 0
    b_vec = state[o:o + n]
    servo = state[o + n:o + 2 * n]
    rhs = state[o + 2 * n:o + 3 * n]
    o = 3 * n
    m_big = 0
    for g in range(ng):
        size = int(consts[2 * n + 2 + 2 * g]) - int(consts[2 * n + 1 + 2 * g])
        if size * (size + 1) // 2 > m_big:
            m_big = size * (size + 1) // 2
    yc_work = state[o:o + m_big]
    o += m_big
    servo_term(qm, qdm, path.q[k], path.qd[k], path.qdd[k], consts[:n], consts[n:2 * n], period_s, servo)
    for g in range(ng):
        g0 = int(consts[2 * n + 1 + 2 * g])
        g1 = int(consts[2 * n + 2 + 2 * g])
        size = g1 - g0
        a_mat = state[o:o + size * size].reshape((size, size))
        work = state[o + size * size:o + size * size + size * (size + 1)].reshape((size, size + 1))
        o += size * size + size * (size + 1)
        if refresh:
            group_model_terms(theta, qdm, g0, g1, a_mat, b_vec, yc_work)
        for i in range(g0, g1):
            rhs[i] = servo[i] + b_vec[i]
            u[i] = 0.0
        rel_pivot = gauss_solve(a_mat, rhs[g0:g1], u[g0:g1], work)
        if not rel_pivot > 1e-14:
            return FAIL_SINGULAR
    return OK


class ActcSplitReference:
    """The law step by step in Python (the oracle's): per group its model terms, kept from the last refresh, and
    Gaussian elimination of its own system (the compiled step's building blocks, so bit for bit)."""

    bitwise = True

    def __init__(self, n: int, k1: np.ndarray, k2: np.ndarray, period_s: float, path):
        self.k1, self.k2, self.period_s, self.path = k1, k2, period_s, path
        self.parts = groups(n)
        self.blocks = [np.zeros((g1 - g0, g1 - g0)) for g0, g1 in self.parts]
        self.b_vec = np.zeros(n)

    def torque(self, k, refresh, qm, qdm, theta):
        p = self.path
        servo = np.zeros(len(qm))
        servo_term(qm, qdm, p.q[k], p.qd[k], p.qdd[k], self.k1, self.k2, self.period_s, servo)
        u = np.zeros(len(qm))
        for (g0, g1), a_mat in zip(self.parts, self.blocks):
            size = g1 - g0
            if refresh:
                group_model_terms(theta, qdm, g0, g1, a_mat, self.b_vec, np.zeros(size * (size + 1) // 2))
            x = np.zeros(size)
            rel_pivot = gauss_solve(a_mat, servo[g0:g1] + self.b_vec[g0:g1], x, np.zeros((size, size + 1)))
            u[g0:g1] = x
            if not rel_pivot > 1e-14:
                return u, FAIL_SINGULAR
        return u, OK


def _setup(cfg, ctx, nominal) -> ControllerSetup:
    n = ctx.spec.n
    k1, k2 = critically_damped_gains(n, cfg.omega_rad_s)
    parts = groups(n)
    consts = np.concatenate([k1, k2, [float(len(parts))], np.array(parts, dtype=float).ravel()])
    ref = ActcSplitReference(n, k1, k2, cfg.timing.period_s, commanded_path(ctx))
    return ControllerSetup(consts=consts, state_size=state_size(n), reference=ref)
