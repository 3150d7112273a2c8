"""Adaptive linear control (ALC): thesis Sect. 3.4, (3.7)-(3.12), after Koivo and Guo 1983; centralized.

The arm is the multivariable autoregressive model (3.7), positions y = q out, torques u in, n x n matrices::

    y(k) = a_0 + A_1 y(k-1) + A_2 y(k-2) + B_1 u(k-1) + B_2 u(k-2) + e(k)                       (3.7)
    y(k) = Theta^T psi(k-1),  psi(k-1) = [y(k-1); y(k-2); u(k-1); u(k-2); 1]  (4n + 1)              (3.1)

identified by one multivariable RLS (one P of (4n+1) x (4n+1) shared by the n outputs:
:func:`archsim.algorithms.capc.rls_update`, CAPC's), and controlled by the one-step-ahead criterion (3.11)
with d = 1, ``J = (y(k+1) - y_r(k+1))^T (y(k+1) - y_r(k+1)) + u(k)^T R u(k)``.  With the prediction
``y_hat(k+1) = c(k) + B_1 u(k)``, ``c(k) = a_0 + A_1 y(k) + A_2 y(k-1) + B_2 u(k-1)``, its gradient
``B_1^T (c + B_1 u - y_r) + R u = 0`` is the scan's ``R u(k) + B_0^T (y_hat(k+d|k-1) - y_r(k+d)) = 0``
(B_0 of (3.10) is (3.7)'s B_1): the law solves ``(B_1^T B_1 + R) u = B_1^T (y_r(k+1) - c(k))`` by Gaussian
elimination with partial pivoting (:func:`archsim.algorithms.actc.gauss_solve`).  Derived, not read: the
scan of (3.12) is garbled (docs/algorithms.md, ALC).

:mod:`archsim.algorithms.koivo_guo` identifies (3.7) open loop with B_1 = 0, as the thesis ran it (Sect. 4.4);
a one-step law needs B_1 (u(k) acts on y(k+1) through it alone), so ALC's regressor has u(k-1) as well.

Layouts.  consts = [lambda (1), R (n x n, row-major), u_hold (n), Theta(0) ((4n+1) x n, row-major), P(0)
diagonal (4n+1)]; Theta[i, r] the weight of psi_i in output r, so A_1[r, c] = Theta[c, r], B_1[r, j] =
Theta[2n + j, r], a_0[r] = Theta[4n, r].  state = Theta, P, psi, P psi, gain, c (n), M (n n), rhs (n), u (n),
elimination work (n (n+1)).  At k = 0 the arm has rested at q_0 holding u_hold (the nominal gravity): y(-1) =
y(0), u(-1) = u_hold.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from archsim.algorithms.actc import commanded_path, gauss_solve
from archsim.algorithms.capc import CapcReference, rls_update
from archsim.contract import FAIL_SINGULAR, OK, ControllerSetup
from archsim.dynamics import fastdyn, portable


def n_regressors(n: int) -> int:
    """4n + 1: y(k-1), y(k-2), u(k-1), u(k-2) and the constant 1 of (3.7)."""
    return 4 * n + 1


def consts_size(n: int) -> int:
    nz = 4 * n + 1
    return 1 + n * n + n + nz * n + nz


@njit(cache=True)
def state_size(n):
    """Length of the controller's state (module docstring)."""
    nz = 4 * n + 1
    return nz * n + nz * nz + 3 * nz + n + n * n + 2 * n + n * (n + 1)


@njit(cache=True)
def one_step_control(th, r_w, psi, yr, c, mat, rhs, x_out, work):
    """u(k) of (3.12) for d = 1 (module docstring), with psi = [y(k); y(k-1); *; u(k-1); 1]: c = the
    prediction without B_1 u(k), then ``(B_1^T B_1 + R) u = B_1^T (y_r - c)``; the smallest relative pivot."""
    n = yr.shape[0]
    nz = psi.shape[0]
    for r in range(n):
        acc = yr[r]
        for i in range(nz):
            if i < 2 * n or i >= 3 * n:
                acc -= th[i, r] * psi[i]
        c[r] = acc  # y_r(k+1) - c(k)
    for j in range(n):
        for m in range(j, n):
            acc = 0.0
            for r in range(n):
                acc += th[2 * n + j, r] * th[2 * n + m, r]
            acc = acc + r_w[j, m]
            mat[j, m] = acc
            mat[m, j] = acc
    for j in range(n):
        acc = 0.0
        for r in range(n):
            acc += th[2 * n + j, r] * c[r]
        rhs[j] = acc
        x_out[j] = 0.0
    return gauss_solve(mat, rhs, x_out, work)


@njit(cache=True)
def alc_step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u):
    """The compiled ALC law (module docstring): RLS update of Theta with y(k) and psi(k-1) (from k = 1), the
    regressor's shift, the one-step control.  ``refresh``, ``arm``, ``qdm``, ``theta`` are not read."""
    n = qm.shape[0]
    nz = 4 * n + 1
    lam = consts[0]
    r_w = consts[1:1 + n * n].reshape((n, n))
    o = 1 + n * n
    th = state[:nz * n].reshape((nz, n))
    cov = state[nz * n:nz * n + nz * nz].reshape((nz, nz))
    s = nz * n + nz * nz
    psi = state[s:s + nz]
    pz = state[s + nz:s + 2 * nz]
    gain = state[s + 2 * nz:s + 3 * nz]
    s = s + 3 * nz
    c = state[s:s + n]
    mat = state[s + n:s + n + n * n].reshape((n, n))
    rhs = state[s + n + n * n:s + 2 * n + n * n]
    x = state[s + 2 * n + n * n:s + 3 * n + n * n]
    s = s + 3 * n + n * n
    work = state[s:s + n * (n + 1)].reshape((n, n + 1))
    if k == 0:
        for i in range(nz * n):
            state[i] = consts[o + n + i]  # Theta(0): th is state's first nz n entries
        for i in range(nz):
            for j in range(nz):
                cov[i, j] = 0.0
            cov[i, i] = consts[o + n + nz * n + i]
        for i in range(n):
            psi[i] = qm[i]  # y(-1) = y(0): at rest
            psi[2 * n + i] = consts[o + i]  # u(-1) = u_hold
        psi[4 * n] = 1.0
    elif not rls_update(th, cov, psi, qm, lam, pz, gain):
        return FAIL_SINGULAR
    for i in range(n):
        psi[n + i] = psi[i]  # y(k-1)
        psi[i] = qm[i]  # y(k)
        psi[3 * n + i] = psi[2 * n + i]  # u(k-1)
    kr = k + 1 if k + 1 < path.q.shape[0] else path.q.shape[0] - 1
    rel_pivot = one_step_control(th, r_w, psi, path.q[kr], c, mat, rhs, x, work)
    if not rel_pivot > 1e-14:
        return FAIL_SINGULAR
    for j in range(n):
        u[j] = x[j]
        psi[2 * n + j] = x[j]  # u(k), psi(k) complete for the next update
    return OK


class AlcReference:
    """The ALC law in Python (the oracle's): the RLS is CAPC's reference RLS (the same attributes), the
    control written out again, the solve by the ACTC law's elimination; the same operations in the same order."""

    bitwise = True
    _rls = CapcReference._rls

    def __init__(self, n: int, consts: np.ndarray, path):
        self.n, self.path = n, path
        nz = 4 * n + 1
        self.lam = float(consts[0])
        self.r_w = consts[1:1 + n * n].reshape((n, n)).copy()
        o = 1 + n * n
        self.u_hold = consts[o:o + n].copy()
        self.theta0 = consts[o + n:o + n + nz * n].reshape((nz, n)).copy()
        self.p0 = consts[o + n + nz * n:o + n + nz * n + nz].copy()
        self.theta, self.cov, self.z = np.zeros((nz, n)), np.zeros((nz, nz)), np.zeros(nz)

    def _control(self, yr):
        th, n, z = self.theta, self.n, self.z
        c = []
        for r in range(n):
            acc = float(yr[r])
            for i in range(len(z)):
                if i < 2 * n or i >= 3 * n:
                    acc -= float(th[i, r]) * float(z[i])
            c.append(acc)
        mat = np.zeros((n, n))
        for j in range(n):
            for m in range(j, n):
                acc = 0.0
                for r in range(n):
                    acc += float(th[2 * n + j, r]) * float(th[2 * n + m, r])
                mat[j, m] = mat[m, j] = acc + float(self.r_w[j, m])
        rhs = np.zeros(n)
        for j in range(n):
            acc = 0.0
            for r in range(n):
                acc += float(th[2 * n + j, r]) * c[r]
            rhs[j] = acc
        x = np.zeros(n)
        return x, gauss_solve(mat, rhs, x, np.zeros((n, n + 1)))

    def torque(self, k, refresh, qm, qdm, theta):
        n, z = self.n, self.z
        if k == 0:
            self.theta[:] = self.theta0
            self.cov[:] = np.diag(self.p0)
            z[:n], z[2 * n:3 * n], z[4 * n] = qm, self.u_hold, 1.0
        elif not self._rls(qm):
            return np.zeros(n), FAIL_SINGULAR
        z[n:2 * n] = z[:n].copy()
        z[:n] = qm
        z[3 * n:4 * n] = z[2 * n:3 * n].copy()
        x, rel_pivot = self._control(self.path.q[min(k + 1, self.path.q.shape[0] - 1)])
        if not rel_pivot > 1e-14:
            return np.zeros(n), FAIL_SINGULAR
        z[2 * n:3 * n] = x
        return x.copy(), OK


# --- the set-up: the initial model from the nominal arm at q_0, R from the servo's bandwidth ------------------


def initial_theta(mass: np.ndarray, gravity: np.ndarray, period_s: float) -> np.ndarray:
    """Theta(0) of (3.7) from the nominal model at q_0 (Sect. 3.11 (3)): the zero-order-hold map of
    D(q_0) qdd = u - G(q_0), q(k+1) - 2 q(k) + q(k-1) = T^2/2 D^-1 (u(k) + u(k-1) - 2 G): A_1 = 2I, A_2 = -I,
    B_1 = B_2 = T^2/2 D^-1, a_0 = -T^2 D^-1 G (docs/algorithms.md, ALC)."""
    n = mass.shape[0]
    dinv = portable.inv(mass)
    half = 0.5 * period_s * period_s * dinv
    a0 = portable.matvec(-period_s * period_s * dinv, gravity)
    return np.vstack([2.0 * np.eye(n), -np.eye(n), half.T, half.T, a0[None, :]])


def pole_beta(omega_rad_s: float, period_s: float) -> float:
    """beta = 1 - p^2, p = exp(-w T): the one-step law on the nominal joint has the closed-loop poles 0 and the
    roots of z^2 + (3 beta - 2) z + (1 - beta), beta = b^2 / (b^2 + r); with beta = 1 - p^2 (< 8/9) both roots
    have modulus p, the decay of the critically damped servo's double pole (docs/algorithms.md, ALC)."""
    p = math.exp(-float(omega_rad_s) * float(period_s))
    return 1.0 - p * p


def torque_weight(b1: np.ndarray, beta: float, factor: float) -> np.ndarray:
    """R = factor rho B_1(0)^T B_1(0), rho = (1 - beta) / beta: with it the law on the nominal model at q_0 is
    u = beta B_1^-1 (y_r - c), each joint's closed loop that of :func:`pole_beta`."""
    rho = float(factor) * (1.0 - beta) / beta
    b1 = np.ascontiguousarray(b1, dtype=float)
    return rho * portable.matmul(np.ascontiguousarray(b1.T), b1)


def _setup(cfg, ctx, nominal) -> ControllerSetup:
    n, period = ctx.spec.n, float(cfg.timing.period_s)
    arm = fastdyn.pack(ctx.spec, 0.0, float(cfg.model_scale))  # the nominal model
    q0 = np.ascontiguousarray(ctx.q_des[0], dtype=float)
    mass, grav = fastdyn.mass_matrix(arm, q0), fastdyn.bias(arm, q0, np.zeros(n))
    theta0 = initial_theta(mass, grav, period)
    b1 = theta0[2 * n:3 * n].T
    r_w = torque_weight(b1, pole_beta(cfg.omega_rad_s, period), cfg.get("controller.alc.r_factor"))
    nz = n_regressors(n)
    p0 = np.full(nz, float(cfg.get("controller.alc.p0")))
    consts = np.concatenate([[float(cfg.get("controller.alc.lambda"))], r_w.reshape(-1), grav,
                             theta0.reshape(-1), p0])
    assert consts.shape[0] == consts_size(n)
    return ControllerSetup(consts=consts, state_size=state_size(n),
                           reference=AlcReference(n, consts, commanded_path(ctx)))
