"""GSTC, the generalized self-tuning controller with pole placement of thesis Sect. 3.8 (Clarke and Gawthrop
1975), one per joint.

Each joint j is its own SISO system (3.25), ``A_j(z^-1) y_j(k) = z^-d B_j(z^-1) u_j(k) + h_j + e_j(k)``
with ``y_j = q_j``, ``u_j`` the joint's whole torque (the forcing term h_j carries gravity, Sect. 3.8),
``n_a = 2`` and ``d = 1``: ``A_j = 1 + a1 z^-1 + a2 z^-2``, ``B_j = b0 + b1 z^-1``, five parameters a joint.
Every sample, per joint (Sect. 3.8.1):

1. RLS (forgetting factor lambda) updates ``theta_j = [a1, a2, b0, b1, h]`` on the regressor
   ``phi = [-y(k-1), -y(k-2), u(k-1), u(k-2), 1]`` and the measured ``y(k)``;
2. the costing polynomials ``P = p0 + p1 z^-1`` (n_p = n_a - 1) and ``Q = q0`` (n_q = n_a - 2) from the
   pole assignment (3.35) ``B P + A Q = A_m``, ``A_m = 1 + m1 z^-1 + m2 z^-2`` (degree 2 n_a - 2 = 2: the
   degree that makes (3.35) a square system): a 3 x 3 Sylvester system solved by Gaussian elimination with
   partial pivoting;
3. (3.30) ``P = A F + z^-1 G``: ``F = p0``, ``G = g0 + g1 z^-1``, ``g0 = p1 - p0 a1``, ``g1 = -p0 a2``;
   ``H = B F + Q`` (3.32, as the derivation of (3.31) gives it): ``h0 = b0 p0 + q0``, ``h1 = b1 p0``;
   ``r = F h`` (3.33);
4. the control (3.31) ``H u(k) + G y(k) - P y_r(k+1) + r = 0``, solved for u(k).

The RLS lives in the controller's state, as PIDC's (docs/algorithms.md, "GSTC" says why).

State per joint (:data:`STRIDE`): theta (5), P (5 x 5), history y(k-1), y(k-2), u(k-1), u(k-2), design
p0, p1, q0; then a scratch of :data:`SCRATCH`.  Consts: [lambda, 1/lambda, m1, m2, P(0) scale], then per
joint theta(0) (5) and the hold torque u(-1) = u(-2) (1).  The state is set from the consts at k = 0 (the
arm at rest at q_0 before the start, under its nominal gravity torque).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from archsim.algorithms.actc import commanded_path
from archsim.algorithms.pidc import exp_neg, joint_rows, joint_start, push_history, regressor, rls_forget, sum_fixed
from archsim.contract import FAIL_SINGULAR, OK, ControllerSetup
from archsim.dynamics import fastdyn
from archsim.dynamics.fastdyn import bias, mass_matrix

NPAR = 5            # a1, a2, b0, b1, h
NUNK = 3            # p0, p1, q0
STRIDE = 37         # theta 5, P 25, history 4, design 3
SCRATCH = 27        # Sylvester matrix 9, right-hand side 3, P phi 5, phi 5, gain 5
HEAD = 5            # consts before the joints'
PER_JOINT = NPAR + 1


@njit(cache=True)
def solve3(m, r):
    """Solve m x = r (3 x 3, row-major flat m) in place, x in r; partial pivoting. False if a pivot is 0."""
    for c in range(3):
        piv = c
        for i in range(c + 1, 3):
            if abs(m[i * 3 + c]) > abs(m[piv * 3 + c]):
                piv = i
        if m[piv * 3 + c] == 0.0:
            return False
        if piv != c:
            for j in range(3):
                t = m[c * 3 + j]
                m[c * 3 + j] = m[piv * 3 + j]
                m[piv * 3 + j] = t
            t = r[c]
            r[c] = r[piv]
            r[piv] = t
        for i in range(c + 1, 3):
            f = m[i * 3 + c] / m[c * 3 + c]
            for j in range(c + 1, 3):
                m[i * 3 + j] = m[i * 3 + j] - f * m[c * 3 + j]
            r[i] = r[i] - f * r[c]
    for c in range(2, -1, -1):
        s = r[c]
        for j in range(c + 1, 3):
            s = s - m[c * 3 + j] * r[j]
        r[c] = s / m[c * 3 + c]
    return True


@njit(cache=True)
def joint_step(k, consts, st, scratch, j, y, yr, yr1):
    """One joint's RLS (Step 1), pole assignment (Step 2), F, G, H, r (Step 3), law (3.31) (Step 4).

    Returns (u_j(k), ok); ok False when H(0) = 0 (no u(k) solves (3.31))."""
    th = st[0:5]
    p = st[5:30]
    h = st[30:34]
    dz = st[34:37]
    base = HEAD + PER_JOINT * j
    if k == 0:
        joint_start(th, p, h, consts, base, consts[4], y, consts[base + 5])
        dz[0] = 0.0
        dz[1] = 0.0
        dz[2] = 0.0
    m = scratch[0:9]
    r = scratch[9:12]
    pphi = scratch[12:17]
    phi = scratch[17:22]
    kg = scratch[22:27]
    # Step 1: RLS on phi = [-y(k-1), -y(k-2), u(k-1), u(k-2), 1], forgetting factor lambda
    regressor(h, phi)
    phi[4] = 1.0
    rls_forget(th, p, phi, y, consts[0], consts[1], pphi, kg)
    # Step 2: B P + A Q = A_m (3.35), unknowns (p0, p1, q0); rows: the coefficients of z^0, z^-1, z^-2
    a1, a2, b0, b1, hh = th[0], th[1], th[2], th[3], th[4]
    m[0] = b0
    m[1] = 0.0
    m[2] = 1.0
    m[3] = b1
    m[4] = b0
    m[5] = a1
    m[6] = 0.0
    m[7] = b1
    m[8] = a2
    r[0] = 1.0
    r[1] = consts[2]
    r[2] = consts[3]
    if solve3(m, r):  # B and A with a common root have no assignment: keep the last P, Q
        dz[0] = r[0]
        dz[1] = r[1]
        dz[2] = r[2]
    p0, p1, q0 = dz[0], dz[1], dz[2]
    # Step 3: F = p0, G = (P - A F) / z^-1 (3.30), H = B F + Q (3.32), r = F h (3.33)
    g0 = p1 - p0 * a1
    g1 = -(p0 * a2)
    h0 = b0 * p0 + q0
    h1 = b1 * p0
    rr = p0 * hh
    if h0 == 0.0:
        return 0.0, False
    # Step 4: (3.31) h0 u(k) + h1 u(k-1) + g0 y(k) + g1 y(k-1) - p0 y_r(k+1) - p1 y_r(k) + r = 0
    u = (p0 * yr1 + p1 * yr - g0 * y - g1 * h[0] - rr - h1 * h[2]) / h0
    push_history(h, y, u)
    return u, True


@njit(cache=True)
def gstc_step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u):
    """GSTC, thesis Sect. 3.8: one generalized self-tuner per joint, h_j identified in place of gravity."""
    n = qm.shape[0]
    scratch = state[n * STRIDE:n * STRIDE + SCRATCH]
    for j in range(n):
        uj, ok = joint_step(k, consts, state[j * STRIDE:(j + 1) * STRIDE], scratch, j, qm[j], path.q[k, j],
                            path.q[k + 1, j])
        if not ok:
            return FAIL_SINGULAR
        u[j] = uj
    return OK


def closed_loop_poles(omega_rad_s: float, period_s: float) -> np.ndarray:
    """[m1, m2] of A_m (3.35): both poles at z = e^(-w T), the discrete image of the servo's critically damped
    s = -w, as PIDC's (docs/algorithms.md, "GSTC")."""
    p = exp_neg(omega_rad_s * period_s)
    return np.array([-2.0 * p, p * p])


def initial_theta(inertia_diag: np.ndarray, gravity: np.ndarray, period_s: float, factor: float) -> np.ndarray:
    """theta_j(0) = [-2, 1, b, b, -2 b G_j(q_0)], b = factor T^2 / (2 D_jj(q_0)): the zero-order-hold image of
    the joint as the double integrator 1 / (D_jj s^2) of the nominal inertia (factor 1), its forcing term the
    one that holds the arm at rest under the nominal gravity torque, (n, 5)."""
    d = np.asarray(inertia_diag, dtype=float)
    b = factor * (period_s * period_s) / (2.0 * d)
    hh = -(b + b) * np.asarray(gravity, dtype=float)
    return np.stack([np.full_like(d, -2.0), np.full_like(d, 1.0), b, b, hh], axis=1)


def pack_consts(lam: float, poles: np.ndarray, p0: float, theta0: np.ndarray, hold: np.ndarray) -> np.ndarray:
    joints = np.concatenate([theta0, np.asarray(hold, dtype=float)[:, None]], axis=1)
    return np.concatenate([[lam, 1.0 / lam, poles[0], poles[1], p0], joints.reshape(-1)])


class GstcReference:
    """GSTC written out on 2-D NumPy arrays per joint (the oracle's), in the kernel's order of operations,
    so it equals :func:`gstc_step` bit for bit."""

    bitwise = True

    def __init__(self, consts: np.ndarray, arm, path):
        self.lam, self.inv_lam = consts[0], consts[1]
        self.m1, self.m2 = consts[2], consts[3]
        self.p0 = consts[4]
        joints = consts[HEAD:].reshape(-1, PER_JOINT)
        self.theta0, self.hold = joints[:, :NPAR].copy(), joints[:, NPAR].copy()
        self.path = path
        self.joints = None

    def _start(self, qm):
        self.joints = [dict(theta=self.theta0[j].copy(), P=self.p0 * np.eye(NPAR), y=[qm[j], qm[j]],
                            u=[self.hold[j], self.hold[j]], design=np.zeros(NUNK)) for j in range(len(qm))]

    @staticmethod
    def _solve(m: np.ndarray, r: np.ndarray):
        m, r = m.copy(), r.copy()
        q = len(r)
        for c in range(q):
            piv = c + int(np.argmax(np.abs(m[c:, c])))  # the first largest, as the kernel's strict >
            if m[piv, c] == 0.0:
                return None
            m[[c, piv]], r[[c, piv]] = m[[piv, c]], r[[piv, c]]
            for i in range(c + 1, q):
                f = m[i, c] / m[c, c]
                m[i, c + 1:] = m[i, c + 1:] - f * m[c, c + 1:]
                r[i] = r[i] - f * r[c]
        x = np.zeros(q)
        for c in range(q - 1, -1, -1):
            s = r[c]
            for j in range(c + 1, q):
                s = s - m[c, j] * x[j]
            x[c] = s / m[c, c]
        return x

    def _joint(self, jt, y, yr, yr1):
        th, P = jt["theta"], jt["P"]
        phi = np.array([-jt["y"][0], -jt["y"][1], jt["u"][0], jt["u"][1], 1.0])
        pphi = np.array([sum_fixed(P[i] * phi) for i in range(NPAR)])
        den, pred = self.lam, 0.0
        for i in range(NPAR):
            den += phi[i] * pphi[i]
            pred += th[i] * phi[i]
        kg = pphi * (1.0 / den)
        th += kg * (y - pred)
        upd = (P - np.outer(kg, pphi)) * self.inv_lam
        jt["P"] = np.triu(upd) + np.triu(upd, 1).T
        a1, a2, b0, b1, hh = th
        x = self._solve(np.array([[b0, 0.0, 1.0], [b1, b0, a1], [0.0, b1, a2]]), np.array([1.0, self.m1, self.m2]))
        if x is not None:
            jt["design"] = x
        p0, p1, q0 = jt["design"]
        g0, g1 = p1 - p0 * a1, -(p0 * a2)
        h0, h1, rr = b0 * p0 + q0, b1 * p0, p0 * hh
        if h0 == 0.0:
            return None
        (y1, _), (u1, _) = jt["y"], jt["u"]
        u = (p0 * yr1 + p1 * yr - g0 * y - g1 * y1 - rr - h1 * u1) / h0
        jt["y"], jt["u"] = [y, y1], [u, u1]
        return u

    def torque(self, k, refresh, qm, qdm, theta):
        if k == 0:
            self._start(qm)
        out = np.zeros(len(qm))
        for j, jt in enumerate(self.joints):
            uj = self._joint(jt, qm[j], self.path.q[k, j], self.path.q[k + 1, j])
            if uj is None:
                return out, FAIL_SINGULAR
            out[j] = uj
        return out, OK


def _setup(cfg, ctx, nominal) -> ControllerSetup:
    n, period = ctx.spec.n, cfg.timing.period_s
    arm = fastdyn.pack(ctx.spec, 0.0, float(cfg.model_scale))  # the nominal model, compiled (as pidc's)
    q0 = np.ascontiguousarray(ctx.q_des[0], dtype=float)
    inertia = np.diag(mass_matrix(arm, q0))
    gravity = bias(arm, q0, np.zeros(n))
    theta0 = initial_theta(inertia, gravity, period, cfg.get("controller.gstc.guess_factor"))
    consts = pack_consts(cfg.get("controller.gstc.lambda"), closed_loop_poles(cfg.omega_rad_s, period),
                         cfg.get("controller.gstc.p0"), theta0, gravity)
    return ControllerSetup(consts=consts, state_size=n * STRIDE + SCRATCH,
                           reference=GstcReference(consts, arm, commanded_path(ctx)))


def parameters(state, n: int) -> np.ndarray:
    """GSTC's identified [a1, a2, b0, b1, h] per joint (Controller.parameters)."""
    return joint_rows(state, n, STRIDE, NPAR)
