"""The arm/wrist decomposition of Sect. 4.1.4 (algorithms/kalman_split.py): its step against a NumPy oracle,
its model against the full one where the arm-wrist coupling is zero, and its closed loop against the oracle loop."""

import numpy as np
import pytest

from archsim.algorithms import actc
from archsim.algorithms import kalman_split as ks
from archsim.algorithms.kalman import kf_step
from archsim.algorithms.kalman_split_graph import groups, n_filter_params_group
from archsim.algorithms.dims import n_params
from archsim.algorithms.regressor import product_pairs
from archsim.experiments.split_claim import cross_coupling
from archsim.loop.config import LoopConfig
from archsim.loop.run import simulate
from archsim.loop.timing import Timing
from archsim.algorithms.kalman_graph import kalman_graph
from archsim.algorithms import actc_split
from archsim.algorithms.control_graph import ACTC_SERVO_STEPS, actc_graph
from archsim.algorithms.kalman_split_graph import actc_split_graph, kalman_split_graph, split_theta_ops
from archsim.errors import ConfigError
from archsim.contract import Path
from archsim.experiments.claims import printed_d
from test_graph_counts import C, E, Counting, arm_inputs, count, counting_arm, path_inputs, steps_total
from test_loop_kernel import assert_same_run, run_both

# The thesis's printed D-matrix of the PUMA 600 (Sect. 3.11), from the thesis's data file.
THESIS_D = np.array([[float(x) for x in row] for row in printed_d()[1]])


def split_inputs(n: int, compensated: bool, seed: int = 0):
    """A random state, regressor and constants of the split step (each group's block filled, the tail zero)."""
    rng = np.random.default_rng(seed)
    mm = ks.m_max(n)
    rows_prev, rows_lag = np.zeros((n, mm)), np.zeros((n, mm))
    cov_prev = np.zeros((n, mm, mm))
    scale, q_diag = np.ones((n, mm)), np.zeros((n, mm))
    bounds = []
    for g0, g1 in groups(n):
        m = n_filter_params_group(g1 - g0)
        rows_prev[g0:g1, :m] = rng.normal(size=(g1 - g0, m))
        rows_lag[g0:g1, :m] = rng.normal(size=(g1 - g0, m))
        b = rng.normal(size=(g1 - g0, m, m))
        cov_prev[g0:g1, :m, :m] = np.einsum("jab,jcb->jac", b, b) + m * np.eye(m)
        scale[g0:g1, :m] = rng.uniform(0.5, 2.0, m)  # one scale per group parameter, shared by its outputs ...
        scale[g0:g1, g1 - g0] = 1.0                    # ... and 1 for the -1 of B', as the settings rule has it
        q_diag[g0:g1, :m] = rng.uniform(0.0, 1e-2, (g1 - g0, m))
        bounds += [g0, g1]
    cov_lag = cov_prev + np.eye(mm)
    consts = np.concatenate([[1.0 if compensated else 0.0, float(len(groups(n)))], bounds, scale.ravel(),
                             q_diag.ravel(), rng.uniform(0.1, 1.0, n)])
    psi = rng.normal(size=n_params(n))
    psi[2 * n] = -1.0
    return rows_prev, cov_prev, rows_lag, cov_lag, psi, rng.normal(size=n), consts


def split_step_numpy(rows_prev, cov_prev, rows_lag, cov_lag, psi, y, n_lag, consts):
    """The decomposition's update in plain NumPy, from the module docstring (not from the step's code)."""
    n, mm = rows_prev.shape
    comp = consts[0] > 0.5
    o = 2 + 2 * len(groups(n))
    scale = consts[o:o + n * mm].reshape(n, mm)
    q_all = consts[o + n * mm:o + 2 * n * mm].reshape(n, mm)
    r_all = consts[o + 2 * n * mm:]
    rows, cov = rows_prev.copy(), cov_prev.copy()
    pairs = product_pairs(n)
    for g0, g1 in groups(n):
        own = [r for r, (i, j) in enumerate(pairs) if g0 <= i and j < g1]
        x = np.concatenate([psi[n + g0:n + g1], [psi[2 * n]], psi[2 * n + 1 + np.array(own)]])
        m = len(x)
        x = x * scale[g0, :m]
        for j in range(g0, g1):
            th_l = rows_lag[j, :m]
            dy = y[j] - psi[j]
            if comp:
                dy -= (rows_prev[j, :m] - th_l) @ x
            q = np.diag(q_all[j, :m] * (n_lag if comp else 1))
            pphi = (cov_lag[j, :m, :m] + q) @ x  # the gain from the lagged P (Sect. 5.3.2) ...
            s = x @ pphi + r_all[j]
            k = pphi / s
            rows[j, :m] = rows_prev[j, :m] + k * (dy - th_l @ x)
            base = cov_lag[j, :m, :m] if comp else cov_prev[j, :m, :m]  # ... applied to P(k-N) + N Q or P(k-1) + Q
            cov[j, :m, :m] = base + q - np.outer(k, pphi)
    return rows, cov


@pytest.mark.parametrize("n", [3, 5, 6])
@pytest.mark.parametrize("mode", ["literal", "compensated"])
def test_split_step_equals_its_numpy_oracle(n, mode):
    args = split_inputs(n, mode == "compensated", seed=n)
    mm = ks.m_max(n)
    rows_out, cov_out = np.empty((n, mm)), np.empty((n, mm, mm))
    gain, ok = ks.split_step(*args[:6], 3, args[6], rows_out, cov_out, np.empty(2 * mm + 2 * n + n * mm))
    assert ok and 0.0 < gain < 1.0
    rows, cov = split_step_numpy(*args[:6], 3, args[6])
    np.testing.assert_allclose(rows_out, rows, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cov_out, cov, rtol=1e-12, atol=1e-12)


def test_the_step_reads_only_its_groups_signals():
    """The arm's rows move with the arm's torques and velocity products, never with the wrist's (and back)."""
    n, mm = 6, ks.m_max(6)
    args = list(split_inputs(n, False))
    out = [np.empty((n, mm)), np.empty((n, mm, mm)), np.empty(2 * mm + 2 * n + n * mm)]
    ks.split_step(*args[:6], 1, args[6], *out)
    base = out[0].copy()
    psi = args[4].copy()
    psi[n + 3:2 * n] += 1.0  # the wrist's torques
    cross = [2 * n + 1 + r for r, (i, j) in enumerate(product_pairs(n)) if i < 3 <= j]
    psi[cross] += 1.0        # and every product of an arm and a wrist velocity
    ks.split_step(*args[:4], psi, args[5], 1, args[6], *out)
    np.testing.assert_array_equal(out[0][:3], base[:3])
    assert not np.allclose(out[0][3:], base[3:])


def decoupled_theta(n: int = 6, seed: int = 1) -> np.ndarray:
    """A Theta whose arm-wrist entries are zero: A' block-diagonal, no cross product in C', B' any."""
    rng = np.random.default_rng(seed)
    theta = np.zeros((n_params(n), n))
    theta[:n] = np.eye(n)
    for g0, g1 in groups(n):
        a = 0.1 * rng.normal(size=(g1 - g0, g1 - g0)) + np.eye(g1 - g0)
        theta[n + g0:n + g1, g0:g1] = a.T
        theta[2 * n, g0:g1] = rng.normal(size=g1 - g0)
        idx = ks.group_psi_index(n, g0, g1)[2 * (g1 - g0) + 1:]
        theta[np.ix_(idx, np.arange(g0, g1))] = rng.normal(size=(len(idx), g1 - g0))
    return theta


def test_split_of_a_decoupled_model_is_the_model():
    theta = decoupled_theta()
    np.testing.assert_allclose(ks.split_theta(theta), theta, rtol=1e-12, atol=1e-14)


def test_split_of_a_coupled_model_drops_the_coupling_and_keeps_d_blocks():
    rng = np.random.default_rng(2)
    n = 6
    theta = decoupled_theta()
    theta[n:2 * n] += 0.05 * rng.normal(size=(n, n))  # coupled A'
    theta[2 * n + 1:] += 0.05 * rng.normal(size=(n_params(n) - 2 * n - 1, n))
    split = ks.split_theta(theta)
    a, a_split = theta[n:2 * n].T, split[n:2 * n].T
    d_over_t = np.linalg.inv(a)
    for g0, g1 in groups(n):
        np.testing.assert_allclose(np.linalg.inv(a_split[g0:g1, g0:g1]), d_over_t[g0:g1, g0:g1], rtol=1e-10)
    assert np.all(a_split[:3, 3:] == 0.0) and np.all(a_split[3:, :3] == 0.0)
    cross = [2 * n + 1 + r for r, (i, j) in enumerate(product_pairs(n)) if i < 3 <= j]
    assert np.all(split[cross] == 0.0)
    # G = A'^-1 B' is kept per group: D_gg^-1 G_g
    g = d_over_t @ theta[2 * n]
    for g0, g1 in groups(n):
        np.testing.assert_allclose(split[2 * n, g0:g1], a_split[g0:g1, g0:g1] @ g[g0:g1], rtol=1e-10)


@pytest.mark.parametrize("mode", ["literal", "compensated"])
def test_split_equals_the_full_bank_when_the_cross_terms_are_known_zero(mode):
    """The full model's filter bank, its arm-wrist parameters at zero with zero P0 and Q (known to be zero),
    is the decomposition: one update of each gives the same rows, P and gain."""
    n = 6
    args = split_inputs(n, mode == "compensated", seed=3)
    rows_prev, cov_prev, rows_lag, cov_lag, psi, y, consts = args
    mm = ks.m_max(n)
    m_full = n_params(n) - n
    o = 2 + 2 * 2
    scale = consts[o:o + n * mm].reshape(n, mm)
    q_all = consts[o + n * mm:o + 2 * n * mm].reshape(n, mm)
    full = [np.zeros((n, m_full)), np.zeros((n, m_full, m_full)), np.zeros((n, m_full)), np.zeros((n, m_full, m_full))]
    q_full, scale_full = np.zeros((n, m_full)), np.ones(m_full)
    where = {}
    for g0, g1 in groups(n):
        idx = ks.group_psi_index(n, g0, g1)[g1 - g0:] - n  # the group's parameters among the full model's m
        where[(g0, g1)] = idx
        scale_full[idx] = scale[g0, :len(idx)]
        for j in range(g0, g1):
            for src, dst in ((rows_prev, full[0]), (rows_lag, full[2])):
                dst[j, idx] = src[j, :len(idx)]
            for src, dst in ((cov_prev, full[1]), (cov_lag, full[3])):
                dst[j][np.ix_(idx, idx)] = src[j, :len(idx), :len(idx)]
            q_full[j, idx] = q_all[j, :len(idx)]
    comp = mode == "compensated"
    x = psi[n:] * scale_full
    dy = y - psi[:n]
    if comp:
        dy = dy - np.einsum("ja,a->j", full[0] - full[2], x)
    th, p = np.empty((n, m_full)), np.empty((n, m_full, m_full))
    gain, _ = kf_step(full[0], full[3] if comp else full[1], full[2], full[3], x, dy, q_full * (3 if comp else 1),
                      consts[o + 2 * n * mm:], th, p, np.empty(m_full), (0.0, np.full((n, m_full), np.inf)))
    rows_out, cov_out = np.empty((n, mm)), np.empty((n, mm, mm))
    gain_split, ok = ks.split_step(*args[:6], 3, consts, rows_out, cov_out, np.empty(2 * mm + 2 * n + n * mm))
    assert ok and gain_split == pytest.approx(gain, rel=1e-13)
    for (g0, g1), idx in where.items():
        np.testing.assert_allclose(th[g0:g1][:, idx], rows_out[g0:g1, :len(idx)], rtol=1e-13, atol=1e-15)
        for j in range(g0, g1):
            np.testing.assert_allclose(p[j][np.ix_(idx, idx)], cov_out[j, :len(idx), :len(idx)], rtol=1e-13, atol=1e-15)
        others = np.setdiff1d(np.arange(m_full), idx)
        assert np.all(th[g0:g1][:, others] == 0.0)  # the known-zero parameters stay zero


def test_theta_of_the_state_is_the_reference_theta():
    n = 6
    args = split_inputs(n, False)
    out = np.empty((n_params(n), n))
    ks.split_theta_step(args[0], args[6], out)
    mm = ks.m_max(n)
    scale = args[6][6:6 + n * mm].reshape(n, mm)
    want = np.zeros((n_params(n), n))
    want[:n] = np.eye(n)
    for g0, g1 in groups(n):
        idx = ks.group_psi_index(n, g0, g1)[g1 - g0:]
        for j in range(g0, g1):
            want[idx, j] = args[0][j, :len(idx)] * scale[j, :len(idx)]
    np.testing.assert_array_equal(out, want)


def test_one_group_for_three_joints_and_arm_plus_wrist_for_six():
    assert groups(3) == ((0, 3),)
    assert groups(6) == ((0, 3), (3, 6))
    assert n_filter_params_group(3) == 10 and n_params(3) == 13  # Sect. 4.1.4: 3 + 3 + 1 + 6 = 13 per output


def test_coupling_of_the_thesis_printed_d():
    """The thesis's printed D (Sect. 3.11) couples joint 3 and joint 4 by 0.37: the largest arm-wrist entry."""
    c, (i, j) = cross_coupling(THESIS_D)
    assert (i, j) == (2, 3)
    assert c == pytest.approx(0.52 / np.sqrt(4.05 * 0.494))
    assert c == pytest.approx(0.37, abs=0.005)
    assert cross_coupling(np.diag(np.diag(THESIS_D)))[0] == 0.0


SPLIT_CASES = {  # all long enough to test something: the split diverges within 0.15 s with a lag of 2 and more at 2.5 m/s
    "puma600-lag3-compensated": LoopConfig(identifier="kalman-split", lag_mode="compensated", speed_m_s=1.25,
                                           timing=Timing(lag_samples=3)),
    "puma600-literal-delay-model-every2": LoopConfig(identifier="kalman-split", lag_mode="literal", speed_m_s=1.25,
                                                     timing=Timing(model_every=2, control_delay_s=0.004)),
    "puma600-actc-split-model-every2": LoopConfig(identifier="kalman-split", controller="actc-split", speed_m_s=1.25,
                                                  timing=Timing(model_every=2, lag_samples=1)),
}


@pytest.mark.parametrize("name", list(SPLIT_CASES))
def test_compiled_loop_equals_the_reference_on_six_joints(name):
    fast, ref = run_both(SPLIT_CASES[name])
    assert_same_run(fast, ref, bitwise=True)
    assert len(fast.tau_nm) > 20


def test_the_loop_hands_the_law_a_decoupled_theta():
    res = simulate(SPLIT_CASES["puma600-literal-delay-model-every2"], record_theta=True)
    n = 6
    cross = [2 * n + 1 + r for r, (i, j) in enumerate(product_pairs(n)) if i < 3 <= j]
    assert np.all(res.theta[:, n:n + 3, 3:] == 0.0) and np.all(res.theta[:, n + 3:2 * n, :3] == 0.0)
    assert np.all(res.theta[:, cross] == 0.0)
    assert np.any(res.theta[-1, n:2 * n, :3] != res.theta[0, n:2 * n, :3])  # it adapts


# --- the task graph against the step's arithmetic (the harness of tests/test_graph_counts.py) -------------------


def count_split(n: int, compensated: bool):
    args = split_inputs(n, compensated, seed=n)
    mm = ks.m_max(n)
    consts = C(args[6])
    consts[1:2 + 2 * len(groups(n))] = args[6][1:2 + 2 * len(groups(n))]  # the group bounds are indices, not data
    c = count(ks.split_step, *(C(x) for x in args[:6]), 3, consts, E(n, mm), E(n, mm, mm), E(2 * mm + 2 * n + n * mm))
    assert c.result[1], "the update must take the normal path (s_j > 0)"
    return c, consts


@pytest.mark.parametrize("n", [1, 2, 3, 6])
@pytest.mark.parametrize("mode", ["literal", "compensated"])
def test_split_graph_is_split_step(n, mode):
    g = kalman_split_graph(n, mode)
    c, consts = count_split(n, mode == "compensated")
    assert c.ops == g.total
    assert c.trig == 0
    out = E(n_params(n), n)
    assert count(ks.split_theta_step, C(split_inputs(n, False)[0]), consts, out).ops == split_theta_ops(n)


def test_split_graph_derives_from_the_group_sizes():
    """Six joints: n filters of 10 parameters (3 + 1 + 6) where the default bank has 28; two scaled regressors."""
    split, full = kalman_split_graph(6, "compensated"), kalman_graph(6, "compensated")
    assert split.names == full.names
    assert split.step("2").extent == 10 and full.step("2").extent == 28
    assert split.step("7i").extent == 55 and split.sizes["P"] == 6 * 55
    assert split.step("0").per_item.mult == 2 + 6
    assert split.total.mult < full.total.mult / 4
    # one group: the default bank, less its innovation gate (the split runs none)
    assert kalman_split_graph(3, "literal").total == kalman_graph(3, "literal", gate=False).total
    with pytest.raises(ConfigError, match="kalman-split"):
        kalman_split_graph(5)


# --- the decomposed law (--controller actc-split) ------------------------------------------------------------


def split_law_consts(n: int):
    """actc-split's constants (gains 3.0) as numbers, and as the counting harness takes them (the bounds plain)."""
    parts = groups(n)
    consts = np.concatenate([np.full(2 * n, 3.0), [float(len(parts))], np.array(parts, dtype=float).ravel()])
    counted = C(consts)
    counted[2 * n:] = consts[2 * n:]  # the group count and bounds are indices, not data
    return consts, counted


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_actc_split_graph_is_actc_split_step(n):
    g = actc_split_graph(n)
    _, consts = split_law_consts(n)
    state = C(np.zeros(actc_split.state_size(n)))
    arm, q, qd = arm_inputs(n)
    path = Path(*(C(x) for x in path_inputs(n, 1)))
    theta = C(decoupled_theta(n))
    full = count(actc_split.actc_split_step, 1, True, counting_arm(arm), consts, state, C(q), C(qd), path, theta,
                 Counting(0.016), E(n))
    servo = count(actc_split.actc_split_step, 1, False, counting_arm(arm), consts, state, C(q), C(qd), path, theta,
                  Counting(0.016), E(n))
    assert full.result == servo.result == 0
    assert full.ops == g.total
    assert servo.ops == steps_total(g, ACTC_SERVO_STEPS)
    if n > 3:
        assert g.total.mult < actc_graph(n).total.mult / 2  # two 3 x 3 systems: 88 mult against 250 for n = 6


def split_law_torque(theta, step=None, n: int = 6):
    """One call of a law's compiled step (actc-split's unless given) on theta, at a seeded state and path sample."""
    consts, _ = split_law_consts(n)
    arm, q, qd = arm_inputs(n)
    u = np.zeros(n)
    if step is None:
        code = actc_split.actc_split_step(1, True, arm, consts, np.zeros(actc_split.state_size(n)), q, qd,
                                          Path(*path_inputs(n, 1)), theta, 0.016, u)
    else:
        code = step(1, True, arm, np.concatenate([consts[:2 * n], [0.0]]), np.zeros(actc.state_size(n)), q, qd, Path(*path_inputs(n, 1)), theta,
                    0.016, u)
    assert code == 0
    return u


def test_actc_split_is_actc_on_the_decomposed_model():
    """On a Theta whose arm-wrist entries are zero the per-group law gives actc's torque, bit for bit."""
    theta = decoupled_theta()
    np.testing.assert_array_equal(split_law_torque(theta), split_law_torque(theta, actc.actc_step))
    closed = [simulate(LoopConfig(identifier="kalman-split", controller=c, speed_m_s=1.25)) for c in ("actc", "actc-split")]
    np.testing.assert_array_equal(closed[0].q_rad, closed[1].q_rad)
    np.testing.assert_array_equal(closed[0].tau_nm, closed[1].tau_nm)


def test_actc_split_ignores_the_coupling_of_a_full_theta():
    theta = decoupled_theta()
    coupled = theta.copy()
    coupled[6:9, 3:] = 0.3  # arm-wrist entries of A'
    np.testing.assert_array_equal(split_law_torque(theta), split_law_torque(coupled))
    assert not np.array_equal(split_law_torque(coupled, actc.actc_step), split_law_torque(coupled))
