"""The closed loop: plant + controller sampled every T, with a :class:`~archsim.loop.timing.Timing` injected.

Per sample k (t = kT):

1. measure q(k), y(k) = q'(k) (encoder noise, if any, on q; the velocity is
   then the true one plus the difference of successive position errors over T); with
   ``--velocity-estimator kalman`` the law reads a filter's estimate of (q, q') instead
   (:mod:`archsim.algorithms.estimator`), the identifier still y;
2. the identifier updates (every M samples), steps 1-2 on the state N' samples
   old, steps 6-7 on the newest (Sect. 5.3.2; :mod:`archsim.loop.timing`);
3. the controller computes U(k) from Theta(k-N) (model terms refreshed every
   ``model_every`` samples from the measured state ``model_age`` samples old,
   the servo term every sample on the newest);
4. U(k) is applied from kT + delay exactly (the RK4 sub-step it falls in is split there); until then
   the previous torque holds.  Before t = 0 the arm is held at rest by the
   nominal gravity torque.

A run that diverges (|e| > 1 rad, non-finite state, |U| > 1e5 N m, an
identifier covariance that loses positive definiteness or blows up, non-finite
identified parameters, a singular A') stops there and is a result:
``verdict = fails`` with ``diverged_at_s`` and ``failure`` (docs/verdicts.md).

Python builds the run (:func:`setup`: plant, nominal model, the identifier's
and controller's packed state, encoder noise drawn before the loop); the
samples run in one compiled call (:mod:`archsim.loop.kernel`, compiled with the
registered plug-ins by :mod:`archsim.loop.build`); Python assembles the
:class:`RunResult`.  ``tests/oracle_loop.py`` is the same loop in plain Python,
the specification the kernel is held equal to.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from archsim import cache
from archsim.version import __version__
from archsim.algorithms.actc import nominal_theta
from archsim.algorithms.dims import n_params
from archsim.dynamics import fastdyn, integrate
from archsim.dynamics.robot import ROBOT_DIR, build_model, check_mass_matrix, file_digest, load_robot
from archsim.dynamics.trajectory import TRAJ_DIR, load_move, move_at_speed, peak_tool_speed_m_s
from archsim.errors import ConfigError
from archsim.loop import build, kernel, registry, watch
from archsim.loop.config import MAX_SUBSTEPS, LoopConfig
from archsim.loop.ensemble import MEMBER_KEY, start_state
from archsim.loop.metrics import THRESHOLDS, error_metrics, lag_gain_bound, verdict
from archsim.loop.timing import Timing
from archsim.contract import Path

@dataclass
class RunResult:
    """One closed-loop run: the resolved config, the time series and the metrics."""

    config: LoopConfig
    t_s: np.ndarray          # (K+1,) sample instants
    q_rad: np.ndarray        # (K+1, n) true joint positions at the sample instants
    qd_rad_s: np.ndarray     # (K+1, n)
    q_des_rad: np.ndarray    # (K+1, n)
    tau_nm: np.ndarray       # (K, n) computed torque of each sample
    gain: np.ndarray         # (K,) identifier's per-sample gain g (nan where no update)
    speed_m_s: float
    diverged_at_s: float | None
    failure: str
    wall_s: float
    theta: np.ndarray | None = None  # (K', p, n) newest identified Theta per sample, if recorded
    stopped_by: str | None = None    # "identifier" (its update failed) or "loop" (diverged); None: completed
    ctrl_state: np.ndarray | None = None  # (K', s) the controller's state after each sample's law, if recorded

    @property
    def error_rad(self) -> np.ndarray:
        return self.q_des_rad - self.q_rad

    def summary(self) -> dict:
        """The run as one flat, JSON-ready dict (also a pandas row)."""
        m = error_metrics(self.error_rad, self.tau_nm)
        cfg = self.config
        finite_gain = self.gain[np.isfinite(self.gain)]
        n_lag = cfg.timing.lag_samples
        return {
            "verdict": verdict(m["max_abs_error_rad"], self.diverged_at_s is not None),
            **m,
            "lag_samples": n_lag,
            "speed_m_s": self.speed_m_s,
            "duration_s": float(self.t_s[-1]) if len(self.t_s) else 0.0,
            "diverged_at_s": self.diverged_at_s,
            "failure": self.failure or None,
            "stopped_by": self.stopped_by,
            "gain_median": float(np.median(finite_gain)) if finite_gain.size else None,
            "gain_max": float(np.max(finite_gain)) if finite_gain.size else None,
            "gain_bound": float(lag_gain_bound(n_lag)),
            "controller": cfg.controller,
            "identifier": cfg.identifier if registry.controller(cfg.controller).uses_identifier else None,
            "robot": cfg.robot,
            "seed": cfg.seed,
            "wall_s": self.wall_s,
            "archsim_version": __version__,
            "config": cfg.to_dict(),
        }


@dataclass(frozen=True)
class Context:
    """What a run's robot, trajectory and speed fix, shared (read-only) by every run with them."""

    key: tuple             # (robot, trajectory, speed asked, period): what it was made from
    spec: object
    move: object
    speed_m_s: float
    t_s: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray

    @property
    def period_s(self) -> float:
        return self.key[3]

    def nominal_run(self, omega_rad_s: float, substep_s: float):
        """The nominal closed loop along this path, through the loop itself: (q, qd, tau) per sample.

        Computed torque with the exact model on the nominal arm (no payload, friction, noise, delay or
        lag; servo bandwidth ``omega_rad_s``, RK4 step ``substep_s``), what the identifiers' settings rules
        take their residual from (:mod:`archsim.algorithms.kalman_rule`).  A plug-in's set-up reaches it
        through its ``ctx``, so no plug-in re-implements a closed loop.  It stops where the loop stops a
        run (docs/verdicts.md); then fewer samples enter the residual.
        """
        robot, trajectory, speed_m_s, period_s, _ = self.key
        out = simulate(LoopConfig(robot=robot, trajectory=trajectory, speed_m_s=speed_m_s, controller="ct",
                                  timing=Timing(period_s=period_s), omega_rad_s=omega_rad_s, substep_s=substep_s))
        return out.q_rad, out.qd_rad_s, out.tau_nm


#: Most samples one run may have (docs/validation.md): 320 s at the thesis's 16 ms; a
#: slower speed or a shorter period than that allows is a ConfigError, not an hour-long run.
MAX_RUN_SAMPLES = 20_000


def inputs_digest(robot: str, trajectory: str) -> tuple:
    """What the robot's and the trajectory's files hold (:func:`archsim.dynamics.robot.file_digest`)."""
    return file_digest(robot, ROBOT_DIR), file_digest(trajectory, TRAJ_DIR)


def context(robot: str, trajectory: str, speed_m_s: float | None, period_s: float) -> Context:
    """Robot, move at the speed, and the commanded path at the sample instants (cached by the files' content).

    Raises ConfigError for a speed the trajectory cannot reach, a period longer
    than the move's acceleration ramp, or a run of more than :data:`MAX_RUN_SAMPLES`
    samples (docs/validation.md).
    """
    return _context(robot, trajectory, speed_m_s, period_s, inputs_digest(robot, trajectory))


@cache.memo(maxsize=64)
def _context(robot: str, trajectory: str, speed_m_s: float | None, period_s: float, digest: tuple) -> Context:
    spec = load_robot(robot)
    move = load_move(trajectory, spec)
    if period_s > move.t_accel_s:
        raise ConfigError("--period-s", period_s, f"a period <= the trajectory's t_accel_s = {move.t_accel_s:g} s "
                          "(at least one sample per acceleration ramp)")
    longest_s = MAX_RUN_SAMPLES * period_s
    if move.duration_s > longest_s:  # even the file's own speed is too long a run at this period
        raise ConfigError("--period-s", period_s, f"a period >= {move.duration_s / MAX_RUN_SAMPLES:.3g} s "
                          f"(the {move.duration_s:.4g} s run would take more than {MAX_RUN_SAMPLES} samples)")
    if speed_m_s is None:
        speed = peak_tool_speed_m_s(move, spec)
    else:
        move, _ = move_at_speed(move, spec, speed_m_s, max_duration_s=longest_s)
        speed = float(speed_m_s)
    n_samples = int(np.ceil(move.duration_s / period_s - 1e-9))
    if n_samples > MAX_RUN_SAMPLES:
        raise ConfigError("--speed", speed_m_s, f"a faster speed (this one needs a {move.duration_s:.4g} s run, "
                          f"{n_samples} samples at {period_s:g} s: more than {MAX_RUN_SAMPLES})")
    t = np.arange(n_samples + 1) * period_s
    q, qd, qdd = move.sample(t)
    # Forward dynamics must be defined along the path, not only at the mid-range pose load_robot checks.
    check_mass_matrix(spec, robot if robot.lower().endswith((".toml", ".urdf")) else None, q)
    return Context((robot, trajectory, speed_m_s, period_s, digest), spec, move, speed, t, q, qd, qdd)


def simulate(cfg: LoopConfig, record_theta: bool = False, progress=None, record_state: bool = False) -> RunResult:
    """Run one closed loop (module docstring) and return its :class:`RunResult`.

    ``record_theta`` keeps the identifier's newest Theta (per-T units) of every
    sample in ``RunResult.theta`` (controllers that use an identifier); ``record_state`` keeps the
    controller's state after each sample's law in ``RunResult.ctrl_state`` (a self-tuner's identified model:
    its declaration's ``parameters`` reads it).
    ``progress(done, total)`` is called about every 0.5 s of a long run with the
    samples done (:mod:`archsim.loop.watch`, which also makes Ctrl-C stop the run).
    """
    cfg.validate()
    wall0 = time.perf_counter()
    run = setup(cfg)
    out = _run_compiled(run, record_theta, progress, record_state)
    ctx = run.ctx
    result = RunResult(
        config=cfg,
        t_s=ctx.t_s[: out.n_states],
        q_rad=out.q_log[: out.n_states],
        qd_rad_s=out.qd_log[: out.n_states],
        q_des_rad=ctx.q_des[: out.n_states],
        tau_nm=out.tau[: out.n_tau],
        gain=out.gain[: out.n_tau],
        speed_m_s=ctx.speed_m_s,
        diverged_at_s=None if out.stop < 0 else float(ctx.t_s[out.stop]),
        failure=out.failure,
        wall_s=0.0,
        theta=out.theta,
        stopped_by=out.stopped_by,
        ctrl_state=out.ctrl_state,
    )
    result.wall_s = time.perf_counter() - wall0
    return result


@dataclass
class Run:
    """What the loop starts from, built in Python once per run (also the oracle loop's input)."""

    cfg: LoopConfig
    ctx: Context
    plant_arm: fastdyn.Arm   # the true arm: payload and friction, unknown to the controller
    nominal: object          # pin.Model of the controller (mass_scale, no payload, no friction)
    n_sub: int               # RK4 sub-steps per sample
    h_s: float               # RK4 sub-step
    delay_sub: int           # control delay: whole sub-steps ...
    delay_frac_s: float      # ... and the part of the next one (split_delay)
    noise: np.ndarray | None  # (K+1, n) encoder noise: row 0 before t = 0, row k+1 at sample k
    hold: np.ndarray         # nominal gravity torque at q_0, held before the first torque acts
    q0: np.ndarray           # the arm's q(0): q_des(0), moved by a few ulps for an ensemble member > 0
    samples_per_step: int    # the identifier's model is discretised at samples_per_step * T
    theta0: np.ndarray | None  # Theta(0) of the nominal model in the identifier's model step (if it has one)
    ident: object            # IdentifierSetup (controllers that use an identifier), else None
    ctrl: object             # ControllerSetup
    p_limit: float           # largest trace of the identifier's covariance (docs/verdicts.md); inf without one
    est_gain: np.ndarray | None = None  # (2, n) the velocity estimator's gains; None: difference


@dataclass
class LoopOutput:
    q_log: np.ndarray        # (K+1, n)
    qd_log: np.ndarray
    tau: np.ndarray          # (K, n)
    gain: np.ndarray         # (K,)
    n_states: int            # rows of q_log that hold data
    n_tau: int               # rows of tau and gain that hold data
    stop: int                # sample index of diverged_at_s, -1 if the run completed
    failure: str
    theta: np.ndarray | None = None  # (K', p, n) newest Theta per sample, if recorded
    stopped_by: str | None = None    # RunResult.stopped_by
    ctrl_state: np.ndarray | None = None  # RunResult.ctrl_state


def setup(cfg: LoopConfig) -> Run:
    """Build a run: its context, plant, nominal model, timing in sub-steps, plug-in state, noise."""
    timing = cfg.timing
    period = timing.period_s
    ctx = context(cfg.robot, cfg.trajectory, cfg.speed_m_s, period)
    spec = ctx.spec
    n = spec.n
    n_samples = len(ctx.t_s) - 1
    n_sub = check_run(cfg, ctx)
    digest = ctx.key[-1][0]  # the robot file's content (inputs_digest)
    nominal, hold, theta_t = _nominal_start(cfg.robot, digest, float(cfg.model_scale), tuple(ctx.q_des[0]), period)
    hold = hold.copy()
    plant_arm = _plant_arm(cfg.robot, digest, float(cfg.payload_kg), float(cfg.friction_nms_rad))
    h = period / n_sub
    delay_sub, delay_frac = split_delay(timing.control_delay_s, h, (n_samples + 1) * n_sub)
    # All of a run's random numbers, drawn before the loop.  Row 0 is the reading before t = 0.
    rng = np.random.default_rng(cfg.seed)
    noise = rng.normal(0.0, cfg.noise_rad, (n_samples + 1, n)) if cfg.noise_rad > 0 else None
    period_mode = timing.id_mode == "period" and timing.id_every > 1
    samples_per_step = timing.id_every if period_mode else 1
    controller = registry.controller(cfg.controller)
    ident, p_limit, theta0 = None, math.inf, None
    if controller.uses_identifier:
        theta0 = _to_model_step(theta_t.copy(), n, samples_per_step)
        ident = registry.identifier(cfg.identifier).setup(cfg, ctx, theta0, samples_per_step)
        if ident.q_trace is not None:
            p_limit = THRESHOLDS.covariance_growth * (kernel.covariance_trace(ident.cov0) + ident.q_trace)
    ctrl = controller.setup(cfg, ctx, nominal)
    q0 = start_state(ctx.q_des[0], cfg.get(MEMBER_KEY))
    est_gain = None if cfg.velocity_estimator == "difference" else estimator_gains(ctx, cfg.noise_rad)
    return Run(cfg=cfg, ctx=ctx, plant_arm=plant_arm, nominal=nominal, n_sub=n_sub, h_s=h, delay_sub=delay_sub,
               delay_frac_s=delay_frac, noise=noise, hold=hold, q0=q0, samples_per_step=samples_per_step, theta0=theta0, ident=ident, ctrl=ctrl,
               p_limit=p_limit, est_gain=est_gain)


def estimator_gains(ctx: Context, noise_rad: float) -> np.ndarray:
    """The velocity estimator's gains (2, n) on this context's path (:func:`archsim.algorithms.estimator.gains`)."""
    from archsim.algorithms import estimator  # noqa: PLC0415 - numba, only for a run that uses it

    return estimator.gains(ctx.qdd_des, noise_rad, ctx.period_s)


def check_run(cfg: LoopConfig, ctx: Context) -> int:
    """What the run's length and plant make impossible or meaningless, as a ConfigError (docs/validation.md);
    else its RK4 sub-steps per sample.

    A lag not shorter than the run; a delay given by hand (``timing.source == "by hand"``) not shorter than
    the run (its torque would never act: an architecture's delay that long is a result, what a too slow
    machine does); a plant whose friction needs more than :data:`~archsim.loop.config.MAX_SUBSTEPS` RK4
    steps per sample for stability.
    """
    cfg.check_step()  # also here: a sweep's points are checked by key, not each by validate()
    timing = cfg.timing
    n_samples = len(ctx.t_s) - 1
    at = f" at {cfg.speed_m_s:g} m/s" if cfg.speed_m_s is not None else ""
    if timing.lag_samples >= n_samples:
        raise ConfigError("--lag", timing.lag_samples, f"a lag shorter than the run ({n_samples} samples{at})")
    duration_s = n_samples * timing.period_s
    if timing.source == "by hand" and timing.control_delay_s >= duration_s:
        raise ConfigError("--delay-s", timing.control_delay_s, f"a delay shorter than the run ({duration_s:.4g} s{at}; "
                          "a torque delayed past its end never acts)")
    # The RK4 step is T / n_sub, the largest such step not above substep_s (T itself when T is shorter)
    # and, with friction, stable for its fastest mode (integrate.substeps).
    digest = ctx.key[-1][0]  # the robot file's content (inputs_digest)
    rate = _friction_rate(cfg.robot, digest, float(cfg.payload_kg), float(cfg.friction_nms_rad), ctx.key)
    n_sub = integrate.substeps(timing.period_s, cfg.substep_s, rate)
    if n_sub > MAX_SUBSTEPS:
        raise ConfigError("--friction", cfg.friction_nms_rad, f"a friction RK4 can integrate in at most {MAX_SUBSTEPS} "
                          f"steps per sample (its fastest mode, {rate:.3g}/s, needs {n_sub}: docs/plant.md, The step)")
    return n_sub


def split_delay(delay_s: float, h_s: float, cap_sub: int) -> tuple[int, float]:
    """A control delay as whole RK4 sub-steps and the part of one more: ``delay = sub * h + frac``, 0 <= frac < h.

    The loop splits the sub-step in which the torque switches at ``frac``, so the
    delay is exact (docs/plant.md).  A delay within 1e-10 sub-steps of the grid
    is on it (``frac = 0``: the sub-step is not split, so a delay of k sub-steps
    integrates exactly as the grid does).  A delay beyond the run (a too slow
    architecture: the torque never arrives) acts as one just beyond it, capped at
    ``cap_sub`` sub-steps so that it fits the kernel's int64 (``--delay-s 1e300``
    is a result, not an overflow).
    """
    x = delay_s / h_s
    if x >= cap_sub:
        return cap_sub, 0.0
    nearest = round(x)
    if abs(x - nearest) <= 1e-10 * max(1.0, x):
        return int(nearest), 0.0
    whole = int(math.floor(x))
    return whole, max(0.0, delay_s - whole * h_s)


@cache.memo(maxsize=64)
def _plant_arm(robot: str, digest: str | None, payload_kg: float, friction_nms_rad: float) -> fastdyn.Arm:
    """The true arm for the kernels (payload and friction), cached by the robot file's content.

    Every run with the same robot, payload and friction shares it; the kernels only read it.
    """
    return fastdyn.pack(load_robot(robot), payload_kg, 1.0, friction_nms_rad)


@cache.memo(maxsize=256)
def _friction_rate(robot: str, digest: str | None, payload_kg: float, friction_nms_rad: float, ctx_key: tuple) -> float:
    """:func:`archsim.dynamics.integrate.friction_rate_per_s` of the true arm on the context's commanded path."""
    if friction_nms_rad == 0.0:
        return 0.0
    return integrate.friction_rate_per_s(_plant_arm(robot, digest, payload_kg, friction_nms_rad), _context(*ctx_key).q_des)


@cache.memo(maxsize=64)
def _nominal_start(robot: str, digest: str | None, model_scale: float, q0: tuple, period_s: float):
    """The controller's nominal ``pin.Model``, its gravity torque at q_0 and its per-T Theta(q_0).

    Cached by the robot file's content, the model scale, q_0 and T: what every run of one
    configuration starts from.  The arrays are read-only (a run takes copies); the model is only
    read (each user makes its own ``pin.Data``).  The torque and Theta come from the compiled
    dynamics, not Pinocchio: the same bits on every CPU (docs/plant.md).
    """
    nominal = build_model(load_robot(robot), mass_scale=model_scale)
    arm = _nominal_arm_of(robot, model_scale, digest)
    q0 = np.array(q0)
    hold = fastdyn.bias(arm, q0, np.zeros(q0.shape[0]))
    theta = nominal_theta(arm, q0, period_s)
    hold.flags.writeable = False
    theta.flags.writeable = False
    return nominal, hold, theta


def _nominal_arm(robot: str, model_scale: float) -> fastdyn.Arm:
    """The controller's nominal model for the kernels, cached by the robot file's content."""
    return _nominal_arm_of(robot, model_scale, file_digest(robot, ROBOT_DIR))


@cache.memo(maxsize=64)
def _nominal_arm_of(robot: str, model_scale: float, digest: str | None) -> fastdyn.Arm:
    """The controller's nominal model for the kernels (as ``build_model(spec, mass_scale=...)``)."""
    return fastdyn.pack(load_robot(robot), 0.0, model_scale, None)


def _run_compiled(run: Run, record_theta: bool, progress=None, record_state: bool = False) -> LoopOutput:
    """The samples of ``run`` in one call of the compiled loop (watched: :mod:`archsim.loop.watch`)."""
    cfg, ctx = run.cfg, run.ctx
    timing = cfg.timing
    n = ctx.spec.n
    n_samples = len(ctx.t_s) - 1
    lags = np.asarray(timing.lag_per_sample or (timing.lag_samples,), dtype=np.int64)
    ring = max(int(lags.max()), timing.lag_samples, 1) + 2
    uses_identifier = run.ident is not None
    if uses_identifier:
        s = run.ident
        # Every slot starts as the initial state, so a slot is never uninitialised memory (whatever a
        # plug-in's step leaves unwritten reads the same in every run).
        rows = np.empty((ring,) + s.rows0.shape)
        rows[:] = s.rows0
        cov = np.empty((ring,) + s.cov0.shape)
        cov[:] = s.cov0
        ident = kernel.IdentState(registry.identifier_index(cfg.identifier), rows, cov,
                                  np.ascontiguousarray(s.consts, dtype=float), np.zeros(s.work_size),
                                  float(run.p_limit), True)
    else:
        ident = kernel.IdentState(0, np.zeros((1, 1, 1)), np.zeros((1, 1, 1, 1)), np.zeros(1), np.zeros(1), math.inf,
                                  False)
    ctrl = kernel.CtrlState(registry.controller_index(cfg.controller), np.ascontiguousarray(run.ctrl.consts, dtype=float),
                            np.zeros(run.ctrl.state_size))
    sim = kernel.Sim(
        float(timing.period_s), float(run.h_s), run.n_sub, run.delay_sub, float(run.delay_frac_s), lags,
        timing.id_every, run.samples_per_step, timing.model_every, model_age(cfg),
        float(THRESHOLDS.divergence_torque_nm), float(THRESHOLDS.divergence_error_rad),
        run.noise if run.noise is not None else np.zeros((1, n)), run.noise is not None, run.hold,
        cfg.id_input == "applied", watch.new_flags(), run.q0, cfg.resolved_lag_mode() != "controller",
        int(run.ident.startup_samples) if uses_identifier else 0,
        int(run.est_gain is not None),
        run.est_gain if run.est_gain is not None else np.zeros((2, n)),
    )
    log_theta = record_theta and uses_identifier
    npar = n_params(n)
    out = kernel.Out(np.zeros((n_samples + 1, n)), np.zeros((n_samples + 1, n)), np.zeros((n_samples, n)),
                     np.full(n_samples, np.nan), np.zeros((n_samples, n)),
                     np.zeros((n_samples, npar, n) if log_theta else (1, 1, 1)), log_theta,
                     np.zeros((n_samples, run.ctrl.state_size) if record_state else (1, 1)), record_state)
    path = Path(ctx.q_des, ctx.qd_des, ctx.qdd_des)
    args = (run.plant_arm, _nominal_arm(cfg.robot, float(cfg.model_scale)), path, sim, ident, ctrl, out)
    shown = None if progress is None else (lambda k: progress(k, n_samples))
    n_states, n_tau, code, stop = watch.call(build.kernel().run_loop, args, sim.flags, n_samples * run.n_sub, shown)
    # Theta is logged after the identifier's update of each sample: also in the sample whose control
    # solve then failed (a singular A'), not in one whose update failed.
    theta = out.theta_log[: n_tau + (1 if code == kernel.FAIL_SINGULAR else 0)] if log_theta else None
    ctrl_state = out.state_log[:n_tau].copy() if record_state else None  # the samples whose law succeeded
    return LoopOutput(out.q_log, out.qd_log, out.tau, out.gain, n_states, n_tau, stop, failure_text(code, cfg), theta,
                      stopped_by(code), ctrl_state)


#: Why a run stopped, by the kernel's code (the identifier's own reason for a lost covariance).
FAILURES = {
    kernel.OK: "",
    kernel.FAIL_SINGULAR: "singular A' in the control solve",
    kernel.FAIL_TORQUE: f"torque beyond {THRESHOLDS.divergence_torque_nm:.0e} N m".replace("e+0", "e"),
    kernel.FAIL_STATE: "non-finite plant state",
    kernel.FAIL_ERROR: f"tracking error beyond {THRESHOLDS.divergence_error_rad:g} rad",
    kernel.FAIL_ID_NONFINITE: "identifier diverged (non-finite Theta or P)",
    kernel.FAIL_BLOWUP: f"identifier covariance blew up (trace P beyond {THRESHOLDS.covariance_growth:.0e}"
                        " x trace P(0) + trace Q)".replace("e+", "e"),
}


#: The kernel's codes of an identifier update that failed (not the loop diverging).
IDENTIFIER_CODES = (kernel.FAIL_COVARIANCE, kernel.FAIL_ID_NONFINITE, kernel.FAIL_BLOWUP)


def model_age(cfg: LoopConfig) -> int:
    """The Timing's model age where the controller keeps model terms; 0 where it keeps none (its step,
    PID's integral for one, must then run once a sample)."""
    return cfg.timing.model_age if registry.controller(cfg.controller).refreshes_model else 0


def stopped_by(code: int) -> str | None:
    """What stopped a run: its identifier's update (``"identifier"``), the loop diverging (``"loop"``), or nothing."""
    if code == kernel.OK:
        return None
    return "identifier" if code in IDENTIFIER_CODES else "loop"


def failure_text(code: int, cfg: LoopConfig) -> str:
    if code == kernel.FAIL_COVARIANCE:
        return registry.identifier(cfg.identifier).failure
    if code == kernel.FAIL_SINGULAR:  # the controller's own text, else the ACTC law's
        return registry.controller(cfg.controller).failure or FAILURES[code]
    return FAILURES[code]


def _to_model_step(theta: np.ndarray, n: int, samples_per_step: int) -> np.ndarray:
    """Per-T Theta -> the identifier's model discretised at samples_per_step * T (non-identity rows times it)."""
    if samples_per_step == 1:
        return theta
    out = theta.copy()
    out[n:] *= samples_per_step
    return out
