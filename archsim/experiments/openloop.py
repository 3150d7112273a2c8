"""The thesis's Chapter 4 identification experiments on the three-joint PUMA 560 (claims T8, T10, T11, T12).

Sect. 4.2-4.4 identify the arm *open loop*: an input drives the arm, its joint
positions are measured (noise-free, or with sigma = 0.001 rad, Sect. 4.3), and an
identifier estimates the parameters of a model; the identified elements of D,
Q = D^-1 G and P = D^-1 H1 are plotted against the actual ones (Fig. 4.3, 4.4,
4.6).  The thesis does not give the input.  archsim's experiment is **closed loop with a
stabilising PD servo** (the arm falls away under any open-loop input, below), on two
reference paths; docs/reproduction.md, "The Chapter 4 experiments", says how the
first was settled and on which criteria, and that the second was fixed in advance:

* **Excitation** (the settled path, ``path="excitation"``). A multisine joint path
  around q0 = the ``puma560`` trajectory's start (0, -45, 45) deg (Sect. 3.10's
  start is (0, 45, 45); joint 2 sits 90 deg lower, since the thesis's 45 deg is
  Appendix I's upper limit of joint 2, which a path around it would cross): per
  joint, ``SINES`` sines log-spaced over ``BAND_HZ`` with seeded random phases,
  rms ``RMS_RAD`` per joint, starting at q0;
  the torque is its computed-torque feedforward on the arm's own dynamics
  (recursive Newton-Euler, the "exciting trajectory" practice of robot
  identification, Swevers et al. 1997), plus an independent multisine torque
  perturbation (``PERTURBATION_*``), without which the torque is a smooth function
  of the path (mostly gravity) and the regressor ill-conditioned.
* **The thesis-like move** (``path="move"``, fixed in advance, never tuned): joints
  1-3 of Sect. 3.10's trajectory (``workloads/trajectories/thesis.toml``: (0, 45, 45)
  to (90, -45, 135) deg at its v_max (80, 35, 120) deg/s, Paul's 0.1 s ramps and its
  0.25 s hold) there and back, with the same feedforward, perturbation and servo.
* **Stabilisation.** Under the feedforward alone the arm falls away within about
  a second (gravity makes the PUMA 560 open-loop unstable in every configuration
  its joint limits allow; the zero-order hold alone leaves a 1 rad error after about 1 s),
  so a PD servo on the arm's true state, ``D_jj(q0) (w^2 e + 2 w e')`` with
  w = 10 rad/s (the loop's servo bandwidth, docs/parameters.md), keeps it on the
  path.  It acts on the plant's state, not on the identifier's measurements: the
  input stays independent of the measurement noise, the property of an open-loop
  experiment the noise claims rest on; but the servo carries much of the torque
  (:func:`torque_shares` reports its rms per joint beside the feedforward's).
* The identifier sees the torque exactly and the positions through the noise.
* The true parameters are the arm's own dynamics (Pinocchio), at each sample.

The model-reference identifier's parallel model is placed in the same loop
(the same feedforward and PD law acting on the model's own output): a parallel
model driven by the arm's torques falls away exactly as the arm does without its
servo.  This is Landau's model reference for a plant under a known feedback
(the "closed-loop output error" form, Landau and Karimi 1997).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from archsim.algorithms import koivo_guo, model_reference, position_model
from archsim.algorithms.rls import ThesisRLS
from archsim.dynamics import fastdyn, portable
from archsim.dynamics.integrate import rk4_zoh
from archsim.dynamics.robot import load_robot
from archsim.dynamics.trajectory import Move, load_move

ROBOT = "puma560"
PERIOD_S = 0.016            # the thesis's sampling period (Sect. 3.10)
SUBSTEPS = 16               # RK4 at 1 ms (docs/plant.md)
DURATION_S = 10.0
SINES = 6
BAND_HZ = (0.1, 1.0)        # below the servo's 1.6 Hz; the thesis's own move takes 2-3 s
RMS_RAD = 0.05              # per joint: small, so the true parameters vary little along the run (docs)
PERTURBATION_SINES = 12
PERTURBATION_BAND_HZ = (1.0, 2.0)  # around the servo bandwidth (1.6 Hz), which attenuates it little; omega T <= 0.2
PERTURBATION_RMS_RAD_S2 = 10.0     # x D_jj(q0): within the peak accelerations of the thesis's move (Sect. 3.10: 6-21 rad/s^2)
SERVO_OMEGA_RAD_S = 10.0
NOISE_RAD = 0.001           # Sect. 4.3
SEED = 0
#: A relative parameter error at or below this "tracks" (docs/reproduction.md: the reading of T8, T10-T12).
TRACKS_REL = 0.1
PATHS = ("excitation", "move")


@dataclass(frozen=True)
class Excitation:
    q0: np.ndarray          # (n,) rad
    freq_hz: np.ndarray     # (L,)
    amp_rad: float          # per sine
    phase: np.ndarray       # (n, L)

    def at(self, t: float):
        w = 2 * np.pi * self.freq_hz
        s, c = portable.sin(w * t + self.phase), portable.cos(w * t + self.phase)
        q = self.q0 + self.amp_rad * (s - portable.sin(self.phase)).sum(axis=1)
        return q, self.amp_rad * (w * c).sum(axis=1), -self.amp_rad * (w * w * s).sum(axis=1)


def excitation(n: int, q0: np.ndarray, seed: int = SEED) -> Excitation:
    rng = np.random.default_rng(seed)
    return Excitation(np.asarray(q0, float), portable.geomspace(*BAND_HZ, SINES), RMS_RAD * np.sqrt(2.0 / SINES),
                      rng.uniform(0.0, 2 * np.pi, (n, SINES)))


@dataclass(frozen=True)
class ThereAndBack:
    """A move and its reverse, each with its hold: the thesis-like reference of Chapter 4 (module docstring)."""

    forward: Move

    @property
    def q0(self) -> np.ndarray:
        return self.forward.q_start_rad

    @property
    def duration_s(self) -> float:
        return 2.0 * self.forward.duration_s

    def at(self, t: float):
        leg = self.forward.duration_s
        if t < leg:
            q, qd, qdd = self.forward.sample(t)
        else:
            back = Move(self.forward.name, self.forward.q_end_rad, self.forward.q_start_rad, self.forward.v_max_rad_s,
                        self.forward.t_accel_s, self.forward.hold_s)
            q, qd, qdd = back.sample(t - leg)
        return q[0], qd[0], qdd[0]


def thesis_move(n: int) -> ThereAndBack:
    """Joints 1..n of Sect. 3.10's trajectory, there and back (module docstring)."""
    full = load_move("thesis")
    return ThereAndBack(Move(f"thesis joints 1-{n} there and back", full.q_start_rad[:n], full.q_end_rad[:n],
                             full.v_max_rad_s[:n], full.t_accel_s, full.hold_s))


@dataclass
class Experiment:
    """One excitation run of the arm: true positions, torques, and what the servo needs to be re-run on a model."""

    t_s: np.ndarray          # (K+1,)
    q_rad: np.ndarray        # (K+1, n) true positions at the samples
    u_nm: np.ndarray         # (K, n) torque held over [kT, (k+1)T)
    exc: Excitation | ThereAndBack  # the reference path: ``at(t) -> (q, qd, qdd)``
    ff_nm: np.ndarray        # (K, n) the feedforward part
    perturbation_nm: np.ndarray  # (K, n) the independent torque perturbation
    kp: np.ndarray
    kd: np.ndarray

    @property
    def servo_nm(self) -> np.ndarray:
        """(K, n) the PD servo's part of the torque: what is left after the feedforward and the perturbation."""
        return self.u_nm - self.ff_nm - self.perturbation_nm


def torque_shares(exp: Experiment) -> dict[str, list[float]]:
    """The rms torque per joint (N m) of the feedforward, the perturbation and the servo, and of the whole."""
    rms = lambda x: [float(v) for v in np.sqrt(np.mean(x * x, axis=0))]  # noqa: E731
    return {"feedforward": rms(exp.ff_nm), "perturbation": rms(exp.perturbation_nm), "servo": rms(exp.servo_nm),
            "total": rms(exp.u_nm)}


def run_excitation(robot: str = ROBOT, duration_s: float | None = DURATION_S, period_s: float = PERIOD_S,
                   substeps: int = SUBSTEPS, seed: int = SEED, path: str = "excitation") -> Experiment:
    """Drive the arm along the reference ``path`` (:data:`PATHS`) with feedforward + PD on its true state.

    ``duration_s`` None: the path's own (the move's there and back; :data:`DURATION_S` for the excitation)."""
    spec = load_robot(robot)
    arm = fastdyn.pack(spec)
    if path == "move":
        exc = thesis_move(spec.n)
        q0 = exc.q0
        duration_s = exc.duration_s if duration_s is None else duration_s
    else:
        q0 = load_move(robot, spec).q_start_rad
        exc = excitation(spec.n, q0, seed)
        duration_s = DURATION_S if duration_s is None else duration_s
    d0 = np.diag(fastdyn.mass_matrix(arm, q0))
    kp, kd = d0 * SERVO_OMEGA_RAD_S**2, d0 * 2.0 * SERVO_OMEGA_RAD_S
    steps = int(round(duration_s / period_s))
    pert = perturbation(d0, steps, period_s, seed)
    q, qd, _ = exc.at(0.0)
    qs, us, ffs = [q.copy()], [], []
    for k in range(steps):
        qr, qdr, qddr = exc.at(k * period_s)
        ff = fastdyn.rnea(arm, qr, qdr, qddr)
        u = ff + pert[k] + kp * (qr - q) + kd * (qdr - qd)
        q, qd = rk4_zoh(arm, q, qd, u, period_s / substeps, substeps)
        qs.append(q.copy())
        us.append(u)
        ffs.append(ff)
    return Experiment(np.arange(steps + 1) * period_s, np.array(qs), np.array(us), exc, np.array(ffs), pert, kp, kd)


def perturbation(d0: np.ndarray, steps: int, period_s: float, seed: int = SEED) -> np.ndarray:
    """The torque perturbation, (steps, n): per joint a random-phase multisine of rms D_jj(q0) x 10 rad/s^2."""
    rng = np.random.default_rng(seed + 100)
    f = portable.geomspace(*PERTURBATION_BAND_HZ, PERTURBATION_SINES)
    phase = rng.uniform(0.0, 2 * np.pi, (len(d0), PERTURBATION_SINES))
    t = np.arange(steps)[:, None, None] * period_s
    amp = d0 * PERTURBATION_RMS_RAD_S2 * np.sqrt(2.0 / PERTURBATION_SINES)
    return amp * portable.sin(2 * np.pi * f * t + phase).sum(axis=2)


def measured(exp: Experiment, noise_rad: float, seed: int = SEED) -> np.ndarray:
    """The positions the identifier sees: true ones plus zero-mean Gaussian noise of ``noise_rad`` (seeded)."""
    if noise_rad == 0:
        return exp.q_rad.copy()
    return exp.q_rad + np.random.default_rng(seed + 1).normal(0.0, noise_rad, exp.q_rad.shape)


def identify_rls(y: np.ndarray, u: np.ndarray, theta0: np.ndarray, model: str, period_s: float = PERIOD_S,
                 alpha: float = 1000.0, lam: float = 1.0) -> np.ndarray:
    """The thesis's RLS (Sect. 5.1 steps 1-7) on the position model (4.32) or the Koivo-Guo model (3.7).

    ``model``: ``position`` (all of Theta identified, as (4.32)-(4.34) print it), ``position-known``
    (the 2I and I blocks known, the model-reference identifier's structure: a like-for-like
    comparison) or ``koivo-guo``.

    Returns Theta after the update at each sample k = 2..K, shape (K-1, p, n), and the sample k of the
    first update that failed (the RLS's ok flag: its covariance lost positive definiteness), else None.
    As in the closed loop (docs/verdicts.md), a failed update ends the run: Theta stops at the last good
    update, and the run reports when and why.
    """
    n = y.shape[1]
    known = 2 * n if model == "position-known" else 0  # rows of Theta taken as known: (4.33)'s 2I and I
    rls = ThesisRLS(alpha=alpha, lam=lam)
    state = rls.initial_state(theta0[known:])
    out, v = [], np.empty(n)
    psi = np.empty(theta0.shape[0])
    for k in range(2, len(y)):
        target = y[k]
        if model == "koivo-guo":
            psi = koivo_guo.regressor(y[k - 1], y[k - 2], u[k - 2])
        else:
            position_model.position_regressor(y[k - 1], y[k - 2], u[k - 2], 1.0 / period_s, v, psi)
        if known:  # what the known blocks do not explain: the second difference Y(k) - 2 Y(k-1) + Y(k-2)
            target = y[k] - 2.0 * y[k - 1] + y[k - 2]
        state, _, ok, _ = rls.update(state, state, psi[known:].copy(), target)
        if not ok:
            return np.array(out).reshape(-1, *theta0.shape), k
        out.append(np.vstack([theta0[:known], rls.theta(state)]))
    return np.array(out), None


def identify_model_reference(y: np.ndarray, exp: Experiment, theta0: np.ndarray, period_s: float = PERIOD_S,
                             alpha: float = 1000.0, lam: float = 1.0) -> np.ndarray:
    """The model-reference plug-in's compiled step on the position model, its parallel model in the servo loop.

    The model's torque is the experiment's feedforward plus the same PD law on the model's own output
    (velocity by forward Euler, (4.23)); Theta after each update, (K-1, p, n), and the sample of the first
    failed update (its ok flag) or None, as :func:`identify_rls`.
    """
    n = y.shape[1]
    npar = theta0.shape[0]
    w = npar - 2 * n
    steps = len(y) - 1
    q0, qd0, _ = exp.exc.at(0.0)
    yh = np.empty_like(y)  # the model's outputs: it starts where the arm is placed, at rest on the path's start
    yh[0], yh[1] = q0, q0 + period_s * qd0
    uh = np.empty((steps, n))

    def model_torque(k: int) -> np.ndarray:
        qr, qdr, _ = exp.exc.at(k * period_s)
        vel = (yh[k] - yh[k - 1]) / period_s if k > 0 else qd0
        return exp.ff_nm[k] + exp.perturbation_nm[k] + exp.kp * (qr - yh[k]) + exp.kd * (qdr - vel)

    uh[0], uh[1] = model_torque(0), model_torque(1)
    consts = model_reference.consts_for(model_reference.MODEL_POSITION, n, lam, period_s, 2, model_input=True)
    rows = model_reference.initial_rows(theta0, np.vstack([yh[1], yh[0]]))
    cov = alpha * np.eye(w)[None]
    rows_new, cov_new = np.empty_like(rows), np.empty_like(cov)
    work = np.zeros(model_reference.work_size(w, n))
    psi, v = np.empty(npar + n), np.empty(n)
    out = []
    for k in range(2, steps + 1):
        position_model.position_regressor(y[k - 1], y[k - 2], exp.u_nm[k - 2], 1.0 / period_s, v, psi[:npar])
        psi[npar:] = uh[k - 2]
        _, ok = model_reference.model_reference_step(rows, cov, rows, cov, psi, y[k], 1, consts, rows_new, cov_new, work)
        if not ok:
            return np.array(out).reshape(-1, *theta0.shape), k
        rows, rows_new = rows_new, rows
        cov, cov_new = cov_new, cov
        yh[k] = rows[npar]
        out.append(rows[:npar].copy())
        if k < steps:
            uh[k] = model_torque(k)
    return np.array(out), None


#: Runs of the Chapter 4 experiments: label -> (model, identifier, measurement noise sigma in rad).
RUNS = {
    "position.clean": ("position", "thesis", 0.0),        # T10, Fig. 4.3
    "position.noisy": ("position", "thesis", NOISE_RAD),  # T8, Fig. 4.4
    "koivo-guo.clean": ("koivo-guo", "thesis", 0.0),      # T11, Fig. 4.6
    "mr.noisy": ("position", "model-reference", NOISE_RAD),  # T12
    "mr.clean": ("position", "model-reference", 0.0),     # T12's noise-free reference
    "known.clean": ("position-known", "thesis", 0.0),     # T12: RLS with the model reference's known blocks
    "known.noisy": ("position-known", "thesis", NOISE_RAD),
}


@dataclass
class IdentificationRun:
    label: str
    model: str
    identifier: str
    noise_rad: float
    t_s: np.ndarray                  # (K-1,) time of each update
    theta: np.ndarray                # (K-1, p, n)
    errors: dict[str, np.ndarray]    # relative error over time, per D, Q, P
    identified: dict[str, np.ndarray]  # D, Q, P identified over time, (K-1, ...)
    actual: dict[str, np.ndarray]      # the arm's own, at the same instants
    failed_at_s: float | None = None   # the time of the first failed update (the run ends there), else None
    path: str = "excitation"           # the reference path (:data:`PATHS`)

    def summary(self) -> dict[str, float]:
        """Median relative error over the second half of the run (after the start), per D, Q, P."""
        half = len(self.t_s) // 2
        return {k: float(np.median(v[half:])) for k, v in self.errors.items()}


def run_chapter4(robot: str = ROBOT, seed: int = SEED, path: str = "excitation",
                 exp: Experiment | None = None) -> dict[str, IdentificationRun]:
    """Every run of :data:`RUNS` on one experiment of the arm along ``path`` (module docstring)."""
    exp = exp if exp is not None else run_excitation(robot, seed=seed, duration_s=None, path=path)
    spec = load_robot(robot)
    mdl = fastdyn.pack(spec)
    n = spec.n
    q0 = exp.q_rad[0]
    out = {}
    for label, (model, ident, noise) in RUNS.items():
        y = measured(exp, noise, seed)
        if model == "koivo-guo":
            theta, failed = identify_rls(y, exp.u_nm, koivo_guo.initial_theta(mdl, q0, PERIOD_S), model)
        elif ident == "thesis":  # position or position-known
            theta, failed = identify_rls(y, exp.u_nm, position_model.true_theta(mdl, q0, PERIOD_S), model)
        else:
            theta, failed = identify_model_reference(y, exp, position_model.true_theta(mdl, q0, PERIOD_S))
        actual = [position_model.physical_true(mdl, q) for q in exp.q_rad[:len(theta)]]
        if model == "koivo-guo":
            identified = [{"D": koivo_guo.inertia(th, n, PERIOD_S)} for th in theta]
        else:
            identified = [position_model.physical(th, n, PERIOD_S) for th in theta]
        keys = identified[0].keys()
        ident_arr = {k: np.array([x[k] for x in identified]) for k in keys}
        act_arr = {k: np.array([x[k] for x in actual]) for k in keys}
        errors = {k: np.linalg.norm((ident_arr[k] - act_arr[k]).reshape(len(theta), -1), axis=1)
                  / np.linalg.norm(act_arr[k].reshape(len(theta), -1), axis=1) for k in keys}
        out[label] = IdentificationRun(label, model, ident, noise, exp.t_s[2:2 + len(theta)], theta, errors, ident_arr,
                                       act_arr, None if failed is None else float(exp.t_s[failed]), path)
    return out


def power(exp: Experiment, robot: str = ROBOT, period_s: float = PERIOD_S) -> dict[str, float]:
    """What T11 can see: the terms the Koivo-Guo model neglects against the position model's own error.

    On the noise-free run, per update k: ``neglected`` = |C' V(k-2)| (the Coriolis and centrifugal terms,
    Sect. 4.4's e_k of (3.7)), ``model_error`` = |Y(k) - Theta(q(k-2))^T psi(k)| (the one-step error of
    (4.31) with the arm's own parameters: its discretisation).  Both the rms over the run of the 2-norm, rad.
    """
    mdl = fastdyn.pack(load_robot(robot))
    y, u = exp.q_rad, exp.u_nm
    n = y.shape[1]
    psi, v = np.empty(position_model.n_position_params(n)), np.empty(n)
    neglected, error = [], []
    for k in range(2, len(y)):
        theta = position_model.true_theta(mdl, y[k - 2], period_s)
        position_model.position_regressor(y[k - 1], y[k - 2], u[k - 2], 1.0 / period_s, v, psi)
        c_v = portable.matvec(theta[3 * n + 1:].T, psi[3 * n + 1:])
        pred = portable.matvec(theta.T, psi)
        neglected.append(portable.norm(c_v))
        error.append(portable.norm(y[k] - pred))
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    return {"neglected_rad": rms(neglected), "model_error_rad": rms(error)}


def variation(run: IdentificationRun) -> dict[str, float]:
    """How much the actual parameters vary along the run: median ||X(k) - mean X|| / ||X(k)||."""
    out = {}
    for k, x in run.actual.items():
        flat = x.reshape(len(x), -1)
        out[k] = float(np.median(np.linalg.norm(flat - flat.mean(axis=0), axis=1) / np.linalg.norm(flat, axis=1)))
    return out
