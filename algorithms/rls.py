"""The thesis's identifier: multivariable RLS, steps 1-7 of Sect. 5.1, exactly as written.

``e = y(k) - Theta^T psi``, ``PHI = P psi``, ``TEMP = lambda + psi^T PHI``,
``L = PHI / TEMP``, ``Theta(k) = Theta(k-1) + L e^T``,
``P(k) = (P(k-1) - L PHI^T) / lambda`` with only the upper triangle of the
symmetric P computed (Sect. 5.1, "taking advantage of the fact that they are
symmetrical").

Pipelining (Sect. 5.3.2) changes steps 1-2 only: they use Theta(k-N) and
P(k-N), while steps 6-7 still add to the newest Theta(k-1), P(k-1).  The
caller passes both.  Nothing else is added: no bound, no reset.  What this
literal RLS does on the PUMA 600 is a result archsim reports (docs/algorithms.md).

The ``compensated`` lag mode is what an engineer would build on a pipeline
(docs/algorithms.md, "Lag modes"): the last stage corrects the innovation to
the newest Theta, ``e = y - Theta(k-N)^T psi - (Theta(k-1) - Theta(k-N))^T psi``
(:func:`compensated_target`: n p multiplications, 2 n p additions), and P is
updated from the P the gain came from, ``P(k) = (P(k-N) - L PHI^T) / lambda``:
N interleaved recursions, each a standard RLS on every N-th sample, so P
stays positive definite whatever N.  At N <= 1 both modes are the same
arithmetic (bit for bit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from archsim.contract import IdentifierSetup


@njit(cache=True)
def rls_step(theta_prev, p_prev, theta_lag, p_lag, psi, y, lam, theta_out, p_out, p_psi, err):
    """One RLS recursion (steps 1-7) into ``theta_out``, ``p_out``.

    Returns ``(temp, gain)``: TEMP of step 3 (<= 0 means P has lost positive
    definiteness along psi; the gain is then inf, and nan if TEMP is nan) and
    the per-sample gain ``g = psi^T PHI / TEMP`` (nan if P or psi is not finite;
    PHI = P psi, Table 5.1's name, goes to the work vector ``p_psi``),
    whose delayed-innovation stability bound is ``2 sin(pi / (2 (2N - 1)))``.
    """
    npar, nout = theta_prev.shape
    for j in range(nout):  # step 1
        acc = y[j]
        for i in range(npar):
            acc -= theta_lag[i, j] * psi[i]
        err[j] = acc
    for i in range(npar):  # step 2
        acc = 0.0
        for c in range(npar):
            acc += p_lag[i, c] * psi[c]
        p_psi[i] = acc
    r = 0.0  # step 3
    for i in range(npar):
        r += psi[i] * p_psi[i]
    temp = lam + r
    if not temp > 0.0:
        for i in range(npar):
            for j in range(nout):
                theta_out[i, j] = theta_prev[i, j]
            for c in range(npar):
                p_out[i, c] = p_prev[i, c]
        # inf: P lost positive definiteness along psi; nan: P or psi is not finite.
        return temp, (np.inf if temp <= 0.0 else np.nan)
    for i in range(npar):  # steps 4-6
        li = p_psi[i] / temp
        for j in range(nout):
            theta_out[i, j] = theta_prev[i, j] + li * err[j]
    for i in range(npar):  # step 7, upper triangle then mirror
        li = p_psi[i] / temp
        for c in range(i, npar):
            v = (p_prev[i, c] - li * p_psi[c]) / lam
            p_out[i, c] = v
            p_out[c, i] = v
    return temp, r / temp


def rls_step_ref(theta_prev, p_prev, theta_lag, p_lag, psi, y, lam):
    """NumPy reference of :func:`rls_step` (full matrices, then symmetrised from the upper triangle)."""
    e = y - theta_lag.T @ psi
    p_psi = p_lag @ psi
    temp = lam + psi @ p_psi
    gain_vec = p_psi / temp
    theta = theta_prev + np.outer(gain_vec, e)
    p_new = (p_prev - np.outer(gain_vec, p_psi)) / lam
    p_new = np.triu(p_new) + np.triu(p_new, 1).T
    return theta, p_new, temp, (psi @ p_psi) / temp


@dataclass(frozen=True)
class ThesisRLS:
    """RLS of Sect. 5.1 with ``P(0) = alpha I`` and forgetting factor ``lam``.

    The dataclass's defaults are Sect. 2.7's (``alpha = 1000``, ``lam = 1``: its
    single-input examples, "P ... initialized to alpha I where alpha = 1000.0"); the
    plug-in's defaults for the closed loop come from a rule fixed in advance
    (:mod:`archsim.algorithms.rls_rule`), since the thesis gives none for Chapters 4-5.
    Where each claim holds over alpha x lambda is reported separately
    (:mod:`archsim.experiments.windows`).
    """

    alpha: float = 1000.0
    lam: float = 1.0
    lag_mode: str = "literal"
    name: str = "thesis"

    def initial_state(self, theta0: np.ndarray):
        p = theta0.shape[0]
        return (theta0.copy(), self.alpha * np.eye(p))

    def update(self, prev, lag, psi: np.ndarray, y: np.ndarray, n_lag: int = 1):
        """(state, gain, ok, why): one recursion with steps 1-2 on ``lag``, 6-7 on ``prev`` (module docstring)."""
        theta_prev, p_prev = prev
        theta_lag, p_lag = lag
        if self.lag_mode == "compensated":
            target = np.empty(theta_prev.shape[1])
            compensated_target(theta_prev, theta_lag, psi, y, target)
            y, p_prev = target, p_lag
        theta = np.empty_like(theta_prev)
        p_new = np.empty_like(p_prev)
        p_psi = np.empty(theta_prev.shape[0])
        err = np.empty(theta_prev.shape[1])
        temp, gain = rls_step(theta_prev, p_prev, theta_lag, p_lag, psi, y, self.lam, theta, p_new, p_psi, err)
        ok = temp > 0.0 and np.isfinite(gain)
        return (theta, p_new), gain, ok, ("" if ok else "RLS covariance lost positive definiteness (TEMP <= 0)")

    @staticmethod
    def theta(state) -> np.ndarray:
        return state[0]


@njit(cache=True)
def compensated_target(theta_prev, theta_lag, psi, y, out):
    """``y - (Theta(k-1) - Theta(k-N))^T psi``: with it as the measurement, step 1 on Theta(k-N) gives the
    innovation of the newest Theta (the compensated mode's correction; exactly y when the two are one)."""
    npar, nout = theta_prev.shape
    for j in range(nout):
        acc = 0.0
        for i in range(npar):
            acc += (theta_prev[i, j] - theta_lag[i, j]) * psi[i]
        out[j] = y[j] - acc


# The plug-in (archsim.contract): state rows = Theta (p, n), covariance stack = P as (1, p, p),
# consts = [lambda, compensated (0 or 1)], work = PHI (p), the innovation (n), the corrected target (n).

@njit(cache=True)
def thesis_step(rows_prev, cov_prev, rows_lag, cov_lag, psi, y, n_lag, consts, rows_out, cov_out, work):
    """The compiled update of the plug-in: :func:`rls_step` on the ring buffers' views, in its lag mode."""
    npar, nout = rows_prev.shape
    p_base = cov_prev[0]
    if consts[1] > 0.5:  # compensated: corrected innovation, P from the P the gain came from
        target = work[npar + nout:npar + 2 * nout]
        compensated_target(rows_prev, rows_lag, psi, y, target)
        y = target
        p_base = cov_lag[0]
    temp, gain = rls_step(rows_prev, p_base, rows_lag, cov_lag[0], psi, y, consts[0], rows_out, cov_out[0],
                          work[:npar], work[npar:npar + nout])
    return gain, temp > 0.0 and np.isfinite(gain)


@njit(cache=True)
def thesis_theta(rows, consts, out):
    out[:] = rows


def _setup(cfg, ctx, theta0, samples_per_step) -> IdentifierSetup:
    """The plug-in's set-up: alpha and lambda as given, else the rule's (:mod:`archsim.algorithms.rls_rule`)."""
    alpha, lam = cfg.get("identifier.thesis.alpha"), cfg.get("identifier.thesis.lambda")
    if alpha is None or lam is None:
        from archsim.algorithms.rls_rule import thesis_settings  # noqa: PLC0415 - only when the rule is used

        rule = thesis_settings(ctx, cfg.model_scale, cfg.get("identifier.thesis.rated_payload_kg"), cfg.omega_rad_s,
                               cfg.substep_s)
        alpha = float(rule.alpha) if alpha is None else alpha
        lam = float(rule.lam) if lam is None else lam
    ident = ThesisRLS(alpha=alpha, lam=lam, lag_mode=cfg.resolved_lag_mode())
    theta, p0 = ident.initial_state(theta0)
    npar, nout = theta.shape
    consts = np.array([float(ident.lam), 1.0 if ident.lag_mode == "compensated" else 0.0])
    return IdentifierSetup(rows0=theta, cov0=p0[None], consts=consts, work_size=npar + 2 * nout, q_trace=0.0,
                           reference=ident, startup_samples=cfg.get("identifier.thesis.startup_samples"))
