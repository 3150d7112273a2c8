"""The closed loop in plain Python: the oracle the compiled kernel is held equal to.

This is the per-sample loop of :mod:`archsim.loop.run` written out step by
step on the NumPy-level references the plug-ins' set-ups give: the
identifier's (``IdentifierSetup.reference``: ``KalmanIdentifier``,
``ThesisRLS``, ``FrozenIdentifier``, ``ModelReferenceIdentifier``) and the
controller's law (``ControllerSetup.reference``: ``ActcReference``,
``PredictReference``, ``CtReference``, ``PidReference``; the baselines' model
terms from Pinocchio), and either plant backend (``numba`` = fastdyn RK4,
``pinocchio`` = ``pin.aba`` per RK4 stage).  Nothing here names a plug-in, so
a new one is run by the oracle as it is registered, and a plug-in without a
reference is an error.  A law whose reference says ``bitwise`` must equal the
kernel bit for bit; the others (Pinocchio's model where the kernel has
fastdyn's) to ~1e-12.  It lives in tests/ because nothing in the product needs it.
"""

from __future__ import annotations

import numpy as np

from archsim.algorithms.estimator import estimate_ref
from archsim.algorithms.dims import n_params
from archsim.algorithms.regressor import regressor
from archsim.dynamics.plant import Plant
from archsim.contract import resolve
from archsim.loop import kernel, registry
from archsim.loop.metrics import THRESHOLDS
from archsim.loop.run import FAILURES, LoopOutput, Run, failure_text, model_age, setup
from archsim.loop.timing import refreshes_at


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


def reference_law(run: Run):
    """The controller's NumPy-level law for this run (``ControllerSetup.reference``); an error if it gives none."""
    law = run.ctrl.reference
    assert law is not None, f"controller {run.cfg.controller}: its set-up gives no reference (ControllerSetup)"
    declared = registry.controller(run.cfg.controller).reference
    assert declared is None or isinstance(law, resolve(declared)), \
        f"controller {run.cfg.controller}: its set-up's reference is no {declared} (its declaration's)"
    return law


def bitwise(cfg) -> bool:
    """Whether the oracle's run of ``cfg`` equals the kernel's bit for bit: its law's reference says."""
    return setup(cfg).ctrl.reference.bitwise


def oracle_loop(run: Run, plant_backend: str = "numba", record_theta: bool = False) -> LoopOutput:
    """The per-sample loop in plain Python (module docstring)."""
    theta_log = [] if record_theta and run.ident is not None else None
    cfg, ctx = run.cfg, run.ctx
    plant = Plant(ctx.spec, cfg.payload_kg, cfg.friction_nms_rad, plant_backend)
    timing = cfg.timing
    period = timing.period_s
    n = ctx.spec.n
    n_samples = len(ctx.t_s) - 1
    n_sub, h, delay_sub, hold = run.n_sub, run.h_s, run.delay_sub, run.hold

    q = run.q0.copy()
    qd = np.zeros(n)
    q_log = np.zeros((n_samples + 1, n))
    qd_log = np.zeros((n_samples + 1, n))
    tau = np.zeros((n_samples, n))
    u_id = np.zeros((n_samples, n))  # the torque the identifier is told acted over sample interval k
    y_meas = np.zeros((n_samples + 1, n))
    gain = np.full(n_samples, np.nan)
    q_log[0], qd_log[0] = q, qd

    # Controller state: the identifier's NumPy-level reference and the law's (their set-ups give them).
    m_rate = timing.id_every
    samples_per_step = run.samples_per_step
    uses_identifier = registry.controller(cfg.controller).uses_identifier
    ident = run.ident.reference if uses_identifier else None
    assert not uses_identifier or ident is not None, f"identifier {cfg.identifier}: its set-up gives no reference"
    declared = registry.identifier(cfg.identifier).reference if uses_identifier else None
    assert declared is None or isinstance(ident, resolve(declared)), \
        f"identifier {cfg.identifier}: its set-up's reference is no {declared} (its declaration's)"
    law = reference_law(run)
    hist: list = [ident.initial_state(run.theta0)] if ident is not None else []
    psi = np.zeros(n_params(n))
    theta_c = np.zeros((n_params(n), n))

    measured: list = []  # (qm, qdm) of every sample
    noise_prev = run.noise[0] if run.noise is not None else np.zeros(n)
    est = (np.zeros(n), np.zeros(n))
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
        measured.append((qm.copy(), qdm.copy()))
        q_law, qd_law = qm, qdm
        if run.est_gain is not None:  # the velocity estimator: the law reads its estimate, the identifier y
            q_law, qd_law, est = estimate_ref(k, ctx.q_des[k], ctx.qd_des[k], qm, run.est_gain, period, est)
        age = model_age(cfg)
        refresh = refreshes_at(k, timing.model_every, age)
        e = ctx.q_des[k] - qm
        e_dot = ctx.qd_des[k] - qdm

        if uses_identifier:
            state = hist[-1]
            if k >= samples_per_step and k % m_rate == 0:
                regressor(y_meas[k - samples_per_step], u_id[k - samples_per_step], psi)
                n_id = max(timing.lag_at(k), 1) if cfg.resolved_lag_mode() != "controller" else 1
                lag_state = hist[max(k - n_id, 0)]
                state, g, ok, why = ident.update(hist[k - 1], lag_state, psi, qdm, n_id)
                gain[k] = g
                cov = run.ident.cov0 if len(state) < 2 else state[1] if state[1].ndim == 3 else state[1][None]
                code = kernel.identifier_health(ok, g, state[0], cov, run.p_limit)  # a state without one: the set-up's
                if code != kernel.OK:
                    stop, n_states, n_tau = k, k + 1, k
                    failure = why if code == kernel.FAIL_COVARIANCE else FAILURES[code]
                    assert code != kernel.FAIL_COVARIANCE or why == registry.identifier(cfg.identifier).failure
                    break
            if k > 0:
                hist.append(state)
            if theta_log is not None:
                theta_log.append(_from_model_step(ident.theta(state), n, samples_per_step).copy())
            if refresh and (k == 0 or k >= run.ident.startup_samples):
                theta_c = _from_model_step(ident.theta(hist[max(k - timing.lag_at(k), 0)]), n, samples_per_step)
        if refresh and age > 0 and k >= age:
            # the model terms from the state the model processor had, A samples ago; that torque is not applied
            _, code = law.torque(k, True, *measured[k - age], theta_c)
            refresh = False
            if code != kernel.OK:
                stop, failure, n_states, n_tau = k, failure_text(code, cfg), k + 1, k
                break
        u, code = law.torque(k, refresh, q_law, qd_law, theta_c)
        if code != kernel.OK:
            stop, failure, n_states, n_tau = k, failure_text(code, cfg), k + 1, k
            break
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




def _from_model_step(theta: np.ndarray, n: int, samples_per_step: int) -> np.ndarray:
    if samples_per_step == 1:
        return theta
    out = theta.copy()
    out[n:] /= samples_per_step
    return out
