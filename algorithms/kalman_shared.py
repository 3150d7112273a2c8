"""One random-walk Kalman filter for all joints, with one shared covariance: the bank's model at the RLS's cost.

The same model as the default identifier (:mod:`archsim.algorithms.kalman`):
the identity block of Theta fixed, ``dy_j = y_j(k) - y_j(k-1) = theta_j^T
phi(k)`` with the scaled regressor ``phi`` (m = p - n = 28 parameters per
output for n = 6), and a random walk on the parameters.  The bank runs n
filters, each with its own P_j (m x m), Q_j and R_j: n covariance updates a
sample, 8176 multiplications for n = 6.

Every output's measurement has the same regressor, so in normalised
covariances ``P~_j = P_j / R_j`` the bank's gain is
``K_j = P~_j phi / (phi^T P~_j phi + 1)`` and its update
``P~_j <- P~_j - K_j phi^T P~_j + Q_j / R_j``: the R_j are gone.  If the
normalised P~_j are the same for every j, so are the gains, and one P~ serves
all outputs: the structure of the thesis's multivariable RLS (one P, one gain
vector, n innovations, Sect. 5.1) with the bank's scaling and random walk.
This is equivalent to dividing each joint's output by the standard deviation
of its residual, sqrt(R_j).

The bank's settings (:func:`~archsim.algorithms.kalman_rule.settings_rule`) give
P~0_j and Q~_j per joint; the shared filter needs one diagonal of each.  The
rule, fixed before any run (docs/algorithms.md, "The shared covariance"),
merges them per parameter by the geometric mean over the joints: a
filter's behaviour depends on the ratio of P to R on a logarithmic scale (the
bank's errors are flat over four decades of Q), and the geometric mean
mistunes every joint by a factor and its reciprocal at worst, the same in
both directions.  The element-wise maximum over-trusts the regressor for the
joints with the smallest ratio, the minimum under-trusts it for the largest;
``identifier.kalman-shared.merge`` keeps them (and the arithmetic mean) as
sensitivity cases.

Lag (Sect. 5.3.2): as the bank.  ``literal``: innovation and gain from the
state N samples old, the correction added to the newest state.
``compensated`` (the default): the innovation corrected to the newest rows
and ``P(k) = (P(k-N) + N Q)_posterior``.  At N <= 1 both are the same
arithmetic.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numba import njit

from archsim.algorithms.kalman import add_rows_times, compensated_dy, kalman_theta, scaled_inputs
from archsim.algorithms.kalman_rule import KalmanSettings, rule_settings, scaled_params
from archsim.dynamics import portable
from archsim.contract import IdentifierSetup

#: How the per-joint normalised diagonals are merged into one (the rule's is the first).
MERGES = ("geometric", "max", "min", "arithmetic")

__all__ = ["MERGES", "SharedSettings", "SharedKalmanIdentifier", "shared_settings", "shared_kf_step",
           "shared_kf_step_ref", "kalman_shared_step", "kalman_theta"]


@njit(cache=True)
def shared_kf_step(th_prev, p_prev, th_lag, p_lag, phi, dy, q_diag, th_out, p_out, pphi, gain):
    """One Kalman update of all n outputs with one normalised covariance, into ``th_out``, ``p_out``.

    Shapes: ``th (n, m)``, ``p (m, m)``, ``phi (m)``, ``dy (n)``, ``q_diag (m)``;
    work ``pphi (m)`` and ``gain (m)``.  Measurement noise 1 (the outputs are
    normalised).  Returns ``(g, s)``: the gain ``g = phi^T PHI / s`` (the
    analogue of RLS's r / (1 + r); nan if P or phi is not finite) and the
    innovation variance ``s = 1 + phi^T (P_lag + Q) phi`` (<= 0: the covariance
    lost positive definiteness; then the previous state is kept).
    """
    nout, m = th_prev.shape
    for a in range(m):  # PHI = (P_lag + Q) phi: each row's sum from Q_aa phi_a, in the bank's order
        pphi[a] = q_diag[a] * phi[a]
    add_rows_times(p_lag, phi, pphi)
    quad = 0.0
    for a in range(m):
        quad += phi[a] * pphi[a]
    s = quad + 1.0
    if not s > 0.0:
        for a in range(m):
            for j in range(nout):
                th_out[j, a] = th_prev[j, a]
            for b in range(m):
                p_out[a, b] = p_prev[a, b]
        return np.nan, s
    g = quad / s
    for a in range(m):
        gain[a] = pphi[a] / s
    for j in range(nout):
        pred = 0.0
        for a in range(m):
            pred += th_lag[j, a] * phi[a]
        e = dy[j] - pred
        for a in range(m):
            th_out[j, a] = th_prev[j, a] + gain[a] * e
    for a in range(m):  # the upper triangle, mirrored
        ka = gain[a]
        p_out[a, a] = (p_prev[a, a] - ka * pphi[a]) + q_diag[a]
        for b in range(a + 1, m):
            v = p_prev[a, b] - ka * pphi[b]
            p_out[a, b] = v
            p_out[b, a] = v
    return g, s


def shared_kf_step_ref(th_prev, p_prev, th_lag, p_lag, phi, dy, q_diag):
    """NumPy reference of :func:`shared_kf_step`: ``(th, p, g)``."""
    pl = p_lag + np.diag(q_diag)
    pphi = pl @ phi
    s = 1.0 + phi @ pphi
    k = pphi / s
    th = th_prev + np.outer(dy - th_lag @ phi, k)
    p = p_prev + np.diag(q_diag) - np.outer(k, pphi)
    return th, p, phi @ pphi / s


@dataclass(frozen=True)
class SharedSettings:
    """Scales and the merged normalised covariances (scaled coordinates, outputs divided by sqrt(R_j))."""

    u_scale: np.ndarray   # (n,) as KalmanSettings
    yc_scale: np.ndarray  # (n(n+1)/2,)
    p0_diag: np.ndarray   # (m,) P~(0) = merge_j P0_j / R_j
    q_diag: np.ndarray    # (m,) Q~ = merge_j Q_j / R_j


def _merge(x: np.ndarray, how: str) -> np.ndarray:
    """(n, m) -> (m,): each column merged over the n joints, in a fixed order (portable)."""
    if how not in MERGES:
        raise ValueError(f"merge {how!r} not in {MERGES}")
    n = x.shape[0]
    if how == "max":
        return x.max(axis=0)
    if how == "min":
        return x.min(axis=0)
    out = np.zeros(x.shape[1])
    if how == "arithmetic":
        for j in range(n):
            out += x[j]
        return out / n
    # geometric: by IEEE arithmetic alone (portable.geometric_mean); 0 where any joint's entry is 0
    pos = np.all(x > 0, axis=0)
    out = np.zeros(x.shape[1])
    if pos.any():
        out[pos] = portable.geometric_mean_columns(x[:, pos])
    return out


def shared_settings(bank: KalmanSettings, merge: str = "geometric") -> SharedSettings:
    """The shared filter's settings from the bank's rule (module docstring): normalise by R_j, then merge."""
    r = np.asarray(bank.r_var, dtype=float)[:, None]
    return SharedSettings(bank.u_scale, bank.yc_scale, _merge(bank.p0_diag / r, merge), _merge(bank.q_diag / r, merge))


@dataclass(frozen=True)
class SharedKalmanIdentifier:
    """The NumPy-level identifier (the oracle's): state (rows (n, m) scaled, P~ stack (1, m, m))."""

    settings: SharedSettings
    lag_mode: str = "compensated"
    name: str = "kalman-shared"

    def phi_scale(self) -> np.ndarray:
        s = self.settings
        return np.concatenate([1.0 / s.u_scale, [1.0], 1.0 / s.yc_scale])

    def initial_state(self, theta0: np.ndarray):
        rows = scaled_params(theta0, self.settings.u_scale, self.settings.yc_scale)
        return (rows.copy(), np.diag(self.settings.p0_diag)[None].copy())

    def update(self, prev, lag, psi: np.ndarray, y: np.ndarray, n_lag: int = 1):
        """One update through the compiled :func:`shared_kf_step` (so the oracle's loop equals the kernel's
        bit for bit); :func:`shared_kf_step_ref` is its NumPy check."""
        th_prev, p_prev = prev
        th_lag, p_lag = lag
        n, m = th_prev.shape
        phi = psi[n:] * self.phi_scale()
        dy = y - psi[:n]
        q_diag, p_base = self.settings.q_diag, p_prev[0]
        if self.lag_mode == "compensated":
            target = np.empty(n)
            compensated_dy(th_prev, th_lag, phi, dy, target)
            dy, p_base, q_diag = target, p_lag[0], float(n_lag) * q_diag
        th = np.empty_like(th_prev)
        p_new = np.empty_like(p_prev)
        g, s = shared_kf_step(th_prev, p_base, th_lag, p_lag[0], phi, dy, q_diag, th, p_new[0], np.empty(m),
                              np.empty(m))
        ok = s > 0.0 and np.isfinite(g)
        return (th, p_new), g, ok, ("" if ok else "Kalman covariance lost positive definiteness")

    def theta(self, state) -> np.ndarray:
        rows = state[0]
        return np.vstack([np.eye(rows.shape[0]), (rows * self.phi_scale()).T])


# The plug-in (archsim.contract): rows = the scaled rows (n, m), covariance stack = P~ (1, m, m);
# consts = [phi_scale (m), Q~ diagonal (m), compensated (0 or 1)]; work = phi (m), dy (n), PHI (m),
# gain (m), corrected dy (n), N Q~ (m).  Theta for the controller: kalman.kalman_theta (same rows, same consts[:m]).

@njit(cache=True)
def kalman_shared_step(rows_prev, cov_prev, rows_lag, cov_lag, psi, y, n_lag, consts, rows_out, cov_out, work):
    """The compiled update of the plug-in: the scaled regressor, then :func:`shared_kf_step` in its lag mode."""
    n, m = rows_prev.shape
    q_diag = consts[m:2 * m]
    phi = work[:m]
    dy = work[m:m + n]
    scaled_inputs(psi, y, consts, phi, dy)
    p_base = cov_prev[0]
    if consts[2 * m] > 0.5:  # compensated: corrected innovation, P(k-N) + N Q
        target = work[3 * m + n:3 * m + 2 * n]
        compensated_dy(rows_prev, rows_lag, phi, dy, target)
        dy = target
        p_base = cov_lag[0]
        q_n = work[3 * m + 2 * n:4 * m + 2 * n]
        for a in range(m):
            q_n[a] = n_lag * q_diag[a]
        q_diag = q_n
    g, s = shared_kf_step(rows_prev, p_base, rows_lag, cov_lag[0], phi, dy, q_diag, rows_out, cov_out[0],
                          work[m + n:2 * m + n], work[2 * m + n:3 * m + n])
    return g, s > 0.0 and np.isfinite(g)


def settings_for(cfg, ctx, samples_per_step: int) -> SharedSettings:
    """The bank's rule for one run (its own factors), merged into one diagonal by ``merge``."""
    bank = rule_settings(cfg, ctx, samples_per_step, "identifier.kalman-shared")
    return shared_settings(bank, cfg.get("identifier.kalman-shared.merge"))


def rule(cfg, ctx) -> dict:
    """The settings the rule picks for one run at the sample rate (the plug-in declaration's ``rule``), by field."""
    settings = settings_for(cfg, ctx, 1)
    return {f.name: getattr(settings, f.name) for f in fields(settings)}


def _setup(cfg, ctx, theta0, samples_per_step) -> IdentifierSetup:
    settings = settings_for(cfg, ctx, samples_per_step)
    ident = SharedKalmanIdentifier(settings, lag_mode=cfg.resolved_lag_mode())
    rows, p0 = ident.initial_state(theta0)
    n, m = rows.shape
    consts = np.concatenate([ident.phi_scale(), np.ascontiguousarray(settings.q_diag, dtype=float),
                             [1.0 if ident.lag_mode == "compensated" else 0.0]])
    return IdentifierSetup(rows0=rows, cov0=p0, consts=consts, work_size=4 * m + 2 * n, q_trace=portable.total(settings.q_diag),
                           reference=ident)
