"""Numba kernels of the identifier and the control law against plain NumPy references."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from archsim.algorithms.actc import control_law_ref, gauss_solve, model_terms, servo_term
from archsim.algorithms.kalman import kf_step
from archsim.algorithms.kalman_reference import kf_step_ref
from archsim.algorithms.dims import n_params
from archsim.algorithms.regressor import products, products_ref, regressor, regressor_ref


@settings(max_examples=30, deadline=None, derandomize=True)
@given(n=st.integers(1, 7), seed=st.integers(0, 2**16))
def test_regressor_and_products(n, seed):
    rng = np.random.default_rng(seed)
    y, u = rng.normal(size=(2, n))
    out = np.empty(n * (n + 1) // 2)
    products(y, out)
    np.testing.assert_allclose(out, products_ref(y))
    psi = np.empty(n_params(n))
    regressor(y, u, psi)
    np.testing.assert_allclose(psi, regressor_ref(y, u))
    assert len(psi) == 2 * n + 1 + n * (n + 1) // 2


@settings(max_examples=30, deadline=None, derandomize=True)
@given(n=st.integers(1, 7), seed=st.integers(0, 2**16))
def test_gauss_solve_and_control_law(n, seed):
    rng = np.random.default_rng(seed)
    p = n_params(n)
    theta = rng.normal(size=(p, n))
    theta[n : 2 * n] += 3 * np.eye(n)  # keep A' well conditioned
    q, qd, q_d, qd_d, qdd_d = rng.normal(size=(5, n))
    k1, k2 = rng.uniform(1, 30, size=(2, n))
    a = np.empty((n, n))
    b = np.empty(n)
    model_terms(theta, qd, a, b, np.empty(n * (n + 1) // 2))
    servo = np.empty(n)
    servo_term(q, qd, q_d, qd_d, qdd_d, k1, k2, 0.016, servo)
    u = np.empty(n)
    rel = gauss_solve(a, servo + b, u, np.empty((n, n + 1)))
    assert rel > 0
    np.testing.assert_allclose(u, control_law_ref(theta, q, qd, q_d, qd_d, qdd_d, k1, k2, 0.016), rtol=1e-9, atol=1e-9)


def test_gauss_solve_flags_a_singular_matrix():
    a = np.array([[1.0, 2.0], [2.0, 4.0]])
    assert gauss_solve(a, np.ones(2), np.empty(2), np.empty((2, 3))) < 1e-14


@settings(max_examples=25, deadline=None, derandomize=True)
@given(n=st.integers(1, 4), m=st.integers(1, 9), seed=st.integers(0, 2**16))
def test_kalman_kernel_equals_reference(n, m, seed):
    rng = np.random.default_rng(seed)

    def spd():
        a = rng.normal(size=(n, m, m))
        return np.einsum("jab,jcb->jac", a, a) + np.eye(m)

    th_prev, th_lag = rng.normal(size=(2, n, m))
    p_prev, p_lag = spd(), spd()
    phi = rng.normal(size=m)
    dy = rng.normal(size=n)
    q_diag = rng.uniform(0, 1, size=(n, m))
    r_var = rng.uniform(0.1, 1, size=n)
    th = np.empty_like(th_prev)
    p = np.empty_like(p_prev)
    g, s_min = kf_step(th_prev, p_prev, th_lag, p_lag, phi, dy, q_diag, r_var, th, p, np.empty(m),
                       (0.0, np.full((n, m), np.inf)))
    ref_th, ref_p, ref_g = kf_step_ref(th_prev, p_prev, th_lag, p_lag, phi, dy, q_diag, r_var)
    np.testing.assert_allclose(th, ref_th, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(p, ref_p, rtol=1e-10, atol=1e-10)
    assert np.isclose(g, ref_g) and s_min > 0
    np.testing.assert_array_equal(p, np.swapaxes(p, 1, 2))
    # The safeguards on (archsim.algorithms.safeguard): a gate that acts on some outputs (a bound below their
    # normalised innovation), a cap that stops the walk on some parameters; the reference does the same.
    e = dy - np.einsum("ja,a->j", th_lag, phi)
    s = np.einsum("a,jab,b->j", phi, p_lag + np.stack([np.diag(q) for q in q_diag]), phi) + r_var
    chi2 = float(np.median(e * e / s)) + 1e-3
    cap = np.where(rng.uniform(size=(n, m)) < 0.5, np.inf, 0.0)
    g, s_min = kf_step(th_prev, p_prev, th_lag, p_lag, phi, dy, q_diag, r_var, th, p, np.empty(m), (chi2, cap))
    ref_th, ref_p, ref_g = kf_step_ref(th_prev, p_prev, th_lag, p_lag, phi, dy, q_diag, r_var, chi2, cap)
    np.testing.assert_allclose(th, ref_th, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(p, ref_p, rtol=1e-10, atol=1e-10)
    assert np.isclose(g, ref_g)
    np.testing.assert_array_equal(p, np.swapaxes(p, 1, 2))
