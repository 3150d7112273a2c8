"""The velocity state estimator (archsim.algorithms.estimator) and the identifier's safeguards (safeguard.py).

Oracle tests: the compiled filter against its NumPy reference, its steady-state gains against the closed form
of the alpha-beta filter (Kalata 1984), the loop with it against the plain-Python loop; its task-graph step in
the law the DES schedules; the safeguards' helpers and when they are on.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from archsim.algorithms import estimator, safeguard
from archsim.algorithms.estimator_graph import estimator_ops, with_estimator
from archsim.algorithms.control_graph import actc_graph
from archsim.errors import ConfigError
from archsim.loop.algorithm import Algorithm
from archsim.loop.config import LoopConfig
from archsim.loop.run import setup, simulate
from oracle_loop import run_oracle

T = 0.016


def test_compiled_filter_equals_its_reference_bit_for_bit():
    rng = np.random.default_rng(7)
    k_steps, n = 50, 4
    q_d, qd_d = rng.normal(size=(k_steps, n)), rng.normal(size=(k_steps, n))
    qm = q_d + 1e-3 * rng.normal(size=(k_steps, n))
    gain = np.vstack([rng.uniform(0.2, 0.9, n), rng.uniform(1.0, 30.0, n)])
    state, ref = np.zeros((2, n)), (np.zeros(n), np.zeros(n))
    q_out, qd_out = np.empty(n), np.empty(n)
    for k in range(k_steps):
        estimator.estimate_step(k, q_d[k], qd_d[k], qm[k], gain, T, state, q_out, qd_out)
        q_ref, qd_ref, ref = estimator.estimate_ref(k, q_d[k], qd_d[k], qm[k], gain, T, ref)
        np.testing.assert_array_equal(q_out, q_ref)
        np.testing.assert_array_equal(qd_out, qd_ref)
    # in place (the loop passes the measurement as the position's output)
    q_in = qm[0].copy()
    estimator.estimate_step(0, q_d[0], qd_d[0], q_in, gain, T, np.zeros((2, n)), q_in, qd_out)
    np.testing.assert_array_equal(q_in, estimator.estimate_ref(0, q_d[0], qd_d[0], qm[0], gain, T, (0 * q_in,) * 2)[0])


@pytest.mark.parametrize("sigma_a, sigma", [(0.67, 1e-3), (3.8, 1e-3), (0.5, 1e-4), (10.0, 1e-2)])
def test_steady_gain_is_the_alpha_beta_filters_closed_form(sigma_a, sigma):
    # Kalata (1984): tracking index lam = sigma_a T^2 / sigma; alpha = -(lam^2 + 8 lam - (lam + 4) sqrt(lam^2 +
    # 8 lam)) / 8, beta = 2 (2 - alpha) - 4 sqrt(1 - alpha); gains (alpha, beta / T).
    lam = sigma_a * T * T / sigma
    root = math.sqrt(lam * lam + 8 * lam)
    alpha = -(lam * lam + 8 * lam - (lam + 4) * root) / 8
    beta = 2 * (2 - alpha) - 4 * math.sqrt(1 - alpha)
    k_q, k_v = estimator.steady_gain(sigma_a, sigma, T)
    assert k_q == pytest.approx(alpha, rel=1e-9)
    assert k_v * T == pytest.approx(beta, rel=1e-7)


def test_process_sigma_rule_and_its_floor():
    qdd = np.zeros((5, 2))
    qdd[:, 0] = [0.0, 1.0, 3.0, 3.0, 0.0]  # changes 1, 2, 0, -3: the largest 3
    sig = estimator.process_sigma(qdd)
    assert sig[0] == 3.0
    assert sig[1] == pytest.approx(estimator.SIGMA_A_FLOOR * sig[0])  # a joint the path does not move
    assert estimator.design_sigma(0.0) == estimator.THESIS_NOISE_RAD and estimator.design_sigma(2e-4) == 2e-4


@pytest.mark.parametrize("noise", [0.0, 1e-3])
def test_loop_with_the_estimator_equals_the_oracle_loop(noise):
    cfg = LoopConfig(speed_m_s=2.5, noise_rad=noise, seed=4, velocity_estimator="kalman")
    a, b = simulate(cfg), run_oracle(cfg)
    np.testing.assert_array_equal(a.q_rad, b.q_rad)
    np.testing.assert_array_equal(a.tau_nm, b.tau_nm)
    assert setup(cfg).est_gain.shape == (2, 6)
    # the estimator changes the run (noise-free too: velocities from positions alone)
    plain = simulate(LoopConfig(speed_m_s=2.5, noise_rad=noise, seed=4))
    assert not np.array_equal(plain.q_rad, a.q_rad)


def test_difference_is_the_loop_without_an_estimator():
    assert LoopConfig().velocity_estimator == "difference" and setup(LoopConfig()).est_gain is None
    with pytest.raises(ConfigError, match="--velocity-estimator"):
        LoopConfig(velocity_estimator="median").validate()
    assert LoopConfig(velocity_estimator="kalman").idle(["sensor.velocity_estimator"]) == {}


def test_estimator_step_leads_the_law_and_the_des_charges_it():
    n = 6
    g = actc_graph(n)
    assert with_estimator(g, "difference") is g
    ge = with_estimator(g, "kalman")
    assert ge.names[0] == "estimate" and ge.total == g.total + estimator_ops().scale(n)
    assert all("estimate" in s.after for s in ge.steps if {"y", "q", "qd"} & set(s.inputs))
    alg = Algorithm("ct", None, None, "kalman")
    assert alg.control_graph(n).names[0] == "estimate" and "kalman velocity" in alg.label
    assert alg.loop_values()["sensor.velocity_estimator"] == "kalman"
    from archsim.arch import load_config, schedule

    cfg = load_config("uniprocessor")  # PID keeps up on it: the latency is one sample's program
    base = schedule(cfg.with_algorithm(Algorithm("pid")), samples=5)
    est = schedule(cfg.with_algorithm(Algorithm("pid", None, None, "kalman")), samples=5)
    assert "estimate" in est.scheduled["control"]
    added_us = cfg.ops.cost_us(estimator_ops().scale(n))
    assert est.to_dict()["latency_s"] == pytest.approx(base.to_dict()["latency_s"] + added_us * 1e-6, rel=1e-9)
    with pytest.raises(ConfigError, match="--velocity-estimator"):
        Algorithm("ct", None, None, "median")


def test_the_estimator_reaches_the_architectures_schedule():
    from archsim.runner.jobs import ArchSpec, resolve_arch

    spec = ArchSpec("uniprocessor").with_overrides({"controller": "ct", "sensor.velocity_estimator": "kalman"})
    res = resolve_arch(spec)
    assert res.loop_values["sensor.velocity_estimator"] == "kalman"
    assert res.key_part["velocity_estimator"] == "kalman"
    assert "velocity_estimator" not in resolve_arch(ArchSpec("uniprocessor")).key_part


# --- safeguards ------------------------------------------------------------------------------


def test_gate_and_walk_and_projection_helpers():
    assert safeguard.gated_variance(1.0, 2.0, 0.0) == 2.0          # off
    assert safeguard.gated_variance(1.0, 2.0, 4.0) == 2.0          # e^2 / s = 0.5 <= 4: untouched
    assert safeguard.gated_variance(4.0, 0.5, 4.0) == 4.0          # e^2 / s = 32 > 4: s = 16 / 4
    assert safeguard.gated_variance_ref(4.0, 0.5, 4.0) == 4.0
    assert safeguard.walk(0.3, 1.0, np.inf) == 0.3 and safeguard.walk(0.3, 1.0, 1.0) == 0.0
    rows = np.array([[-3.0, 0.5, 9.0]])
    safeguard.clamp_rows(rows, np.array([[-1.0, -1.0, -np.inf]]), np.array([[1.0, 1.0, 2.0]]))
    np.testing.assert_array_equal(rows, [[-1.0, 0.5, 2.0]])


def test_safeguards_act_only_under_noise_and_are_idle_without():
    from archsim.algorithms.safeguard import safeguards

    z = np.ones((2, 3))
    settings = 4.0 * z  # P(0)'s diagonal
    assert safeguards(LoopConfig(), settings) == (0.0, None, None)
    chi2, cap, box = safeguards(LoopConfig(noise_rad=1e-4), settings)
    assert chi2 == 23.93 and cap is None and box is None  # the gate on, the others off (docs/algorithms.md)
    on = LoopConfig(noise_rad=1e-4).with_values({"identifier.kalman.box_sigmas": 1.0, "identifier.kalman.cap_factor": 2.0})
    _, cap, box = safeguards(on, settings)
    np.testing.assert_array_equal(box, 2.0 * z)  # 1 x sqrt(P(0))
    np.testing.assert_array_equal(cap, 8.0 * z)
    assert "only under encoder noise" in LoopConfig().idle(["identifier.kalman.box_sigmas"])["identifier.kalman.box_sigmas"]
    assert LoopConfig(noise_rad=1e-4).idle(["identifier.kalman.box_sigmas"]) == {}


def test_gate_rule_is_the_chi_square_tail_of_one_in_a_million():
    from archsim.loop import registry

    # P(chi2_1 > c) = erfc(sqrt(c / 2)): the default bound is the 1e-6 tail its reason states.
    p = registry.param("identifier.kalman.gate_chi2")
    assert math.erfc(math.sqrt(p.default / 2)) == pytest.approx(1e-6, rel=0.01)
    assert "probability 1e-6" in p.reason


def test_safeguarded_loop_equals_the_oracle_and_noise_free_runs_are_unchanged():
    cfg = LoopConfig(speed_m_s=1.25, noise_rad=1e-4, seed=271).with_values(
        {"timing.lag_samples": 3, "identifier.kalman.gate_chi2": 1.0, "identifier.kalman.cap_factor": 1.0,
         "identifier.kalman.box_sigmas": 1.0})
    a, b = simulate(cfg), run_oracle(cfg)
    np.testing.assert_array_equal(a.q_rad, b.q_rad)
    off = cfg.with_values({"identifier.kalman.gate_chi2": 0.0, "identifier.kalman.cap_factor": 0.0,
                           "identifier.kalman.box_sigmas": 0.0})
    assert not np.array_equal(simulate(off).q_rad, a.q_rad)  # they act
