"""The default identifier's settings, fixed by a rule before any run (docs/algorithms.md, "The default identifier").

From the nominal model and the commanded path, never fitted to a result: ``P0`` = (largest deviation of the
nominal parameters from Theta(q_0) along the path + the change a rated payload causes)^2, ``Q`` = (rms
per-sample change of the nominal parameters along the path)^2, ``R`` = mean-square one-step residual of the
exact nominal model in a nominal closed-loop run.  That run is the loop's own: computed torque with the
exact model on the nominal arm (:meth:`archsim.loop.run.Context.nominal_run`), so the rule re-implements
no closed loop.  The settings are cached (:mod:`archsim.algorithms.settings_store`).  The thesis RLS's rule
(:mod:`archsim.algorithms.rls_rule`) and the decomposition's (:mod:`archsim.algorithms.kalman_split`) take
their inputs from :func:`prior_inputs` too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from archsim.algorithms.actc import nominal_theta
from archsim.algorithms.regressor import products_ref, regressor_ref
from archsim.algorithms.settings_store import cached
from archsim.dynamics import fastdyn, portable


@dataclass(frozen=True)
class KalmanSettings:
    """Scales and covariances of the default identifier (all in scaled coordinates)."""

    u_scale: np.ndarray   # (n,) max |tau_nom,j| on the commanded path, N m
    yc_scale: np.ndarray  # (n(n+1)/2,) max |y_c,r| on the commanded path, (rad/s)^2
    p0_diag: np.ndarray   # (n, m)
    q_diag: np.ndarray    # (n, m)
    r_var: np.ndarray     # (n,) (rad/s)^2


_FIELDS = ("u_scale", "yc_scale", "p0_diag", "q_diag", "r_var")


def scaled_params(theta: np.ndarray, u_scale: np.ndarray, yc_scale: np.ndarray) -> np.ndarray:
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
    rows = scaled_params(theta_path, u_scale, yc_scale)  # (K, n, m)
    deviation = np.max(np.abs(rows - rows[0]), axis=0)
    payload = np.abs(scaled_params(theta_payload0, u_scale, yc_scale) - rows[0])
    p0 = (deviation + payload) ** 2
    steps = np.diff(rows, axis=0)
    q_diag = q_factor * portable.mean_axis0(steps**2) if len(steps) else np.zeros_like(p0)
    r_var = np.maximum(np.asarray(residual_ms, dtype=float), np.finfo(float).tiny)
    return KalmanSettings(u_scale, yc_scale, p0, q_diag, r_var)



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
    q_run, qd_run, tau_run = ctx.nominal_run(omega_rad_s, substep_s)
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
