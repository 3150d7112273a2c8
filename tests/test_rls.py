"""The thesis's RLS (Sect. 5.1): exactness on a known system, kernel vs reference, and Table 5.1."""

import numpy as np
import pytest

from archsim.algorithms.rls import ThesisRLS, rls_step, rls_step_ref


def _random_problem(rng, p=7, n=3):
    theta = rng.normal(size=(p, n))
    a = rng.normal(size=(p, p))
    cov = a @ a.T + p * np.eye(p)
    return theta, cov


def test_kernel_equals_numpy_reference():
    rng = np.random.default_rng(0)
    for lag in (False, True):
        theta_prev, p_prev = _random_problem(rng)
        theta_lag, p_lag = _random_problem(rng) if lag else (theta_prev, p_prev)
        psi = rng.normal(size=7)
        y = rng.normal(size=3)
        out_t = np.empty_like(theta_prev)
        out_p = np.empty_like(p_prev)
        temp, g = rls_step(theta_prev, p_prev, theta_lag, p_lag, psi, y, 0.97, out_t, out_p, np.empty(7), np.empty(3))
        ref_t, ref_p, ref_temp, ref_g = rls_step_ref(theta_prev, p_prev, theta_lag, p_lag, psi, y, 0.97)
        np.testing.assert_allclose(out_t, ref_t, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out_p, ref_p, rtol=1e-12, atol=1e-12)
        assert temp == pytest.approx(ref_temp, rel=1e-12)
        assert g == pytest.approx(ref_g, rel=1e-12)


def test_noise_free_rls_recovers_a_known_mimo_system_exactly():
    """y = Theta^T psi with Theta 6 x 3 (p = 6, n = 3): after p exciting samples, RLS with a large P(0) has it."""
    rng = np.random.default_rng(1)
    p, n = 6, 3
    true = rng.normal(size=(p, n))
    rls = ThesisRLS(alpha=1e8, lam=1.0)
    state = rls.initial_state(np.zeros((p, n)))
    for _ in range(40):
        psi = rng.normal(size=p)
        state, gain, ok, _ = rls.update(state, state, psi, true.T @ psi)
        assert ok
    np.testing.assert_allclose(rls.theta(state), true, atol=1e-6)
    # and the covariance stayed symmetric
    np.testing.assert_array_equal(state[1], state[1].T)


def test_non_positive_temp_is_reported_not_divided_by():
    p, n = 4, 2
    state = (np.zeros((p, n)), -np.eye(p))
    psi = np.ones(p)
    rls = ThesisRLS(alpha=1.0, lam=1.0)
    new, gain, ok, why = rls.update(state, state, psi, np.ones(n))
    assert not ok and "positive definiteness" in why
    np.testing.assert_array_equal(new[0], state[0])


class Counted:
    """A float that counts the arithmetic done on it (multiplications, additions, divisions)."""

    ops = {"mult": 0, "add": 0, "div": 0}

    def __init__(self, v):
        self.v = float(v)

    def _val(self, o):
        return o.v if isinstance(o, Counted) else float(o)

    def __mul__(self, o):
        Counted.ops["mult"] += 1
        return Counted(self.v * self._val(o))

    __rmul__ = __mul__

    def __add__(self, o):
        Counted.ops["add"] += 1
        return Counted(self.v + self._val(o))

    __radd__ = __add__

    def __sub__(self, o):
        Counted.ops["add"] += 1
        return Counted(self.v - self._val(o))

    def __rsub__(self, o):
        Counted.ops["add"] += 1
        return Counted(self._val(o) - self.v)

    def __truediv__(self, o):
        Counted.ops["div"] += 1
        return Counted(self.v / self._val(o))


def _counted_rls(theta, cov, psi, y, lam):
    """Steps 1-7 of Sect. 5.1 on scalars, one step at a time, counting each step's operations."""
    p, n = len(theta), len(theta[0])
    counts = {}

    def mark(name):
        counts[name] = dict(Counted.ops)
        for k in Counted.ops:
            Counted.ops[k] = 0

    mark("start")
    e = []
    for j in range(n):  # step 1: e = y - Theta^T psi
        acc = theta[0][j] * psi[0]
        for i in range(1, p):
            acc = acc + theta[i][j] * psi[i]
        e.append(y[j] - acc)
    mark("step 1")
    p_psi = []
    for i in range(p):  # step 2: PHI = P psi (full matrix-vector product)
        acc = cov[i][0] * psi[0]
        for c in range(1, p):
            acc = acc + cov[i][c] * psi[c]
        p_psi.append(acc)
    mark("step 2")
    temp = psi[0] * p_psi[0]  # step 3: TEMP = lambda + psi^T PHI
    for i in range(1, p):
        temp = temp + psi[i] * p_psi[i]
    temp = temp + lam
    mark("step 3")
    gain = [p_psi[i] / temp for i in range(p)]  # step 4
    mark("step 4")
    el = [[gain[i] * e[j] for j in range(n)] for i in range(p)]  # step 5
    mark("step 5")
    new_theta = [[theta[i][j] + el[i][j] for j in range(n)] for i in range(p)]  # step 6
    mark("step 6")
    lphi = {(i, c): gain[i] * p_psi[c] for i in range(p) for c in range(i, p)}  # step 7 i, upper triangle
    mark("step 7 i")
    diff = {(i, c): cov[i][c] - lphi[i, c] for (i, c) in lphi}  # step 7 ii
    mark("step 7 ii")
    new_cov = {(i, c): diff[i, c] / lam for (i, c) in diff}  # step 7 iii
    mark("step 7 iii")
    del counts["start"]
    return new_theta, new_cov, counts


def test_op_count_of_one_step_equals_table_5_1():
    """Counted on the implementation's own shapes (Theta 34 x 6, P 34 x 34) for the PUMA 600.

    Expectations: thesis Table 5.1.  The thesis lists divisions (steps 4 and 7 iii)
    under multiplications; its printed multiplication total 2882 is not the sum of
    its own rows (2822): our total is checked against the rows.
    """
    from archsim.algorithms.dims import n_params

    rng = np.random.default_rng(2)
    n = 6
    rls = ThesisRLS(alpha=0.5)
    theta0 = rng.normal(size=(n_params(n), n))
    theta_np, cov_np = rls.initial_state(theta0)
    p = theta_np.shape[0]
    assert (p, n) == (34, 6)
    psi = rng.normal(size=p)
    y = rng.normal(size=n)
    cov_np = cov_np + 0.01 * np.ones((p, p))
    wrap = lambda a: [[Counted(v) for v in row] for row in a]  # noqa: E731
    new_theta, new_cov, counts = _counted_rls(wrap(theta_np), wrap(cov_np), [Counted(v) for v in psi], [Counted(v) for v in y], 1.0)

    # the counted algorithm is the implemented one
    ref_t, ref_p, _, _ = rls_step_ref(theta_np, cov_np, theta_np, cov_np, psi, y, 1.0)
    np.testing.assert_allclose([[v.v for v in row] for row in new_theta], ref_t, rtol=1e-12)
    np.testing.assert_allclose([new_cov[i, c].v for (i, c) in new_cov], [ref_p[i, c] for (i, c) in new_cov], rtol=1e-12)

    table_5_1 = {  # step: (multiplications incl. divisions, additions)
        "step 1": (204, 204),
        "step 2": (1156, 1122),
        "step 3": (34, 34),
        "step 4": (34, 0),
        "step 5": (204, 0),
        "step 6": (0, 204),
        "step 7 i": (595, 0),
        "step 7 ii": (0, 595),
        "step 7 iii": (595, 0),
    }
    for step, (mult, add) in table_5_1.items():
        got = counts[step]
        assert (got["mult"] + got["div"], got["add"]) == (mult, add), step
    assert sum(c["add"] for c in counts.values()) == 2159
    assert sum(c["mult"] + c["div"] for c in counts.values()) == sum(m for m, _ in table_5_1.values()) == 2822
