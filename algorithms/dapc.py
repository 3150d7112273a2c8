"""DAPC, decentralized adaptive perturbation control: thesis Sect. 3.9 (Fig. 3.2), with Sect. 2.3's M.V. law.

The perturbation idea of CAPC (Sect. 3.5, :mod:`archsim.algorithms.capc`) made decentralized: the torque is the
nominal torque along the commanded path plus, per joint, a SISO feedback on that joint's perturbation::

    u(k)    = u_n(k) + du(k),    u_n(k) = RNEA(q_d(k), qd_d(k), qdd_d(k)) of the nominal model   (3.15)
    y_j(k)  = q_j(k) - q_dj(k)   the joint's position perturbation, the model's output (Sect. 3.9)
    A_j(z^-1) y_j(k) = z^-1 B_j(z^-1) du_j(k)                    (2.2) with d = 0
    A_j = 1 + a1 z^-1 + a2 z^-2,  B_j = b0 + b1 z^-1            four parameters a joint, as PIDC's (3.22)

Every sample, per joint: RLS (2.3)-(2.5) with forgetting factor lambda updates ``theta_j = [a1, a2, b0, b1]``
on ``phi = [-y(k-1), -y(k-2), du(k-1), du(k-2)]`` and the measured y(k); then the minimum-variance law,
Sect. 2.3's Algorithm 2 (RLS, the design (2.13)-(2.14) with the estimates, the law (2.12)/(2.18)): with
d = 0 the Diophantine equation (2.14) gives ``F_1 = 1``, ``z^-1 G = C - A``, ``F = B`` (2.13), and the law
``B du(k) = -G y(k)`` (the perturbation's reference is 0: y_r = 0 in (2.18)), that is::

    du(k) = -((c1 - a1) y(k) + (c2 - a2) y(k-1) + b1 du(k-1)) / b0

C(z^-1) = 1 + c1 z^-1 + c2 z^-2 is where the closed loop's output poles go (``(A + z^-1 G) y = C y``):
C = 1 is the thesis's Algorithm 2 as written (all poles at the origin, Sect. 3.12); the default puts both
at ``z = e^(-w T)``, the critically damped servo the other controllers use (docs/algorithms.md, DAPC).
B's zero, ``z = -b1 / b0``, is cancelled: it becomes a pole of du, and a zero outside the unit circle
(the non-minimum phase of Sect. 3.11 (1)) makes du grow without bound.  :func:`identified_zeros` reads it.

The RLS lives in the controller's state, as PIDC's and CAPC's: its regressor is formed from position
perturbations and the controller's own du, which the loop's identifier contract (4.17) does not form.

State per joint (:data:`STRIDE`): theta (4), P (4 x 4), history y(k-1), y(k-2), du(k-1), du(k-2); then a
scratch of :data:`SCRATCH` (P phi, phi, gain) and the nominal torque (n).  Consts: [lambda, 1/lambda, c1, c2,
P(0) scale, then theta(0) per joint (4 n)].  At k = 0 the arm has rested at q_0 = q_d(0) under its hold
torque (the nominal gravity, u_n(0) at rest): y(-1) = y(-2) = y(0), du(-1) = du(-2) = 0.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from archsim.algorithms.actc import commanded_path
from archsim.algorithms.pidc import (exp_neg, joint_rows, initial_theta, joint_start, push_history, regressor, rls_apply, rls_prepare,
                                    sum_fixed)
from archsim.contract import FAIL_SINGULAR, OK, ControllerSetup
from archsim.dynamics import fastdyn
from archsim.dynamics.fastdyn import mass_matrix, rnea

NPAR = 4            # a1, a2, b0, b1
STRIDE = 24         # theta 4, P 16, history 4
SCRATCH = 12        # P phi 4, phi 4, gain 4
HEAD = 5            # consts before theta(0)


@njit(cache=True)
def joint_step(k, consts, st, scratch, j, y):
    """One joint's RLS update and M.V. law; (du_j(k), ok).  ok is False if lambda + phi' P phi is not
    positive (P lost positive definiteness) or b0 is identified as 0 (the law has no solution)."""
    th = st[0:4]
    p = st[4:20]
    h = st[20:24]
    if k == 0:
        joint_start(th, p, h, consts, HEAD + 4 * j, consts[4], y, 0.0)
    pphi = scratch[0:4]
    phi = scratch[4:8]
    kg = scratch[8:12]
    # RLS (2.3)-(2.5) on phi = [-y(k-1), -y(k-2), du(k-1), du(k-2)], forgetting factor lambda
    regressor(h, phi)
    den, pred = rls_prepare(th, p, phi, consts[0], pphi)
    if not den > 0.0:
        return 0.0, False
    rls_apply(th, p, pphi, kg, y - pred, 1.0 / den, consts[1])
    # the M.V. law (2.12)-(2.15), (2.18) with d = 0, y_r = 0: z^-1 G = C - A, F = B
    a1, a2, b0, b1 = th[0], th[1], th[2], th[3]
    if b0 == 0.0:
        return 0.0, False
    g0 = consts[2] - a1
    g1 = consts[3] - a2
    du = -(g0 * y + g1 * h[0] + b1 * h[2]) / b0
    push_history(h, y, du)
    return du, True


@njit(cache=True)
def dapc_step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u):
    """DAPC, thesis Sect. 3.9: the nominal torque u_n(k) plus one M.V. perturbation feedback per joint."""
    n = qm.shape[0]
    scratch = state[n * STRIDE:n * STRIDE + SCRATCH]
    un = state[n * STRIDE + SCRATCH:n * STRIDE + SCRATCH + n]
    tau_n = rnea(arm, path.q[k], path.qd[k], path.qdd[k])
    for i in range(n):
        un[i] = tau_n[i]
    for j in range(n):
        y = qm[j] - path.q[k, j]
        du, ok = joint_step(k, consts, state[j * STRIDE:(j + 1) * STRIDE], scratch, j, y)
        if not ok:
            return FAIL_SINGULAR
        u[j] = un[j] + du
    return OK


def state_size(n: int) -> int:
    return n * STRIDE + SCRATCH + n


def identified_zeros(theta) -> np.ndarray:
    """The zero of each joint's identified B_j = b0 + b1 z^-1, z = -b1 / b0 (inf where b0 = 0), from the
    joints' theta rows [a1, a2, b0, b1] (n, 4) or from the kernel's state (its first n STRIDE entries).
    |z| > 1: the joint's model is non-minimum phase (Sect. 3.11 (1)), the M.V. law's du unstable (Sect. 2.3)."""
    th = np.asarray(theta, dtype=float)
    if th.ndim == 1:
        n = (th.shape[0] - SCRATCH) // (STRIDE + 1)
        th = th[:n * STRIDE].reshape(n, STRIDE)[:, :NPAR]
    b0, b1 = th[:, 2], th[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b0 != 0.0, -b1 / np.where(b0 != 0.0, b0, 1.0), np.inf)


def output_poles(omega_rad_s: float, period_s: float, rule: str) -> tuple[float, float]:
    """(c1, c2) of C(z^-1): "bandwidth" = (1 - e^(-w T) z^-1)^2, "origin" = 1 (Algorithm 2 with C = 1)."""
    if rule == "origin":
        return 0.0, 0.0
    if rule != "bandwidth":
        raise ValueError(f"unknown DAPC pole rule {rule!r}")
    p = exp_neg(omega_rad_s * period_s)
    return -2.0 * p, p * p


def pack_consts(lam: float, c: tuple[float, float], p0: float, theta0: np.ndarray) -> np.ndarray:
    return np.concatenate([[lam, 1.0 / lam, c[0], c[1], p0], theta0.reshape(-1)])


class DapcReference:
    """DAPC written out on NumPy arrays per joint (the oracle's), in the kernel's order of operations, so it
    equals :func:`dapc_step` bit for bit; the nominal torque is fastdyn's RNEA (the kernel's nominal model)."""

    bitwise = True

    def __init__(self, consts: np.ndarray, arm, path):
        self.lam, self.inv_lam = consts[0], consts[1]
        self.c1, self.c2, self.p0 = consts[2], consts[3], consts[4]
        self.theta0 = consts[HEAD:].reshape(-1, NPAR).copy()
        self.arm, self.path = arm, path
        self.joints = None

    def theta(self) -> np.ndarray:
        """The joints' current [a1, a2, b0, b1] (n, 4), for :func:`identified_zeros`."""
        return np.array([jt["theta"] for jt in self.joints])

    def _joint(self, jt, y):
        th, P = jt["theta"], jt["P"]
        (y1, y2), (u1, u2) = jt["y"], jt["u"]
        phi = np.array([-y1, -y2, u1, u2])
        pphi = np.array([sum_fixed(P[i] * phi) for i in range(4)])
        den, pred = self.lam, 0.0
        for i in range(4):
            den += phi[i] * pphi[i]
            pred += th[i] * phi[i]
        if not den > 0.0:
            return None
        kg = pphi * (1.0 / den)
        th += kg * (y - pred)
        upd = (P - np.outer(kg, pphi)) * self.inv_lam
        jt["P"] = np.triu(upd) + np.triu(upd, 1).T
        a1, a2, b0, b1 = th
        if b0 == 0.0:
            return None
        du = -((self.c1 - a1) * y + (self.c2 - a2) * y1 + b1 * u1) / b0
        jt["y"], jt["u"] = [y, y1], [du, u1]
        return du

    def torque(self, k, refresh, qm, qdm, theta):
        p = self.path
        n = len(qm)
        if k == 0:
            self.joints = [dict(theta=self.theta0[j].copy(), P=self.p0 * np.eye(NPAR),
                                y=[qm[j] - p.q[0, j]] * 2, u=[0.0, 0.0]) for j in range(n)]
        un = fastdyn.rnea(self.arm, np.ascontiguousarray(p.q[k]), np.ascontiguousarray(p.qd[k]),
                          np.ascontiguousarray(p.qdd[k]))
        out = np.zeros(n)
        for j, jt in enumerate(self.joints):
            du = self._joint(jt, qm[j] - p.q[k, j])
            if du is None:
                return np.zeros(n), FAIL_SINGULAR
            out[j] = un[j] + du
        return out, OK


def _setup(cfg, ctx, nominal) -> ControllerSetup:
    n, period = ctx.spec.n, cfg.timing.period_s
    arm = fastdyn.pack(ctx.spec, 0.0, float(cfg.model_scale))  # the nominal model, compiled (as capc's)
    inertia = np.diag(mass_matrix(arm, np.ascontiguousarray(ctx.q_des[0], dtype=float)))
    theta0 = initial_theta(inertia, period, cfg.get("controller.dapc.guess_factor"))
    c = output_poles(float(cfg.omega_rad_s), period, cfg.get("controller.dapc.poles"))
    consts = pack_consts(cfg.get("controller.dapc.lambda"), c, cfg.get("controller.dapc.p0"), theta0)
    return ControllerSetup(consts=consts, state_size=state_size(n),
                           reference=DapcReference(consts, arm, commanded_path(ctx)))


def parameters(state, n: int) -> np.ndarray:
    """DAPC's identified [a1, a2, b0, b1] of the perturbation model per joint (Controller.parameters)."""
    return joint_rows(state, n, STRIDE, NPAR)
