"""archsim's default identifier: one Kalman filter per joint on the ACTC model, scaled, with a random walk.

Same model (4.17) and control law as the thesis, identified differently
(DESIGN.md, "A second round tried engineered identifiers"):

* the known identity block of Theta is fixed, and the filter identifies
  ``dy_j = y_j(k) - y_j(k-1) = theta_j^T phi(k)`` with
  ``phi = [U(k-1); -1; -y_c(k-1)]`` (m = n + 1 + n(n+1)/2 = 28 parameters per output);
* in scaled coordinates: ``U_j`` divided by ``max |tau_nom,j|`` and ``y_c,r`` by
  ``max |y_c,r|`` on the commanded path, so all regressors are O(1);
* parameters follow a random walk ``theta(k) = theta(k-1) + w``, ``w ~ N(0, Q)``.

Settings come from a rule fixed in advance (:func:`settings_rule`), computed
from the nominal model and the commanded path, never fitted to a result:
``P0`` = (largest deviation of the nominal parameters from Theta(q_0) along the
path + the change a rated payload causes)^2, ``Q`` = (rms per-sample change of the
nominal parameters along the path)^2, ``R`` = mean-square one-step residual of
the exact nominal model in a nominal closed-loop run.

Lag (Sect. 5.3.2) is applied as for the thesis's RLS: innovation and gain from
the state N samples old, the correction added to the newest state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


@njit(cache=True)
def kf_step(th_prev, p_prev, th_lag, p_lag, phi, dy, q_diag, r_var, th_out, p_out, pphi):
    """One scalar-measurement Kalman update per output j into ``th_out``, ``p_out``.

    Shapes: ``th (n, m)``, ``p (n, m, m)``, ``phi (m)``, ``dy (n)``, ``q_diag (n, m)``,
    ``r_var (n)``.  Returns ``(gain_max, s_min)``: the largest per-output gain
    ``g_j = phi^T P phi / (phi^T P phi + R_j)`` (the analogue of RLS's r / (1 + r))
    and the smallest innovation variance (<= 0 means a covariance lost
    positive definiteness).  The gain is nan if an innovation variance or a
    gain is (P, phi or R not finite).
    """
    nout, m = th_prev.shape
    gain_max = 0.0
    s_min = np.inf
    finite = True
    for j in range(nout):
        for a in range(m):  # P_lag + Q, times phi
            acc = q_diag[j, a] * phi[a]
            for b in range(m):
                acc += p_lag[j, a, b] * phi[b]
            pphi[a] = acc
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
        g = quad / s
        if g > gain_max:
            gain_max = g
        elif g != g:
            finite = False
        e = dy[j] - pred
        for a in range(m):
            th_out[j, a] = th_prev[j, a] + pphi[a] / s * e
        for a in range(m):
            ka = pphi[a] / s
            for b in range(a, m):
                v = p_prev[j, a, b] - ka * pphi[b]
                if a == b:
                    v += q_diag[j, a]
                p_out[j, a, b] = v
                p_out[j, b, a] = v
    return (gain_max if finite else np.nan), s_min


def kf_step_ref(th_prev, p_prev, th_lag, p_lag, phi, dy, q_diag, r_var):
    """NumPy reference of :func:`kf_step`."""
    th = th_prev.copy()
    p = p_prev.copy()
    gains = []
    for j in range(th_prev.shape[0]):
        pl = p_lag[j] + np.diag(q_diag[j])
        pphi = pl @ phi
        s = phi @ pphi + r_var[j]
        k = pphi / s
        th[j] = th_prev[j] + k * (dy[j] - th_lag[j] @ phi)
        p[j] = p_prev[j] + np.diag(q_diag[j]) - np.outer(k, pphi)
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
        Multiplies Q (the "noise ratio" of the gain sweep); 1 is the rule.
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
    q_diag = q_factor * np.mean(steps**2, axis=0) if len(steps) else np.zeros_like(p0)
    r_var = np.maximum(np.asarray(residual_ms, dtype=float), np.finfo(float).tiny)
    return KalmanSettings(u_scale, yc_scale, p0, q_diag, r_var)


@dataclass(frozen=True)
class KalmanIdentifier:
    """The default identifier (module docstring); ``settings`` from :func:`settings_rule`."""

    settings: KalmanSettings
    name: str = "kalman"

    def _phi_scale(self) -> np.ndarray:
        s = self.settings
        return np.concatenate([1.0 / s.u_scale, [1.0], 1.0 / s.yc_scale])

    def initial_state(self, theta0: np.ndarray):
        rows = _scaled_params(theta0, self.settings.u_scale, self.settings.yc_scale)
        p0 = np.stack([np.diag(d) for d in self.settings.p0_diag])
        return (rows.copy(), p0)

    def update(self, prev, lag, psi: np.ndarray, y: np.ndarray):
        th_prev, p_prev = prev
        th_lag, p_lag = lag
        n = th_prev.shape[0]
        phi = psi[n:] * self._phi_scale()
        dy = y - psi[:n]
        th = np.empty_like(th_prev)
        p_new = np.empty_like(p_prev)
        work = np.empty(th_prev.shape[1])
        gain, s_min = kf_step(th_prev, p_prev, th_lag, p_lag, phi, dy, self.settings.q_diag, self.settings.r_var, th, p_new, work)
        ok = s_min > 0.0 and np.isfinite(gain)
        return (th, p_new), gain, ok, ("" if ok else "Kalman covariance lost positive definiteness")

    def theta(self, state) -> np.ndarray:
        """Theta (p x n) of (4.18) from the scaled per-output rows."""
        rows = state[0]
        n = rows.shape[0]
        unscaled = rows * self._phi_scale()  # (n, m)
        return np.vstack([np.eye(n), unscaled.T])


@dataclass(frozen=True)
class FrozenIdentifier:
    """No adaptation: Theta stays at its q_0 value (the design's 'no adaptation' yardstick)."""

    name: str = "frozen"

    def initial_state(self, theta0: np.ndarray):
        return (theta0.copy(),)

    def update(self, prev, lag, psi, y):
        return prev, 0.0, True, ""

    @staticmethod
    def theta(state) -> np.ndarray:
        return state[0]
