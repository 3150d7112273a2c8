"""The closed loop: plant + controller sampled every T, with a :class:`~archsim.loop.timing.Timing` injected.

Per sample k (t = kT):

1. measure q(k), y(k) = q'(k) (encoder noise, if any, on q; the velocity is
   then the true one plus the difference of successive position errors over T);
2. the identifier updates (every M samples), steps 1-2 on the state N' samples
   old, steps 6-7 on the newest (Sect. 5.3.2; :mod:`archsim.loop.timing`);
3. the controller computes U(k) from Theta(k-N) (model terms refreshed every
   ``model_every`` samples, the servo term every sample);
4. U(k) is applied from kT + delay (rounded to the RK4 sub-step); until then
   the previous torque holds.  Before t = 0 the arm is held at rest by the
   nominal gravity torque.

A run that diverges (|e| > 1 rad, non-finite state, |U| > 1e5 N m, an
identifier covariance that loses positive definiteness or blows up, non-finite
identified parameters, a singular A') stops there and is a result:
``verdict = fails`` with ``diverged_at_s`` and ``failure`` (docs/verdicts.md).

Two engines run these steps (``LoopConfig.engine``): ``numba`` (default), the
whole run in one compiled call (:mod:`archsim.loop.kernel`), and ``python``,
the per-sample loop :func:`_loop_reference`, which is the specification
(``tests/test_loop_kernel.py`` holds them equal; the ``pinocchio`` plant
always runs the Python loop).  Both start from the same set-up (:func:`_setup`),
encoder noise included: it is drawn before the loop, one (K+1, n) array.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache

import numpy as np
import pinocchio as pin

from archsim.algorithms.actc import critically_damped_gains, gauss_solve, model_terms, nominal_theta, servo_term
from archsim.algorithms.baselines import pid_gains, pid_torque
from archsim.algorithms.regressor import n_params, regressor
from archsim import __version__
from archsim.dynamics import fastdyn
from archsim.loop import kernel as loop_kernel
from archsim.errors import ConfigError
from archsim.loop.identifiers import IDENTIFIERS, make_identifier
from archsim.loop.metrics import THRESHOLDS, error_metrics, lag_gain_bound, verdict
from archsim.dynamics.plant import BACKENDS, Plant
from archsim.dynamics.robot import build_model, load_robot
from archsim.loop.timing import Timing
from archsim.dynamics.trajectory import load_move, move_at_speed, peak_tool_speed_m_s

CONTROLLERS = ("actc", "ct", "pid", "pid-gravity")
#: What U(k-1) in the identifier's regressor means: the torque that actually acted
#: over sample interval k-1 (its time average, which differs from the computed one
#: under a control delay), or the torque computed at sample k-1.
ID_INPUTS = ("applied", "computed")
ENGINES = ("numba", "python")


@dataclass(frozen=True)
class LoopConfig:
    """Everything one closed-loop run depends on (defaults and reasons: docs/parameters.md)."""

    robot: str = "puma600"
    trajectory: str = "thesis"
    speed_m_s: float | None = None
    controller: str = "actc"
    identifier: str = "kalman"
    timing: Timing = field(default_factory=Timing)
    payload_kg: float = 0.0
    model_scale: float = 1.0
    friction_nms_rad: float = 0.0
    noise_rad: float = 0.0
    seed: int = 0
    omega_rad_s: float = 10.0
    substep_s: float = 0.002
    plant: str = "numba"
    engine: str = "numba"
    thesis_alpha: float = 4e-8
    thesis_lambda: float = 1.0
    kalman_q_factor: float = 100.0
    kalman_r_factor: float = 1.0
    id_input: str = "applied"
    rated_payload_kg: float = 5.0

    def validate(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ConfigError("--controller", self.controller, "one of " + ", ".join(CONTROLLERS))
        if self.identifier not in IDENTIFIERS:
            raise ConfigError("--identifier", self.identifier, "one of " + ", ".join(IDENTIFIERS))
        if self.plant not in BACKENDS:
            raise ConfigError("--plant", self.plant, "one of " + ", ".join(BACKENDS))
        if self.id_input not in ID_INPUTS:
            raise ConfigError("--id-input", self.id_input, "one of " + ", ".join(ID_INPUTS))
        if self.engine not in ENGINES:
            raise ConfigError("--engine", self.engine, "one of " + ", ".join(ENGINES))
        numbers = (
            ("--payload-kg", self.payload_kg, lambda v: v >= 0, "a mass >= 0 kg"),
            ("--model-scale", self.model_scale, lambda v: v > 0, "a factor > 0"),
            ("--friction", self.friction_nms_rad, lambda v: v >= 0, "a coefficient >= 0 N m s/rad"),
            ("--noise-rad", self.noise_rad, lambda v: v >= 0, "a standard deviation >= 0 rad"),
            ("--omega", self.omega_rad_s, lambda v: v > 0, "a bandwidth > 0 rad/s"),
            ("--substep-s", self.substep_s, lambda v: v > 0, "an RK4 step > 0 s"),
            ("--alpha", self.thesis_alpha, lambda v: v > 0, "P(0) scale > 0"),
            ("--lambda", self.thesis_lambda, lambda v: 0 < v <= 1, "a forgetting factor in (0, 1]"),
            ("--q-factor", self.kalman_q_factor, lambda v: v >= 0, "a factor >= 0"),
            ("--r-factor", self.kalman_r_factor, lambda v: v > 0, "a factor > 0"),
            ("rated_payload_kg", self.rated_payload_kg, lambda v: v >= 0, "a mass >= 0 kg"),
        )
        for key, value, ok, allowed in numbers:
            # A bool or a string is a wrong type, not a number to compare (no TypeError from the API).
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or not ok(value):
                raise ConfigError(key, value, allowed)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError("--seed", self.seed, "an integer >= 0")
        if self.speed_m_s is not None and (isinstance(self.speed_m_s, bool) or not isinstance(self.speed_m_s, (int, float))
                                           or not np.isfinite(self.speed_m_s) or not self.speed_m_s > 0):
            raise ConfigError("--speed", self.speed_m_s, "a peak tool speed > 0 m/s")
        for key, value in (("--robot", self.robot), ("--trajectory", self.trajectory)):
            if not isinstance(value, str) or not value:
                raise ConfigError(key, value, "a shipped name or a .toml file")
        if not isinstance(self.timing, Timing):
            raise ConfigError("timing", self.timing, "an archsim.loop.timing.Timing")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["timing"] = self.timing.to_dict()
        return d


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
            "gain_median": float(np.median(finite_gain)) if finite_gain.size else None,
            "gain_max": float(np.max(finite_gain)) if finite_gain.size else None,
            "gain_bound": float(lag_gain_bound(n_lag)),
            "controller": cfg.controller,
            "identifier": cfg.identifier if cfg.controller == "actc" else None,
            "robot": cfg.robot,
            "seed": cfg.seed,
            "wall_s": self.wall_s,
            "archsim_version": __version__,
            "config": cfg.to_dict(),
        }


@dataclass(frozen=True)
class Context:
    """What a run's robot, trajectory and speed fix, shared (read-only) by every run with them."""

    spec: object
    move: object
    speed_m_s: float
    t_s: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray


#: Most samples one run may have (docs/validation.md): 320 s at the thesis's 16 ms; a
#: slower speed or a shorter period than that allows is a ConfigError, not an hour-long run.
MAX_SAMPLES = 20_000


@lru_cache(maxsize=64)
def context(robot: str, trajectory: str, speed_m_s: float | None, period_s: float) -> Context:
    """Robot, move at the speed, and the commanded path at the sample instants (cached).

    Raises ConfigError for a speed the trajectory cannot reach, a period longer
    than the move's acceleration ramp, or a run of more than :data:`MAX_SAMPLES`
    samples (docs/validation.md).
    """
    spec = load_robot(robot)
    move = load_move(trajectory, spec)
    if period_s > move.t_accel_s:
        raise ConfigError("--period-s", period_s, f"a period <= the trajectory's t_accel_s = {move.t_accel_s:g} s "
                          "(at least one sample per acceleration ramp)")
    longest_s = MAX_SAMPLES * period_s
    if move.duration_s > longest_s:  # even the file's own speed is too long a run at this period
        raise ConfigError("--period-s", period_s, f"a period >= {move.duration_s / MAX_SAMPLES:.3g} s "
                          f"(the {move.duration_s:.4g} s run would take more than {MAX_SAMPLES} samples)")
    if speed_m_s is None:
        speed = peak_tool_speed_m_s(move, spec)
    else:
        move, _ = move_at_speed(move, spec, speed_m_s, max_duration_s=longest_s)
        speed = float(speed_m_s)
    n_samples = int(np.ceil(move.duration_s / period_s - 1e-9))
    if n_samples > MAX_SAMPLES:
        raise ConfigError("--speed", speed_m_s, f"a faster speed (this one needs a {move.duration_s:.4g} s run, "
                          f"{n_samples} samples at {period_s:g} s: more than {MAX_SAMPLES})")
    t = np.arange(n_samples + 1) * period_s
    q, qd, qdd = move.sample(t)
    return Context(spec, move, speed, t, q, qd, qdd)


def simulate(cfg: LoopConfig, record_theta: bool = False) -> RunResult:
    """Run one closed loop (module docstring) and return its :class:`RunResult`.

    Python builds the run (:func:`_setup`), one of two engines runs the
    samples (``cfg.engine``: the compiled :func:`archsim.loop.kernel.run_loop`,
    or the reference :func:`_loop_reference`; the ``pinocchio`` plant always
    uses the reference), and Python assembles the result.  ``record_theta``
    keeps the identifier's newest Theta (per-T units) of every sample in
    ``RunResult.theta`` and runs the reference engine (ACTC only).
    """
    cfg.validate()
    wall0 = time.perf_counter()
    run = _setup(cfg)
    theta_log: list | None = [] if record_theta and cfg.controller == "actc" else None
    if theta_log is not None or cfg.engine == "python" or cfg.plant == "pinocchio":
        out = _loop_reference(run, theta_log)
    else:
        out = _loop_numba(run)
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
        theta=None if theta_log is None else np.array(theta_log),
    )
    result.wall_s = time.perf_counter() - wall0
    return result


@dataclass
class _Run:
    """What both engines start from, built in Python once per run."""

    cfg: LoopConfig
    ctx: Context
    plant: Plant
    nominal: object        # pin.Model of the controller (mass_scale, no payload, no friction)
    n_sub: int             # RK4 sub-steps per sample
    h_s: float             # RK4 sub-step
    delay_sub: int         # control delay in sub-steps
    noise: np.ndarray | None  # (K+1, n) encoder noise: row 0 before t = 0, row k+1 at sample k
    hold: np.ndarray       # nominal gravity torque at q_0, held before the first torque acts
    k1: np.ndarray
    k2: np.ndarray
    pid: tuple | None      # (Kp, Kd, Ki)
    unit: int              # the identifier's model is discretised at unit * T
    ident: object          # from archsim.loop.identifiers.make_identifier (actc only)
    state0: tuple          # its initial state
    p_limit: float         # largest trace of its covariance (docs/verdicts.md); inf without one


@dataclass
class _LoopOutput:
    q_log: np.ndarray      # (K+1, n)
    qd_log: np.ndarray
    tau: np.ndarray        # (K, n)
    gain: np.ndarray       # (K,)
    n_states: int          # rows of q_log that hold data
    n_tau: int             # rows of tau and gain that hold data
    stop: int              # sample index of diverged_at_s, -1 if the run completed
    failure: str


def _setup(cfg: LoopConfig) -> _Run:
    timing = cfg.timing
    period = timing.period_s
    ctx = context(cfg.robot, cfg.trajectory, cfg.speed_m_s, period)
    spec = ctx.spec
    n = spec.n
    n_samples = len(ctx.t_s) - 1
    if timing.lag_samples >= n_samples:
        raise ConfigError("--lag", timing.lag_samples, f"a lag shorter than the run ({n_samples} samples)")
    plant = Plant(spec, cfg.payload_kg, cfg.friction_nms_rad, cfg.plant)
    nominal = build_model(spec, mass_scale=cfg.model_scale)
    ndata = nominal.createData()
    # The RK4 step is T / n_sub, the largest such step not above substep_s (T itself when T is shorter).
    n_sub = max(1, int(math.ceil(period / cfg.substep_s - 1e-9)))
    h = period / n_sub
    # Nearest sub-step, halves up (Python's round() would send 0.005 s to 4 ms and 0.003 s to 4 ms alike).
    delay_sub = int(math.floor(timing.control_delay_s / h + 0.5 + 1e-9))
    # A delay beyond the run (a too slow architecture: the torque never arrives) acts like one just
    # beyond it; capped so that it fits the kernel's int64 (--delay-s 1e300 is a result, not an overflow).
    delay_sub = min(delay_sub, (n_samples + 1) * n_sub)
    # All of a run's random numbers, drawn before the loop so both engines consume the generator alike.
    rng = np.random.default_rng(cfg.seed)
    # Row 0 is the reading before t = 0, row k+1 that of sample k.
    noise = rng.normal(0.0, cfg.noise_rad, (n_samples + 1, n)) if cfg.noise_rad > 0 else None

    q0 = ctx.q_des[0]
    hold = pin.computeGeneralizedGravity(nominal, ndata, q0).copy()
    k1, k2 = critically_damped_gains(n, cfg.omega_rad_s)
    pid = None
    if cfg.controller in ("pid", "pid-gravity"):
        pid = pid_gains(np.diag(pin.crba(nominal, ndata, q0)), cfg.omega_rad_s)
    period_mode = timing.id_mode == "period" and timing.id_every > 1
    unit = timing.id_every if period_mode else 1
    ident, state0 = None, ()
    if cfg.controller == "actc":
        theta0 = nominal_theta(nominal, ndata, q0, period)
        ident = make_identifier(cfg, ctx, unit)
        state0 = ident.initial_state(_to_unit(theta0, n, unit))
    p_limit = math.inf
    if cfg.controller == "actc" and cfg.identifier != "frozen":
        p0 = state0[1] if state0[1].ndim == 3 else state0[1][None]
        q_trace = float(np.sum(ident.settings.q_diag)) if cfg.identifier == "kalman" else 0.0
        p_limit = THRESHOLDS.covariance_growth * (loop_kernel.covariance_trace(p0) + q_trace)
    return _Run(cfg, ctx, plant, nominal, n_sub, h, delay_sub, noise, hold, k1, k2, pid, unit, ident, state0, p_limit)


def _loop_reference(run: _Run, theta_log: list | None = None) -> _LoopOutput:
    """The per-sample loop in Python: the specification the compiled loop is tested against."""
    cfg, ctx, plant = run.cfg, run.ctx, run.plant
    timing = cfg.timing
    period = timing.period_s
    n = ctx.spec.n
    n_samples = len(ctx.t_s) - 1
    nominal = run.nominal
    ndata = nominal.createData()
    n_sub, h, delay_sub, hold = run.n_sub, run.h_s, run.delay_sub, run.hold
    k1, k2 = run.k1, run.k2

    q = ctx.q_des[0].copy()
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
    ident = run.ident
    hist: list = [run.state0] if cfg.controller == "actc" else []
    a_mat = np.zeros((n, n))
    b_vec = np.zeros(n)
    yc_work = np.zeros(n * (n + 1) // 2)
    servo = np.zeros(n)
    gauss_work = np.zeros((n, n + 1))
    psi = np.zeros(n_params(n))
    kp, kd, ki = run.pid if run.pid is not None else (None, None, None)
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
                state, g, ok, why = ident.update(hist[k - 1], lag_state, psi, qdm)
                gain[k] = g
                code = loop_kernel.OK
                if cfg.identifier != "frozen":
                    cov = state[1] if state[1].ndim == 3 else state[1][None]
                    code = loop_kernel.identifier_code(ok, g, state[0], cov, run.p_limit)
                if code != loop_kernel.OK:
                    stop, n_states, n_tau = k, k + 1, k
                    failure = why if code == loop_kernel.FAIL_COVARIANCE else FAILURES[code]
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
                stop, failure, n_states, n_tau = k, FAILURES[loop_kernel.FAIL_SINGULAR], k + 1, k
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
            stop, failure, n_states, n_tau = k, FAILURES[loop_kernel.FAIL_TORQUE], k + 1, k + 1
            break

        # Integrate from kT to (k+1)T: torque U(j) acts from sub-step j * n_sub + delay_sub on.
        i0 = k * n_sub
        i = i0
        u_id[k] = 0.0 if cfg.id_input == "applied" else u
        while i < i0 + n_sub:
            j = (i - delay_sub) // n_sub
            switch = (j + 1) * n_sub + delay_sub
            steps = min(switch, i0 + n_sub) - i
            applied = tau[j] if j >= 0 else hold
            q, qd = plant.advance(q, qd, applied, h, steps)
            if cfg.id_input == "applied":
                u_id[k] += applied * (steps / n_sub)
            i += steps
        q_log[k + 1], qd_log[k + 1] = q, qd
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            stop, failure, n_states, n_tau = k + 1, FAILURES[loop_kernel.FAIL_STATE], k + 1, k + 1
            break
        if np.max(np.abs(ctx.q_des[k + 1] - q)) > THRESHOLDS.divergence_error_rad:
            stop, failure, n_states, n_tau = k + 1, FAILURES[loop_kernel.FAIL_ERROR], k + 2, k + 1
            break
    return _LoopOutput(q_log, qd_log, tau, gain, n_states, n_tau, stop, failure)


_CONTROLLER_CODES = {
    "actc": loop_kernel.CTRL_ACTC,
    "ct": loop_kernel.CTRL_CT,
    "pid": loop_kernel.CTRL_PID,
    "pid-gravity": loop_kernel.CTRL_PID_GRAVITY,
}
_IDENTIFIER_CODES = {"frozen": loop_kernel.ID_FROZEN, "thesis": loop_kernel.ID_THESIS, "kalman": loop_kernel.ID_KALMAN}


@lru_cache(maxsize=64)
def _nominal_arm(robot: str, model_scale: float) -> fastdyn.Arm:
    """The controller's nominal model for the kernels (as ``build_model(spec, mass_scale=...)``)."""
    return fastdyn.pack(load_robot(robot), 0.0, model_scale, None)


def _loop_numba(run: _Run) -> _LoopOutput:
    """The same loop as :func:`_loop_reference`, in one call of :func:`archsim.loop.kernel.run_loop`."""
    cfg, ctx = run.cfg, run.ctx
    timing = cfg.timing
    n = ctx.spec.n
    n_samples = len(ctx.t_s) - 1
    lags = np.asarray(timing.lag_per_sample or (timing.lag_samples,), dtype=np.int64)
    ring = max(int(lags.max()), timing.lag_samples, 1) + 2
    kind = _IDENTIFIER_CODES[cfg.identifier] if cfg.controller == "actc" else loop_kernel.ID_FROZEN
    m = n_params(n) - n
    phi_scale, q_diag, r_var, lam = np.ones(m), np.zeros((n, m)), np.ones(n), 1.0
    if cfg.controller != "actc":
        th_hist, p_hist = np.zeros((1, 1, 1)), np.zeros((1, 1, 1, 1))
    else:
        theta0 = run.state0[0]
        th_hist = np.empty((ring,) + theta0.shape)
        th_hist[0] = theta0
        if kind == loop_kernel.ID_THESIS:
            p_hist = np.empty((ring, 1) + run.state0[1].shape)
            p_hist[0, 0] = run.state0[1]
            lam = float(run.ident.lam)
        elif kind == loop_kernel.ID_KALMAN:
            p_hist = np.empty((ring,) + run.state0[1].shape)
            p_hist[0] = run.state0[1]
            settings = run.ident.settings
            phi_scale = run.ident._phi_scale()  # the identifier's own scaling, so both engines use the same numbers
            q_diag, r_var = np.ascontiguousarray(settings.q_diag, dtype=float), np.ascontiguousarray(settings.r_var, dtype=float)
        else:
            p_hist = np.zeros((ring, 1, 1, 1))
    kp, kd, ki = run.pid if run.pid is not None else (np.zeros(n), np.zeros(n), np.zeros(n))
    noise = run.noise if run.noise is not None else np.zeros((1, n))

    q_log = np.zeros((n_samples + 1, n))
    qd_log = np.zeros((n_samples + 1, n))
    tau = np.zeros((n_samples, n))
    gain = np.full(n_samples, np.nan)
    n_states, n_tau, code, stop = loop_kernel.run_loop(
        run.plant.arm, _nominal_arm(cfg.robot, float(cfg.model_scale)),
        _CONTROLLER_CODES[cfg.controller], kind,
        ctx.q_des, ctx.qd_des, ctx.qdd_des, noise, run.noise is not None, run.hold,
        float(timing.period_s), float(run.h_s), run.n_sub, run.delay_sub,
        run.k1, run.k2, kp, kd, ki,
        th_hist, p_hist, lags, timing.id_every, run.unit, timing.model_every,
        lam, phi_scale, q_diag, r_var,
        float(THRESHOLDS.divergence_torque_nm), float(THRESHOLDS.divergence_error_rad), float(run.p_limit),
        q_log, qd_log, tau, gain, np.zeros_like(tau), cfg.id_input == "applied",
    )
    if code == loop_kernel.FAIL_COVARIANCE:
        failure = _COVARIANCE_FAILURES[cfg.identifier]
    else:
        failure = FAILURES[code]
    return _LoopOutput(q_log, qd_log, tau, gain, n_states, n_tau, stop, failure)


#: Why a run stopped, by the kernel's code (the identifiers' own reasons for a lost covariance).
FAILURES = {
    loop_kernel.OK: "",
    loop_kernel.FAIL_SINGULAR: "singular A' in the control solve",
    loop_kernel.FAIL_TORQUE: f"torque beyond {THRESHOLDS.divergence_torque_nm:.0e} N m".replace("e+0", "e"),
    loop_kernel.FAIL_STATE: "non-finite plant state",
    loop_kernel.FAIL_ERROR: f"tracking error beyond {THRESHOLDS.divergence_error_rad:g} rad",
    loop_kernel.FAIL_ID_NONFINITE: "identifier diverged (non-finite Theta or P)",
    loop_kernel.FAIL_BLOWUP: f"identifier covariance blew up (trace P beyond {THRESHOLDS.covariance_growth:.0e}"
                             " x trace P(0) + trace Q)".replace("e+", "e"),
}
_COVARIANCE_FAILURES = {
    "thesis": "RLS covariance lost positive definiteness (TEMP <= 0)",  # archsim.algorithms.rls.ThesisRLS.update
    "kalman": "Kalman covariance lost positive definiteness",  # archsim.algorithms.kalman.KalmanIdentifier.update
}


def _to_unit(theta: np.ndarray, n: int, unit: int) -> np.ndarray:
    """Per-T Theta -> the identifier's model discretised at unit * T (non-identity rows times unit)."""
    if unit == 1:
        return theta
    out = theta.copy()
    out[n:] *= unit
    return out


def _from_unit(theta: np.ndarray, n: int, unit: int) -> np.ndarray:
    if unit == 1:
        return theta
    out = theta.copy()
    out[n:] /= unit
    return out


def with_timing(cfg: LoopConfig, timing: Timing) -> LoopConfig:
    return replace(cfg, timing=timing)
