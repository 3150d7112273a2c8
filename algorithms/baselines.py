"""Baseline controllers that identify nothing (Craig ch. 10).

* independent-joint PID (Craig (10.27)): ``tau = Kp e + Kd e' + Ki int e``;
* PID with gravity compensation (Craig (10.28)): the same plus ``G(q)`` of the nominal model;
* computed torque with a fixed model (exact or mismatched): ``tau = D(q) (qdd_d + K1 e' + K2 e) + H(q, qd) + G(q)``.

PID gains place the three poles of ``D_ii s^3 + Kd s^2 + Kp s + Ki`` at ``-w``
(``Kd = 3 D_ii w``, ``Kp = 3 D_ii w^2``, ``Ki = D_ii w^3``), with D_ii the nominal
inertia at q_0: the same bandwidth as the computed-torque gains, per joint.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from archsim.algorithms.actc import commanded_path, critically_damped_gains
from archsim.dynamics import fastdyn
from archsim.dynamics.fastdyn import bias, mass_matrix
from archsim.contract import OK
from archsim.contract import ControllerSetup


def pid_gains(inertia_diag: np.ndarray, omega_rad_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Kp, Kd, Ki) with a triple pole at -omega per joint."""
    d = np.asarray(inertia_diag, dtype=float)
    w2 = omega_rad_s * omega_rad_s  # products, not **: a power's last bit may depend on the C library
    return 3.0 * d * w2, 3.0 * d * omega_rad_s, d * (w2 * omega_rad_s)


def pid_torque(e, e_dot, e_int, kp, kd, ki) -> np.ndarray:
    """Craig (10.27); add G(q) for (10.28)."""
    return kp * e + kd * e_dot + ki * e_int


# The plug-ins (archsim.contract).  ct: consts = [K1, K2], state = D(q) (n n), bias (n), acceleration (n),
# both refreshed every model_every samples (Craig 10.5 dual rate); pid: consts = [Kp, Kd, Ki], state = the
# error integral (n).  The nominal model ``arm`` is fastdyn's (Pinocchio's, to ~1e-12: tests/test_dynamics.py).

@njit(cache=True)
def ct_step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u):
    """Computed torque with the fixed nominal model: ``D (qdd_d + K1 e' + K2 e) + H + G``."""
    n = qm.shape[0]
    k1 = consts[:n]
    k2 = consts[n:2 * n]
    mass = state[:n * n].reshape((n, n))
    bias_nm = state[n * n:n * n + n]
    acc = state[n * n + n:n * n + 2 * n]
    if refresh:
        mass[:, :] = mass_matrix(arm, qm)
        bias_nm[:] = bias(arm, qm, qdm)
    for i in range(n):
        acc[i] = path.qdd[k, i] + k1[i] * (path.qd[k, i] - qdm[i]) + k2[i] * (path.q[k, i] - qm[i])
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += mass[i, j] * acc[j]
        u[i] = s + bias_nm[i]
    return OK


@njit(cache=True)
def pid_step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u):
    """Independent-joint PID, Craig (10.27)."""
    n = qm.shape[0]
    for i in range(n):
        e = path.q[k, i] - qm[i]
        state[i] += e * period_s
        u[i] = consts[i] * e + consts[n + i] * (path.qd[k, i] - qdm[i]) + consts[2 * n + i] * state[i]
    return OK


@njit(cache=True)
def pid_gravity_step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u):
    """PID plus the nominal gravity torque, Craig (10.28)."""
    pid_step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u)
    grav = bias(arm, qm, np.zeros(qm.shape[0]))
    for i in range(qm.shape[0]):
        u[i] = u[i] + grav[i]
    return OK


class CtReference:
    """Computed torque with Pinocchio's D and H + G of the nominal model (the oracle's); fastdyn's agree to ~1e-12."""

    bitwise = False

    def __init__(self, nominal, k1, k2, path):
        self.nominal, self.k1, self.k2, self.path = nominal, k1, k2, path
        self.data = None
        n = len(k1)
        self.mass, self.bias = np.zeros((n, n)), np.zeros(n)

    def torque(self, k, refresh, qm, qdm, theta):
        if self.data is None:
            self.data = self.nominal.createData()
        if refresh:
            mass = pin.crba(self.nominal, self.data, qm)
            self.mass = np.triu(mass) + np.triu(mass, 1).T
            self.bias = pin.nonLinearEffects(self.nominal, self.data, qm, qdm).copy()
        p = self.path
        return self.mass @ (p.qdd[k] + self.k1 * (p.qd[k] - qdm) + self.k2 * (p.q[k] - qm)) + self.bias, OK


class PidReference:
    """Craig (10.27), and (10.28) with Pinocchio's nominal gravity (the oracle's; bitwise without it)."""

    def __init__(self, kp, kd, ki, period_s, path, gravity_model=None):
        self.kp, self.kd, self.ki, self.period_s, self.path = kp, kd, ki, period_s, path
        self.gravity_model = gravity_model
        self.bitwise = gravity_model is None
        self.e_int = np.zeros(len(kp))
        self.data = None

    def torque(self, k, refresh, qm, qdm, theta):
        e = self.path.q[k] - qm
        self.e_int += e * self.period_s
        u = pid_torque(e, self.path.qd[k] - qdm, self.e_int, self.kp, self.kd, self.ki)
        if self.gravity_model is not None:
            self.data = self.data or self.gravity_model.createData()
            u = u + pin.computeGeneralizedGravity(self.gravity_model, self.data, qm)
        return u, OK


def _ct_setup(cfg, ctx, nominal) -> ControllerSetup:
    n = ctx.spec.n
    k1, k2 = critically_damped_gains(n, cfg.omega_rad_s)
    return ControllerSetup(consts=np.concatenate([k1, k2]), state_size=n * n + 2 * n,
                           reference=CtReference(nominal, k1, k2, commanded_path(ctx)))


def _pid_setup(cfg, ctx, nominal, gravity: bool = False) -> ControllerSetup:
    arm = fastdyn.pack(ctx.spec, 0.0, float(cfg.model_scale))  # the nominal model, compiled (docs/plant.md)
    kp, kd, ki = pid_gains(np.diag(mass_matrix(arm, np.ascontiguousarray(ctx.q_des[0], dtype=float))),
                           cfg.omega_rad_s)
    ref = PidReference(kp, kd, ki, cfg.timing.period_s, commanded_path(ctx), nominal if gravity else None)
    return ControllerSetup(consts=np.concatenate([kp, kd, ki]), state_size=ctx.spec.n, reference=ref)


def _pid_gravity_setup(cfg, ctx, nominal) -> ControllerSetup:
    return _pid_setup(cfg, ctx, nominal, gravity=True)

