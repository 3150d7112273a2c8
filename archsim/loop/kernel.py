"""The closed loop of :mod:`archsim.loop.run`, one compiled (numba, nopython) call per run.

Why compiled: a run is 150-200 samples, and driving each sample from Python
(numba dispatches, NumPy temporaries) costs several times what the arithmetic
does; sweeps run thousands of runs.

:func:`run_loop` is written once, here, against three dispatch functions,
``identify``, ``identified_theta`` and ``control``, which call the compiled
step of the identifier or controller whose small integer code they are given
(:mod:`archsim.contract`).  :mod:`archsim.loop.build` generates those
dispatchers from the registry and compiles this function with them, in a
module file of its own (``cache=True`` needs a file, and numba's cache is
keyed by that file), so a new plug-in needs no edit here.  The plain-Python
loop in ``tests/oracle_loop.py`` is the specification it is held equal to.

Model terms (``refresh``): at a refresh the step is called with ``refresh``
True on the measured state of sample k - A (``Sim.model_age``, kept in the
history of measured states); when that is not sample k's own, the step is called
again at k with ``refresh`` False on the measured state, and that torque is the
one applied (the contract of :class:`archsim.contract.Controller`).

Identifier state: the kernel keeps the last ``L = max(max lag, 1) + 2`` states
in ring buffers (slot ``k % L`` holds the state after sample k): the newest,
the one N' samples old and the one being written.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from archsim.dynamics.integrate import rk4_zoh
from archsim.algorithms.estimator import estimate_step
from archsim.algorithms.regressor import regressor
# Why a run stopped: the contract's codes (archsim.loop.run maps them to the reasons' text).
from archsim.contract import (FAIL_BLOWUP, FAIL_COVARIANCE, FAIL_ERROR, FAIL_ID_NONFINITE,  # noqa: F401
                              FAIL_SINGULAR, FAIL_STATE, FAIL_TORQUE, INTERRUPTED, OK)



class Sim(NamedTuple):
    """The run's clock, its Timing as arrays, limits, and what the plant starts from."""

    period_s: float
    h_s: float             # RK4 sub-step, T / n_sub
    n_sub: int
    delay_sub: int         # control delay: whole sub-steps ...
    delay_frac_s: float    # ... plus this part of the next one (0 <= frac < h_s): the exact delay
    lags: np.ndarray       # (L_pat,) int64: N_k = lags[k % L_pat]
    id_every: int          # M of the reduced-rate identifier
    samples_per_step: int  # samples per identifier model step (M in the "period" reading, else 1)
    model_every: int       # dual-rate model period M
    model_age: int         # ... and age A: refreshed at k = 0 and k = A + jM, from the state of k - A (Timing)
    torque_limit_nm: float
    error_limit_rad: float
    noise: np.ndarray      # (K+1, n) encoder noise (row 0 before t = 0), or (1, n) unused
    has_noise: bool
    hold: np.ndarray       # (n,) torque before the first computed one acts
    id_applied: bool       # the identifier sees the torque that acted (else the computed one)
    flags: np.ndarray      # (2,) int64: [0] set non-zero by another thread stops the run before the next
                           # sample (INTERRUPTED); [1] the kernel writes the sample it is at (progress)
    q0: np.ndarray         # (n,) the arm's q(0) (q_des(0) but for an ensemble member: archsim.loop.ensemble)
    id_lagged: bool        # the identifier's steps 1-2 use the lagged state (lag modes literal, compensated);
                           # False: lag mode controller, the identifier runs unlagged, the law still on Theta(k-N)
    startup: int           # identify-only start-up: the law keeps Theta(0) for samples k < startup (Sect. 2.7)
    estimator: int         # velocity estimator: 0 difference, 1 kalman (archsim.algorithms.estimator)
    est_gain: np.ndarray   # (2, n) its gains k_q, k_v (unused for difference)


class IdentState(NamedTuple):
    index: int             # the identifier's position in the registry (registry.identifier_index)
    rows: np.ndarray       # (L, a, b) ring buffer of parameter rows; slot 0 holds the initial state
    cov: np.ndarray        # (L, c, d, d) ring buffer of covariances
    consts: np.ndarray
    work: np.ndarray
    p_limit: float         # largest trace of the covariance (identifier_health)
    active: bool           # the controller uses the identifier


class CtrlState(NamedTuple):
    index: int             # the controller's position in the registry (registry.controller_index)
    consts: np.ndarray
    state: np.ndarray


class Out(NamedTuple):
    """Outputs, filled by the kernel (``gain`` starts as nan)."""

    q_log: np.ndarray      # (K+1, n)
    qd_log: np.ndarray     # (K+1, n)
    tau: np.ndarray        # (K, n) computed torque
    gain: np.ndarray       # (K,) identifier gain g (nan where no update)
    u_id: np.ndarray       # (K, n) the torque the identifier is told acted over interval k
    theta_log: np.ndarray  # (K, p, n) newest identified Theta per sample, if log_theta
    log_theta: bool
    state_log: np.ndarray  # (K, s) the controller's state after each sample's law, if log_state
    log_state: bool


@njit(cache=True)
def covariance_trace(p):
    """Sum of the diagonals of a stack of covariances ``(b, m, m)``."""
    s = 0.0
    for j in range(p.shape[0]):
        for a in range(p.shape[1]):
            s += p[j, a, a]
    return s


@njit(cache=True)
def identifier_health(ok, gain, rows, cov, p_limit):
    """Whether an identifier update left a usable state: ``OK`` or a ``FAIL_*`` code.

    A nan gain, non-finite rows or trace P is ``FAIL_ID_NONFINITE``; the
    identifier's own test (``ok`` False) ``FAIL_COVARIANCE``; trace P above
    ``p_limit`` ``FAIL_BLOWUP`` (docs/verdicts.md).
    """
    if gain != gain:
        return FAIL_ID_NONFINITE
    if not ok:
        return FAIL_COVARIANCE
    for i in range(rows.shape[0]):
        for j in range(rows.shape[1]):
            if not np.isfinite(rows[i, j]):
                return FAIL_ID_NONFINITE
    tr = covariance_trace(cov)
    if not np.isfinite(tr):
        return FAIL_ID_NONFINITE
    if tr > p_limit:
        return FAIL_BLOWUP
    return OK


@njit(cache=True)
def _hold_step(plant_arm, q, qd, tau, hold, j, h_s, steps, u_id_k, weight, id_applied):
    """``steps`` RK4 steps of ``h_s`` under U(j) (the hold torque before the first), adding its share to ``u_id_k``."""
    applied = tau[j] if j >= 0 else hold
    q, qd = rk4_zoh(plant_arm, q, qd, applied, h_s, steps)
    if id_applied:
        for c in range(q.shape[0]):
            u_id_k[c] += applied[c] * weight
    return q, qd


def identify(index, rows_prev, cov_prev, rows_lag, cov_lag, psi, y, n_lag, consts, rows_out, cov_out, work):
    """Placeholder: the generated module defines the dispatch over the registry (module docstring)."""
    raise NotImplementedError("archsim.loop.kernel.run_loop runs only as compiled by archsim.loop.build")


def identified_theta(index, rows, consts, out):
    """Placeholder (see :func:`identify`)."""
    raise NotImplementedError("archsim.loop.kernel.run_loop runs only as compiled by archsim.loop.build")


def control(index, k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u):
    """Placeholder (see :func:`identify`)."""
    raise NotImplementedError("archsim.loop.kernel.run_loop runs only as compiled by archsim.loop.build")


def run_loop(plant_arm, nominal_arm, path, sim, ident, ctrl, out):
    """One closed-loop run (:mod:`archsim.loop.run` docstring), written into ``out``.

    Returns
    -------
    n_states, n_tau, code, stop : int
        Rows of ``out.q_log`` and of ``out.tau``/``out.gain`` that hold the
        result, the ``OK``/``FAIL_*`` code, and the sample index whose instant
        is ``diverged_at_s`` (-1 if the run completed).
    """
    n_samples = out.tau.shape[0]
    n = path.q.shape[1]
    ring = ident.rows.shape[0]
    n_lags = sim.lags.shape[0]
    npar = 2 * n + 1 + n * (n + 1) // 2
    period_s = sim.period_s
    noise = sim.noise

    q = sim.q0.copy()
    qd = np.zeros(n)
    out.q_log[0] = q
    out.qd_log[0] = qd
    y_meas = np.zeros((n_samples + 1, n))
    q_meas = np.zeros((n_samples + 1, n))  # the measured positions, for a model computed from an older state
    qm = np.empty(n)
    qdm = np.empty(n)
    noise_prev = noise[0].copy()
    u = np.zeros(n)
    psi = np.zeros(npar)
    theta_c = np.zeros((npar, n))
    theta_new = np.zeros((npar, n))
    est = np.zeros((2, n))  # the velocity estimator's state (e, e') and its estimates
    q_est = np.zeros(n)
    qd_est = np.zeros(n)

    for k in range(n_samples):
        # numba's code never sees Python's signals: Ctrl-C reaches it as this flag (archsim.loop.watch).
        sim.flags[1] = k
        if sim.flags[0] != 0:
            return k + 1, k, INTERRUPTED, k
        if sim.has_noise:
            for i in range(n):
                qm[i] = q[i] + noise[k + 1, i]
                qdm[i] = qd[i] + (noise[k + 1, i] - noise_prev[i]) / period_s
                noise_prev[i] = noise[k + 1, i]
        else:
            qm[:] = q
            qdm[:] = qd
        y_meas[k] = qdm
        q_meas[k] = qm
        q_law = qm
        qd_law = qdm
        if sim.estimator == 1:  # the law reads the estimate from the measured positions; the identifier, y
            estimate_step(k, path.q[k], path.qd[k], qm, sim.est_gain, period_s, est, q_est, qd_est)
            q_law = q_est
            qd_law = qd_est
        age = sim.model_age
        refresh = k == 0 or (k >= age and (k - age) % sim.model_every == 0)  # Timing.model_refresh

        if ident.active:
            slot = k % ring
            prev = (k - 1) % ring
            if k >= sim.samples_per_step and k % sim.id_every == 0:
                regressor(y_meas[k - sim.samples_per_step], out.u_id[k - sim.samples_per_step], psi)
                n_id = max(sim.lags[k % n_lags], 1) if sim.id_lagged else 1
                lag = max(k - n_id, 0) % ring
                g, ok = identify(ident.index, ident.rows[prev], ident.cov[prev], ident.rows[lag], ident.cov[lag],
                                 psi, qdm, n_id, ident.consts, ident.rows[slot], ident.cov[slot], ident.work)
                code = identifier_health(ok, g, ident.rows[slot], ident.cov[slot], ident.p_limit)
                out.gain[k] = g
                if code != OK:
                    return k + 1, k, code, k
            elif k > 0:
                ident.rows[slot] = ident.rows[prev]
                ident.cov[slot] = ident.cov[prev]
            if out.log_theta:
                identified_theta(ident.index, ident.rows[slot], ident.consts, theta_new)
                for r in range(npar):
                    for j in range(n):
                        out.theta_log[k, r, j] = theta_new[r, j] / sim.samples_per_step if r >= n else theta_new[r, j]
            if refresh and (k == 0 or k >= sim.startup):  # in the start-up the law keeps Theta(0) (k = 0's)
                src = max(k - sim.lags[k % n_lags], 0) % ring
                identified_theta(ident.index, ident.rows[src], ident.consts, theta_c)
                if sim.samples_per_step > 1:
                    for r in range(n, npar):
                        for j in range(n):
                            theta_c[r, j] /= sim.samples_per_step
        src = max(k - age, 0)
        if refresh and src < k:  # the model terms of the older (measured) state; its torque is not applied
            code = control(ctrl.index, k, True, nominal_arm, ctrl.consts, ctrl.state, q_meas[src], y_meas[src], path,
                           theta_c, period_s, u)
            if code != OK:
                return k + 1, k, code, k
            refresh = False
        code = control(ctrl.index, k, refresh, nominal_arm, ctrl.consts, ctrl.state, q_law, qd_law, path, theta_c,
                       period_s, u)
        if code != OK:
            return k + 1, k, code, k
        out.tau[k] = u
        if out.log_state:
            out.state_log[k] = ctrl.state
        for i in range(n):
            if not np.isfinite(u[i]) or abs(u[i]) > sim.torque_limit_nm:
                return k + 1, k + 1, FAIL_TORQUE, k

        # Integrate from kT to (k+1)T: torque U(j) acts from jT + delay on, i.e. from sub-step
        # j * n_sub + delay_sub plus delay_frac_s into it; that sub-step is split at the switch.
        n_sub = sim.n_sub
        i0 = k * n_sub
        i = i0
        for c in range(n):
            out.u_id[k, c] = 0.0 if sim.id_applied else u[c]
        while i < i0 + n_sub:
            j = (i - sim.delay_sub) // n_sub
            start = j * n_sub + sim.delay_sub
            if i == start and sim.delay_frac_s > 0.0:
                # The switch sub-step: delay_frac_s under the torque before, the rest under U(j).
                q, qd = _hold_step(plant_arm, q, qd, out.tau, sim.hold, j - 1, sim.delay_frac_s, 1,
                                   out.u_id[k], sim.delay_frac_s / period_s, sim.id_applied)
                q, qd = _hold_step(plant_arm, q, qd, out.tau, sim.hold, j, sim.h_s - sim.delay_frac_s, 1,
                                   out.u_id[k], (sim.h_s - sim.delay_frac_s) / period_s, sim.id_applied)
                i += 1
                continue
            switch = (j + 1) * n_sub + sim.delay_sub
            steps = min(switch, i0 + n_sub) - i
            q, qd = _hold_step(plant_arm, q, qd, out.tau, sim.hold, j, sim.h_s, steps, out.u_id[k], steps / n_sub,
                               sim.id_applied)
            i += steps
        out.q_log[k + 1] = q
        out.qd_log[k + 1] = qd
        for i in range(n):
            if not (np.isfinite(q[i]) and np.isfinite(qd[i])):
                return k + 1, k + 1, FAIL_STATE, k + 1
        for i in range(n):
            if abs(path.q[k + 1, i] - q[i]) > sim.error_limit_rad:
                return k + 2, k + 1, FAIL_ERROR, k + 1
    return n_samples + 1, n_samples, OK, -1
