"""The plant's integrator: fixed-step classical RK4 under a zero-order hold of the torque.

:func:`rk4_zoh` advances the compiled arm (:mod:`archsim.dynamics.fastdyn`)
by one held-torque interval in one numba call; :func:`rk4_zoh_pin` is the
same integrator on ``pin.aba``, the reference (``tests/test_dynamics.py``
holds them to 1e-9).  Why RK4 at a fixed step, and which step: docs/plant.md.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# The compiled forward dynamics' work layout and kernel: the integrator is fastdyn's companion.
from archsim.dynamics.fastdyn import _NWORK, _fd_into, mass_matrix


@njit(cache=True)
def rk4_zoh(arm, q, qd, tau, dt_s, n_sub):
    """Integrate ``n_sub`` classical RK4 steps of ``dt_s`` under a constant torque (zero-order hold).

    One call advances the plant by one control sample, so the Python-to-numba
    call overhead is paid once per sample, not once per RK4 stage.

    Parameters
    ----------
    arm : Arm
    q, qd : (n,) float64 arrays
        State at the start (not modified).
    tau : (n,) float64 array
        Torque held over the whole interval ``n_sub * dt_s`` (N m).
    dt_s : float
        RK4 sub-step (s).
    n_sub : int
        Number of sub-steps.

    Returns
    -------
    q, qd : (n,) float64 arrays
        State after ``n_sub * dt_s`` seconds.
    """
    n = q.shape[0]
    tab, gravity = arm.table, arm.gravity
    work = np.empty((n, _NWORK))
    mm = np.empty((n, n))
    # One buffer for the state and the stages: rows qn, vn, qs, vs, k1..k4.
    buf = np.empty((8, n))
    qn, vn, qs, vs, k1, k2, k3, k4 = buf[0], buf[1], buf[2], buf[3], buf[4], buf[5], buf[6], buf[7]
    qn[:] = q
    vn[:] = qd
    half = 0.5 * dt_s
    sixth = dt_s / 6.0
    for _ in range(n_sub):
        # The position slopes are the stage velocities v1 = vn, v2 = vn + h/2 k1, v3 = vn + h/2 k2, v4 = vn + h k3.
        _fd_into(tab, gravity, qn, vn, tau, work, mm, k1)
        for i in range(n):
            qs[i] = qn[i] + half * vn[i]
            vs[i] = vn[i] + half * k1[i]
        _fd_into(tab, gravity, qs, vs, tau, work, mm, k2)
        for i in range(n):
            qs[i] = qn[i] + half * (vn[i] + half * k1[i])
            vs[i] = vn[i] + half * k2[i]
        _fd_into(tab, gravity, qs, vs, tau, work, mm, k3)
        for i in range(n):
            qs[i] = qn[i] + dt_s * (vn[i] + half * k2[i])
            vs[i] = vn[i] + dt_s * k3[i]
        _fd_into(tab, gravity, qs, vs, tau, work, mm, k4)
        for i in range(n):
            v2 = vn[i] + half * k1[i]
            v3 = vn[i] + half * k2[i]
            v4 = vn[i] + dt_s * k3[i]
            qn[i] += sixth * (vn[i] + 2.0 * v2 + 2.0 * v3 + v4)
            vn[i] += sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return qn.copy(), vn.copy()


def rk4_zoh_pin(model, data, q, qd, tau, dt_s, n_sub, viscous=None):
    """Reference for :func:`rk4_zoh`: the same RK4 in plain Python on ``pin.aba``.

    Parameters
    ----------
    model, data : pin.Model, pin.Data
        E.g. ``build_model(spec, payload_kg, mass_scale)`` and its ``createData()``.
    q, qd, tau : (n,) arrays
    dt_s : float
    n_sub : int
    viscous : float or (n,) array, optional
        Viscous friction b (N m s/rad); the torque is ``tau - b qd``.

    Returns
    -------
    q, qd : (n,) arrays after ``n_sub * dt_s`` seconds.
    """
    import pinocchio as pin

    b = np.zeros(len(q)) if viscous is None else np.broadcast_to(np.asarray(viscous, dtype=float), (len(q),))
    tau = np.asarray(tau, dtype=float)

    def accel(qq, vv):
        return pin.aba(model, data, qq, vv, tau - b * vv).copy()

    qn = np.array(q, dtype=float)
    vn = np.array(qd, dtype=float)
    h = dt_s
    for _ in range(n_sub):
        k1 = accel(qn, vn)
        v2 = vn + 0.5 * h * k1
        k2 = accel(qn + 0.5 * h * vn, v2)
        v3 = vn + 0.5 * h * k2
        k3 = accel(qn + 0.5 * h * v2, v3)
        v4 = vn + h * k3
        k4 = accel(qn + h * v3, v4)
        qn = qn + h / 6.0 * (vn + 2.0 * v2 + 2.0 * v3 + v4)
        vn = vn + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return qn, vn


#: Largest ``h * rate`` the step rule allows for the plant's fastest friction mode.  Classical RK4 is
#: stable on the negative real axis up to ``h * rate = 2.785``; at 2 the slow motion's integration
#: error stays below 1e-8 rad on the PUMA 600 with friction 5-20 N m s/rad (docs/plant.md, "The step").
MAX_STEP_RATE = 2.0


def friction_rate_per_s(arm, q_path: np.ndarray) -> float:
    """The fastest rate of the friction modes along a path: max over its samples of the largest eigenvalue of M(q)^-1 B.

    ``B = diag(arm.viscous)``; 0 for a frictionless arm (nothing is computed).  These modes
    (the motion a joint's friction damps, fastest on light links) are what bound a stable
    explicit step; the rigid-body motion itself has no fast mode.

    Parameters
    ----------
    arm : fastdyn.Arm
        The true arm (payload included).
    q_path : (K, n) array
        Joint positions (rad) at the samples of the commanded path.
    """
    b = np.asarray(arm.viscous, dtype=float)
    if not np.any(b > 0):
        return 0.0
    rate = 0.0
    for q in q_path:
        m = mass_matrix(arm, np.ascontiguousarray(q, dtype=float))
        rate = max(rate, float(np.max(np.linalg.eigvals(np.linalg.solve(m, np.diag(b))).real)))
    return rate


def substeps(period_s: float, substep_s: float, rate_per_s: float = 0.0) -> int:
    """RK4 steps per sample: the fewest whose step ``period_s / n`` is at most ``substep_s`` and, for a
    plant with friction, at most ``MAX_STEP_RATE / rate_per_s`` (:func:`friction_rate_per_s`).

    ``substep_s`` is the accuracy bound (the step's error on the motion), the rate the stability
    bound; a frictionless plant (rate 0) is bounded by accuracy alone.
    """
    n = max(1, int(math.ceil(period_s / substep_s - 1e-9)))
    if rate_per_s > 0:
        n = max(n, int(math.ceil(period_s * rate_per_s / MAX_STEP_RATE - 1e-9)))
    return n
