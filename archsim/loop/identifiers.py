"""Which identifier a run uses, and the settings rule that configures the default one.

* ``kalman`` (default): :class:`archsim.algorithms.kalman.KalmanIdentifier`, settings from
  :func:`archsim.algorithms.kalman.settings_rule` on the nominal model and the commanded
  path, plus the residual of the exact nominal model in a nominal closed-loop
  (computed-torque) run with the same T, gains and speed;
* ``thesis``: :class:`archsim.algorithms.rls.ThesisRLS`, Sect. 5.1 exactly as written;
* ``frozen``: Theta stays at its q_0 value (no adaptation).
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import numpy as np
import pinocchio as pin

from archsim.algorithms.actc import nominal_theta
from archsim.algorithms.kalman import FrozenIdentifier, KalmanIdentifier, KalmanSettings, settings_rule
from archsim.algorithms.regressor import products_ref, regressor_ref
from archsim.algorithms.rls import ThesisRLS
from archsim.dynamics.robot import build_model

IDENTIFIERS = ("kalman", "thesis", "frozen")


def make_identifier(cfg, ctx, unit: int = 1):
    """The identifier of ``cfg`` (a :class:`archsim.loop.run.LoopConfig`) for the run context ``ctx``.

    ``unit`` > 1: the identifier's own model is discretised at unit * T (reduced
    rate, reading "period"); its covariances scale accordingly (docs/algorithms.md).
    """
    if cfg.identifier == "thesis":
        return ThesisRLS(alpha=cfg.thesis_alpha, lam=cfg.thesis_lambda)
    if cfg.identifier == "frozen":
        return FrozenIdentifier()
    settings = kalman_settings(
        cfg.robot, cfg.trajectory, cfg.speed_m_s, cfg.timing.period_s, cfg.model_scale,
        cfg.rated_payload_kg, cfg.omega_rad_s, cfg.substep_s, cfg.kalman_q_factor,
    )
    if cfg.kalman_r_factor != 1.0:
        # The gain sweep's "noise ratio": R scaled, P0 and Q kept; larger R, smaller gain g.
        settings = KalmanSettings(settings.u_scale, settings.yc_scale, settings.p0_diag, settings.q_diag, settings.r_var * cfg.kalman_r_factor)
    if cfg.noise_rad > 0:
        # A known encoder noise sigma enters dy = y(k) - y(k-1) through the
        # differenced velocity (n_k - 2 n_(k-1) + n_(k-2)) / T: variance 6 sigma^2 / T^2.
        extra = 6.0 * cfg.noise_rad**2 / cfg.timing.period_s**2
        settings = KalmanSettings(settings.u_scale, settings.yc_scale, settings.p0_diag, settings.q_diag, settings.r_var + extra)
    if unit > 1:
        settings = KalmanSettings(
            settings.u_scale, settings.yc_scale, settings.p0_diag * unit**2, settings.q_diag * unit**3, settings.r_var * unit
        )
    return KalmanIdentifier(settings)


@lru_cache(maxsize=64)
def kalman_settings(robot, trajectory, speed_m_s, period_s, model_scale, rated_payload_kg, omega_rad_s, substep_s, q_factor) -> KalmanSettings:
    """The rule's settings for one (robot, path, speed, T); cached, since sweeps reuse them."""
    from archsim.loop.run import LoopConfig, context, simulate  # noqa: PLC0415 - the rule runs a nominal loop

    ctx = context(robot, trajectory, speed_m_s, period_s)
    spec = ctx.spec
    nominal = build_model(spec, mass_scale=model_scale)
    data = nominal.createData()
    k_path = len(ctx.t_s) - 1
    theta_path = np.stack([nominal_theta(nominal, data, ctx.q_des[k], period_s) for k in range(k_path)])
    loaded = build_model(spec, payload_kg=rated_payload_kg, mass_scale=model_scale)
    theta_payload0 = nominal_theta(loaded, loaded.createData(), ctx.q_des[0], period_s)
    tau_path = np.stack([pin.rnea(nominal, data, ctx.q_des[k], ctx.qd_des[k], ctx.qdd_des[k]) for k in range(k_path)])
    yc_path = np.stack([products_ref(ctx.qd_des[k]) for k in range(k_path)])

    # Residual of the exact model in a nominal closed-loop run: computed torque on the
    # unscaled arm with its own model (the residual is the discretisation error of
    # (4.13); a model scale error changes it little, so it is not re-run per scale).
    # The reference engine, on Pinocchio's model as before the compiled loop existed: the
    # compiled ct uses fastdyn's (~1e-13 apart), and the Kalman-identified loop amplifies a
    # 1e-15 relative change of R to ~1e-3 rad (docs/plant.md), so the engine must not move R.
    base = LoopConfig(
        robot=robot, trajectory=trajectory, speed_m_s=speed_m_s, controller="ct", engine="python",
        omega_rad_s=omega_rad_s, substep_s=substep_s,
    )
    run = simulate(replace(base, timing=replace(base.timing, period_s=period_s)))
    exact = build_model(spec)
    exact_data = exact.createData()
    residual = []
    for k in range(1, len(run.tau_nm)):
        theta_k = nominal_theta(exact, exact_data, run.q_rad[k - 1], period_s)
        psi = regressor_ref(run.qd_rad_s[k - 1], run.tau_nm[k - 1])
        residual.append(run.qd_rad_s[k] - theta_k.T @ psi)
    residual_ms = np.mean(np.square(residual), axis=0)
    return settings_rule(theta_path, theta_payload0, tau_path, yc_path, residual_ms, q_factor)

