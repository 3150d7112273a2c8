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

Settings come from a rule fixed in advance (:mod:`archsim.algorithms.kalman_rule`), computed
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

This module is the compiled step; the settings rule is :mod:`archsim.algorithms.kalman_rule`, the NumPy
reference :mod:`archsim.algorithms.kalman_reference` and the set-up that packs them
:mod:`archsim.algorithms.kalman_setup`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from archsim.algorithms.safeguard import clamp_rows, gated_variance, walk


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


