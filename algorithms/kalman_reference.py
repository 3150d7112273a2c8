"""The default identifier in NumPy, the oracle loop's (tests/oracle_loop.py): :class:`KalmanIdentifier`, whose
update calls the compiled filter step (:func:`archsim.algorithms.kalman.kf_step`) so that it equals the kernel
bit for bit, and :func:`kf_step_ref`, that step written in NumPy, against which the compiled one is tested.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from archsim.algorithms.kalman import compensated_dy, kf_step
from archsim.algorithms.kalman_rule import KalmanSettings, scaled_params
from archsim.algorithms.safeguard import clamp_rows, gated_variance_ref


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
        rows = scaled_params(theta0, self.settings.u_scale, self.settings.yc_scale)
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
