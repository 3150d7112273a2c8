"""PPST, pole-placement self-tuning control, thesis Sect. 3.3, (3.2)-(3.6) (Leininger and Wang 1982), one per joint.

Each joint j is its own SISO system (3.2), ``A_j(z^-1) y_j(k) = B_j(z^-1) u_j(k-d) + h_j``, with ``y_j = q_j``,
``u_j`` the joint's applied torque and ``h_j`` a constant (gravity and the couplings, Sect. 3.3).  The orders
are those of a joint under a zero-order hold at T, a double integrator (docs/algorithms.md, PPST): ``d = 1``,
``A = 1 + a1 z^-1 + a2 z^-2`` (na = 2), ``B = b0 + b1 z^-1`` (nb = 1); five parameters a joint,
``theta = [a1, a2, b0, b1, h]``.  Every sample, per joint:

1. RLS (forgetting factor lambda) updates theta on ``phi = [-y(k-1), -y(k-2), u(k-1), u(k-2), 1]`` and y(k);
2. the characteristic equation (3.5) ``A G + z^-1 B F = A_m``, with ``G = 1 + g1 z^-1`` and
   ``F = f0 + f1 z^-1`` (the minimal degrees, deg A_m = na + nb + d - 1 = 3), is the 3 x 3 Sylvester system
   ``[1 b0 0; a1 b1 b0; a2 0 b1] [g1 f0 f1]' = [m1 - a1, m2 - a2, m3]'``, solved by Gaussian elimination
   with partial pivoting; a zero pivot (A and B not coprime) or B(1) = 0 keeps the last design;
3. the control (3.3) with h cancelled in it: ``G u(k) = t0 y_r(k+1) - F y(k) - r``, ``t0 = A_m(1) / B(1)``
   (unit steady-state gain) and ``r = G(1) h / B(1)`` (so the closed loop is ``A_m y = t0 B y_r``); so
   ``u(k) = t0 y_r(k+1) - f0 y(k) - f1 y(k-1) - r - g1 u(k-1)``, the torque applied.

The RLS lives in the controller's state, as PIDC's (docs/algorithms.md, PPST, says why it is no identifier).

State per joint (:data:`STRIDE`): theta (5), P (5 x 5), history y(k-1), y(k-2), u(k-1), u(k-2), design g1,
f0, f1, t0, 1/B(1); then a scratch of :data:`SCRATCH`.  Consts: [lambda, 1/lambda, m1, m2, m3, A_m(1),
P(0) scale, then per joint theta(0) (5) and the hold torque u(-1) (1)].  The state is set from the consts at
k = 0 (the arm at rest at q_0 before the start under its hold torque, the nominal gravity).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from archsim.algorithms.actc import commanded_path
from archsim.algorithms.pidc import (dense_solve, exp_neg, joint_rows, joint_start, push_history, regressor,
                                    rls_forget)
from archsim.contract import OK, ControllerSetup
from archsim.dynamics import fastdyn
from archsim.dynamics.fastdyn import mass_matrix

NPAR = 5            # a1, a2, b0, b1, h
STRIDE = 39         # theta 5, P 25, history 4, design 5
SCRATCH = 27        # Sylvester matrix 9, right-hand side 3, P phi 5, phi 5, gain 5
HEAD = 7            # consts before the joints'
PER_JOINT = NPAR + 1


@njit(cache=True)
def joint_step(k, consts, st, scratch, j, y, yr):
    """One joint's RLS update, design (3.5) and control (3.3); returns the torque u_j(k) applied."""
    th = st[0:5]
    p = st[5:30]
    h = st[30:34]
    g = st[34:39]
    o = HEAD + PER_JOINT * j
    if k == 0:
        joint_start(th, p, h, consts, o, consts[6], y, consts[o + 5])
    m = scratch[0:9]
    r = scratch[9:12]
    pphi = scratch[12:17]
    phi = scratch[17:22]
    kg = scratch[22:27]
    # 1. RLS on phi = [-y(k-1), -y(k-2), u(k-1), u(k-2), 1], forgetting factor lambda
    regressor(h, phi)
    phi[4] = 1.0
    rls_forget(th, p, phi, y, consts[0], consts[1], pphi, kg)
    # 2. the characteristic equation (3.5): A (1 + g1 z^-1) + z^-1 B (f0 + f1 z^-1) = A_m, unknowns (g1, f0, f1);
    # the rows are the coefficients of z^-1 .. z^-3.
    a1, a2, b0, b1, hh = th[0], th[1], th[2], th[3], th[4]
    m[0] = 1.0
    m[1] = b0
    m[2] = 0.0
    m[3] = a1
    m[4] = b1
    m[5] = b0
    m[6] = a2
    m[7] = 0.0
    m[8] = b1
    r[0] = consts[2] - a1
    r[1] = consts[3] - a2
    r[2] = consts[4]
    bsum = b0 + b1
    if bsum != 0.0 and dense_solve(m, r, 3):  # no design (A, B not coprime; B(1) = 0): keep the last F, G, t0
        ib = 1.0 / bsum
        g[0] = r[0]
        g[1] = r[1]
        g[2] = r[2]
        g[3] = consts[5] * ib
        g[4] = ib
    # 3. the control (3.3), h cancelled: G u = t0 y_r(k+1) - F y - G(1) h / B(1)
    rr = (1.0 + g[0]) * hh * g[4]
    u = g[3] * yr - g[1] * y - g[2] * h[0] - rr - g[0] * h[2]
    push_history(h, y, u)
    return u


@njit(cache=True)
def ppst_step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u):
    """PPST, thesis Sect. 3.3: one pole-placement self-tuner per joint on y_r(k+1) = q_d(k+1)."""
    n = qm.shape[0]
    scratch = state[n * STRIDE:n * STRIDE + SCRATCH]
    kr = k + 1 if k + 1 < path.q.shape[0] else k
    for j in range(n):
        u[j] = joint_step(k, consts, state[j * STRIDE:(j + 1) * STRIDE], scratch, j, qm[j], path.q[kr, j])
    return OK


def closed_loop_poles(omega_rad_s: float, period_s: float) -> np.ndarray:
    """[m1, m2, m3, A_m(1)] of A_m (3.6): all three poles at z = e^(-w T), the discrete image of the servo's
    critically damped s = -w (docs/algorithms.md, "PPST")."""
    p = exp_neg(omega_rad_s * period_s)
    p2 = p * p
    m = [-3.0 * p, 3.0 * p2, -(p2 * p)]
    return np.array(m + [((1.0 + m[0]) + m[1]) + m[2]])


def initial_theta(inertia_diag: np.ndarray, gravity: np.ndarray, period_s: float, factor: float) -> np.ndarray:
    """theta_j(0) = [-2, 1, b, b, -2 b G_j(q_0)], b = factor T^2 / (2 D_jj(q_0)): the zero-order-hold image of the
    joint as the double integrator 1 / (D_jj s^2) of the nominal inertia (factor 1), with the h that holds the
    arm at rest at q_0 under its nominal gravity torque (A(1) = 0: B(1) G_j + h = 0), (n, 5)."""
    d = np.asarray(inertia_diag, dtype=float)
    b = factor * (period_s * period_s) / (2.0 * d)
    return np.stack([np.full_like(d, -2.0), np.full_like(d, 1.0), b, b, -(b + b) * gravity], axis=1)


def pack_consts(lam: float, poles: np.ndarray, p0: float, theta0: np.ndarray, hold: np.ndarray) -> np.ndarray:
    joints = np.concatenate([theta0, np.asarray(hold, dtype=float)[:, None]], axis=1)
    return np.concatenate([[lam, 1.0 / lam], poles, [p0], joints.reshape(-1)])


class PpstReference:
    """PPST written out on Python floats per joint (the oracle's), in the kernel's order of operations, so it
    equals :func:`ppst_step` bit for bit.  It logs every joint's g1 (G = 1 + g1 z^-1, its zero at z = -g1) per
    sample in ``g1_log``: Sect. 3.12's "PPST will fail if G has zeros outside the unit circle"."""

    bitwise = True

    def __init__(self, consts: np.ndarray, path):
        self.c = [float(v) for v in consts]
        self.path = path
        self.joints = None
        self.g1_log: list[list[float]] = []

    def _start(self, qm):
        c = self.c
        self.joints = []
        for j in range(len(qm)):
            o = HEAD + PER_JOINT * j
            self.joints.append(dict(theta=c[o:o + 5], P=[[c[6] if i == l else 0.0 for l in range(5)] for i in range(5)],
                                    y=[float(qm[j])] * 2, u=[c[o + 5]] * 2, design=[0.0] * 5))

    @staticmethod
    def _solve(m, r):
        m, r = [row[:] for row in m], r[:]
        for c in range(3):
            piv = c
            for i in range(c + 1, 3):
                if abs(m[i][c]) > abs(m[piv][c]):
                    piv = i
            if m[piv][c] == 0.0:
                return None
            m[c], m[piv] = m[piv], m[c]
            r[c], r[piv] = r[piv], r[c]
            for i in range(c + 1, 3):
                f = m[i][c] / m[c][c]
                for j in range(c + 1, 3):
                    m[i][j] = m[i][j] - f * m[c][j]
                r[i] = r[i] - f * r[c]
        for c in range(2, -1, -1):
            s = r[c]
            for j in range(c + 1, 3):
                s = s - m[c][j] * r[j]
            r[c] = s / m[c][c]
        return r

    def _joint(self, jt, y, yr):
        c, th, P = self.c, jt["theta"], jt["P"]
        (y1, y2), (u1, u2) = jt["y"], jt["u"]
        phi = [-y1, -y2, u1, u2, 1.0]
        pphi = []
        for i in range(5):
            acc = 0.0
            for l in range(5):
                acc += P[i][l] * phi[l]
            pphi.append(acc)
        den, pred = c[0], 0.0
        for i in range(5):
            den += phi[i] * pphi[i]
            pred += th[i] * phi[i]
        err = y - pred
        inv = 1.0 / den
        kg = [pphi[i] * inv for i in range(5)]
        jt["theta"] = th = [th[i] + kg[i] * err for i in range(5)]
        for i in range(5):
            for l in range(i, 5):
                P[i][l] = P[l][i] = (P[i][l] - kg[i] * pphi[l]) * c[1]
        a1, a2, b0, b1, hh = th
        bsum = b0 + b1
        x = None
        if bsum != 0.0:
            x = self._solve([[1.0, b0, 0.0], [a1, b1, b0], [a2, 0.0, b1]], [c[2] - a1, c[3] - a2, c[4]])
        if x is not None:
            ib = 1.0 / bsum
            jt["design"] = [x[0], x[1], x[2], c[5] * ib, ib]
        g1, f0, f1, t0, ib = jt["design"]
        rr = (1.0 + g1) * hh * ib
        u = t0 * yr - f0 * y - f1 * y1 - rr - g1 * u1
        jt["y"], jt["u"] = [y, y1], [u, u1]
        return u

    def torque(self, k, refresh, qm, qdm, theta):
        if k == 0:
            self._start(qm)
        kr = k + 1 if k + 1 < self.path.q.shape[0] else k
        u = np.array([self._joint(jt, float(qm[j]), float(self.path.q[kr, j])) for j, jt in enumerate(self.joints)])
        self.g1_log.append([jt["design"][0] for jt in self.joints])
        return u, OK


def _setup(cfg, ctx, nominal) -> ControllerSetup:
    n, period = ctx.spec.n, cfg.timing.period_s
    arm = fastdyn.pack(ctx.spec, 0.0, float(cfg.model_scale))  # the nominal model (as pidc's)
    q0 = np.ascontiguousarray(ctx.q_des[0], dtype=float)
    inertia = np.diag(mass_matrix(arm, q0))
    gravity = fastdyn.bias(arm, q0, np.zeros(n))
    theta0 = initial_theta(inertia, gravity, period, cfg.get("controller.ppst.guess_factor"))
    consts = pack_consts(cfg.get("controller.ppst.lambda"), closed_loop_poles(cfg.omega_rad_s, period),
                         cfg.get("controller.ppst.p0"), theta0, gravity)
    return ControllerSetup(consts=consts, state_size=n * STRIDE + SCRATCH,
                           reference=PpstReference(consts, commanded_path(ctx)))


def parameters(state, n: int) -> np.ndarray:
    """PPST's identified [a1, a2, b0, b1, h] per joint (Controller.parameters)."""
    return joint_rows(state, n, STRIDE, NPAR)
