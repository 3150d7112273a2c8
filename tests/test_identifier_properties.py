"""Properties of the identifiers' covariance updates (hypothesis): P stays exactly symmetric.

Both kernels compute one triangle and mirror it (thesis Sect. 5.1: "taking
advantage of the fact that they are symmetrical"), so P(k) must equal its
transpose bit for bit whatever goes in: lagged P(k-N) different from P(k-1),
regressors from 1e-6 to 1e6, P from 1e-10 to 1e4, forgetting factors in
(0.9, 1], and along whole runs of lagged updates.  A kernel that computed the
full matrix would drift off symmetry by rounding, and the lagged recursion
(which makes P indefinite, docs/algorithms.md) would then amplify the asymmetry.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from archsim.algorithms.kalman import kf_step
from archsim.algorithms.kalman_reference import KalmanIdentifier
from archsim.algorithms.kalman_rule import KalmanSettings
from archsim.algorithms.rls import ThesisRLS, rls_step

SEEDS = st.integers(0, 2**32 - 1)
DECADES = st.floats(-6.0, 6.0)


def spd(rng, p: int, scale: float, cond_decades: float) -> np.ndarray:
    """A random symmetric positive definite p x p matrix of the given scale and condition number."""
    q, _ = np.linalg.qr(rng.normal(size=(p, p)))
    eig = scale * np.logspace(0.0, -cond_decades, p)
    m = (q * eig) @ q.T
    return np.triu(m) + np.triu(m, 1).T  # exactly symmetric input


def exactly_symmetric(m: np.ndarray) -> bool:
    return bool(np.array_equal(m, m.T))


@settings(max_examples=300, deadline=None, derandomize=True)
@given(seed=SEEDS, p=st.integers(2, 34), n=st.integers(1, 6), p_decades=st.floats(-10.0, 4.0),
       psi_decades=DECADES, cond=st.floats(0.0, 8.0), lam=st.floats(0.9, 1.0, exclude_min=True),
       lagged=st.booleans())
def test_rls_step_keeps_p_exactly_symmetric(seed, p, n, p_decades, psi_decades, cond, lam, lagged):
    rng = np.random.default_rng(seed)
    p_prev = spd(rng, p, 10.0**p_decades, cond)
    p_lag = spd(rng, p, 10.0**p_decades * rng.uniform(0.1, 10.0), cond) if lagged else p_prev
    theta_prev = rng.normal(size=(p, n))
    theta_lag = theta_prev + 0.1 * rng.normal(size=(p, n)) if lagged else theta_prev
    psi = rng.normal(size=p) * 10.0 ** (psi_decades + rng.uniform(-2.0, 2.0, size=p))
    y = rng.normal(size=n)
    theta_out, p_out = np.empty_like(theta_prev), np.empty_like(p_prev)
    temp, gain = rls_step(theta_prev, p_prev, theta_lag, p_lag, psi, y, lam, theta_out, p_out,
                          np.empty(p), np.empty(n))
    assert exactly_symmetric(p_out)
    assert temp > 0.0  # P_lag positive definite, lambda > 0


@settings(max_examples=300, deadline=None, derandomize=True)
@given(seed=SEEDS, m=st.integers(2, 28), n=st.integers(1, 6), p_decades=st.floats(-10.0, 4.0),
       phi_decades=DECADES, q_decades=st.floats(-14.0, 0.0), r_decades=st.floats(-12.0, 0.0),
       cond=st.floats(0.0, 8.0), lagged=st.booleans())
def test_kf_step_keeps_each_outputs_p_exactly_symmetric(seed, m, n, p_decades, phi_decades, q_decades, r_decades,
                                                       cond, lagged):
    rng = np.random.default_rng(seed)
    scale = 10.0**p_decades
    p_prev = np.stack([spd(rng, m, scale * rng.uniform(0.1, 10.0), cond) for _ in range(n)])
    p_lag = np.stack([spd(rng, m, scale * rng.uniform(0.1, 10.0), cond) for _ in range(n)]) if lagged else p_prev
    th_prev = rng.normal(size=(n, m))
    th_lag = th_prev + 0.1 * rng.normal(size=(n, m)) if lagged else th_prev
    phi = rng.normal(size=m) * 10.0 ** (phi_decades + rng.uniform(-2.0, 2.0, size=m))
    q_diag = 10.0**q_decades * rng.uniform(0.0, 1.0, size=(n, m))
    r_var = 10.0**r_decades * rng.uniform(0.5, 2.0, size=n)
    th_out, p_out = np.empty_like(th_prev), np.empty_like(p_prev)
    gain, s_min = kf_step(th_prev, p_prev, th_lag, p_lag, phi, rng.normal(size=n), q_diag, r_var, th_out, p_out,
                          np.empty(m), (0.0, np.full((n, m), np.inf)))
    assert s_min > 0.0
    for j in range(n):
        assert exactly_symmetric(p_out[j]), j


def _run(identifier, state, rng, p: int, n: int, lag: int, steps: int, psi_scale: np.ndarray):
    """Lagged updates on a synthetic regressor sequence; yields each state's covariance(s)."""
    true = rng.normal(size=(p, n))
    history = [state]
    for _ in range(steps):
        psi = psi_scale * rng.normal(size=p)
        y = true.T @ psi + 1e-3 * rng.normal(size=n)
        prev = history[-1]
        lagged = history[max(len(history) - lag, 0)] if lag > 0 else prev
        state, gain, ok, _ = identifier.update(prev, lagged, psi, y)
        if not ok:  # the lagged recursion may lose definiteness; symmetry held up to here
            return
        history.append(state)
        yield state[1]


def test_thesis_rls_p_stays_symmetric_along_a_lagged_run():
    states = []

    @settings(max_examples=60, deadline=None, derandomize=True)
    @given(seed=SEEDS, lag=st.integers(0, 6), alpha_decades=st.floats(-9.0, 2.0), psi_decades=st.floats(-3.0, 3.0),
           lam=st.floats(0.9, 1.0, exclude_min=True))
    def prop(seed, lag, alpha_decades, psi_decades, lam):
        rng = np.random.default_rng(seed)
        p, n = 34, 6  # the PUMA 600's Theta
        rls = ThesisRLS(alpha=10.0**alpha_decades, lam=lam)
        psi_scale = 10.0 ** (psi_decades + rng.uniform(-3.0, 3.0, size=p))  # torques ~1e3, velocities ~1
        count = 0
        for cov in _run(rls, rls.initial_state(np.zeros((p, n))), rng, p, n, lag, 150, psi_scale):
            assert exactly_symmetric(cov)
            count += 1
        states.append(count)

    prop()
    print(f"\nthesis RLS: {len(states)} runs, {sum(states)} covariances checked")
    assert len(states) >= 60 and sum(states) >= 60 * 150 // 3


def test_kalman_p_stays_symmetric_along_a_lagged_run():
    states = []

    @settings(max_examples=40, deadline=None, derandomize=True)
    @given(seed=SEEDS, lag=st.integers(0, 6), q_decades=st.floats(-12.0, -2.0), psi_decades=st.floats(-3.0, 3.0))
    def prop(seed, lag, q_decades, psi_decades):
        rng = np.random.default_rng(seed)
        n = 6
        m = n + 1 + n * (n + 1) // 2
        p = n + m
        ks = KalmanSettings(u_scale=10.0 ** rng.uniform(0, 3, size=n),
                            yc_scale=10.0 ** rng.uniform(-1, 2, size=m - n - 1),
                            p0_diag=10.0 ** rng.uniform(-6, 0, size=(n, m)),
                            q_diag=10.0**q_decades * rng.uniform(size=(n, m)),
                            r_var=10.0 ** rng.uniform(-8, -4, size=n))
        kf = KalmanIdentifier(ks)
        theta0 = np.vstack([np.eye(n), rng.normal(size=(m, n))])
        psi_scale = 10.0 ** (psi_decades + rng.uniform(-3.0, 3.0, size=p))
        count = 0
        for cov in _run(kf, kf.initial_state(theta0), rng, p, n, lag, 150, psi_scale):
            assert all(exactly_symmetric(cov[j]) for j in range(n))
            count += 1
        states.append(count)

    prop()
    print(f"\nKalman: {len(states)} runs, {sum(states)} covariance stacks checked")
    assert len(states) >= 40 and sum(states) >= 40 * 150 // 3
