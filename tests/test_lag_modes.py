"""Lag modes: ``literal`` (Sect. 5.3.2 as written) and ``compensated`` (a pipeline an engineer would build).

compensated corrects the innovation to the newest Theta and updates P from the
P its gain came from (N interleaved recursions; the Kalman filter's with N Q of
random walk), so P stays positive definite under any lag.  At N <= 1 the two
are the same arithmetic, bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from archsim.algorithms.kalman_reference import KalmanIdentifier
from archsim.algorithms.kalman_rule import KalmanSettings
from archsim.algorithms.rls import ThesisRLS
from archsim.errors import ConfigError
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.loop.run import simulate
from archsim.loop.timing import Timing

P3 = {"robot": "puma560", "trajectory": "puma560"}


def positive_definite(p: np.ndarray) -> bool:
    """Cholesky of P scaled to unit diagonal (the test is on P's shape, not its scale)."""
    d = np.sqrt(np.diag(p))
    if not np.all(d > 0):
        return False
    try:
        np.linalg.cholesky(p / np.outer(d, d))
    except np.linalg.LinAlgError:
        return False
    return True


def lagged_run(identifier, state, rng, p, n, lag, steps, psi_scale):
    """Lagged updates (N' = max(lag, 1)) on a synthetic regressor sequence: (ok, covariance) per update."""
    true = rng.normal(size=(p, n))
    history = [state]
    for _ in range(steps):
        psi = psi_scale * rng.normal(size=p)
        y = true.T @ psi + 1e-3 * rng.normal(size=n)
        n_lag = max(lag, 1)
        state, gain, ok, _ = identifier.update(history[-1], history[max(len(history) - n_lag, 0)], psi, y, n_lag)
        history.append(state)
        yield ok, state[1]


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), lag=st.integers(2, 8), alpha_decades=st.floats(-3.0, 2.0),
       psi_decades=st.floats(-1.0, 1.0), lam=st.floats(0.95, 1.0, exclude_min=True))
def test_compensated_rls_keeps_p_positive_definite_under_any_lag(seed, lag, alpha_decades, psi_decades, lam):
    rng = np.random.default_rng(seed)
    p, n = 13, 3  # the PUMA 560's Theta
    rls = ThesisRLS(alpha=10.0**alpha_decades, lam=lam, lag_mode="compensated")
    psi_scale = 10.0 ** (psi_decades + rng.uniform(-1.0, 1.0, size=p))
    for ok, cov in lagged_run(rls, rls.initial_state(np.zeros((p, n))), rng, p, n, lag, 120, psi_scale):
        assert ok and positive_definite(cov)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), lag=st.integers(2, 8), q_decades=st.floats(-8.0, -2.0),
       psi_decades=st.floats(-1.0, 1.0))
def test_compensated_kalman_keeps_p_positive_definite_under_any_lag(seed, lag, q_decades, psi_decades):
    rng = np.random.default_rng(seed)
    n = 3
    m = n + 1 + n * (n + 1) // 2
    ks = KalmanSettings(u_scale=10.0 ** rng.uniform(0, 2, size=n), yc_scale=10.0 ** rng.uniform(-1, 1, size=m - n - 1),
                        p0_diag=10.0 ** rng.uniform(-4, 0, size=(n, m)), q_diag=10.0**q_decades * rng.uniform(size=(n, m)),
                        r_var=10.0 ** rng.uniform(-6, -3, size=n))
    kf = KalmanIdentifier(ks, lag_mode="compensated")
    theta0 = np.vstack([np.eye(n), rng.normal(size=(m, n))])
    psi_scale = 10.0 ** (psi_decades + rng.uniform(-1.0, 1.0, size=n + m))
    for ok, cov in lagged_run(kf, kf.initial_state(theta0), rng, n + m, n, lag, 120, psi_scale):
        assert ok and all(positive_definite(cov[j]) for j in range(n))


def test_the_literal_lagged_kalman_update_does_lose_positive_definiteness():
    # What compensated is for: the default identifier's literal update at N = 2 on the PUMA 600.
    s = simulate(LoopConfig(lag_mode="literal", timing=Timing(lag_samples=2))).summary()
    assert s["failure"] == "Kalman covariance lost positive definiteness"
    s = simulate(LoopConfig(lag_mode="compensated", timing=Timing(lag_samples=2))).summary()
    assert s["failure"] is None


@pytest.mark.parametrize("identifier", ["kalman", "thesis"])
@pytest.mark.parametrize("timing", [Timing(), Timing(lag_samples=1), Timing(lag_samples=1, id_every=3, id_mode="period"),
                                    Timing(lag_per_sample=(0, 1, 1, 0), control_delay_s=0.005)])
def test_compensated_equals_literal_at_lag_0_and_1_bit_for_bit(identifier, timing):
    runs = [simulate(LoopConfig(**P3, identifier=identifier, lag_mode=mode, timing=timing), record_theta=True)
            for mode in ("literal", "compensated")]
    for name in ("q_rad", "tau_nm", "gain", "theta"):
        np.testing.assert_array_equal(getattr(runs[0], name), getattr(runs[1], name), err_msg=name)
    # ... and they differ once there is a lag
    lagged = [simulate(LoopConfig(**P3, identifier=identifier, lag_mode=mode, timing=Timing(lag_samples=3)))
              for mode in ("literal", "compensated")]
    assert not np.array_equal(lagged[0].q_rad, lagged[1].q_rad)


def test_compensated_targets_on_the_puma600():
    # docs/algorithms.md: no divergence at N = 8 even at 4.25 m/s; N = 3 tracks at 1.5 m/s.
    n8 = simulate(LoopConfig(speed_m_s=4.25, timing=Timing(lag_samples=8))).summary()
    assert n8["diverged_at_s"] is None
    n3 = simulate(LoopConfig(speed_m_s=1.5, timing=Timing(lag_samples=3))).summary()
    assert n3["verdict"] == "tracks" and n3["max_abs_error_rad"] <= 0.05


def test_the_lag_mode_defaults_to_the_identifiers_own_and_is_one_key():
    assert LoopConfig().resolved_lag_mode() == "compensated"
    assert LoopConfig(identifier="thesis").resolved_lag_mode() == "literal"
    assert LoopConfig(controller="ct").resolved_lag_mode() is None
    assert LoopConfig().to_dict() == LoopConfig(lag_mode="compensated").to_dict()
    assert LoopConfig().to_dict() != LoopConfig(lag_mode="literal").to_dict()
    assert registry.identifier("kalman").lag_modes[0] == "compensated"
    with pytest.raises(ConfigError, match="--lag-mode"):
        LoopConfig(lag_mode="eager").validate()
