"""The thesis RLS's P(0) = alpha I and lambda from a rule of the nominal model and the commanded path.

The thesis gives no P(0) and no lambda for Chapters 4-5 (Sect. 2.7's 1000 I and
lambda = 1 are those of its single-input examples), so archsim fixes them by a
rule registered in advance (docs/reproduction.md, "The reading registered in
advance"), the principle of the default identifier's rule
(:func:`archsim.algorithms.kalman_rule.settings_rule`) without its scaling:

* an RLS with weight 1 is the Kalman filter of a constant parameter with prior
  covariance r P(0) (r the equation error's variance), so P(0) = prior variance / r.
  Per entry (i, j) of the blocks A', B', C' of Theta: d_ij = the largest deviation
  of the nominal Theta_ij along the commanded path from Theta_ij(q_0) + the change
  a rated payload makes at q_0; r_j = the mean-square one-step residual of the
  exact nominal model in a nominal run.  ``alpha`` = the mean of d_ij^2 / r_j
  (the scalar P(0) with the trace of the diagonal one: the thesis starts P as
  alpha I);
* ``lambda = 1 - 1 / N_eff``, N_eff = the samples over which the nominal Theta
  changes by its own uncertainty, sqrt(sum d^2 / r) / sqrt(sum s^2 / r) with s_ij
  the rms per-sample change along the path (at least 1; no change: lambda = 1).

Everything in fixed-order sums (:mod:`archsim.dynamics.portable`), elementwise
otherwise: the same bits on every CPU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from archsim.algorithms import kalman_rule
from archsim.algorithms.settings_store import cached
from archsim.dynamics import portable


@dataclass(frozen=True)
class ThesisSettings:
    """The rule's P(0) scale, forgetting factor and memory (0-d arrays, as stored)."""

    alpha: np.ndarray
    lam: np.ndarray
    n_eff: np.ndarray


_FIELDS = ("alpha", "lam", "n_eff")


def thesis_rule(theta_path: np.ndarray, theta_payload0: np.ndarray, residual_ms: np.ndarray) -> ThesisSettings:
    """The rule (module docstring) from the nominal Theta along the path (K, p, n), Theta at q_0 with the
    rated payload (p, n) and the residual's mean square per output (n,)."""
    n = theta_path.shape[-1]
    rows = theta_path[:, n:, :]  # A', B', C': the identity block is known exactly
    r_var = np.maximum(np.asarray(residual_ms, dtype=float), np.finfo(float).tiny)
    deviation = np.max(np.abs(rows - rows[0]), axis=0) + np.abs(theta_payload0[n:] - rows[0])
    prior = deviation**2 / r_var  # (p - n, n): prior variance over the equation error's, per entry
    alpha = portable.total(prior) / prior.size
    drift = portable.mean_axis0(np.diff(rows, axis=0) ** 2) / r_var if len(rows) > 1 else np.zeros_like(prior)
    moved = portable.total(drift)
    n_eff = max(math.sqrt(portable.total(prior) / moved), 1.0) if moved > 0 else math.inf
    lam = 1.0 - 1.0 / n_eff if math.isfinite(n_eff) else 1.0
    return ThesisSettings(np.array(alpha), np.array(lam), np.array(n_eff))


_SETTINGS: dict[tuple, ThesisSettings] = {}


def thesis_settings(ctx, model_scale: float, rated_payload_kg: float, omega_rad_s: float,
                    substep_s: float) -> ThesisSettings:
    """The rule's settings for one (robot, path, speed, T); cached in the process and on disk as the default
    identifier's are (:func:`archsim.algorithms.settings_store.cached`)."""
    key = ("thesis-rule", ctx.key, model_scale, rated_payload_kg, omega_rad_s, substep_s)

    def compute() -> ThesisSettings:
        theta_path, theta_payload0, _, _, residual_ms = kalman_rule.prior_inputs(ctx, *key[2:])
        return thesis_rule(theta_path, theta_payload0, residual_ms)

    return cached(_SETTINGS, ctx, key, compute, "thesis_settings", ThesisSettings, _FIELDS, __name__)


def rule(cfg, ctx) -> dict:
    """The settings the rule picks for one run (the plug-in declaration's ``rule``): alpha, lambda, N_eff."""
    s = thesis_settings(ctx, cfg.model_scale, cfg.get("identifier.thesis.rated_payload_kg"), cfg.omega_rad_s,
                        cfg.substep_s)
    return {"alpha": float(s.alpha), "lambda": float(s.lam), "n_eff": float(s.n_eff)}
