"""The default identifier's set-up (the plug-in declaration's ``setup``): the rule's settings for the run
(:mod:`archsim.algorithms.kalman_rule`) and its safeguards packed into the compiled step's constants
(:mod:`archsim.algorithms.kalman`), with its NumPy reference (:mod:`archsim.algorithms.kalman_reference`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from archsim.algorithms.kalman_reference import KalmanIdentifier
from archsim.algorithms.kalman_rule import rule_settings
from archsim.algorithms.safeguard import safeguards
from archsim.contract import IdentifierSetup
from archsim.dynamics import portable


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
