"""The Chapter 4 models and identifiers (thesis Sect. 4.2-4.4): oracles and known answers.

* The position-output model (4.31) with the arm's own parameters predicts the
  noise-free PUMA 560 (RK4 plant) one step ahead to within its forward-Euler
  discretisation error, which falls as T^3 (third order: the model's second
  difference is T^2 times an acceleration taken one sample early).
* Its regressor's op count is derived from n (like Table 5.1) and equals what the
  kernel executes (the counting harness of test_graph_counts).
* The model-reference identifier recovers a known linear system's parameters under
  output noise where RLS is biased (Landau 1976's result; the thesis's Sect. 4.3.1).
"""

import numpy as np
import pytest

from archsim.algorithms import koivo_guo, model_reference, position_model
from archsim.algorithms.position_graph import position_regressor_graph, regressor_ops
from archsim.algorithms.rls import ThesisRLS
from archsim.dynamics import fastdyn
from archsim.dynamics.robot import load_robot
from archsim.experiments import openloop
from archsim.loop import registry
from test_graph_counts import C, Counting, E, V, count


@pytest.fixture(scope="module")
def arm():
    spec = load_robot("puma560")
    return spec, fastdyn.pack(spec), None


def test_position_regressor_is_its_numpy_reference():
    rng = np.random.default_rng(0)
    for n in (1, 3, 6):
        y1, y2, u2 = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n) * 50
        out, v = np.empty(position_model.n_position_params(n)), np.empty(n)
        position_model.position_regressor(y1, y2, u2, 1.0 / 0.016, v, out)
        np.testing.assert_allclose(out, position_model.position_regressor_ref(y1, y2, u2, 0.016), rtol=1e-13)
    assert position_model.n_position_params(3) == 16  # 3n + 1 + n(n+1)/2 (4.34)


@pytest.mark.parametrize("n", (1, 2, 3, 6))
def test_position_regressor_op_count_is_derived_from_n(n):
    rng = np.random.default_rng(n)
    p = position_model.n_position_params(n)
    c = count(position_model.position_regressor, C(rng.normal(size=n)), C(rng.normal(size=n)), C(rng.normal(size=n)),
              Counting(62.5), E(n), E(p))
    assert c.ops == regressor_ops(n) == position_regressor_graph(n).total
    assert c.ops.mult == n + n * (n + 1) // 2 and c.ops.add == 2 * n and c.ops.div == 0


def _residuals(period_s: float, substeps: int, model, data, inertia_factor: float = 1.0):
    exp = openloop.run_excitation(duration_s=2.0, period_s=period_s, substeps=substeps)
    y, n = exp.q_rad, exp.q_rad.shape[1]
    res, second = [], []
    psi, v = np.empty(position_model.n_position_params(n)), np.empty(n)
    for k in range(2, len(y)):
        theta = position_model.true_theta(model, y[k - 2], period_s)
        theta[2 * n:3 * n] *= inertia_factor  # A' = T^2 D^-1
        position_model.position_regressor(y[k - 1], y[k - 2], exp.u_nm[k - 2], 1.0 / period_s, v, psi)
        res.append(np.abs(y[k] - theta.T @ psi).max())
        second.append(np.abs(y[k] - 2 * y[k - 1] + y[k - 2]).max())
    return np.array(res), np.array(second)


def test_position_model_predicts_the_puma560_one_step_ahead_within_its_discretisation_error(arm):
    _, model, data = arm
    res16, second16 = _residuals(0.016, 16, model, data)
    res8, _ = _residuals(0.008, 8, model, data)
    res4, _ = _residuals(0.004, 4, model, data)
    # The one-step error is a small part of what the model predicts (the second difference) ...
    assert np.median(res16) < 0.1 * np.median(second16)
    # ... and it is the discretisation's: third order in T (x8 per halving; the ZOH torque's step is second order
    # in its own right only where U jumps, and U is smooth here).
    for coarse, fine in ((res16, res8), (res8, res4)):
        assert 5.0 < np.max(coarse) / np.max(fine) < 12.0
    # A wrong parameter set is not within it: A' = T^2 D^-1 30% off errs well above the model's own error.
    wrong, _ = _residuals(0.016, 16, model, data, inertia_factor=1.3)
    assert np.median(wrong) > 2 * np.median(res16)


def test_true_parameters_come_from_the_dynamics(arm):
    _, model, data = arm
    q = np.radians([10.0, -30.0, 60.0])
    theta = position_model.true_theta(model, q, 0.016)
    np.testing.assert_allclose(theta[:6].T, np.hstack([2 * np.eye(3), np.eye(3)]))  # (4.33)'s known blocks
    phys, true = position_model.physical(theta, 3, 0.016), position_model.physical_true(model, q)
    for key in "DQP":
        np.testing.assert_allclose(phys[key], true[key], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(koivo_guo.inertia(koivo_guo.initial_theta(model, q, 0.016), 3, 0.016), true["D"],
                               rtol=1e-10)


# --- the model-reference identifier: a known answer ---------------------------------------------------

A_TRUE = (-0.5, 0.2)   # y(k) - 0.5 y(k-1) + 0.2 y(k-2) = 1.0 u(k-1) + 0.5 u(k-2): stable, 1/A - 1/2 is SPR
B_TRUE = (1.0, 0.5)


def _linear_data(samples: int, noise: float, seed: int = 3):
    rng = np.random.default_rng(seed)
    u = rng.normal(size=samples)
    y = np.zeros(samples)
    for k in range(2, samples):
        y[k] = -A_TRUE[0] * y[k - 1] - A_TRUE[1] * y[k - 2] + B_TRUE[0] * u[k - 1] + B_TRUE[1] * u[k - 2]
    return u, y + rng.normal(0.0, noise, samples)


def _identify(u, ym, which: str) -> np.ndarray:
    """theta = [a1, a2, b1, b2] of the thesis's form (2.7), psi = [-y(k-1), -y(k-2), u(k-1), u(k-2)]."""
    theta0 = np.zeros((4, 1))
    if which == "rls":
        rls = ThesisRLS(alpha=1000.0)
        state = rls.initial_state(theta0)
        for k in range(2, len(u)):
            psi = np.array([-ym[k - 1], -ym[k - 2], u[k - 1], u[k - 2]])
            state, *_ = rls.update(state, state, psi, ym[k:k + 1])
        return rls.theta(state)[:, 0]
    plugin = registry.identifier("model-reference")  # through the plug-in point
    rows = model_reference.initial_rows(theta0, np.zeros((2, 1)))
    cov = 1000.0 * np.eye(4)[None]
    consts = model_reference.consts_for(model_reference.MODEL_LINEAR, 1, 1.0, 1.0, 2)
    work = np.zeros(model_reference.work_size(4, 1))
    rows_new, cov_new = np.empty_like(rows), np.empty_like(cov)
    for k in range(2, len(u)):
        psi = np.array([-ym[k - 1], -ym[k - 2], u[k - 1], u[k - 2]])
        _, ok = plugin.step(rows, cov, rows, cov, psi, ym[k:k + 1], 1, consts, rows_new, cov_new, work)
        assert ok
        rows, rows_new, cov, cov_new = rows_new, rows, cov_new, cov
    out = np.empty((4, 1))
    plugin.theta(rows, consts, out)
    return out[:, 0]


def test_model_reference_recovers_a_known_linear_system_under_noise_where_rls_is_biased():
    truth = np.array(A_TRUE + B_TRUE)
    u, ym = _linear_data(20000, noise=0.5)
    rls, mr = _identify(u, ym, "rls"), _identify(u, ym, "mr")
    assert np.abs(rls[:2] - truth[:2]).max() > 0.1       # the RLS's a's are biased by the output noise
    np.testing.assert_allclose(mr, truth, atol=0.05)      # the model reference's are not
    assert np.abs(mr - truth).max() < 0.5 * np.abs(rls - truth).max()
    # Noise-free, both find the system.
    u, y = _linear_data(3000, noise=0.0)
    np.testing.assert_allclose(_identify(u, y, "rls"), truth, atol=1e-6)
    np.testing.assert_allclose(_identify(u, y, "mr"), truth, atol=1e-3)


def test_model_reference_is_a_registered_identifier():
    plugin = registry.identifier("model-reference")
    assert plugin.step.resolve() is model_reference.model_reference_step
    assert "identifier.model-reference.alpha" in registry.params()


def test_a_failed_update_ends_the_identification_and_is_reported():
    # P(0) = -I makes TEMP = lambda + psi' P psi negative at the first update: the RLS's ok flag is False
    exp = openloop.run_excitation(duration_s=0.2)
    theta0 = position_model.true_theta(fastdyn.pack(load_robot("puma560")), exp.q_rad[0], openloop.PERIOD_S)
    theta, failed = openloop.identify_rls(exp.q_rad, exp.u_nm, theta0, "position", alpha=-1.0)
    assert failed == 2 and theta.shape == (0,) + theta0.shape
    theta, failed = openloop.identify_rls(exp.q_rad, exp.u_nm, theta0, "position")
    assert failed is None and len(theta) == len(exp.q_rad) - 2


def test_the_servo_share_is_what_is_left_of_the_torque():
    exp = openloop.run_excitation(duration_s=1.0)
    np.testing.assert_allclose(exp.ff_nm + exp.perturbation_nm + exp.servo_nm, exp.u_nm, rtol=0, atol=1e-9)
    shares = openloop.torque_shares(exp)
    assert set(shares) == {"feedforward", "perturbation", "servo", "total"} and all(len(v) == 3 for v in shares.values())
    assert shares["servo"][0] == pytest.approx(float(np.sqrt(np.mean(exp.servo_nm[:, 0] ** 2))))


def test_the_thesis_like_move_is_sect_3_10_joints_1_to_3_there_and_back():
    move = openloop.thesis_move(3)
    leg = move.forward.duration_s
    # Sect. 3.10: q_i = (0, 45, 45) deg, q_f = (90, -45, 135) deg on joints 1-3
    for t, target in ((0.0, (0.0, 45.0, 45.0)), (leg - 1e-9, (90.0, -45.0, 135.0)), (2 * leg - 1e-9, (0.0, 45.0, 45.0))):
        q, qd, _ = move.at(t)
        np.testing.assert_allclose(np.rad2deg(q), target, atol=1e-6)
        np.testing.assert_allclose(qd, 0.0, atol=1e-9)
    exp = openloop.run_excitation(duration_s=None, path="move")
    assert exp.t_s[-1] == pytest.approx(move.duration_s, abs=openloop.PERIOD_S)


def test_the_power_check_measures_the_neglected_terms_and_the_models_error():
    exp = openloop.run_excitation(duration_s=2.0)
    p = openloop.power(exp)
    assert 0 < p["neglected_rad"] and 0 < p["model_error_rad"]
    # at rest the velocity products, hence the neglected terms, vanish
    still = openloop.Experiment(exp.t_s, np.repeat(exp.q_rad[:1], len(exp.q_rad), axis=0), exp.u_nm, exp.exc,
                                exp.ff_nm, exp.perturbation_nm, exp.kp, exp.kd)
    assert openloop.power(still)["neglected_rad"] == 0.0
