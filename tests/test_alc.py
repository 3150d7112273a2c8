"""ALC (thesis Sect. 3.4, Koivo and Guo 1983): its initial model, its R rule, its graph against its kernel.

The closed loop against its NumPy reference, bit for bit, is tests/test_loop_kernel.py's (every registered
plug-in); the graph's counts are taken with tests/test_graph_counts.py's harness.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from archsim.algorithms import alc
from archsim.algorithms.alc_graph import RLS_STEPS, alc_graph, n_model_params
from archsim.arch.config import ARCH_DIR
from archsim.cli import main
from archsim.contract import FAIL_SINGULAR, OK, Path
from archsim.dynamics import fastdyn
from archsim.dynamics.robot import load_robot
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.loop.run import FAILURES, failure_text
from test_graph_counts import NS, C, V, arm_inputs, run_controller, steps_total


def _nominal_loop(beta: float) -> np.ndarray:
    """Closed-loop poles of the one-step law on a unit double integrator (ZOH, b = T^2/2): state
    [y(k), y(k-1), u(k-1)], u(k) = (beta / b)(y_r - 2 y(k) + y(k-1) - b u(k-1)) at y_r = 0."""
    b = 0.016 * 0.016 / 2.0
    # u = g . x with g from the law; y(k+1) = 2 y - y1 + b u + b u1
    g = np.array([-2.0 * beta / b, beta / b, -beta])
    a = np.array([[2.0, -1.0, b], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    bb = np.array([b, 0.0, 1.0])
    return np.linalg.eigvals(a + np.outer(bb, g))


@pytest.mark.parametrize("omega", (5.0, 10.0, 20.0))
def test_the_rule_gives_every_pole_the_servos_decay(omega):
    beta = alc.pole_beta(omega, 0.016)
    poles = _nominal_loop(beta)
    p = np.exp(-omega * 0.016)
    moduli = np.sort(np.abs(poles))
    assert moduli[0] < 1e-9 and np.allclose(moduli[1:], p, rtol=1e-9)
    # and the pair's polynomial is z^2 + (3 beta - 2) z + (1 - beta)
    assert np.allclose(np.poly(poles[np.abs(poles) > 1e-9]), [1.0, 3 * beta - 2, 1 - beta])


def test_the_law_is_unstable_when_r_has_a_negative_eigenvalue():
    """Sect. 3.12: 'if matrix R has unstable eigen values, ALC will fail'. On the nominal joint beta =
    b^2 / (b^2 + r): stable for 0 < beta < 1 (r > 0), a pole on the unit circle at r = 0 (the hold's zero at
    z = -1), unstable for beta > 1 (-b^2 < r < 0)."""
    b = 0.016 * 0.016 / 2.0
    for r, stable in ((1e-9, True), (1e-12, True), (-1e-9, False), (-0.5 * b * b, False)):
        assert (np.abs(_nominal_loop(b * b / (b * b + r))).max() < 1.0) == stable
    assert np.isclose(np.abs(_nominal_loop(1.0)).max(), 1.0)


def test_the_initial_model_is_the_nominal_arms_hold_map():
    spec = load_robot("puma600")
    arm = fastdyn.pack(spec)
    n, t = spec.n, 0.016
    q = np.ascontiguousarray(np.linspace(0.1, 0.6, n))
    mass, g = fastdyn.mass_matrix(arm, q), fastdyn.bias(arm, q, np.zeros(n))
    th = alc.initial_theta(mass, g, t)
    dinv = np.linalg.inv(mass)
    assert th.shape == (alc.n_regressors(n), n)
    assert np.array_equal(th[:n], 2 * np.eye(n)) and np.array_equal(th[n:2 * n], -np.eye(n))
    assert np.allclose(th[2 * n:3 * n].T, t * t / 2 * dinv) and np.array_equal(th[2 * n:3 * n], th[3 * n:4 * n])
    assert np.allclose(th[4 * n], -t * t * dinv @ g)
    # at rest under u = G the model stands still: y = 2y - y + B_1 G + B_2 G + a_0
    assert np.allclose(th[2 * n:4 * n].T @ np.concatenate([g, g]) + th[4 * n], 0.0, atol=1e-12)
    # with the rule's R the law on this model is u = beta B_1^-1 (y_r - c)
    beta = alc.pole_beta(10.0, t)
    b1 = th[2 * n:3 * n].T
    r_w = alc.torque_weight(b1, beta, 1.0)
    assert np.allclose(np.linalg.solve(b1.T @ b1 + r_w, b1.T), beta * np.linalg.inv(b1), rtol=1e-6)


def _inputs(n: int, seed: int = 3):
    """consts and a state with a random model and an SPD covariance (what a step at k >= 1 finds)."""
    rng = np.random.default_rng(seed)
    nz = alc.n_regressors(n)
    theta = 0.1 * rng.normal(size=(nz, n))
    theta[2 * n:3 * n] += np.eye(n)
    r = rng.normal(size=(n, n))
    consts = np.concatenate([[0.99], (0.1 * r @ r.T).reshape(-1), rng.normal(size=n), theta.reshape(-1),
                             rng.uniform(1.0, 2.0, nz)])
    g = rng.normal(size=(nz, nz))
    state = np.zeros(alc.state_size(n))
    state[:nz * n] = theta.reshape(-1)
    state[nz * n:nz * n + nz * nz] = (g @ g.T + nz * np.eye(nz)).reshape(-1)
    state[nz * n + nz * nz:nz * n + nz * nz + nz] = rng.normal(size=nz)
    return consts, state


def _call(n: int, k: int, consts, state, counting: bool):
    return run_controller(alc.alc_step, n, consts, state, False, np.zeros((1, 1)), counting=counting, k=k,
                          path_seed=3)


@pytest.mark.parametrize("n", NS)
def test_alc_graph_is_alc_step(n):
    g = alc_graph(n)
    consts, state = _inputs(n)
    full, u = _call(n, 1, consts, C(state), True)
    assert full.result == OK
    assert full.ops == g.total
    assert full.trig == 0
    first, _ = _call(n, 0, consts, C(state), True)
    assert first.result == OK
    assert first.ops == steps_total(g, [s for s in g.names if s not in RLS_STEPS])
    code, u_compiled = _call(n, 1, consts, state.copy(), False)
    assert code == OK and np.array_equal(V(u), u_compiled)


def test_the_graph_counts_the_models_parameters():
    assert n_model_params(6) == 150  # A_1, A_2, B_1, B_2 (6 x 6) and a_0
    g = alc_graph(6)
    assert g.sizes["theta"] == n_model_params(6) == alc.n_regressors(6) * 6


def test_alc_is_declared_after_the_existing_plug_ins():
    names = [c.name for c in registry.controllers()]
    assert names.index("alc") > names.index("pidc")
    ctrl = registry.controller("alc")
    assert not ctrl.uses_identifier and not ctrl.refreshes_model
    assert {s.key for s in ctrl.windows} == {"controller.alc.r_factor", "controller.alc.p0"}


def test_a_failed_solve_is_reported_in_alcs_words():
    assert failure_text(FAIL_SINGULAR, LoopConfig(controller="alc")) == registry.controller("alc").failure
    assert "ALC" in registry.controller("alc").failure
    assert failure_text(FAIL_SINGULAR, LoopConfig(controller="actc")) == FAILURES[FAIL_SINGULAR]


def test_the_uniprocessor_schedules_alc(capsys):
    path = str(ARCH_DIR / "uniprocessor.toml")
    assert main(["schedule", path, "--algorithm", "alc", "--samples", "20", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["samples"] == 20


def test_the_reference_is_the_step_bit_for_bit_on_the_puma_600():
    """The set-up's reference and the compiled step on the same measurements, sample after sample (n = 6; the
    oracle loop of tests/test_loop_kernel.py runs the closed loop on a three-joint arm)."""
    from archsim.loop.run import setup
    run = setup(LoopConfig(controller="alc", speed_m_s=2.5))
    ref, ctrl, ctx = run.ctrl.reference, run.ctrl, run.ctx
    arm = fastdyn.pack(ctx.spec)
    rng = np.random.default_rng(0)
    state, u = np.zeros(ctrl.state_size), np.zeros(6)
    for k in range(40):
        qm = ctx.q_des[k] + 1e-3 * rng.normal(size=6)
        qdm = ctx.qd_des[k] + 1e-2 * rng.normal(size=6)
        code = alc.alc_step(k, True, arm, ctrl.consts, state, qm, qdm, ref.path, np.zeros((1, 1)), 0.016, u)
        u_ref, code_ref = ref.torque(k, True, qm, qdm, None)
        assert code == code_ref == OK
        np.testing.assert_array_equal(u, u_ref)


def test_the_law_tracks_a_plant_of_its_own_model_class_and_identifies_it():
    """A two-joint plant that is exactly (3.7) (coupled B_1 = B_2, gravity in a_0), started from a Theta(0)
    whose B and a_0 are half the plant's: the RLS finds the plant and the law tracks a sinusoid."""
    n, t = 2, 0.016
    mass = np.array([[2.0, 0.3], [0.3, 0.5]])
    grav = np.array([10.0, 2.0])
    true = alc.initial_theta(mass, grav, t)
    guess = alc.initial_theta(2.0 * mass, 0.5 * grav, t)
    beta = alc.pole_beta(10.0, t)
    r_w = alc.torque_weight(guess[2 * n:3 * n].T, beta, 1.0)
    consts = np.concatenate([[1.0], r_w.reshape(-1), 0.5 * grav, guess.reshape(-1), np.full(4 * n + 1, 1000.0)])
    steps = 400
    ks = np.arange(steps + 1) * t
    q_des = np.stack([0.3 * np.sin(2.0 * ks), 0.2 * np.sin(3.0 * ks + 0.5)], axis=1)
    path = Path(q_des, np.zeros_like(q_des), np.zeros_like(q_des))
    state, u = np.zeros(alc.state_size(n)), np.zeros(n)
    y1 = y = q_des[0].copy()
    u1 = grav.copy()  # at rest before the start, holding the plant's gravity
    arm = arm_inputs(n)[0]
    err = []
    for k in range(steps):
        assert alc.alc_step(k, False, arm, consts, state, y, np.zeros(n), path, np.zeros((1, 1)), t, u) == OK
        psi = np.concatenate([y, y1, u, u1, [1.0]])
        y, y1, u1 = true.T @ psi, y, u.copy()
        err.append(np.abs(y - q_des[k + 1]).max())
    assert max(err[200:]) < 0.02 * 0.3
    theta = state[:(4 * n + 1) * n].reshape((4 * n + 1, n))
    prediction = lambda th: th.T @ np.concatenate([y, y1, u, u1, [1.0]])  # noqa: E731
    assert np.allclose(prediction(theta), prediction(true), atol=1e-6)
