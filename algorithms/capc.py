"""Centralized adaptive perturbation control (CAPC): thesis Sect. 3.5, (3.15)-(3.20), after Lee and Chung 1984.

The torque is the nominal torque along the commanded path plus a feedback on the perturbation::

    u(k)   = u_n(k) + du(k),       u_n(k) = RNEA(q_d(k), qd_d(k), qdd_d(k)) of the nominal model
    dx(k)  = x(k) - x_n(k),        x = [q; qd],  x_n = [q_d; qd_d]
    dx(k+1) = A(k) dx(k) + B(k) du(k)                                       (3.17)
    du(k)  = -K(k) dx(k),          K = (R + B^T Q B)^-1 B^T Q A             (3.19)-(3.20)

A (2n x 2n) and B (2n x n), the "6n^2 parameters", are identified by one multivariable RLS with the regressor
z(k) = [dx(k); du(k)] (3n) and the 2n outputs dx(k+1), one covariance P (3n x 3n) shared by all outputs, as the
thesis's RLS of Sect. 5.1 shares it.  The RLS lives in the controller's state (a self-tuner): the loop gives an
identifier the velocity model's regressor psi (4.17) and the measured velocity, but z needs the measured
position, the commanded path and the nominal torque, which only the controller has (docs/algorithms.md, CAPC).

K is never formed: the law needs K dx only, so it solves (R + B^T Q B) x = B^T Q (A dx) for x = K dx by
Gaussian elimination with partial pivoting (:func:`archsim.algorithms.actc.gauss_solve`, the ACTC law's), one
right-hand side instead of 2n.  Every sum runs from index 0 upwards, in plain loops (no BLAS): the same bits on
every x86-64 CPU (archsim/dynamics/portable.py).

Layouts.  consts = [Q diagonal (2n), R diagonal (n), lambda (1), Theta(0) (3n x 2n, row-major), P(0) diagonal
(3n)], Theta[i, r] the weight of z_i in output r, so A[r, c] = Theta[c, r] and B[r, j] = Theta[2n + j, r].
state = Theta (3n 2n), P (3n 3n), z(k-1) (3n), dx (2n), P z (3n), gain (3n), u_n (n), A dx (2n), Q B (2n n),
right-hand side (n), K dx (n), elimination work (n (n+1)), R + B^T Q B (n n).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from archsim.algorithms.actc import commanded_path, gauss_solve
from archsim.contract import FAIL_SINGULAR, OK, ControllerSetup
from archsim.dynamics import fastdyn, integrate
from archsim.dynamics.fastdyn import rnea


#: The verdicts' tracking bound (rad), the perturbation scale of P(0)'s rule (held equal to the loop's in the tests).
TRACKS_RAD = 0.05


def consts_size(n: int) -> int:
    return 3 * n + 1 + 6 * n * n + 3 * n


@njit(cache=True)
def state_size(n):
    """Length of the controller's state (module docstring)."""
    nz, nx = 3 * n, 2 * n
    return nz * nx + nz * nz + 3 * nz + nx + n + nx + nx * n + 2 * n + n * (n + 1) + n * n


@njit(cache=True)
def rls_update(theta, cov, z, y, lam, pz, gain):
    """One multivariable RLS update of ``y = Theta^T z`` with one P for all outputs; False if
    ``lambda + z^T P z`` is not positive (P lost positive definiteness)."""
    nz = z.shape[0]
    for i in range(nz):
        acc = 0.0
        for j in range(nz):
            acc += cov[i, j] * z[j]
        pz[i] = acc
    s = lam
    for i in range(nz):
        s += z[i] * pz[i]
    if not s > 0.0:
        return False
    for i in range(nz):
        gain[i] = pz[i] / s
    for r in range(y.shape[0]):
        e = y[r]
        for i in range(nz):
            e -= theta[i, r] * z[i]
        for i in range(nz):
            theta[i, r] += gain[i] * e
    for i in range(nz):
        for j in range(i, nz):
            c = (cov[i, j] - gain[i] * pz[j]) / lam
            cov[i, j] = c
            cov[j, i] = c
    return True


@njit(cache=True)
def lq_feedback(theta, q_w, r_w, dx, adx, qb, mat, rhs, x_out, work):
    """x = K dx of (3.20) by a solve of ``(R + B^T Q B) x = B^T Q A dx`` (Q, R diagonal); the smallest relative
    pivot of the elimination (0: singular)."""
    n = r_w.shape[0]
    nx = dx.shape[0]
    for r in range(nx):
        for j in range(n):
            qb[r, j] = q_w[r] * theta[nx + j, r]
    for j in range(n):
        for m in range(j, n):
            acc = 0.0
            for r in range(nx):
                acc += theta[nx + j, r] * qb[r, m]
            mat[j, m] = acc
            mat[m, j] = acc
        mat[j, j] = mat[j, j] + r_w[j]
    for r in range(nx):
        acc = 0.0
        for c in range(nx):
            acc += theta[c, r] * dx[c]
        adx[r] = acc
    for j in range(n):
        acc = 0.0
        for r in range(nx):
            acc += qb[r, j] * adx[r]
        rhs[j] = acc
        x_out[j] = 0.0
    return gauss_solve(mat, rhs, x_out, work)


@njit(cache=True)
def capc_step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u):
    """The compiled CAPC law (module docstring): nominal torque, perturbation, RLS update of A, B with the
    last sample's data (from k = 1), the one-step LQ feedback.  ``refresh`` and ``theta`` are not read."""
    n = qm.shape[0]
    nx, nz = 2 * n, 3 * n
    q_w = consts[:nx]
    r_w = consts[nx:nx + n]
    lam = consts[nx + n]
    o = nx + n + 1
    th = state[:nz * nx].reshape((nz, nx))
    cov = state[nz * nx:nz * nx + nz * nz].reshape((nz, nz))
    s = nz * nx + nz * nz
    z = state[s:s + nz]
    dx = state[s + nz:s + nz + nx]
    pz = state[s + nz + nx:s + 2 * nz + nx]
    gain = state[s + 2 * nz + nx:s + 3 * nz + nx]
    s = s + 3 * nz + nx
    un = state[s:s + n]
    adx = state[s + n:s + n + nx]
    qb = state[s + n + nx:s + n + nx + nx * n].reshape((nx, n))
    s = s + n + nx + nx * n
    rhs = state[s:s + n]
    x = state[s + n:s + 2 * n]
    s = s + 2 * n
    work = state[s:s + n * (n + 1)].reshape((n, n + 1))
    s = s + n * (n + 1)
    mat = state[s:s + n * n].reshape((n, n))
    tau_n = rnea(arm, path.q[k], path.qd[k], path.qdd[k])
    for i in range(n):
        un[i] = tau_n[i]
        dx[i] = qm[i] - path.q[k, i]
        dx[n + i] = qdm[i] - path.qd[k, i]
    if k == 0:
        for i in range(nz * nx):
            state[i] = consts[o + i]  # Theta(0): th is state's first nz nx entries
        for i in range(nz):
            for j in range(nz):
                cov[i, j] = 0.0
            cov[i, i] = consts[o + nz * nx + i]
    elif not rls_update(th, cov, z, dx, lam, pz, gain):
        return FAIL_SINGULAR
    rel_pivot = lq_feedback(th, q_w, r_w, dx, adx, qb, mat, rhs, x, work)
    if not rel_pivot > 1e-14:
        return FAIL_SINGULAR
    for i in range(nx):
        z[i] = dx[i]
    for j in range(n):
        du = -x[j]
        z[nx + j] = du
        u[j] = un[j] + du
    return OK


class CapcReference:
    """The CAPC law in Python (the oracle's): the RLS and the LQ assembly written out again, the nominal torque
    from fastdyn's RNEA and the solve by the ACTC law's elimination; the same operations in the same order."""

    bitwise = True

    def __init__(self, n: int, consts: np.ndarray, arm, path):
        self.n, self.arm, self.path = n, arm, path
        nx, nz = 2 * n, 3 * n
        self.q_w, self.r_w, self.lam = consts[:nx].copy(), consts[nx:nx + n].copy(), float(consts[nx + n])
        o = nx + n + 1
        self.theta0 = consts[o:o + nz * nx].reshape((nz, nx)).copy()
        self.p0 = consts[o + nz * nx:o + nz * nx + nz].copy()
        self.theta, self.cov, self.z = np.zeros((nz, nx)), np.zeros((nz, nz)), np.zeros(nz)

    def _rls(self, y) -> bool:
        th, cov, z, lam = self.theta, self.cov, self.z, self.lam
        nz = len(z)
        pz = [0.0] * nz
        for i in range(nz):
            acc = 0.0
            for j in range(nz):
                acc += float(cov[i, j]) * float(z[j])
            pz[i] = acc
        s = lam
        for i in range(nz):
            s += float(z[i]) * pz[i]
        if not s > 0.0:
            return False
        gain = [p / s for p in pz]
        for r in range(len(y)):
            e = float(y[r])
            for i in range(nz):
                e -= float(th[i, r]) * float(z[i])
            for i in range(nz):
                th[i, r] = float(th[i, r]) + gain[i] * e
        for i in range(nz):
            for j in range(i, nz):
                c = (float(cov[i, j]) - gain[i] * pz[j]) / lam
                cov[i, j] = cov[j, i] = c
        return True

    def _feedback(self, dx):
        """(K dx, relative pivot): R + B^T Q B and B^T Q A dx as lq_feedback sums them."""
        th, n, nx = self.theta, self.n, 2 * self.n
        qb = [[float(self.q_w[r]) * float(th[nx + j, r]) for j in range(n)] for r in range(nx)]
        mat = np.zeros((n, n))
        for j in range(n):
            for m in range(j, n):
                acc = 0.0
                for r in range(nx):
                    acc += float(th[nx + j, r]) * qb[r][m]
                mat[j, m] = mat[m, j] = acc
            mat[j, j] = mat[j, j] + self.r_w[j]
        adx = []
        for r in range(nx):
            acc = 0.0
            for c in range(nx):
                acc += float(th[c, r]) * float(dx[c])
            adx.append(acc)
        rhs = np.zeros(n)
        for j in range(n):
            acc = 0.0
            for r in range(nx):
                acc += qb[r][j] * adx[r]
            rhs[j] = acc
        x = np.zeros(n)
        return x, gauss_solve(mat, rhs, x, np.zeros((n, n + 1)))

    def torque(self, k, refresh, qm, qdm, theta):
        p, n = self.path, self.n
        un = fastdyn.rnea(self.arm, np.ascontiguousarray(p.q[k]), np.ascontiguousarray(p.qd[k]),
                          np.ascontiguousarray(p.qdd[k]))
        dx = np.concatenate([qm - p.q[k], qdm - p.qd[k]])
        if k == 0:
            self.theta[:] = self.theta0
            self.cov[:] = np.diag(self.p0)
        elif not self._rls(dx):
            return np.zeros(n), FAIL_SINGULAR
        x, rel_pivot = self._feedback(dx)
        if not rel_pivot > 1e-14:
            return np.zeros(n), FAIL_SINGULAR
        du = -x
        self.z[:] = np.concatenate([dx, du])
        return un + du, OK


# --- the set-up: the rule for Q and R, the initial model and P(0) ---------------------------------------------


def bandwidth_weights(omega_rad_s: float, period_s: float) -> tuple[float, float, float, float]:
    """(rho, r, k1, k2): the one-step LQ weights Q = diag(rho, 1), R = r of a unit-inertia double integrator
    (discretised exactly at T, zero-order hold) whose gain K = [k1, k2] places a double closed-loop pole at
    exp(-omega T), the critically damped servo of the other controllers at their bandwidth (docs/algorithms.md).

    With A = [[1, T], [0, 1]], B = [T^2/2, T]: tr(A - BK) = 2 - k1 T^2/2 - k2 T = 2p and det = 1 - k2 T
    + k1 T^2/2 = p^2 give k1 = (1-p)^2 / T^2, k2 = (1-p)(3+p) / (2T); K = (r + B^T Q B)^-1 B^T Q A has
    k2 / k1 = T + 2 / (rho T), and then k1 = (rho T^2/2) / (r + rho T^4/4 + T^2).  With a = 1 - p that is
    rho = 4a / (T^2 (4 - 3a)) and r = 2 T^2 (1 - a)^2 / (a (4 - 3a)), both > 0 for every w T > 0.
    """
    t = float(period_s)
    p = math.exp(-float(omega_rad_s) * t)
    k1 = (1.0 - p) * (1.0 - p) / (t * t)
    k2 = (1.0 - p) * (3.0 + p) / (2.0 * t)
    ratio = k2 / k1 - t
    if not ratio > 0.0:
        raise ValueError(f"no one-step LQ weights give a double pole at exp(-{omega_rad_s:g} * {t:g})")
    rho = 2.0 / (t * ratio)
    r = rho * t * t / (2.0 * k1) - rho * (t * t) * (t * t) / 4.0 - t * t
    if not r > 0.0:
        raise ValueError(f"no positive R gives a double pole at exp(-{omega_rad_s:g} * {t:g}) in one step")
    return rho, r, k1, k2


def linearised_model(arm, q, qd, tau, period_s: float, n_sub: int) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of (3.17) at (q, qd, tau): central differences of the nominal model's discrete map (the plant's
    RK4 under a torque held over T, ``n_sub`` steps).  Each perturbation moves the next position by about
    1e-6 rad: h = 1e-6 rad, 1e-6 / T rad/s, 1e-6 D_jj / T^2 N m (D the nominal inertia at q)."""
    n = q.shape[0]
    dt = period_s / n_sub
    mass = fastdyn.mass_matrix(arm, q)
    a_mat, b_mat = np.zeros((2 * n, 2 * n)), np.zeros((2 * n, n))

    def step(qq, qqd, tt):
        q1, qd1 = integrate.rk4_zoh(arm, qq, qqd, tt, dt, n_sub)
        return np.concatenate([q1, qd1])

    for c in range(2 * n):
        h = 1e-6 if c < n else 1e-6 / period_s
        e = np.zeros(2 * n)
        e[c] = h
        plus = step(q + e[:n], qd + e[n:], tau)
        minus = step(q - e[:n], qd - e[n:], tau)
        a_mat[:, c] = (plus - minus) / (2.0 * h)
    for j in range(n):
        h = 1e-6 * float(mass[j, j]) / (period_s * period_s)
        e = np.zeros(n)
        e[j] = h
        b_mat[:, j] = (step(q, qd, tau + e) - step(q, qd, tau - e)) / (2.0 * h)
    return a_mat, b_mat


def _setup(cfg, ctx, nominal) -> ControllerSetup:
    n = ctx.spec.n
    period = float(cfg.timing.period_s)
    arm = fastdyn.pack(ctx.spec, 0.0, float(cfg.model_scale))  # the nominal model, compiled (as the step's arm)
    path = commanded_path(ctx)
    q0, qd0 = np.ascontiguousarray(path.q[0], dtype=float), np.ascontiguousarray(path.qd[0], dtype=float)
    tau0 = fastdyn.rnea(arm, q0, qd0, np.ascontiguousarray(path.qdd[0], dtype=float))
    n_sub = integrate.substeps(period, float(cfg.substep_s))
    a0, b0 = linearised_model(arm, q0, qd0, tau0, period, n_sub)
    inertia = np.diag(fastdyn.mass_matrix(arm, q0)).astype(float)
    rho, r_unit, _, _ = bandwidth_weights(float(cfg.omega_rad_s), period)
    q_w = np.concatenate([np.full(n, rho * float(cfg.get("controller.capc.q_factor"))), np.ones(n)])
    r_w = r_unit * float(cfg.get("controller.capc.r_factor")) / (inertia * inertia)
    lam = float(cfg.get("controller.capc.lambda"))
    # P(0) = alpha diag(1 / s_i^2), s the regressor's scales: e, omega e, D_jj omega^2 e, with e = 0.05 rad the
    # verdicts' tracking bound (archsim.loop.metrics.THRESHOLDS.tracks_rad, a layer above: tests/test_capc.py).
    e_max, w = TRACKS_RAD, float(cfg.omega_rad_s)
    scales = np.concatenate([np.full(n, e_max), np.full(n, w * e_max), inertia * (w * w * e_max)])
    p0 = float(cfg.get("controller.capc.alpha")) / (scales * scales)
    theta0 = np.vstack([a0.T, b0.T])  # Theta[i, r]: z_i's weight in output r
    consts = np.concatenate([q_w, r_w, [lam], theta0.reshape(-1), p0])
    assert consts.shape[0] == consts_size(n)
    return ControllerSetup(consts=consts, state_size=state_size(n), reference=CapcReference(n, consts, arm, path))
