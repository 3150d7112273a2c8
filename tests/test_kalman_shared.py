"""The shared-covariance Kalman filter (algorithms/kalman_shared.py): its kernel against NumPy, against the bank
it stands for, its merge rule, and the portable geometric mean it uses."""

import decimal

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from archsim.algorithms import kalman, kalman_shared
from archsim.algorithms.kalman_rule import KalmanSettings
from archsim.algorithms.kalman_graph import n_filter_params
from archsim.dynamics import portable
from archsim.loop.config import LoopConfig
from archsim.loop.run import simulate


def _spd(rng, m):
    b = rng.normal(size=(m, m))
    return b @ b.T + m * np.eye(m)


@pytest.mark.parametrize("n", (1, 3, 6))
def test_the_step_equals_its_numpy_reference(n):
    rng = np.random.default_rng(n)
    m = n_filter_params(n)
    th_prev, th_lag = rng.normal(size=(n, m)), rng.normal(size=(n, m))
    p_prev = _spd(rng, m)
    p_lag = p_prev + np.eye(m)
    phi, dy, q = rng.normal(size=m), rng.normal(size=n), rng.uniform(0, 1e-2, m)
    th, p = np.empty((n, m)), np.empty((m, m))
    g, s = kalman_shared.shared_kf_step(th_prev, p_prev, th_lag, p_lag, phi, dy, q, th, p, np.empty(m), np.empty(m))
    th_ref, p_ref, g_ref = kalman_shared.shared_kf_step_ref(th_prev, p_prev, th_lag, p_lag, phi, dy, q)
    assert s > 1.0
    np.testing.assert_allclose(th, th_ref, rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(p, p_ref, rtol=1e-11, atol=1e-11)
    np.testing.assert_array_equal(p, p.T)  # one triangle computed, mirrored
    assert g == pytest.approx(g_ref, rel=1e-12)


@pytest.mark.parametrize("n", (2, 6))
def test_it_is_the_bank_when_the_normalised_covariances_agree(n):
    """The bank with P_j = R_j P~ and Q_j = R_j Q~ computes the shared filter's rows and R_j times its P~."""
    rng = np.random.default_rng(10 + n)
    m = n_filter_params(n)
    r = rng.uniform(0.1, 10.0, n)
    p_sh = _spd(rng, m)
    q_sh = rng.uniform(0, 1e-2, m)
    th_prev, th_lag = rng.normal(size=(n, m)), rng.normal(size=(n, m))
    phi, dy = rng.normal(size=m), rng.normal(size=n)
    th, p = np.empty((n, m)), np.empty((m, m))
    kalman_shared.shared_kf_step(th_prev, p_sh, th_lag, p_sh, phi, dy, q_sh, th, p, np.empty(m), np.empty(m))
    p_bank = r[:, None, None] * p_sh
    th_b, p_b = np.empty((n, m)), np.empty((n, m, m))
    kalman.kf_step(th_prev, p_bank, th_lag, p_bank, phi, dy, r[:, None] * q_sh, r, th_b, p_b, np.empty(m),
                   (0.0, np.full((n, m), np.inf)))  # no safeguards
    np.testing.assert_allclose(th, th_b, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(r[:, None, None] * p, p_b, rtol=1e-11, atol=1e-12)


def _bank(rng, n, m, same=False):
    r = rng.uniform(0.1, 10.0, n)
    p0 = rng.uniform(0.01, 100.0, (n, m))
    q = rng.uniform(1e-8, 1e-4, (n, m))
    if same:  # every joint's normalised diagonal the same
        p0, q = r[:, None] * p0[:1], r[:, None] * q[:1]
    return KalmanSettings(np.ones(n), np.ones(n * (n + 1) // 2), p0, q, r)


def test_the_merges_are_in_order_and_agree_when_the_joints_do():
    rng = np.random.default_rng(3)
    n, m = 6, n_filter_params(6)
    bank = _bank(rng, n, m)
    merged = {how: kalman_shared.shared_settings(bank, how) for how in kalman_shared.MERGES}
    for field in ("p0_diag", "q_diag"):
        lo, geo, ari, hi = (getattr(merged[h], field) for h in ("min", "geometric", "arithmetic", "max"))
        assert np.all(lo <= geo) and np.all(geo <= ari) and np.all(ari <= hi)  # AM-GM, and the bounds
        norm = getattr(bank, field) / bank.r_var[:, None]
        np.testing.assert_allclose(geo, np.exp(np.mean(np.log(norm), axis=0)), rtol=1e-14)
    same = _bank(rng, n, m, same=True)
    for how in kalman_shared.MERGES:
        s = kalman_shared.shared_settings(same, how)
        np.testing.assert_allclose(s.p0_diag, same.p0_diag[0] / same.r_var[0], rtol=1e-14)
        np.testing.assert_allclose(s.q_diag, same.q_diag[0] / same.r_var[0], rtol=1e-14)
    with pytest.raises(ValueError, match="merge"):
        kalman_shared.shared_settings(bank, "median")


def test_a_parameter_that_never_moves_merges_to_zero():
    rng = np.random.default_rng(4)
    bank = _bank(rng, 3, n_filter_params(3))
    q = bank.q_diag.copy()
    q[1, 5] = 0.0
    merged = kalman_shared.shared_settings(KalmanSettings(bank.u_scale, bank.yc_scale, bank.p0_diag, q, bank.r_var))
    assert merged.q_diag[5] == 0.0 and np.all(np.delete(merged.q_diag, 5) > 0)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(st.floats(min_value=1e-300, max_value=1e300, allow_nan=False), min_size=1, max_size=12))
def test_the_portable_geometric_mean_is_the_geometric_mean(values):
    got = portable.geometric_mean(values)
    # the reference in 40 digits (exp of a mean log in doubles errs |log v| eps: 1e-13 near 1e300)
    with decimal.localcontext() as ctx:
        ctx.prec = 40
        want = float((sum(decimal.Decimal(v).ln() for v in values) / len(values)).exp())
    assert got == pytest.approx(want, rel=2e-15)
    assert min(values) * (1 - 1e-15) <= got <= max(values) * (1 + 1e-15)


def test_the_portable_geometric_mean_refuses_what_has_none():
    for bad in ([], [1.0, 0.0], [2.0, -1.0]):
        with pytest.raises(ValueError, match="positive"):
            portable.geometric_mean(bad)


def test_kalman_shared_tracks_noise_free_where_the_bank_does():
    """Behaviour (no threshold on the error): at lag 0 on the thesis's path it completes at the top speed."""
    r = simulate(LoopConfig(identifier="kalman-shared", speed_m_s=4.25))
    assert r.diverged_at_s is None and r.failure == ""
    assert r.summary()["verdict"] == "tracks"


def test_the_shipped_array_runs_it_at_the_top_speed(capsys):
    """Behaviour (no threshold on the error): the thesis's array at 25 us keeps up with kalman-shared, with no
    parameter lag, and its closed loop completes at 4.25 m/s."""
    import json

    from archsim.cli import main

    assert main(["compare", "array_shared", "--speeds", "4.25", "--format", "json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["identifier"] == "kalman-shared" and row["unit_us"] == 25.0 and row["processors"] <= 8
    assert row["keeps_up"] and row["deadline_met"] and row["lag_samples"] == 0
    assert row["diverged_at_s"] is None and row["failure"] is None


def test_the_geometric_mean_of_equal_numbers_is_the_number():
    for v in (7.0, 4.455914167234159e299, 1e-300, 0.1):
        assert portable.geometric_mean([v]) == v  # exactly: no root to take
        for k in (2, 3, 6, 12):  # within the rounding of k - 1 products (an ulp or two)
            assert portable.geometric_mean([v] * k) == pytest.approx(v, rel=5e-16)
