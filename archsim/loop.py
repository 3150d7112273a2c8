"""The closed loop: plant + controller sampled every T, with a :class:`~archsim.timing.Timing` injected.

Per sample k (t = kT):

1. measure q(k), y(k) = q'(k) (encoder noise, if any, on q; the velocity is
   then the true one plus the difference of successive position errors over T);
2. the identifier updates (every M samples), steps 1-2 on the state N' samples
   old, steps 6-7 on the newest (Sect. 5.3.2; :mod:`archsim.timing`);
3. the controller computes U(k) from Theta(k-N) (model terms refreshed every
   ``model_every`` samples, the servo term every sample);
4. U(k) is applied from kT + delay (rounded to the RK4 sub-step); until then
   the previous torque holds.  Before t = 0 the arm is held at rest by the
   nominal gravity torque.

A run that diverges (|e| > 1 rad, non-finite state, |U| > 1e5 N m, an
identifier covariance that loses positive definiteness, a singular A') stops
there and is a result: ``verdict = fails`` with ``diverged_at_s`` and ``failure``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache

import numpy as np
import pinocchio as pin

from algorithms.actc import critically_damped_gains, gauss_solve, model_terms, nominal_theta, servo_term
from algorithms.baselines import pid_gains, pid_torque
from algorithms.regressor import n_params, products, regressor
from archsim import __version__
from archsim.errors import ConfigError
from archsim.identifiers import IDENTIFIERS, make_identifier
from archsim.metrics import THRESHOLDS, error_metrics, lag_gain_bound, verdict
from archsim.plant import BACKENDS, Plant
from archsim.robot import build_model, load_robot
from archsim.timing import Timing
from archsim.trajectory import load_move, move_at_speed, peak_tool_speed_m_s

CONTROLLERS = ("actc", "ct", "pid", "pid-gravity")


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
    thesis_alpha: float = 4e-8
    thesis_lambda: float = 1.0
    kalman_q_factor: float = 100.0
    rated_payload_kg: float = 5.0

    def validate(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ConfigError("--controller", self.controller, "one of " + ", ".join(CONTROLLERS))
        if self.identifier not in IDENTIFIERS:
            raise ConfigError("--identifier", self.identifier, "one of " + ", ".join(IDENTIFIERS))
        if self.plant not in BACKENDS:
            raise ConfigError("--plant", self.plant, "one of " + ", ".join(BACKENDS))
        checks = (
            ("--payload-kg", self.payload_kg, self.payload_kg >= 0, "a mass >= 0 kg"),
            ("--model-scale", self.model_scale, self.model_scale > 0, "a factor > 0"),
            ("--friction", self.friction_nms_rad, self.friction_nms_rad >= 0, "a coefficient >= 0 N m s/rad"),
            ("--noise-rad", self.noise_rad, self.noise_rad >= 0, "a standard deviation >= 0 rad"),
            ("--omega", self.omega_rad_s, self.omega_rad_s > 0, "a bandwidth > 0 rad/s"),
            ("--substep-s", self.substep_s, 0 < self.substep_s <= self.timing.period_s, f"a step in (0, {self.timing.period_s}] s"),
            ("--alpha", self.thesis_alpha, self.thesis_alpha > 0, "P(0) scale > 0"),
            ("--lambda", self.thesis_lambda, 0 < self.thesis_lambda <= 1, "a forgetting factor in (0, 1]"),
            ("--q-factor", self.kalman_q_factor, self.kalman_q_factor >= 0, "a factor >= 0"),
            ("--seed", self.seed, isinstance(self.seed, int) and self.seed >= 0, "an integer >= 0"),
        )
        for key, value, ok, allowed in checks:
            if not ok or (isinstance(value, float) and not np.isfinite(value)):
                raise ConfigError(key, value, allowed)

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


@lru_cache(maxsize=64)
def context(robot: str, trajectory: str, speed_m_s: float | None, period_s: float) -> Context:
    spec = load_robot(robot)
    move = load_move(trajectory, spec)
    if speed_m_s is None:
        speed = peak_tool_speed_m_s(move, spec)
    else:
        move, _ = move_at_speed(move, spec, speed_m_s)
        speed = float(speed_m_s)
    n_samples = int(np.ceil(move.duration_s / period_s - 1e-9))
    t = np.arange(n_samples + 1) * period_s
    q, qd, qdd = move.sample(t)
    return Context(spec, move, speed, t, q, qd, qdd)


def simulate(cfg: LoopConfig) -> RunResult:
    """Run one closed loop (module docstring) and return its :class:`RunResult`."""
    cfg.validate()
    wall0 = time.perf_counter()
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
    n_sub = max(1, int(round(period / cfg.substep_s)))
    h = period / n_sub
    delay_sub = int(round(timing.control_delay_s / h))
    rng = np.random.default_rng(cfg.seed)

    q = ctx.q_des[0].copy()
    qd = np.zeros(n)
    hold = pin.computeGeneralizedGravity(nominal, ndata, q).copy()
    k1, k2 = critically_damped_gains(n, cfg.omega_rad_s)

    q_log = np.zeros((n_samples + 1, n))
    qd_log = np.zeros((n_samples + 1, n))
    tau = np.zeros((n_samples, n))
    y_meas = np.zeros((n_samples + 1, n))
    gain = np.full(n_samples, np.nan)
    q_log[0], qd_log[0] = q, qd

    # Controller state.
    m_rate = timing.id_every
    period_mode = timing.id_mode == "period" and m_rate > 1
    unit = m_rate if period_mode else 1  # the identifier's model is discretised at unit * T
    ident = None
    hist: list = []
    if cfg.controller == "actc":
        theta0 = nominal_theta(nominal, ndata, q, period)
        ident = make_identifier(cfg, ctx, unit)
        hist = [ident.initial_state(_to_unit(theta0, n, unit))]
    a_mat = np.zeros((n, n))
    b_vec = np.zeros(n)
    yc_work = np.zeros(n * (n + 1) // 2)
    servo = np.zeros(n)
    gauss_work = np.zeros((n, n + 1))
    psi = np.zeros(n_params(n))
    kp = kd = ki = None
    if cfg.controller in ("pid", "pid-gravity"):
        mass0 = pin.crba(nominal, ndata, q)
        kp, kd, ki = pid_gains(np.diag(mass0), cfg.omega_rad_s)
    e_int = np.zeros(n)
    ct_mass = np.zeros((n, n))
    ct_bias = np.zeros(n)

    noise_prev = np.zeros(n)
    diverged_at = None
    failure = ""
    n_states, n_tau = n_samples + 1, n_samples  # rows of q_log and tau that hold data
    for k in range(n_samples):
        t_k = ctx.t_s[k]
        if cfg.noise_rad > 0:
            noise = rng.normal(0.0, cfg.noise_rad, n)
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
                regressor(y_meas[k - unit], tau[k - unit], psi)
                n_id = max(timing.lag_at(k), 1)
                lag_state = hist[max(k - n_id, 0)]
                state, g, ok, why = ident.update(hist[k - 1], lag_state, psi, qdm)
                gain[k] = g
                if not ok:
                    diverged_at, failure, n_states, n_tau = t_k, why, k + 1, k
                    break
            if k > 0:
                hist.append(state)
            if k % timing.model_every == 0:
                theta_c = _from_unit(ident.theta(hist[max(k - timing.lag_at(k), 0)]), n, unit)
                model_terms(theta_c, qdm, a_mat, b_vec, yc_work)
            servo_term(qm, qdm, ctx.q_des[k], ctx.qd_des[k], ctx.qdd_des[k], k1, k2, period, servo)
            u = np.zeros(n)
            rel_pivot = gauss_solve(a_mat, servo + b_vec, u, gauss_work)
            if not rel_pivot > 1e-14:
                diverged_at, failure, n_states, n_tau = t_k, "singular A' in the control solve", k + 1, k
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
            diverged_at, failure, n_states, n_tau = t_k, "torque beyond 1e5 N m", k + 1, k + 1
            break

        # Integrate from kT to (k+1)T: torque U(j) acts from sub-step j * n_sub + delay_sub on.
        i0 = k * n_sub
        i = i0
        while i < i0 + n_sub:
            j = (i - delay_sub) // n_sub
            switch = (j + 1) * n_sub + delay_sub
            steps = min(switch, i0 + n_sub) - i
            applied = tau[j] if j >= 0 else hold
            q, qd = plant.advance(q, qd, applied, h, steps)
            i += steps
        q_log[k + 1], qd_log[k + 1] = q, qd
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            diverged_at, failure, n_states, n_tau = ctx.t_s[k + 1], "non-finite plant state", k + 1, k + 1
            break
        if np.max(np.abs(ctx.q_des[k + 1] - q)) > THRESHOLDS.divergence_error_rad:
            diverged_at, failure, n_states, n_tau = ctx.t_s[k + 1], "tracking error beyond 1 rad", k + 2, k + 1
            break

    result = RunResult(
        config=cfg,
        t_s=ctx.t_s[:n_states],
        q_rad=q_log[:n_states],
        qd_rad_s=qd_log[:n_states],
        q_des_rad=ctx.q_des[:n_states],
        tau_nm=tau[:n_tau],
        gain=gain[:n_tau],
        speed_m_s=ctx.speed_m_s,
        diverged_at_s=None if diverged_at is None else float(diverged_at),
        failure=failure,
        wall_s=0.0,
    )
    result.wall_s = time.perf_counter() - wall0
    return result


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
