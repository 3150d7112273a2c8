"""The ACTC law's guard (docs/algorithms.md, "The law's guard"): under encoder noise the model terms are
refreshed only from an identified A' whose symmetric part has every eigenvalue above T / (F max tr D)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from oracle_loop import run_oracle
from archsim.algorithms import actc
from archsim.algorithms.control_graph import GUARD_STEP
from archsim.algorithms.dims import n_params
from archsim.cli import main
from archsim.runner.jobs import ArchSpec, make_job
from archsim.loop.algorithm import Algorithm
from archsim.loop.config import LoopConfig
from archsim.contract import Path
from archsim.loop.run import setup, simulate

#: A seed of the divergence study (bench/noise.py diverge) whose run diverges without the guard: the
#: default identifier, lag 8 compensated, 1.25 m/s, sigma = 1e-4 rad.
NOISY_LAG8 = LoopConfig(speed_m_s=1.25, noise_rad=1e-4, lag_mode="compensated", seed=0).with_values(
    {"timing.lag_samples": 8})


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 6), st.integers(0, 10_000), st.floats(-2.0, 2.0))
def test_the_test_is_the_symmetric_parts_smallest_eigenvalue(n, seed, shift):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, n)) + shift * np.eye(n)
    bound = float(rng.uniform(0.0, 1.0))
    lowest = np.linalg.eigvalsh(a + a.T)[0] - bound
    passes = actc.inertia_plausible(np.ascontiguousarray(a), bound, np.zeros((n, n)))
    assert passes == actc.inertia_plausible_ref(a, bound)
    if abs(lowest) > 1e-9:  # away from a tie the factorisation decides as the eigenvalue does
        assert passes == (lowest > 0)


def test_a_noise_free_run_has_no_guard_and_is_unchanged():
    cfg = LoopConfig(speed_m_s=1.25)
    assert setup(cfg).ctrl.consts[-1] == 0.0
    a, b = simulate(cfg), simulate(cfg.with_values({"law.guard_factor": 0.0}))
    assert np.array_equal(a.q_rad, b.q_rad) and np.array_equal(a.tau_nm, b.tau_nm)
    assert not Algorithm.of(cfg).law_guard and GUARD_STEP not in Algorithm.of(cfg).control_graph(6).names


def test_the_bound_is_the_rule():
    run = setup(NOISY_LAG8)
    traces = [float(np.trace(actc.fastdyn.mass_matrix(actc.fastdyn.pack(run.ctx.spec, 0.0, 1.0),
                                                        np.ascontiguousarray(q)))) for q in run.ctx.q_des]
    factor = NOISY_LAG8.get("law.guard_factor")
    assert factor == 3.0
    assert run.ctrl.consts[12] == pytest.approx(2 * 0.016 / (factor * max(traces)), rel=1e-12)


def test_a_refused_model_keeps_the_last_accepted_terms():
    n = 6
    rng = np.random.default_rng(1)
    good = 0.05 * rng.normal(size=(n_params(n), n))
    good[n:2 * n] += np.eye(n)
    bad = good.copy()
    bad[n:2 * n] = -np.eye(n)   # A' negative definite: no inertia gives it
    consts = np.concatenate([np.full(2 * n, 3.0), [0.5]])
    q, qd = rng.normal(size=n), rng.normal(size=n)
    path = Path(*(rng.normal(size=(3, n)) for _ in range(3)))

    def call(state, refresh, theta):
        u = np.zeros(n)
        assert actc.actc_step(1, refresh, None, consts, state, q, qd, path, theta, 0.016, u) == 0
        return u

    state = np.zeros(actc.state_size(n))
    first = call(state, True, good)
    assert np.array_equal(call(state, True, bad), first)        # refused: the good model's torque
    fresh = np.zeros(actc.state_size(n))
    assert np.array_equal(call(fresh, True, good), first)
    # Off (bound 0) the bad model is taken.
    consts[2 * n] = 0.0
    assert not np.array_equal(call(np.zeros(actc.state_size(n)), True, bad), first)


def test_a_run_the_guard_saves_and_its_oracle():
    off = simulate(NOISY_LAG8.with_values({"law.guard_factor": 0.0}))
    assert off.diverged_at_s is not None            # without the guard this seed diverges ...
    on = simulate(NOISY_LAG8, record_theta=True)
    assert on.diverged_at_s is None                 # ... with it the run completes (no threshold on its error)
    ref = run_oracle(NOISY_LAG8, record_theta=True)
    for name in ("q_rad", "tau_nm", "theta"):
        np.testing.assert_array_equal(getattr(on, name), getattr(ref, name), err_msg=name)
    law = setup(NOISY_LAG8).ctrl.reference
    assert law.bound > 0


def test_refusals_are_counted_by_the_oracle():
    from oracle_loop import oracle_loop

    run = setup(NOISY_LAG8)
    oracle_loop(run)
    assert run.ctrl.reference.refused > 0


def test_the_schedule_budgets_the_guard_under_noise():
    from archsim.runner.jobs import resolve_arch

    plain, guarded = (resolve_arch(ArchSpec("array_shared", samples=24, law_guard=g)) for g in (False, True))
    assert GUARD_STEP not in plain.columns["schedule_json"] and GUARD_STEP in guarded.columns["schedule_json"]
    assert guarded.key_part["law_guard"] and "law_guard" not in plain.key_part
    assert guarded.timing.control_delay_s > plain.timing.control_delay_s  # the law runs the guard's arithmetic
    noisy = make_job(LoopConfig(speed_m_s=1.25, noise_rad=1e-4), ArchSpec("array_shared", samples=24))
    assert noisy.loop.timing == guarded.timing
    alg = Algorithm.of(noisy.loop)
    assert alg.law_guard and GUARD_STEP in alg.control_graph(6).names and GUARD_STEP in alg.model_steps


def test_the_factor_without_noise_is_refused(capsys):
    assert main(["run", "--law-guard-factor", "5"]) == 2
    err = capsys.readouterr().err
    assert "--law-guard-factor" in err and "noise" in err and "Traceback" not in err
    assert main(["run", "--controller", "ct", "--noise-rad", "1e-4", "--law-guard-factor", "5"]) == 2
    assert "no law guard" in capsys.readouterr().err
