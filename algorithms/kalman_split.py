"""The arm/wrist decomposition of Sect. 4.1.4: two three-joint ACTC models, each identified by the default bank.

Sect. 4.1.4 proposes cutting the computation by controlling the 'arm' (the
first three joints) and the 'wrist' (the last three) independently of each
other, and judges it impossible for the PUMA "by observation of the D-matrix".
Here the decomposition is an identifier: each group ``g`` of joints identifies
the ACTC model (4.17) of a three-joint robot from its own joints' signals only,

    y_g(k) = y_g(k-1) + A'_g U_g(k-1) - B'_g - C'_g y_c,g(k-1),

with ``y_c,g`` the products of the group's own velocities (4.14): 3 + 3 + 1 + 6
= 13 parameters per output instead of 34, or m_g = 10 once the identity block
is fixed as the default identifier fixes it (:mod:`archsim.algorithms.kalman`).
The identifier is that default identifier's filter bank, one scaled
random-walk Kalman filter per output, run on each group's regressor.  What it
hands the controller is the full Theta (p x n) of (4.18) with every arm-wrist
entry zero: A' block-diagonal (D's off-diagonal arm-wrist blocks neglected), no
product of an arm and a wrist velocity in C', and the unchanged ACTC law of
Sect. 5.2 (:mod:`archsim.algorithms.actc`) solves it, or the law per group
(``--controller actc-split``, :mod:`archsim.algorithms.actc_split`), which gives
the same torque for less arithmetic.

The decoupled model's nominal parameters (:func:`group_theta`) are those of the
arm with D's cross blocks dropped: ``A'_g = T D_gg^-1``, ``B'_g = T D_gg^-1 G_g``,
``C'_g = T D_gg^-1 H1_g`` (H1's rows of the group, its columns of the group's
products).  They follow from the full model's Theta alone (T cancels):
``D / T = A'^-1``, ``G = A'^-1 B'``, ``H1 = A'^-1 C'``.

Settings (docs/algorithms.md, "The arm/wrist decomposition"): the default
identifier's rule (:func:`archsim.algorithms.kalman_rule.settings_rule`), applied to
each group's model as it stands, fixed before any run: its scales from the
group's torques and products on the commanded path, P0 and Q from its nominal
parameters along the path (and a rated payload), R from the one-step residual
of the group's exact decoupled model in the same nominal closed-loop run (so R
holds the coupling the group's model neglects), the default identifier's own
factors (``identifier.kalman.*`` defaults: Q x 100, R x 1, 5 kg).  Noise,
reduced rate and both lag modes as the default identifier.  On an arm of at
most three joints there is one group: the split is the default identifier.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from archsim.algorithms.actc import nominal_theta, theta_from_blocks
from archsim.algorithms.kalman import compensated_dy, kf_step
from archsim.algorithms.kalman_reference import KalmanIdentifier
from archsim.algorithms.kalman_rule import KalmanSettings, adjusted_settings, settings_rule
from archsim.algorithms.kalman_split_graph import groups, n_filter_params_group
from archsim.algorithms.dims import n_params
from archsim.algorithms.regressor import products_ref, regressor_ref
from archsim.dynamics import fastdyn, portable
from archsim.contract import IdentifierSetup


def pair_index(i: int, j: int, n: int) -> int:
    """Position of ``y_i y_j`` (i <= j) in y_c of (4.14) for n joints."""
    return i * n - i * (i - 1) // 2 + (j - i)


def group_psi_index(n: int, g0: int, g1: int) -> np.ndarray:
    """Indices into psi (4.19) of the group's own regressor ``[y_g; U_g; -1; -y_c,g]`` (its 3-joint psi)."""
    pairs = [2 * n + 1 + pair_index(i, j, n) for i in range(g0, g1) for j in range(i, g1)]
    return np.array(list(range(g0, g1)) + list(range(n + g0, n + g1)) + [2 * n] + pairs, dtype=np.int64)


def group_theta(theta: np.ndarray, g0: int, g1: int) -> np.ndarray:
    """Theta (p_g x n_g) of the group's decoupled model from a full Theta (p x n) (module docstring)."""
    n = theta.shape[1]
    a_full = np.ascontiguousarray(theta[n:2 * n].T)
    d_over_t = portable.inv(a_full)
    a_g = portable.inv(np.ascontiguousarray(d_over_t[g0:g1, g0:g1]))
    gravity = portable.matvec(d_over_t, np.ascontiguousarray(theta[2 * n]))
    h1 = portable.matmul(d_over_t, np.ascontiguousarray(theta[2 * n + 1:].T))
    cols = group_psi_index(n, g0, g1)[2 * (g1 - g0) + 1:] - (2 * n + 1)
    h1_g = np.ascontiguousarray(h1[g0:g1][:, cols])
    return theta_from_blocks(a_g, portable.matvec(a_g, np.ascontiguousarray(gravity[g0:g1])), portable.matmul(a_g, h1_g))


def split_theta(theta: np.ndarray) -> np.ndarray:
    """The full Theta (p x n) of the decomposed model: each group's :func:`group_theta`, zero across groups."""
    n = theta.shape[1]
    out = np.zeros_like(theta)
    for g0, g1 in groups(n):
        idx = group_psi_index(n, g0, g1)
        out[np.ix_(idx, np.arange(g0, g1))] = group_theta(theta, g0, g1)
    return out


@dataclass(frozen=True)
class SplitIdentifier:
    """The decomposition step by step in NumPy (the oracle's): one :class:`KalmanIdentifier` per group on its psi.

    ``settings`` holds each group's :class:`KalmanSettings` (n_g outputs); the state is the full-size rows
    (n, m_max) and P (n, m_max, m_max) the compiled step keeps, each group in its top-left corner.
    """

    settings: tuple[KalmanSettings, ...]
    lag_mode: str = "literal"
    name: str = "kalman-split"

    def banks(self, n: int):
        return [(g0, g1, KalmanIdentifier(s, self.lag_mode)) for (g0, g1), s in zip(groups(n), self.settings)]

    def initial_state(self, theta0: np.ndarray):
        n = theta0.shape[1]
        rows, cov = np.zeros((n, m_max(n))), np.zeros((n, m_max(n), m_max(n)))
        for g0, g1, bank in self.banks(n):
            r, p = bank.initial_state(group_theta(theta0, g0, g1))
            m = r.shape[1]
            rows[g0:g1, :m], cov[g0:g1, :m, :m] = r, p
        return rows, cov

    def update(self, prev, lag, psi: np.ndarray, y: np.ndarray, n_lag: int = 1):
        n = y.shape[0]
        rows, cov = prev[0].copy(), prev[1].copy()
        gain, ok = 0.0, True
        for g0, g1, bank in self.banks(n):
            m = n_filter_params_group(g1 - g0)
            part = lambda s: (np.ascontiguousarray(s[0][g0:g1, :m]), np.ascontiguousarray(s[1][g0:g1, :m, :m]))  # noqa: E731
            (r, p), g, good, _ = bank.update(part(prev), part(lag), psi[group_psi_index(n, g0, g1)], y[g0:g1], n_lag)
            rows[g0:g1, :m], cov[g0:g1, :m, :m] = r, p
            if gain == gain:  # a nan from any group stays nan (as split_step)
                gain = g if g != g else max(gain, g)
            ok = ok and good
        return (rows, cov), gain, ok, ("" if ok else "Kalman covariance lost positive definiteness")

    def theta(self, state) -> np.ndarray:
        rows = state[0]
        n = rows.shape[0]
        out = np.zeros((n_params(n), n))
        out[:n] = np.eye(n)
        for g0, g1, bank in self.banks(n):
            m = n_filter_params_group(g1 - g0)
            t_g = bank.theta((rows[g0:g1, :m],))
            out[np.ix_(group_psi_index(n, g0, g1)[g1 - g0:], np.arange(g0, g1))] = t_g[g1 - g0:]
        return out


def m_max(n: int) -> int:
    return max(n_filter_params_group(g1 - g0) for g0, g1 in groups(n))


# The plug-in (archsim.contract): rows (n, m_max), P (n, m_max, m_max), group g in rows g0:g1, columns :m_g;
# consts = [compensated (0 or 1), G, (g0, g1) per group, phi scale (n m_max, per output), Q diagonal (n m_max),
# R (n)]; work = phi (m_max), dy (n), P phi (m_max), corrected dy (n), N Q (n m_max).

@njit(cache=True)
def split_step(rows_prev, cov_prev, rows_lag, cov_lag, psi, y, n_lag, consts, rows_out, cov_out, work):
    """The compiled update: per group its scaled regressor from psi, then :func:`kf_step` on its block."""
    n, mm = rows_prev.shape
    ng = int(consts[1])
    o = 2 + 2 * ng
    scale = consts[o:o + n * mm].reshape((n, mm))
    q_all = consts[o + n * mm:o + 2 * n * mm].reshape((n, mm))
    r_all = consts[o + 2 * n * mm:o + 2 * n * mm + n]
    phi = work[:mm]
    dy = work[mm:mm + n]
    pphi = work[mm + n:2 * mm + n]
    target = work[2 * mm + n:2 * mm + 2 * n]
    q_n = work[2 * mm + 2 * n:2 * mm + 2 * n + n * mm].reshape((n, mm))
    for i in range(n):
        dy[i] = y[i] - psi[i]
    for j in range(n):  # the unused tail of a smaller group's rows and P (none when the groups are equal)
        for a in range(mm):
            rows_out[j, a] = rows_prev[j, a]
            for b in range(mm):
                cov_out[j, a, b] = cov_prev[j, a, b]
    gain_max = 0.0
    ok = True
    for g in range(ng):
        g0 = int(consts[2 + 2 * g])
        g1 = int(consts[3 + 2 * g])
        ngr = g1 - g0
        m = ngr + 1 + ngr * (ngr + 1) // 2
        for a in range(ngr):
            phi[a] = psi[n + g0 + a] * scale[g0, a]
        phi[ngr] = psi[2 * n] * scale[g0, ngr]
        r = ngr + 1
        for i in range(g0, g1):
            for j in range(i, g1):
                phi[r] = psi[2 * n + 1 + i * n - i * (i - 1) // 2 + (j - i)] * scale[g0, r]
                r += 1
        dy_g = dy[g0:g1]
        q_g = q_all[g0:g1, :m]
        p_base = cov_prev[g0:g1, :m, :m]
        if consts[0] > 0.5:  # compensated: corrected innovation, P(k-N) + N Q (as kalman_step)
            compensated_dy(rows_prev[g0:g1, :m], rows_lag[g0:g1, :m], phi[:m], dy_g, target[g0:g1])
            dy_g = target[g0:g1]
            p_base = cov_lag[g0:g1, :m, :m]
            for j in range(g0, g1):
                for a in range(m):
                    q_n[j, a] = n_lag * q_all[j, a]
            q_g = q_n[g0:g1, :m]
        gain, s_min = kf_step(rows_prev[g0:g1, :m], p_base, rows_lag[g0:g1, :m], cov_lag[g0:g1, :m, :m], phi[:m],
                              dy_g, q_g, r_all[g0:g1], rows_out[g0:g1, :m], cov_out[g0:g1, :m, :m], pphi[:m],
                              (0.0, np.full((g1 - g0, m), np.inf)))  # no safeguards (the bank's are off noise-free)
        if gain != gain:
            gain_max = gain
        elif gain > gain_max:
            gain_max = gain
        ok = ok and s_min > 0.0
    return gain_max, ok and np.isfinite(gain_max)


@njit(cache=True)
def split_theta_step(rows, consts, out):
    """Theta (p x n) of (4.18) from the groups' scaled rows, every arm-wrist entry zero (module docstring)."""
    n, mm = rows.shape
    ng = int(consts[1])
    scale = consts[2 + 2 * ng:2 + 2 * ng + n * mm].reshape((n, mm))
    for i in range(out.shape[0]):
        for j in range(n):
            out[i, j] = 1.0 if i == j else 0.0
    for g in range(ng):
        g0 = int(consts[2 + 2 * g])
        g1 = int(consts[3 + 2 * g])
        ngr = g1 - g0
        for j in range(g0, g1):
            for a in range(ngr):
                out[n + g0 + a, j] = rows[j, a] * scale[j, a]
            out[2 * n, j] = rows[j, ngr] * scale[j, ngr]
            r = ngr + 1
            for i in range(g0, g1):
                for k in range(i, g1):
                    out[2 * n + 1 + i * n - i * (i - 1) // 2 + (k - i), j] = rows[j, r] * scale[j, r]
                    r += 1


@dataclass(frozen=True)
class _Material:
    """What the rule reads, per group: nominal Theta along the path, with the payload at q_0, torques, products, R."""

    theta_path: np.ndarray
    theta_payload0: np.ndarray
    tau_path: np.ndarray
    yc_path: np.ndarray
    residual_ms: np.ndarray


def group_material(ctx, model_scale: float, rated_payload_kg: float, omega_rad_s: float,
                   substep_s: float) -> list[_Material]:
    """The settings rule's inputs for each group's decoupled model (module docstring)."""
    spec, period_s = ctx.spec, ctx.period_s
    n = spec.n
    nominal = fastdyn.pack(spec, 0.0, model_scale)
    k_path = len(ctx.t_s) - 1
    theta_path = [nominal_theta(nominal, ctx.q_des[k], period_s) for k in range(k_path)]
    theta_payload0 = nominal_theta(fastdyn.pack(spec, rated_payload_kg, model_scale), ctx.q_des[0], period_s)
    tau_path = np.stack([fastdyn.rnea(nominal, *(np.ascontiguousarray(a[k], dtype=float)
                                                 for a in (ctx.q_des, ctx.qd_des, ctx.qdd_des)))
                         for k in range(k_path)])
    q_run, qd_run, tau_run = ctx.nominal_run(omega_rad_s, substep_s)
    exact = fastdyn.pack(spec)
    theta_run = [nominal_theta(exact, q_run[k - 1], period_s) for k in range(1, len(tau_run))]
    out = []
    for g0, g1 in groups(n):
        residual = []
        for k in range(1, len(tau_run)):
            psi = regressor_ref(qd_run[k - 1][g0:g1], tau_run[k - 1][g0:g1])
            residual.append(qd_run[k][g0:g1] - portable.matvec(np.ascontiguousarray(group_theta(theta_run[k - 1], g0, g1).T), psi))
        out.append(_Material(np.stack([group_theta(t, g0, g1) for t in theta_path]),
                             group_theta(theta_payload0, g0, g1), tau_path[:, g0:g1],
                             np.stack([products_ref(ctx.qd_des[k][g0:g1]) for k in range(k_path)]),
                             portable.mean_axis0(np.square(residual))))
    return out


_SETTINGS: dict[tuple, tuple[KalmanSettings, ...]] = {}


def split_settings(ctx, model_scale: float, rated_payload_kg: float, omega_rad_s: float, substep_s: float,
                   q_factor: float) -> tuple[KalmanSettings, ...]:
    """Each group's settings by the default identifier's rule (cached in the process: sweeps reuse them)."""
    key = (ctx.key, model_scale, rated_payload_kg, omega_rad_s, substep_s, q_factor)
    if key not in _SETTINGS:
        if len(_SETTINGS) >= 64:
            _SETTINGS.pop(next(iter(_SETTINGS)))
        _SETTINGS[key] = tuple(settings_rule(g.theta_path, g.theta_payload0, g.tau_path, g.yc_path, g.residual_ms,
                                             q_factor)
                               for g in group_material(ctx, model_scale, rated_payload_kg, omega_rad_s, substep_s))
    return _SETTINGS[key]


def _setup(cfg, ctx, theta0, samples_per_step) -> IdentifierSetup:
    n = ctx.spec.n
    # The default identifier's factors, at their defaults: its options are refused for another identifier.
    rule = split_settings(ctx, cfg.model_scale, cfg.get("identifier.kalman.rated_payload_kg"), cfg.omega_rad_s,
                          cfg.substep_s, cfg.get("identifier.kalman.q_factor"))
    settings = tuple(adjusted_settings(s, cfg.get("identifier.kalman.r_factor"), cfg.noise_rad, ctx.period_s, samples_per_step)
                     for s in rule)
    ident = SplitIdentifier(settings, lag_mode=cfg.resolved_lag_mode())
    rows, cov = ident.initial_state(theta0)
    mm = rows.shape[1]
    scale, q_diag = np.ones((n, mm)), np.zeros((n, mm))
    bounds = []
    for (g0, g1, bank), s in zip(ident.banks(n), settings):
        m = n_filter_params_group(g1 - g0)
        scale[g0:g1, :m] = bank.phi_scale()
        q_diag[g0:g1, :m] = s.q_diag
        bounds += [g0, g1]
    r_var = np.concatenate([s.r_var for s in settings])
    consts = np.concatenate([[1.0 if ident.lag_mode == "compensated" else 0.0, float(len(settings))],
                             np.array(bounds, dtype=float), scale.ravel(), q_diag.ravel(), r_var])
    return IdentifierSetup(rows0=rows, cov0=cov, consts=consts, work_size=2 * mm + 2 * n + n * mm,
                           q_trace=portable.total(q_diag), reference=ident)


__all__ = ["groups", "group_theta", "split_theta", "group_psi_index", "SplitIdentifier", "split_step",
           "split_theta_step", "split_settings", "n_filter_params_group"]
