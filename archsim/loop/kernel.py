"""The closed loop of :mod:`archsim.loop.run` as one compiled (numba, nopython) call per run.

Why this exists: a closed-loop run is 150-200 samples, and driving each sample
from Python (about ten numba dispatches, NumPy temporaries, the identifier
objects) costs several times what the arithmetic does; sweeps run thousands of
runs.  :func:`run_loop` does the whole run in compiled code.  The Python loop
(``archsim.loop.run._loop_reference``) stays the specification: ``LoopConfig(engine="python")``
selects it, and ``tests/test_loop_kernel.py`` holds the two equal.

Nothing here is new numerics: the kernel calls the numba building blocks the
Python loop calls (:func:`archsim.algorithms.regressor.regressor`,
:func:`archsim.algorithms.rls.rls_step`, :func:`archsim.algorithms.kalman.kf_step`,
:func:`archsim.algorithms.actc.model_terms`, :func:`~archsim.algorithms.actc.servo_term`,
:func:`~archsim.algorithms.actc.gauss_solve`, :func:`archsim.dynamics.fastdyn.rk4_zoh`), in the
same order, so ACTC runs agree bit for bit.  The baselines use
:func:`archsim.dynamics.fastdyn.mass_matrix` and :func:`~archsim.dynamics.fastdyn.bias` of the
controller's nominal model where the Python loop calls Pinocchio (agreement
~1e-12, not bitwise).

Identifier state: the Python loop keeps every state in a list; the kernel keeps
the last ``L = max(max lag, 1) + 2`` in a ring buffer (slot ``k % L`` holds the
state after sample k), enough for the newest state, the one N' samples old
and the one being written.  The state arrays are, per identifier:

* thesis: ``theta (p, n)`` and ``P (p, p)``, stored as ``th_hist (L, p, n)``, ``p_hist (L, 1, p, p)``;
* kalman: scaled rows ``(n, m)`` and ``P (n, m, m)``: ``th_hist (L, n, m)``, ``p_hist (L, n, m, m)``;
* frozen: ``theta (p, n)``; ``p_hist`` is unused (shape ``(L, 1, 1, 1)``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from archsim.algorithms.actc import gauss_solve, model_terms, servo_term
from archsim.algorithms.kalman import kf_step
from archsim.algorithms.regressor import regressor
from archsim.algorithms.rls import rls_step
from archsim.dynamics.fastdyn import bias, mass_matrix, rk4_zoh

# Controller and identifier codes (``archsim.loop.run`` maps the names).
CTRL_ACTC, CTRL_CT, CTRL_PID, CTRL_PID_GRAVITY = 0, 1, 2, 3
ID_FROZEN, ID_THESIS, ID_KALMAN = 0, 1, 2

# Why a run stopped (``archsim.loop.run.FAILURES`` maps them to the reasons' text).
OK, FAIL_COVARIANCE, FAIL_SINGULAR, FAIL_TORQUE, FAIL_STATE, FAIL_ERROR = 0, 1, 2, 3, 4, 5
FAIL_ID_NONFINITE, FAIL_BLOWUP = 6, 7


@njit(cache=True)
def covariance_trace(p):
    """Sum of the diagonals of a stack of covariances ``(b, m, m)`` (thesis: b = 1; Kalman: b = n)."""
    s = 0.0
    for j in range(p.shape[0]):
        for a in range(p.shape[1]):
            s += p[j, a, a]
    return s


@njit(cache=True)
def identifier_code(ok, gain, theta, p, p_limit):
    """Whether an identifier update left a usable state: ``OK`` or a ``FAIL_*`` code.

    Both engines call this after every update, so they classify alike: a nan
    gain, a non-finite Theta or trace P is ``FAIL_ID_NONFINITE``; the
    identifier's own test (RLS TEMP <= 0, Kalman innovation variance <= 0)
    ``FAIL_COVARIANCE``; trace P above ``p_limit`` ``FAIL_BLOWUP``
    (docs/verdicts.md).  ``theta`` is (p, n) or the Kalman rows (n, m); ``p`` (b, m, m).
    """
    if gain != gain:
        return FAIL_ID_NONFINITE
    if not ok:
        return FAIL_COVARIANCE
    for i in range(theta.shape[0]):
        for j in range(theta.shape[1]):
            if not np.isfinite(theta[i, j]):
                return FAIL_ID_NONFINITE
    tr = covariance_trace(p)
    if not np.isfinite(tr):
        return FAIL_ID_NONFINITE
    if tr > p_limit:
        return FAIL_BLOWUP
    return OK


@njit(cache=True)
def kalman_theta(rows, phi_scale, out):
    """Theta (p x n) of (4.18) from the Kalman identifier's scaled rows (n, m), into ``out``.

    The identity block is fixed; row ``n + a`` of Theta is column a of the rows
    unscaled, as :meth:`archsim.algorithms.kalman.KalmanIdentifier.theta`.
    """
    n, m = rows.shape
    for i in range(n):
        for j in range(n):
            out[i, j] = 1.0 if i == j else 0.0
    for a in range(m):
        for j in range(n):
            out[n + a, j] = rows[j, a] * phi_scale[a]


@njit(cache=True)
def run_loop(
    plant_arm, nominal_arm, controller, ident_kind,
    q_des, qd_des, qdd_des, noise, has_noise, hold,
    period_s, h_s, n_sub, delay_sub,
    k1, k2, kp, kd, ki,
    th_hist, p_hist, lags, id_every, unit, model_every,
    lam, phi_scale, q_diag, r_var,
    torque_limit_nm, error_limit_rad, p_limit,
    q_log, qd_log, tau, gain, u_id, id_applied,
):
    """One closed-loop run (``archsim.loop.run`` module docstring), written into the logs.

    Parameters
    ----------
    plant_arm, nominal_arm : archsim.dynamics.fastdyn.Arm
        The true arm (payload, friction) and the controller's nominal model
        (used by ``ct`` and ``pid-gravity`` only).
    controller, ident_kind : int
        ``CTRL_*`` and ``ID_*`` codes.
    q_des, qd_des, qdd_des : (K+1, n)
        Commanded path at the sample instants.
    noise : (K+1, n)
        Encoder noise, pre-drawn: row 0 is the reading before t = 0 (so the
        first differenced velocity is as noisy as the rest), row k+1 sample k's;
        read only if ``has_noise``.
    hold : (n,)
        Torque before the first computed one takes effect.
    period_s, h_s, n_sub, delay_sub
        T, the RK4 sub-step (T / n_sub) and the control delay in sub-steps.
    k1, k2 : (n,)
        Servo gains; ``kp, kd, ki`` (n,) the PID gains.
    th_hist, p_hist
        Identifier ring buffers (module docstring); slot 0 holds the initial state.
    lags : (L_pat,) int
        N_k = ``lags[k % L_pat]`` (Timing.lag_at).
    id_every, unit, model_every : int
        M of the reduced-rate identifier, the identifier's model unit (M in
        the ``period`` reading, else 1), and the dual-rate model period.
    lam : float
        Thesis RLS forgetting factor.
    phi_scale : (m,), q_diag : (n, m), r_var : (n,)
        Kalman scaling and covariances.
    torque_limit_nm, error_limit_rad : float
        Divergence thresholds.
    p_limit : float
        Largest trace of the identifier's covariance (:func:`identifier_code`).
    q_log, qd_log : (K+1, n); tau : (K, n); gain : (K,) (filled with nan by the caller)
        Outputs.

    Returns
    -------
    n_states, n_tau, code, stop : int
        Rows of ``q_log`` and of ``tau``/``gain`` that hold the result, the
        ``OK``/``FAIL_*`` code, and the sample index whose instant is
        ``diverged_at_s`` (-1 if the run completed).
    """
    n_samples = tau.shape[0]
    n = q_des.shape[1]
    ring = th_hist.shape[0]
    n_lags = lags.shape[0]
    npar = 2 * n + 1 + n * (n + 1) // 2

    q = q_des[0].copy()
    qd = np.zeros(n)
    q_log[0] = q
    qd_log[0] = qd
    y_meas = np.zeros((n_samples + 1, n))
    qm = np.empty(n)
    qdm = np.empty(n)
    noise_prev = noise[0].copy()
    e = np.empty(n)
    e_dot = np.empty(n)
    u = np.zeros(n)
    # ACTC work arrays.
    psi = np.zeros(npar)
    theta_c = np.empty((npar, n))
    a_mat = np.zeros((n, n))
    b_vec = np.zeros(n)
    yc_work = np.zeros(n * (n + 1) // 2)
    servo = np.zeros(n)
    rhs = np.zeros(n)
    gauss_work = np.zeros((n, n + 1))
    rls_phi = np.empty(npar)
    rls_err = np.empty(n)
    kf_phi = np.empty(npar - n)
    kf_dy = np.empty(n)
    kf_work = np.empty(npar - n)
    # Baseline state.
    ct_mass = np.zeros((n, n))
    ct_bias = np.zeros(n)
    acc = np.empty(n)
    e_int = np.zeros(n)
    zero_qd = np.zeros(n)

    for k in range(n_samples):
        if has_noise:
            for i in range(n):
                qm[i] = q[i] + noise[k + 1, i]
                qdm[i] = qd[i] + (noise[k + 1, i] - noise_prev[i]) / period_s
                noise_prev[i] = noise[k + 1, i]
        else:
            qm[:] = q
            qdm[:] = qd
        y_meas[k] = qdm
        for i in range(n):
            e[i] = q_des[k, i] - qm[i]
            e_dot[i] = qd_des[k, i] - qdm[i]

        if controller == CTRL_ACTC:
            slot = k % ring
            prev = (k - 1) % ring
            if k >= unit and k % id_every == 0:
                regressor(y_meas[k - unit], u_id[k - unit], psi)
                n_id = max(lags[k % n_lags], 1)
                lag = max(k - n_id, 0) % ring
                if ident_kind == ID_THESIS:
                    temp, g = rls_step(
                        th_hist[prev], p_hist[prev, 0], th_hist[lag], p_hist[lag, 0], psi, qdm, lam,
                        th_hist[slot], p_hist[slot, 0], rls_phi, rls_err,
                    )
                    ok = temp > 0.0 and np.isfinite(g)
                    code = identifier_code(ok, g, th_hist[slot], p_hist[slot], p_limit)
                elif ident_kind == ID_KALMAN:
                    for a in range(npar - n):
                        kf_phi[a] = psi[n + a] * phi_scale[a]
                    for i in range(n):
                        kf_dy[i] = qdm[i] - psi[i]
                    g, s_min = kf_step(
                        th_hist[prev], p_hist[prev], th_hist[lag], p_hist[lag], kf_phi, kf_dy, q_diag, r_var,
                        th_hist[slot], p_hist[slot], kf_work,
                    )
                    ok = s_min > 0.0 and np.isfinite(g)
                    code = identifier_code(ok, g, th_hist[slot], p_hist[slot], p_limit)
                else:
                    th_hist[slot] = th_hist[prev]
                    g = 0.0
                    code = OK
                gain[k] = g
                if code != OK:
                    return k + 1, k, code, k
            elif k > 0:
                th_hist[slot] = th_hist[prev]
                if ident_kind != ID_FROZEN:
                    p_hist[slot] = p_hist[prev]
            if k % model_every == 0:
                src = max(k - lags[k % n_lags], 0) % ring
                if ident_kind == ID_KALMAN:
                    kalman_theta(th_hist[src], phi_scale, theta_c)
                else:
                    theta_c[:] = th_hist[src]
                if unit > 1:
                    for r in range(n, npar):
                        for j in range(n):
                            theta_c[r, j] /= unit
                model_terms(theta_c, qdm, a_mat, b_vec, yc_work)
            servo_term(qm, qdm, q_des[k], qd_des[k], qdd_des[k], k1, k2, period_s, servo)
            for i in range(n):
                rhs[i] = servo[i] + b_vec[i]
                u[i] = 0.0
            rel_pivot = gauss_solve(a_mat, rhs, u, gauss_work)
            if not rel_pivot > 1e-14:
                return k + 1, k, FAIL_SINGULAR, k
        elif controller == CTRL_CT:
            if k % model_every == 0:
                ct_mass = mass_matrix(nominal_arm, qm)
                ct_bias = bias(nominal_arm, qm, qdm)
            for i in range(n):
                acc[i] = qdd_des[k, i] + k1[i] * e_dot[i] + k2[i] * e[i]
            for i in range(n):
                s = 0.0
                for j in range(n):
                    s += ct_mass[i, j] * acc[j]
                u[i] = s + ct_bias[i]
        else:
            for i in range(n):
                e_int[i] += e[i] * period_s
                u[i] = kp[i] * e[i] + kd[i] * e_dot[i] + ki[i] * e_int[i]
            if controller == CTRL_PID_GRAVITY:
                grav = bias(nominal_arm, qm, zero_qd)
                for i in range(n):
                    u[i] = u[i] + grav[i]
        tau[k] = u
        for i in range(n):
            if not np.isfinite(u[i]) or abs(u[i]) > torque_limit_nm:
                return k + 1, k + 1, FAIL_TORQUE, k

        # Integrate from kT to (k+1)T: torque U(j) acts from sub-step j * n_sub + delay_sub on.
        i0 = k * n_sub
        i = i0
        if id_applied:
            for c in range(n):
                u_id[k, c] = 0.0
        else:
            for c in range(n):
                u_id[k, c] = u[c]
        while i < i0 + n_sub:
            j = (i - delay_sub) // n_sub
            switch = (j + 1) * n_sub + delay_sub
            steps = min(switch, i0 + n_sub) - i
            if j >= 0:
                q, qd = rk4_zoh(plant_arm, q, qd, tau[j], h_s, steps)
                if id_applied:
                    for c in range(n):
                        u_id[k, c] += tau[j, c] * (steps / n_sub)
            else:
                q, qd = rk4_zoh(plant_arm, q, qd, hold, h_s, steps)
                if id_applied:
                    for c in range(n):
                        u_id[k, c] += hold[c] * (steps / n_sub)
            i += steps
        q_log[k + 1] = q
        qd_log[k + 1] = qd
        for i in range(n):
            if not (np.isfinite(q[i]) and np.isfinite(qd[i])):
                return k + 1, k + 1, FAIL_STATE, k + 1
        for i in range(n):
            if abs(q_des[k + 1, i] - q[i]) > error_limit_rad:
                return k + 2, k + 1, FAIL_ERROR, k + 1
    return n_samples + 1, n_samples, OK, -1
