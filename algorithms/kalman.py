"""archsim's default identifier: one Kalman filter per joint on the ACTC model, scaled, with a random walk.

Same model (4.17) and control law as the thesis, identified differently
(docs/algorithms.md):

* the known identity block of Theta is fixed, and the filter identifies
  ``dy_j = y_j(k) - y_j(k-1) = theta_j^T phi(k)`` with ``phi`` the *scaled*
  regressor: psi (4.19) without its y block, ``[U(k-1); -1; -y_c(k-1)]``
  (m = n + 1 + n(n+1)/2 = 28 parameters per output), in scaled coordinates;
* the scaling: ``U_j`` divided by ``max |tau_nom,j|`` and ``y_c,r`` by
  ``max |y_c,r|`` on the commanded path, so all regressors are O(1)
  (``phi = S psi[n:]``, :func:`scaled_inputs`; ``pphi`` is (P + Q) phi);
* parameters follow a random walk ``theta(k) = theta(k-1) + w``, ``w ~ N(0, Q)``.

Settings come from a rule fixed in advance (:func:`settings_rule`), computed
from the nominal model and the commanded path, never fitted to a result:
``P0`` = (largest deviation of the nominal parameters from Theta(q_0) along the
path + the change a rated payload causes)^2, ``Q`` = (rms per-sample change of the
nominal parameters along the path)^2, ``R`` = mean-square one-step residual of
the exact nominal model in a nominal closed-loop run.

Lag (Sect. 5.3.2), ``literal`` mode: as for the thesis's RLS, innovation and
gain from the state N samples old, the correction added to the newest state
(its covariance update then loses positive definiteness for N >= 2 on this
plant).  ``compensated`` mode (the default, docs/algorithms.md "Lag modes"):
the innovation corrected to the newest rows (:func:`compensated_dy`), and P
updated from the P the gain came from with N Q of random walk,
``P(k) = (P(k-N) + N Q)_posterior``: N interleaved filters, each seeing every
N-th sample, whose parameters walk N samples between their updates.  At
N <= 1 both modes are the same arithmetic (bit for bit).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from archsim.algorithms.actc import critically_damped_gains, nominal_theta
from archsim.algorithms.regressor import products_ref, regressor_ref
from archsim.algorithms.safeguard import clamp_rows, gated_variance, gated_variance_ref, safeguards, walk
from archsim.algorithms.settings_store import cached
from archsim.dynamics import fastdyn, integrate, portable
from archsim.contract import IdentifierSetup


@njit(cache=True)
def add_rows_times(p, x, out):
    """``out[a] += sum_b p[a, b] x[b]`` for every row a of the square ``p``, each sum in the order b = 0, 1, ...

    Four rows side by side: their sums are independent chains, so bit for bit the row-by-row loop (the
    covariance-times-regressor product of both Kalman identifiers, step 2 of their graphs).
    """
    m = p.shape[0]
    a = 0
    while a + 4 <= m:
        acc0 = out[a]
        acc1 = out[a + 1]
        acc2 = out[a + 2]
        acc3 = out[a + 3]
        for b in range(m):
            v = x[b]
            acc0 += p[a, b] * v
            acc1 += p[a + 1, b] * v
            acc2 += p[a + 2, b] * v
            acc3 += p[a + 3, b] * v
        out[a] = acc0
        out[a + 1] = acc1
        out[a + 2] = acc2
        out[a + 3] = acc3
        a += 4
    while a < m:
        acc = out[a]
        for b in range(m):
            acc += p[a, b] * x[b]
        out[a] = acc
        a += 1


@njit(cache=True)
def kf_step(th_prev, p_prev, th_lag, p_lag, phi, dy, q_diag, r_var, th_out, p_out, pphi, guard):
    """One scalar-measurement Kalman update per output j into ``th_out``, ``p_out``.

    Shapes: ``th (n, m)``, ``p (n, m, m)``, ``phi (m)``, ``dy (n)``, ``q_diag (n, m)``,
    ``r_var (n)``, ``guard = (chi2, cap (n, m))``.  Returns ``(gain_max, s_min)``: the largest per-output gain
    ``g_j = phi^T P phi / (phi^T P phi + R_j)`` (the analogue of RLS's r / (1 + r))
    and the smallest innovation variance (<= 0 means a covariance lost
    positive definiteness).  The gain is nan if an innovation variance or a
    gain is (P, phi or R not finite).

    Safeguards (:mod:`archsim.algorithms.safeguard`): the random walk ``Q_ja`` is added only while
    ``P_lag[j, a, a] < cap[j, a]`` (``inf``: always), and an innovation with ``e^2 > chi2 s`` updates with
    ``s = e^2 / chi2`` (``chi2 <= 0``: never).  The gain reported is the one applied.
    """
    nout, m = th_prev.shape
    chi2, cap = guard
    gain_max = 0.0
    s_min = np.inf
    finite = True
    for j in range(nout):
        # (P_lag + Q) phi: each row's sum starts from its walk term, then add_rows_times
        for a in range(m):
            pphi[a] = walk(q_diag[j, a], p_lag[j, a, a], cap[j, a]) * phi[a]
        add_rows_times(p_lag[j], phi, pphi)
        quad = 0.0
        pred = 0.0
        for a in range(m):
            quad += phi[a] * pphi[a]
            pred += th_lag[j, a] * phi[a]
        s = quad + r_var[j]
        if s < s_min:
            s_min = s
        if s != s:
            finite = False
        if not s > 0.0:
            for a in range(m):
                th_out[j, a] = th_prev[j, a]
                for b in range(m):
                    p_out[j, a, b] = p_prev[j, a, b]
            continue
        e = dy[j] - pred
        s = gated_variance(e, s, chi2)
        g = quad / s
        if g > gain_max:
            gain_max = g
        elif g != g:
            finite = False
        for a in range(m):
            th_out[j, a] = th_prev[j, a] + pphi[a] / s * e
        for a in range(m):  # the upper triangle, mirrored
            ka = pphi[a] / s
            p_out[j, a, a] = (p_prev[j, a, a] - ka * pphi[a]) + walk(q_diag[j, a], p_lag[j, a, a], cap[j, a])
            for b in range(a + 1, m):
                v = p_prev[j, a, b] - ka * pphi[b]
                p_out[j, a, b] = v
                p_out[j, b, a] = v
    return (gain_max if finite else np.nan), s_min


def kf_step_ref(th_prev, p_prev, th_lag, p_lag, phi, dy, q_diag, r_var, chi2=0.0, cap=None):
    """NumPy reference of :func:`kf_step` (its safeguards: ``chi2``, ``cap``; off by default)."""
    th = th_prev.copy()
    p = p_prev.copy()
    gains = []
    for j in range(th_prev.shape[0]):
        q = q_diag[j] if cap is None else np.where(np.diag(p_lag[j]) < cap[j], q_diag[j], 0.0)
        pl = p_lag[j] + np.diag(q)
        pphi = pl @ phi
        e = dy[j] - th_lag[j] @ phi
        s = gated_variance_ref(e, phi @ pphi + r_var[j], chi2)
        k = pphi / s
        th[j] = th_prev[j] + k * e
        p[j] = p_prev[j] + np.diag(q) - np.outer(k, pphi)
        gains.append(phi @ pphi / s)
    return th, p, max(gains)


@dataclass(frozen=True)
class KalmanSettings:
    """Scales and covariances of the default identifier (all in scaled coordinates)."""

    u_scale: np.ndarray   # (n,) max |tau_nom,j| on the commanded path, N m
    yc_scale: np.ndarray  # (n(n+1)/2,) max |y_c,r| on the commanded path, (rad/s)^2
    p0_diag: np.ndarray   # (n, m)
    q_diag: np.ndarray    # (n, m)
    r_var: np.ndarray     # (n,) (rad/s)^2


_FIELDS = ("u_scale", "yc_scale", "p0_diag", "q_diag", "r_var")


def _scaled_params(theta: np.ndarray, u_scale: np.ndarray, yc_scale: np.ndarray) -> np.ndarray:
    """Per-output parameter rows (n, m) in scaled coordinates from Theta (p x n) or a stack (K, p, n)."""
    n = theta.shape[-1]
    scale = np.concatenate([u_scale, [1.0], yc_scale])
    rows = theta[..., n:, :]  # drop the identity block: (.., m, n)
    return np.swapaxes(rows, -1, -2) * scale


def settings_rule(
    theta_path: np.ndarray,
    theta_payload0: np.ndarray,
    tau_path: np.ndarray,
    yc_path: np.ndarray,
    residual_ms: np.ndarray,
    q_factor: float = 1.0,
) -> KalmanSettings:
    """The rule that fixes the default identifier's settings before any run (module docstring).

    Parameters
    ----------
    theta_path : (K, p, n)
        Nominal Theta at the commanded positions q_d(kT), k = 0..K-1.
    theta_payload0 : (p, n)
        Theta at q_d(0) of the nominal model carrying the rated payload.
    tau_path : (K, n)
        Nominal inverse-dynamics torque along the commanded path.
    yc_path : (K, n(n+1)/2)
        y_c of the commanded velocities.
    residual_ms : (n,)
        Mean-square one-step residual of the exact nominal model in a nominal closed-loop run.
    q_factor : float
        Multiplies Q (the "noise ratio" of the gain sweep); 1 is the rule as derived, the
        identifier's default is 100 (``identifier.kalman.q_factor``, docs/parameters.md).
    """
    u_scale = np.max(np.abs(tau_path), axis=0)
    u_scale = np.where(u_scale > 0, u_scale, 1.0)
    yc_scale = np.max(np.abs(yc_path), axis=0)
    yc_scale = np.where(yc_scale > 0, yc_scale, 1.0)
    rows = _scaled_params(theta_path, u_scale, yc_scale)  # (K, n, m)
    deviation = np.max(np.abs(rows - rows[0]), axis=0)
    payload = np.abs(_scaled_params(theta_payload0, u_scale, yc_scale) - rows[0])
    p0 = (deviation + payload) ** 2
    steps = np.diff(rows, axis=0)
    q_diag = q_factor * portable.mean_axis0(steps**2) if len(steps) else np.zeros_like(p0)
    r_var = np.maximum(np.asarray(residual_ms, dtype=float), np.finfo(float).tiny)
    return KalmanSettings(u_scale, yc_scale, p0, q_diag, r_var)


@dataclass(frozen=True)
class KalmanIdentifier:
    """The default identifier (module docstring); ``settings`` from :func:`settings_rule`."""

    settings: KalmanSettings
    lag_mode: str = "literal"
    name: str = "kalman"
    gate_chi2: float = 0.0               # the innovation gate's bound (0: off; docs/algorithms.md, Safeguards)
    walk_cap: np.ndarray | None = None   # (n, m) the variances past which the walk stops (None: no cap)
    box: np.ndarray | None = None        # (n, m) half-widths of the parameters' box about their start (None: none)
    start: np.ndarray | None = None      # (n, m) the scaled rows the box is centred on (with a box)

    def cap(self) -> np.ndarray:
        """The walk's caps, (n, m); inf where there is none."""
        return np.full_like(self.settings.q_diag, np.inf) if self.walk_cap is None else self.walk_cap

    def bounds(self, rows0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The projection's box (low, high), flattened: rows0 -+ the half-widths; +-inf without a box."""
        if self.box is None:
            inf = np.full(rows0.size, np.inf)
            return -inf, inf
        return (rows0 - self.box).ravel(), (rows0 + self.box).ravel()

    def phi_scale(self) -> np.ndarray:
        s = self.settings
        return np.concatenate([1.0 / s.u_scale, [1.0], 1.0 / s.yc_scale])

    def initial_state(self, theta0: np.ndarray):
        rows = _scaled_params(theta0, self.settings.u_scale, self.settings.yc_scale)
        p0 = np.stack([np.diag(d) for d in self.settings.p0_diag])
        return (rows.copy(), p0)

    def update(self, prev, lag, psi: np.ndarray, y: np.ndarray, n_lag: int = 1):
        th_prev, p_prev = prev
        th_lag, p_lag = lag
        n = th_prev.shape[0]
        phi = psi[n:] * self.phi_scale()
        dy = y - psi[:n]
        q_diag = self.settings.q_diag
        if self.lag_mode == "compensated":
            target = np.empty(n)
            compensated_dy(th_prev, th_lag, phi, dy, target)
            dy, p_prev, q_diag = target, p_lag, float(n_lag) * q_diag
        th = np.empty_like(th_prev)
        p_new = np.empty_like(p_prev)
        work = np.empty(th_prev.shape[1])
        gain, s_min = kf_step(th_prev, p_prev, th_lag, p_lag, phi, dy, q_diag, self.settings.r_var, th, p_new, work,
                              (self.gate_chi2, self.cap()))
        if self.box is not None:
            clamp_rows(th, *(b.reshape(th.shape) for b in self.bounds(self.start)))
        ok = s_min > 0.0 and np.isfinite(gain)
        return (th, p_new), gain, ok, ("" if ok else "Kalman covariance lost positive definiteness")

    def theta(self, state) -> np.ndarray:
        """Theta (p x n) of (4.18) from the scaled per-output rows."""
        rows = state[0]
        n = rows.shape[0]
        unscaled = rows * self.phi_scale()  # (n, m)
        return np.vstack([np.eye(n), unscaled.T])


@njit(cache=True)
def compensated_dy(th_prev, th_lag, phi, dy, out):
    """``dy - (rows(k-1) - rows(k-N)) phi`` per output: the lagged prediction then gives the newest rows' innovation."""
    nout, m = th_prev.shape
    for j in range(nout):
        acc = 0.0
        for a in range(m):
            acc += (th_prev[j, a] - th_lag[j, a]) * phi[a]
        out[j] = dy[j] - acc


# The plug-in (archsim.contract): state rows = the scaled per-output rows (n, m), covariance
# stack = P (n, m, m); consts = [phi_scale (m), Q diagonal (n m), R (n), compensated (0 or 1), gate chi2 (1),
# walk caps (n m)];
# work = phi (m), dy (n), P phi (m), corrected dy (n), N Q (n m).

@njit(cache=True)
def kalman_theta(rows, consts, out):
    """Theta (p x n) of (4.18) from the scaled rows (n, m), into ``out``: as :meth:`KalmanIdentifier.theta`.

    The identity block is fixed; row ``n + a`` of Theta is column a of the rows unscaled.
    """
    n, m = rows.shape
    for i in range(n):
        for j in range(n):
            out[i, j] = 1.0 if i == j else 0.0
    for a in range(m):
        for j in range(n):
            out[n + a, j] = rows[j, a] * consts[a]


@njit(cache=True)
def scaled_inputs(psi, y, scale, phi, dy):
    """The filters' inputs: the scaled regressor ``phi_a = psi_(n+a) scale_a`` (the known identity block left
    out) and ``dy = y - psi[:n]``, the change of the velocity to be explained (m mult, n add)."""
    n, m = dy.shape[0], phi.shape[0]
    for a in range(m):
        phi[a] = psi[n + a] * scale[a]
    for i in range(n):
        dy[i] = y[i] - psi[i]


@njit(cache=True)
def kalman_step(rows_prev, cov_prev, rows_lag, cov_lag, psi, y, n_lag, consts, rows_out, cov_out, work):
    """The compiled update of the plug-in: scaled regressors, then :func:`kf_step` in its lag mode."""
    n, m = rows_prev.shape
    q_diag = consts[m:m + n * m].reshape((n, m))
    r_var = consts[m + n * m:m + n * m + n]
    phi = work[:m]
    dy = work[m:m + n]
    scaled_inputs(psi, y, consts, phi, dy)
    p_base = cov_prev
    if consts[m + n * m + n] > 0.5:  # compensated: corrected innovation, P(k-N) + N Q
        target = work[2 * m + n:2 * m + 2 * n]
        compensated_dy(rows_prev, rows_lag, phi, dy, target)
        dy = target
        p_base = cov_lag
        q_n = work[2 * m + 2 * n:2 * m + 2 * n + n * m].reshape((n, m))
        for j in range(n):
            for a in range(m):
                q_n[j, a] = n_lag * q_diag[j, a]
        q_diag = q_n
    guard = m + n * m + n + 1  # the safeguards: chi2, then the walk's caps, the rows' low and high bounds (n, m)
    nm = n * m
    gain, s_min = kf_step(rows_prev, p_base, rows_lag, cov_lag, phi, dy, q_diag, r_var, rows_out, cov_out,
                          work[m + n:m + n + m], (consts[guard], consts[guard + 1:guard + 1 + nm].reshape((n, m))))
    clamp_rows(rows_out, consts[guard + 1 + nm:guard + 1 + 2 * nm].reshape((n, m)),
               consts[guard + 1 + 2 * nm:guard + 1 + 3 * nm].reshape((n, m)))
    return gain, s_min > 0.0 and np.isfinite(gain)


def nominal_ct_run(spec, ctx, omega_rad_s: float, substep_s: float):
    """Computed torque with the exact model on the nominal arm along ``ctx``'s path: (q, qd, tau) per sample.

    The run the settings rule takes its residual from: the compiled dynamics' mass
    matrix and bias in the law, and products in a fixed order (the Kalman-identified
    loop amplifies a 1e-15 relative change of R to ~1e-3 rad, docs/plant.md), the
    plant integrated by :func:`archsim.dynamics.integrate.rk4_zoh` with no delay, no
    noise, T = ``ctx``'s period.  Stops early if the state
    goes non-finite or the error passes 1 rad (then fewer samples enter R).
    """
    arm = fastdyn.pack(spec, 0.0, 1.0, 0.0)
    period = ctx.period_s
    n_sub = integrate.substeps(period, substep_s)  # the nominal arm has no friction
    h = period / n_sub
    k1, k2 = critically_damped_gains(spec.n, omega_rad_s)
    q, qd = ctx.q_des[0].copy(), np.zeros(spec.n)
    qs, qds, taus = [q], [qd], []
    for k in range(len(ctx.t_s) - 1):
        mass = fastdyn.mass_matrix(arm, q)
        bias = fastdyn.bias(arm, q, qd)
        u = portable.matvec(mass, ctx.qdd_des[k] + k1 * (ctx.qd_des[k] - qd) + k2 * (ctx.q_des[k] - q)) + bias
        taus.append(u)
        q, qd = integrate.rk4_zoh(arm, q, qd, u, h, n_sub)
        qs.append(q)
        qds.append(qd)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))) or np.max(np.abs(ctx.q_des[k + 1] - q)) > 1.0:
            break
    return np.array(qs), np.array(qds), np.array(taus)


_SETTINGS: dict[tuple, KalmanSettings] = {}


def kalman_settings(ctx, model_scale: float, rated_payload_kg: float, omega_rad_s: float, substep_s: float,
                    q_factor: float) -> KalmanSettings:
    """The rule's settings for one (robot, path, speed, T); cached, since sweeps reuse them.

    Cached in the process and on disk (``settings/`` of the cache root, :mod:`archsim.cache`), under a
    hash of everything they are computed from: the robot, the commanded path, the arguments and the
    code that computes them (this module's import closure).  A new process (a command, a Dask worker) then reads them instead of re-running the rule
    (about 80 ms, a tenth of ``archsim run``).
    """
    key = (ctx.key, model_scale, rated_payload_kg, omega_rad_s, substep_s, q_factor)
    return cached(_SETTINGS, ctx, key, lambda: _compute_settings(ctx, *key[1:]), "kalman_settings", KalmanSettings,
                  _FIELDS, __name__)


def _compute_settings(ctx, model_scale: float, rated_payload_kg: float, omega_rad_s: float, substep_s: float,
                      q_factor: float) -> KalmanSettings:
    """The settings rule (:func:`settings_rule`) on the nominal model, the commanded path and a nominal run."""
    return settings_rule(*prior_inputs(ctx, model_scale, rated_payload_kg, omega_rad_s, substep_s), q_factor)


def prior_inputs(ctx, model_scale: float, rated_payload_kg: float, omega_rad_s: float, substep_s: float):
    """What a settings rule is computed from: ``(theta_path, theta_payload0, tau_path, yc_path, residual_ms)``
    (:func:`settings_rule`'s arguments) from the nominal model, the commanded path and a nominal run."""
    spec, period_s = ctx.spec, ctx.period_s
    nominal = fastdyn.pack(spec, 0.0, model_scale)
    k_path = len(ctx.t_s) - 1
    theta_path = np.stack([nominal_theta(nominal, ctx.q_des[k], period_s) for k in range(k_path)])
    loaded = fastdyn.pack(spec, rated_payload_kg, model_scale)
    theta_payload0 = nominal_theta(loaded, ctx.q_des[0], period_s)
    tau_path = np.stack([fastdyn.rnea(nominal, *(np.ascontiguousarray(a[k], dtype=float)
                                                 for a in (ctx.q_des, ctx.qd_des, ctx.qdd_des)))
                         for k in range(k_path)])
    yc_path = np.stack([products_ref(ctx.qd_des[k]) for k in range(k_path)])

    # Residual of the exact model in a nominal closed-loop run: computed torque on the unscaled
    # arm with its own model (the residual is the discretisation error of (4.13); a model scale
    # error changes it little, so it is not re-run per scale).
    q_run, qd_run, tau_run = nominal_ct_run(spec, ctx, omega_rad_s, substep_s)
    exact = fastdyn.pack(spec)
    residual = []
    for k in range(1, len(tau_run)):
        theta_k = nominal_theta(exact, q_run[k - 1], period_s)
        psi = regressor_ref(qd_run[k - 1], tau_run[k - 1])
        residual.append(qd_run[k] - portable.matvec(np.ascontiguousarray(theta_k.T), psi))
    residual_ms = portable.mean_axis0(np.square(residual))
    return theta_path, theta_payload0, tau_path, yc_path, residual_ms


def adjusted_settings(settings: KalmanSettings, r_factor: float, noise_rad: float, period_s: float,
                      samples_per_step: int) -> KalmanSettings:
    """The rule's settings for one run: R times the gain sweep's factor, plus a known encoder noise's share,
    and the covariances of the identifier's model at ``samples_per_step`` samples a step (docs/algorithms.md)."""
    r_var = settings.r_var
    if r_factor != 1.0:
        # The gain sweep's "noise ratio": R scaled, P0 and Q kept; larger R, smaller gain g.
        r_var = r_var * r_factor
    if noise_rad > 0:
        # A known encoder noise sigma enters dy = y(k) - y(k-1) through the
        # differenced velocity (n_k - 2 n_(k-1) + n_(k-2)) / T: variance 6 sigma^2 / T^2.
        r_var = r_var + 6.0 * noise_rad**2 / period_s**2
    p0, q_diag = settings.p0_diag, settings.q_diag
    if samples_per_step > 1:  # the identifier's model at samples_per_step * T: covariances scale
        m = samples_per_step
        p0, q_diag, r_var = p0 * m**2, q_diag * (m * m * m), r_var * m
    return KalmanSettings(settings.u_scale, settings.yc_scale, p0, q_diag, r_var)


def rule_settings(cfg, ctx, samples_per_step: int, prefix: str = "identifier.kalman") -> KalmanSettings:
    """The rule's settings for one run (:func:`kalman_settings`, then :func:`adjusted_settings`).

    ``prefix`` names the plug-in whose ``q_factor``, ``r_factor`` and ``rated_payload_kg`` apply
    (the bank's own, or the shared filter's: :mod:`archsim.algorithms.kalman_shared`).
    """
    settings = kalman_settings(ctx, cfg.model_scale, cfg.get(f"{prefix}.rated_payload_kg"),
                               cfg.omega_rad_s, cfg.substep_s, cfg.get(f"{prefix}.q_factor"))
    return adjusted_settings(settings, cfg.get(f"{prefix}.r_factor"), cfg.noise_rad, ctx.period_s, samples_per_step)


def rule(cfg, ctx, prefix: str = "identifier.kalman") -> dict:
    """The settings the rule picks for one run at the sample rate (the plug-in declaration's ``rule``), by field."""
    settings = rule_settings(cfg, ctx, 1, prefix)
    return {name: getattr(settings, name) for name in _FIELDS}


def _setup(cfg, ctx, theta0, samples_per_step) -> IdentifierSetup:
    settings = rule_settings(cfg, ctx, samples_per_step)
    chi2, cap, box = safeguards(cfg, settings.p0_diag)
    ident = KalmanIdentifier(settings, lag_mode=cfg.resolved_lag_mode(), gate_chi2=chi2, walk_cap=cap, box=box)
    rows, p0 = ident.initial_state(theta0)
    ident = replace(ident, start=rows.copy())
    n, m = rows.shape
    consts = np.concatenate([ident.phi_scale(), np.ascontiguousarray(settings.q_diag, dtype=float).ravel(),
                             np.ascontiguousarray(settings.r_var, dtype=float),
                             [1.0 if ident.lag_mode == "compensated" else 0.0, chi2], ident.cap().ravel(),
                             *ident.bounds(rows)])
    return IdentifierSetup(rows0=rows, cov0=p0, consts=consts, work_size=2 * m + 2 * n + n * m,
                           q_trace=portable.total(settings.q_diag), reference=ident)


