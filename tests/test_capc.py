"""CAPC (thesis Sect. 3.5, Lee and Chung 1984): its Q/R rule, its initial model, its graph against its kernel.

The closed loop against its NumPy reference, bit for bit, is tests/test_loop_kernel.py's (every registered
plug-in); the graph's counts are taken with tests/test_graph_counts.py's harness.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from archsim.algorithms import capc
from archsim.arch.config import ARCH_DIR
from archsim.algorithms.capc_graph import RLS_STEPS, capc_graph, n_model_params
from archsim.algorithms.dynamics_graph import rnea_ops, trig_evaluations
from archsim.cli import main
from archsim.contract import FAIL_SINGULAR, OK
from archsim.dynamics import fastdyn
from archsim.dynamics.robot import load_robot
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.loop.run import FAILURES, failure_text
from archsim.loop.metrics import THRESHOLDS
from test_graph_counts import NS, C, V, run_controller, steps_total


@pytest.mark.parametrize("omega", (5.0, 10.0, 20.0))
def test_the_rule_places_the_double_pole_of_the_critically_damped_servo(omega):
    t = 0.016
    rho, r, k1, k2 = capc.bandwidth_weights(omega, t)
    a = np.array([[1.0, t], [0.0, 1.0]])
    b = np.array([[t * t / 2.0], [t]])
    q = np.diag([rho, 1.0])
    gain = np.linalg.solve(r + b.T @ q @ b, b.T @ q @ a)
    assert np.allclose(gain, [[k1, k2]], rtol=1e-9)
    assert np.allclose(np.linalg.eigvals(a - b @ gain), np.exp(-omega * t), atol=1e-6)


def test_the_rule_exists_at_every_bandwidth():
    """With a = 1 - exp(-w T): r / T^2 = (2 - a^2) / (a (4 - 3a)) - 1 = 2 (1 - a)^2 / (a (4 - 3a)) > 0."""
    for omega in (0.1, 1.0, 10.0, 100.0, 250.0):
        rho, r, _, _ = capc.bandwidth_weights(omega, 0.016)
        a = 1.0 - np.exp(-omega * 0.016)
        assert rho > 0 and r > 0
        assert np.isclose(r / 0.016**2, 2 * (1 - a) ** 2 / (a * (4 - 3 * a)), rtol=1e-6)


def test_the_p0_scale_is_the_verdicts_tracking_bound():
    assert capc.TRACKS_RAD == THRESHOLDS.tracks_rad


def test_the_initial_model_is_the_nominal_arms_linearisation():
    """A(0), B(0) by central differences of the RK4 map against the first-order expansion of the dynamics:
    B's velocity block ~ T D^-1, position block ~ T^2/2 D^-1, A ~ [[I, T I], [.., I]]."""
    spec = load_robot("puma600")
    arm = fastdyn.pack(spec)
    n, t = spec.n, 0.016
    q = np.ascontiguousarray(np.linspace(0.1, 0.6, n))
    qd = np.zeros(n)
    tau = fastdyn.rnea(arm, q, qd, np.zeros(n))
    a0, b0 = capc.linearised_model(arm, q, qd, tau, t, 4)
    dinv = np.linalg.inv(fastdyn.mass_matrix(arm, q))
    scale = np.abs(dinv).max()
    assert np.allclose(b0[n:], t * dinv, atol=0.05 * t * scale)
    assert np.allclose(b0[:n], t * t / 2.0 * dinv, atol=0.05 * t * t * scale)
    assert np.allclose(a0[:n, n:], t * np.eye(n), atol=0.01 * t)
    assert np.allclose(np.diag(a0)[n:], 1.0, atol=0.05)


def _inputs(n: int, seed: int = 3):
    """consts and a state with a random model and an SPD covariance (what a step at k >= 1 finds)."""
    rng = np.random.default_rng(seed)
    nx, nz = 2 * n, 3 * n
    theta = 0.1 * rng.normal(size=(nz, nx))
    theta[:nx] += np.eye(nx)
    theta[nx:, n:] += np.eye(n)
    consts = np.concatenate([rng.uniform(0.5, 2.0, nx), rng.uniform(0.1, 1.0, n), [0.99], theta.reshape(-1),
                             rng.uniform(1.0, 2.0, nz)])
    g = rng.normal(size=(nz, nz))
    state = np.zeros(capc.state_size(n))
    state[:nz * nx] = theta.reshape(-1)
    state[nz * nx:nz * nx + nz * nz] = (g @ g.T + nz * np.eye(nz)).reshape(-1)
    state[nz * nx + nz * nz:nz * nx + nz * nz + nz] = rng.normal(size=nz)
    return consts, state


def _call(n: int, k: int, consts, state, counting: bool):
    return run_controller(capc.capc_step, n, consts, state, False, np.zeros((1, 1)), counting=counting, k=k,
                          path_seed=1)


@pytest.mark.parametrize("n", NS)
def test_capc_graph_is_capc_step(n):
    g = capc_graph(n)
    consts, state = _inputs(n)
    full, u = _call(n, 1, consts, C(state), True)
    assert full.result == OK
    assert full.ops == g.total
    assert full.trig == trig_evaluations(n)
    assert g.step("nominal").ops == rnea_ops(n, with_qdd=True)
    # the first sample: no RLS update, the rest as every sample
    first, _ = _call(n, 0, consts, C(state), True)
    assert first.result == OK
    assert first.ops == steps_total(g, [s for s in g.names if s not in RLS_STEPS])
    # the counted arithmetic is the compiled kernel's, bit for bit
    code, u_compiled = _call(n, 1, consts, state.copy(), False)
    assert code == OK and np.array_equal(V(u), u_compiled)


def test_the_graph_counts_the_thesis_6n2_parameters():
    assert n_model_params(6) == 216  # Sect. 3.11 (3): "216 and 24"
    g = capc_graph(6)
    assert g.sizes["theta"] == n_model_params(6)


def test_capc_is_declared_after_the_existing_plug_ins():
    names = [c.name for c in registry.controllers()]
    assert names.index("capc") > names.index("actc-split")
    ctrl = registry.controller("capc")
    assert not ctrl.uses_identifier and not ctrl.refreshes_model
    assert {s.key for s in ctrl.windows} == {"controller.capc.q_factor", "controller.capc.r_factor"}


def test_a_failed_solve_is_reported_in_capcs_words():
    assert failure_text(FAIL_SINGULAR, LoopConfig(controller="capc")) == registry.controller("capc").failure
    assert "CAPC" in registry.controller("capc").failure
    assert failure_text(FAIL_SINGULAR, LoopConfig(controller="actc")) == FAILURES[FAIL_SINGULAR]


def test_the_uniprocessor_schedules_capc(capsys):
    path = str(ARCH_DIR / "uniprocessor.toml")
    assert main(["schedule", path, "--algorithm", "capc", "--samples", "20", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["samples"] == 20


def test_the_reference_is_the_step_bit_for_bit_on_the_puma_600():
    """The set-up's reference and the compiled step on the same measurements, sample after sample (n = 6; the
    oracle loop of tests/test_loop_kernel.py runs the closed loop on a three-joint arm)."""
    from archsim.loop.run import setup
    run = setup(LoopConfig(controller="capc", speed_m_s=2.5))
    ref, ctrl, ctx = run.ctrl.reference, run.ctrl, run.ctx
    arm = ref.arm
    rng = np.random.default_rng(0)
    state, u = np.zeros(ctrl.state_size), np.zeros(6)
    for k in range(40):
        qm = ctx.q_des[k] + 1e-3 * rng.normal(size=6)
        qdm = ctx.qd_des[k] + 1e-2 * rng.normal(size=6)
        code = capc.capc_step(k, True, arm, ctrl.consts, state, qm, qdm, ref.path, np.zeros((1, 1)), 0.016, u)
        u_ref, code_ref = ref.torque(k, True, qm, qdm, None)
        assert code == code_ref == OK
        np.testing.assert_array_equal(u, u_ref)
