"""The closed loop in plain Python: the oracle the compiled kernel is held equal to.

This is the per-sample loop of :mod:`archsim.loop.run` written out step by
step on the NumPy-level identifiers (``IdentifierSetup.reference``:
``ThesisRLS``, ``KalmanIdentifier``, ``FrozenIdentifier``), Pinocchio for the
baselines' model terms, and either plant backend (``numba`` = fastdyn RK4,
``pinocchio`` = ``pin.aba`` per RK4 stage).  ACTC and PID runs must equal the
kernel bit for bit; the computed-torque baselines to ~1e-12 (fastdyn's mass
matrix in the kernel, Pinocchio's here).  It lives in tests/ because nothing
in the product needs it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from archsim.algorithms.actc import gauss_solve, model_terms, servo_term
from archsim.algorithms.baselines import pid_torque
from archsim.algorithms.regressor import n_params, regressor
from archsim.dynamics.plant import Plant
from archsim.loop import kernel, registry
from archsim.loop.metrics import THRESHOLDS
from archsim.loop.run import FAILURES, LoopOutput, Run, setup


def run_oracle(cfg, plant_backend: str = "numba", record_theta: bool = False):
    """A RunResult-like object of ``cfg`` run by the oracle loop."""
    from archsim.loop.run import RunResult

    cfg.validate()
    run = setup(cfg)
    out = oracle_loop(run, plant_backend, record_theta)
    ctx = run.ctx
    return RunResult(config=cfg, t_s=ctx.t_s[: out.n_states], q_rad=out.q_log[: out.n_states],
                     qd_rad_s=out.qd_log[: out.n_states], q_des_rad=ctx.q_des[: out.n_states],
                     tau_nm=out.tau[: out.n_tau], gain=out.gain[: out.n_tau], speed_m_s=ctx.speed_m_s,
                     diverged_at_s=None if out.stop < 0 else float(ctx.t_s[out.stop]), failure=out.failure,
                     wall_s=0.0, theta=out.theta)


def oracle_loop(run: Run, plant_backend: str = "numba", record_theta: bool = False) -> LoopOutput:
    """The per-sample loop in plain Python (module docstring)."""
    theta_log = [] if record_theta and run.ident is not None else None
    cfg, ctx = run.cfg, run.ctx
    plant = Plant(ctx.spec, cfg.payload_kg, cfg.friction_nms_rad, plant_backend)
    timing = cfg.timing
    period = timing.period_s
    n = ctx.spec.n
    n_samples = len(ctx.t_s) - 1
    nominal = run.nominal
    ndata = nominal.createData()
    n_sub, h, delay_sub, hold = run.n_sub, run.h_s, run.delay_sub, run.hold
    n_gain = ctx.spec.n
    k1, k2 = run.ctrl.consts[:n_gain], run.ctrl.consts[n_gain:2 * n_gain]

    q = run.q0.copy()
    qd = np.zeros(n)
    q_log = np.zeros((n_samples + 1, n))
    qd_log = np.zeros((n_samples + 1, n))
    tau = np.zeros((n_samples, n))
    u_id = np.zeros((n_samples, n))  # the torque the identifier is told acted over sample interval k
    y_meas = np.zeros((n_samples + 1, n))
    gain = np.full(n_samples, np.nan)
    q_log[0], qd_log[0] = q, qd

    # Controller state.
    m_rate = timing.id_every
    unit = run.unit
    ident = run.ident.reference if run.ident is not None else None
    hist: list = [ident.initial_state(run.theta0)] if ident is not None else []
    a_mat = np.zeros((n, n))
    b_vec = np.zeros(n)
    yc_work = np.zeros(n * (n + 1) // 2)
    servo = np.zeros(n)
    gauss_work = np.zeros((n, n + 1))
    psi = np.zeros(n_params(n))
    kp, kd, ki = (run.ctrl.consts[i * n_gain:(i + 1) * n_gain] for i in range(3)) if cfg.controller.startswith("pid") else (None,) * 3
    e_int = np.zeros(n)
    ct_mass = np.zeros((n, n))
    ct_bias = np.zeros(n)

    noise_prev = run.noise[0] if run.noise is not None else np.zeros(n)
    stop = -1
    failure = ""
    n_states, n_tau = n_samples + 1, n_samples  # rows of q_log and tau that hold data
    for k in range(n_samples):
        if run.noise is not None:
            noise = run.noise[k + 1]
            qm = q + noise
            qdm = qd + (noise - noise_prev) / period
            noise_prev = noise
        else:
            qm, qdm = q, qd
        y_meas[k] = qdm
        e = ctx.q_des[k] - qm
        e_dot = ctx.qd_des[k] - qdm

        if cfg.controller == "actc":
            state = hist[-1]
            if k >= unit and k % m_rate == 0:
                regressor(y_meas[k - unit], u_id[k - unit], psi)
                n_id = max(timing.lag_at(k), 1)
                lag_state = hist[max(k - n_id, 0)]
                state, g, ok, why = ident.update(hist[k - 1], lag_state, psi, qdm, n_id)
                gain[k] = g
                code = kernel.OK
                if cfg.identifier != "frozen":
                    cov = state[1] if state[1].ndim == 3 else state[1][None]
                    code = kernel.identifier_code(ok, g, state[0], cov, run.p_limit)
                if code != kernel.OK:
                    stop, n_states, n_tau = k, k + 1, k
                    failure = why if code == kernel.FAIL_COVARIANCE else FAILURES[code]
                    assert code != kernel.FAIL_COVARIANCE or why == registry.identifier(cfg.identifier).failure
                    break
            if k > 0:
                hist.append(state)
            if theta_log is not None:
                theta_log.append(_from_unit(ident.theta(state), n, unit).copy())
            if k % timing.model_every == 0:
                theta_c = _from_unit(ident.theta(hist[max(k - timing.lag_at(k), 0)]), n, unit)
                model_terms(theta_c, qdm, a_mat, b_vec, yc_work)
            servo_term(qm, qdm, ctx.q_des[k], ctx.qd_des[k], ctx.qdd_des[k], k1, k2, period, servo)
            u = np.zeros(n)
            rel_pivot = gauss_solve(a_mat, servo + b_vec, u, gauss_work)
            if not rel_pivot > 1e-14:
                stop, failure, n_states, n_tau = k, FAILURES[kernel.FAIL_SINGULAR], k + 1, k
                break
        elif cfg.controller == "ct":
            if k % timing.model_every == 0:
                ct_mass = pin.crba(nominal, ndata, qm)
                ct_mass = np.triu(ct_mass) + np.triu(ct_mass, 1).T
                ct_bias = pin.nonLinearEffects(nominal, ndata, qm, qdm).copy()
            u = ct_mass @ (ctx.qdd_des[k] + k1 * e_dot + k2 * e) + ct_bias
        else:
            e_int += e * period
            u = pid_torque(e, e_dot, e_int, kp, kd, ki)
            if cfg.controller == "pid-gravity":
                u = u + pin.computeGeneralizedGravity(nominal, ndata, qm)
        tau[k] = u
        if not np.all(np.isfinite(u)) or np.max(np.abs(u)) > THRESHOLDS.divergence_torque_nm:
            stop, failure, n_states, n_tau = k, FAILURES[kernel.FAIL_TORQUE], k + 1, k + 1
            break

        # Integrate from kT to (k+1)T: torque U(j) acts from jT + delay on; the sub-step in
        # which it switches is split there (delay = delay_sub sub-steps + delay_frac_s).
        i0 = k * n_sub
        i = i0
        u_id[k] = 0.0 if cfg.id_input == "applied" else u
        pieces = []  # (torque index, step, number of steps)
        while i < i0 + n_sub:
            j = (i - delay_sub) // n_sub
            if i == j * n_sub + delay_sub and run.delay_frac_s > 0:
                pieces += [(j - 1, run.delay_frac_s, 1), (j, h - run.delay_frac_s, 1)]
                i += 1
                continue
            steps = min((j + 1) * n_sub + delay_sub, i0 + n_sub) - i
            pieces.append((j, h, steps))
            i += steps
        for j, step_s, steps in pieces:
            applied = tau[j] if j >= 0 else hold
            q, qd = plant.advance(q, qd, applied, step_s, steps)
            if cfg.id_input == "applied":
                u_id[k] += applied * (steps / n_sub if step_s == h else step_s / period)
        q_log[k + 1], qd_log[k + 1] = q, qd
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            stop, failure, n_states, n_tau = k + 1, FAILURES[kernel.FAIL_STATE], k + 1, k + 1
            break
        if np.max(np.abs(ctx.q_des[k + 1] - q)) > THRESHOLDS.divergence_error_rad:
            stop, failure, n_states, n_tau = k + 1, FAILURES[kernel.FAIL_ERROR], k + 2, k + 1
            break
    theta = None if theta_log is None else np.array(theta_log)
    return LoopOutput(q_log, qd_log, tau, gain, n_states, n_tau, stop, failure, theta)




def _from_unit(theta: np.ndarray, n: int, unit: int) -> np.ndarray:
    if unit == 1:
        return theta
    out = theta.copy()
    out[n:] /= unit
    return out
