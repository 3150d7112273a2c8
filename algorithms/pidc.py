"""PIDC, the adaptive PID controller of thesis Sect. 3.7 (the self-tuning PID of Sect. 2.6, one per joint).

Each joint j is its own SISO system (3.22), ``A_j(z^-1) y_j(k) = z^-1 B_j(z^-1) u_j(k)`` with
``y_j = q_j``, ``u_j`` the joint's computed torque without gravity, ``A_j = 1 + a1 z^-1 + a2 z^-2`` and
``B_j = b0 + b1 z^-1``: four parameters a joint, the thesis's "4n parameters" (Sect. 3.11).  Every
sample, per joint:

1. RLS (forgetting factor lambda) updates ``theta_j = [a1, a2, b0, b1]`` on the regressor
   ``phi = [-y(k-1), -y(k-2), u(k-1), u(k-2)]`` and the measured ``y(k)``;
2. pole placement: the PID (3.23) with ``R = (1 - z^-1)(1 + gamma z^-1)`` (2.41) and
   ``beta(z^-1) = (1 - z^-1)(beta0 - beta2 z^-1)`` (2.38) gives the closed-loop polynomial
   ``A R + z^-1 B (alpha + beta)``, of degree 4; equated to ``A_mj`` (3.24), it is a 4 x 4 linear
   (Sylvester) system in ``gamma`` and ``c = alpha + beta = c0 + c1 z^-1 + c2 z^-2``, solved by
   Gaussian elimination with partial pivoting; ``alpha = c0 + c1 + c2``, ``beta0 = -(c1 + c2)``,
   ``beta2 = c2``;
3. the control (3.23): ``u(k) = u(k-1) + gamma (u(k-2) - u(k-1)) + alpha e(k) - beta0 (y(k) - y(k-1))
   + beta2 (y(k-1) - y(k-2))``, ``e = q_d - q``;
4. the torque applied is ``u(k) + G_j(q)``, the nominal gravity at the measured position (Sect. 3.7).

Sect. 2.6 identifies the controller's parameters directly (implicit, (2.42)); archsim identifies the
model and solves the design (explicit), docs/algorithms.md says why.  The RLS lives in the
controller's state, not in an identifier plug-in: an identifier's regressor is the loop's (4.17),
formed from velocities and the applied torque, and PIDC's is formed from positions and its own
gravity-free torque.

State per joint (:data:`STRIDE`): theta (4), P (4 x 4), history y(k-1), y(k-2), u(k-1), u(k-2),
gains gamma, alpha, beta0, beta2; then a scratch of :data:`SCRATCH`.  Consts: [lambda, 1/lambda,
m1 + 1, m2, m3, m4, P(0) scale, then theta(0) per joint (4 n)].  The state is set from the consts at
k = 0 (the arm at rest at q_0 before the start, its gravity-free torque 0).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from archsim.algorithms.actc import commanded_path
from archsim.contract import OK, ControllerSetup
from archsim.dynamics import fastdyn
from archsim.dynamics.fastdyn import bias, mass_matrix

NPAR = 4            # a1, a2, b0, b1
STRIDE = 28         # theta 4, P 16, history 4, gains 4
SCRATCH = 32        # Sylvester matrix 16, right-hand side 4, P phi 4, phi 4, gain 4
HEAD = 7            # consts before theta(0)


@njit(cache=True)
def dense_solve(m, r, q):
    """Solve m x = r (q x q, row-major flat m) in place, x in r; partial pivoting. False if a pivot is 0."""
    for c in range(q):
        piv = c
        for i in range(c + 1, q):
            if abs(m[i * q + c]) > abs(m[piv * q + c]):
                piv = i
        if m[piv * q + c] == 0.0:
            return False
        if piv != c:
            for j in range(q):
                t = m[c * q + j]
                m[c * q + j] = m[piv * q + j]
                m[piv * q + j] = t
            t = r[c]
            r[c] = r[piv]
            r[piv] = t
        for i in range(c + 1, q):
            f = m[i * q + c] / m[c * q + c]
            for j in range(c + 1, q):
                m[i * q + j] = m[i * q + j] - f * m[c * q + j]
            r[i] = r[i] - f * r[c]
    for c in range(q - 1, -1, -1):
        s = r[c]
        for j in range(c + 1, q):
            s = s - m[c * q + j] * r[j]
        r[c] = s / m[c * q + c]
    return True


@njit(cache=True)
def sylvester_solve(m, r):
    """PIDC's 4 x 4 Sylvester system (:func:`dense_solve`)."""
    return dense_solve(m, r, 4)


@njit(cache=True)
def joint_start(th, p, h, consts, at, p0, y, u_hold):
    """k = 0 of a per-joint self-tuner: theta(0) from consts[at:at + q] (q = len(th)), P(0) = p0 I (flat, q x q),
    the history at rest: y(-1) = y(-2) = y, u(-1) = u(-2) = u_hold (the hold torque; 0 where gravity is added
    apart)."""
    q = th.shape[0]
    for i in range(q):
        th[i] = consts[at + i]
        for l in range(q):
            p[i * q + l] = p0 if i == l else 0.0
    h[0] = y
    h[1] = y
    h[2] = u_hold
    h[3] = u_hold


def joint_rows(state, n: int, stride: int, npar: int) -> np.ndarray:
    """Each joint's identified theta_j, (..., n, npar), from a per-joint self-tuner's state (joint j's block
    starts at j * stride with its theta) or from a log of states (K, s)."""
    st = np.asarray(state, dtype=float)
    return st[..., :n * stride].reshape(st.shape[:-1] + (n, stride))[..., :npar].copy()


def parameters(state, n: int) -> np.ndarray:
    """PIDC's identified [a1, a2, b0, b1] per joint (Controller.parameters)."""
    return joint_rows(state, n, STRIDE, NPAR)


@njit(cache=True)
def push_history(h, y, u):
    """The history h = [y(k-1), y(k-2), u(k-1), u(k-2)] moved on one sample: y(k) and u(k) in front."""
    h[1] = h[0]
    h[0] = y
    h[3] = h[2]
    h[2] = u


@njit(cache=True)
def regressor(h, phi):
    """phi = [-y(k-1), -y(k-2), u(k-1), u(k-2)] from the history h = [y(k-1), y(k-2), u(k-1), u(k-2)]."""
    phi[0] = -h[0]
    phi[1] = -h[1]
    phi[2] = h[2]
    phi[3] = h[3]


@njit(cache=True)
def rls_prepare(th, p, phi, lam, pphi):
    """The first half of an RLS update on q = len(th) parameters (P row-major flat, q x q): P phi into pphi;
    returns (lambda + phi' P phi, theta' phi)."""
    q = th.shape[0]
    for i in range(q):
        acc = 0.0
        for l in range(q):
            acc += p[i * q + l] * phi[l]
        pphi[i] = acc
    den = lam
    pred = 0.0
    for i in range(q):
        den += phi[i] * pphi[i]
        pred += th[i] * phi[i]
    return den, pred


@njit(cache=True)
def rls_apply(th, p, pphi, kg, err, inv, inv_lam):
    """The second half: K = P phi / den (inv = 1 / den), theta += K err, P = (P - K (P phi)^T) / lambda, the
    upper triangle, mirrored: P stays symmetric."""
    q = th.shape[0]
    for i in range(q):
        kg[i] = pphi[i] * inv
        th[i] = th[i] + kg[i] * err
    for i in range(q):
        for l in range(i, q):
            v = (p[i * q + l] - kg[i] * pphi[l]) * inv_lam
            p[i * q + l] = v
            p[l * q + i] = v


@njit(cache=True)
def rls_forget(th, p, phi, y, lam, inv_lam, pphi, kg):
    """One RLS update with forgetting of ``y = th' phi``: :func:`rls_prepare`, then :func:`rls_apply` with the
    innovation y - th' phi."""
    den, pred = rls_prepare(th, p, phi, lam, pphi)
    rls_apply(th, p, pphi, kg, y - pred, 1.0 / den, inv_lam)


@njit(cache=True)
def joint_step(k, consts, st, scratch, j, y, yr):
    """One joint's RLS update, pole placement and PID law (3.23); returns u_j(k) without gravity."""
    th = st[0:4]
    p = st[4:20]
    h = st[20:24]
    g = st[24:28]
    if k == 0:
        joint_start(th, p, h, consts, HEAD + 4 * j, consts[6], y, 0.0)
    m = scratch[0:16]
    r = scratch[16:20]
    pphi = scratch[20:24]
    phi = scratch[24:28]
    kg = scratch[28:32]
    # 1. RLS on phi = [-y(k-1), -y(k-2), u(k-1), u(k-2)], forgetting factor lambda
    regressor(h, phi)
    rls_forget(th, p, phi, y, consts[0], consts[1], pphi, kg)
    # 2. pole placement: A (1 - z^-1)(1 + gamma z^-1) + z^-1 B (c0 + c1 z^-1 + c2 z^-2) = A_m, unknowns
    # (gamma, c0, c1, c2); the rows are the coefficients of z^-1 .. z^-4.
    a1, a2, b0, b1 = th[0], th[1], th[2], th[3]
    for i in range(16):
        m[i] = 0.0
    m[0] = 1.0
    m[1] = b0
    m[4] = a1 - 1.0
    m[5] = b1
    m[6] = b0
    m[8] = a2 - a1
    m[10] = b1
    m[11] = b0
    m[12] = -a2
    m[15] = b1
    r[0] = consts[2] - a1
    r[1] = consts[3] + a1 - a2
    r[2] = consts[4] + a2
    r[3] = consts[5]
    if sylvester_solve(m, r):  # a model with A (1 - z^-1) and B not coprime has no design: keep the last gains
        s = r[2] + r[3]
        g[0] = r[0]
        g[1] = r[1] + s
        g[2] = -s
        g[3] = r[3]
    # 3. the PID law (3.23), incremental, set point in the integral term only (2.38)
    u = h[2] + g[0] * (h[3] - h[2]) + g[1] * (yr - y) - g[2] * (y - h[0]) + g[3] * (h[0] - h[1])
    push_history(h, y, u)
    return u


@njit(cache=True)
def pidc_step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u):
    """PIDC, thesis Sect. 3.7: one adaptive PID per joint, plus the nominal gravity G(q)."""
    n = qm.shape[0]
    scratch = state[n * STRIDE:n * STRIDE + SCRATCH]
    grav = bias(arm, qm, np.zeros(n))
    for j in range(n):
        uj = joint_step(k, consts, state[j * STRIDE:(j + 1) * STRIDE], scratch, j, qm[j], path.q[k, j])
        u[j] = uj + grav[j]
    return OK


def exp_neg(x: float) -> float:
    """e^-x for x >= 0 in a fixed order of IEEE operations (the C library's exp may differ by CPU):
    halve x below 1/2, sum the Taylor series (30 terms), square back."""
    halvings = 0
    while x > 0.5:
        x *= 0.5
        halvings += 1
    term, acc = 1.0, 1.0
    for i in range(1, 30):
        term = term * (-x) / i
        acc += term
    for _ in range(halvings):
        acc = acc * acc
    return acc


def closed_loop_poles(omega_rad_s: float, period_s: float) -> np.ndarray:
    """[m1, m2, m3, m4] of A_m (3.24): all four poles at z = e^(-w T), the discrete image of the servo's
    critically damped s = -w (docs/algorithms.md, "PIDC")."""
    p = exp_neg(omega_rad_s * period_s)
    p2 = p * p
    return np.array([-4.0 * p, 6.0 * p2, -4.0 * (p2 * p), p2 * p2])


def initial_theta(inertia_diag: np.ndarray, period_s: float, factor: float) -> np.ndarray:
    """theta_j(0) = [-2, 1, b, b], b = factor T^2 / (2 D_jj(q_0)): the zero-order-hold image of the joint as
    the double integrator 1 / (D_jj s^2) of the nominal inertia (factor 1), (n, 4)."""
    d = np.asarray(inertia_diag, dtype=float)
    b = factor * (period_s * period_s) / (2.0 * d)
    return np.stack([np.full_like(d, -2.0), np.full_like(d, 1.0), b, b], axis=1)


def pack_consts(lam: float, poles: np.ndarray, p0: float, theta0: np.ndarray) -> np.ndarray:
    return np.concatenate([[lam, 1.0 / lam, poles[0] + 1.0, poles[1], poles[2], poles[3], p0], theta0.reshape(-1)])


class PidcReference:
    """PIDC written out on 2-D NumPy arrays per joint (the oracle's), in the kernel's order of operations,
    so it equals :func:`pidc_step` bit for bit; the gravity is fastdyn's (the kernel's nominal model)."""

    bitwise = True

    def __init__(self, consts: np.ndarray, arm, path):
        self.lam, self.inv_lam = consts[0], consts[1]
        self.rhs0 = consts[2:6].copy()
        self.p0 = consts[6]
        self.theta0 = consts[HEAD:].reshape(-1, NPAR).copy()
        self.arm, self.path = arm, path
        self.joints = None

    def _start(self, qm):
        n = len(qm)
        self.joints = [dict(theta=self.theta0[j].copy(), P=self.p0 * np.eye(NPAR), y=[qm[j], qm[j]], u=[0.0, 0.0],
                            gains=np.zeros(4)) for j in range(n)]

    @staticmethod
    def _solve(m: np.ndarray, r: np.ndarray):
        m, r = m.copy(), r.copy()
        for c in range(4):
            piv = c + int(np.argmax(np.abs(m[c:, c])))  # the first largest, as the kernel's strict >
            if m[piv, c] == 0.0:
                return None
            m[[c, piv]], r[[c, piv]] = m[[piv, c]], r[[piv, c]]
            for i in range(c + 1, 4):
                f = m[i, c] / m[c, c]
                m[i, c + 1:] = m[i, c + 1:] - f * m[c, c + 1:]
                r[i] = r[i] - f * r[c]
        x = np.zeros(4)
        for c in range(3, -1, -1):
            s = r[c]
            for j in range(c + 1, 4):
                s = s - m[c, j] * x[j]
            x[c] = s / m[c, c]
        return x

    def _joint(self, jt, y, yr):
        th, P = jt["theta"], jt["P"]
        phi = np.array([-jt["y"][0], -jt["y"][1], jt["u"][0], jt["u"][1]])
        pphi = np.array([sum_fixed(P[i] * phi) for i in range(4)])
        den, pred = self.lam, 0.0
        for i in range(4):
            den += phi[i] * pphi[i]
            pred += th[i] * phi[i]
        kg = pphi * (1.0 / den)
        th += kg * (y - pred)
        upd = (P - np.outer(kg, pphi)) * self.inv_lam
        jt["P"] = np.triu(upd) + np.triu(upd, 1).T
        a1, a2, b0, b1 = th
        m = np.array([[1.0, b0, 0.0, 0.0], [a1 - 1.0, b1, b0, 0.0], [a2 - a1, 0.0, b1, b0], [-a2, 0.0, 0.0, b1]])
        rhs = np.array([self.rhs0[0] - a1, self.rhs0[1] + a1 - a2, self.rhs0[2] + a2, self.rhs0[3]])
        x = self._solve(m, rhs)
        if x is not None:
            s = x[2] + x[3]
            jt["gains"] = np.array([x[0], x[1] + s, -s, x[3]])
        gamma, alpha, beta0, beta2 = jt["gains"]
        (y1, y2), (u1, u2) = jt["y"], jt["u"]
        u = u1 + gamma * (u2 - u1) + alpha * (yr - y) - beta0 * (y - y1) + beta2 * (y1 - y2)
        jt["y"], jt["u"] = [y, y1], [u, u1]
        return u

    def torque(self, k, refresh, qm, qdm, theta):
        if k == 0:
            self._start(qm)
        grav = fastdyn.bias(self.arm, np.ascontiguousarray(qm, dtype=float), np.zeros(len(qm)))
        law = np.array([self._joint(jt, qm[j], self.path.q[k, j]) for j, jt in enumerate(self.joints)])
        return law + grav, OK


def sum_fixed(x) -> float:
    """x[0] + x[1] + ... from a 0.0 start, in index order (the kernel's sums)."""
    acc = 0.0
    for v in x:
        acc += v
    return acc


def _setup(cfg, ctx, nominal) -> ControllerSetup:
    n, period = ctx.spec.n, cfg.timing.period_s
    arm = fastdyn.pack(ctx.spec, 0.0, float(cfg.model_scale))  # the nominal model, compiled (as pid's)
    inertia = np.diag(mass_matrix(arm, np.ascontiguousarray(ctx.q_des[0], dtype=float)))
    theta0 = initial_theta(inertia, period, cfg.get("controller.pidc.guess_factor"))
    consts = pack_consts(cfg.get("controller.pidc.lambda"), closed_loop_poles(cfg.omega_rad_s, period),
                         cfg.get("controller.pidc.p0"), theta0)
    return ControllerSetup(consts=consts, state_size=n * STRIDE + SCRATCH,
                           reference=PidcReference(consts, arm, commanded_path(ctx)))
