"""The dual-rate model's age (Craig Sect. 10.5, Fig. 10.7): from the DES schedule to the closed loop.

The model processor's D(q) and h(q, qd) reach the servo some samples after the
sample whose state they were computed from; the Timing carries that age
(``model_age``) and the loop evaluates D and h at that older state, as the
machine does (docs/architectures.md, dual rate).
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import pytest

from archsim.algorithms.actc import critically_damped_gains
from archsim.arch import schedule, timing_for
from archsim.des.result import first_use_ages
from archsim.dynamics import fastdyn
from archsim.dynamics.robot import load_robot
from archsim.errors import ConfigError
from archsim.experiments.compare import compare
from archsim.runner.distributed import Executor
from archsim.loop.run import LoopConfig, setup, simulate
from archsim.loop.timing import Timing

SMALL = """arch = "dual-rate"
variant = "model"
robot = "puma600"
controller = "ct"
period_s = 0.004
unit_us = 8.0
bus_word_us = 1.0
model_every = 4
overrun = "late"
"""


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("dr") / "small.toml"
    path.write_text(SMALL)
    return str(path)


def test_first_use_ages():
    # versions -1 (initial: no age), 0 from sample 3 on, 4 from sample 7 on, 8 from sample 12 on (a late one)
    lag = [1, 2, 3, 3, 4, 5, 6, 3, 4, 5, 6, 7, 4]
    assert first_use_ages(lag) == [3, 3, 4]
    assert first_use_ages([0, 0, 0]) == [0, 0, 0]   # a model of the sample itself, every sample
    assert first_use_ages([]) == []


def test_age_of_a_small_config_by_hand(small):
    tim, res = timing_for(small, samples=24)
    # unit 8 us = 4 us a mult, 4 us an add.  model.cpu: D by CRBA 1275 ops = 5.1 ms, h by RNEA 1233 ops =
    # 4.932 ms, then 42 words at 1 us: model(4j) is at the servo 10.074 ms after 4j T.  servo.cpu: its
    # servo term (12m + 24a = 0.144 ms), then the apply task, which latches the model, at k T + 0.144 ms.
    assert res.stage_latency_s("model") == pytest.approx((1275 + 1233) * 4e-6 + 42e-6)
    assert tim.control_delay_s == pytest.approx(0.144e-3 + 36 * 2 * 4e-6)  # apply: 36m + 36a
    # sample 2's apply (8.144 ms) is before 10.074 ms, sample 3's (12.144 ms) after: model(4j) is first used
    # at 4j + 3, computed from the state 3 samples before; used through 4j + 6 (age 3 .. 6)
    assert 2 * 4 + 0.144 < 10.074 < 3 * 4 + 0.144
    assert res.id_lag["servo/model->servo"][:11] == [1, 2, 3, 3, 4, 5, 6, 3, 4, 5, 6]
    assert (tim.model_every, tim.model_age) == (4, 3)    # every given, age derived


def test_craig_age_reaches_the_loop():
    tim, res = timing_for("dual_rate_craig")
    # model(8j) is at the servo 31.392 ms after 8j T, before sample 8j + 8 (tests/test_arch_rates.py):
    # computed from the state of 8j, first used at 8j + 8
    assert (tim.model_every, tim.model_age) == (8, 8)
    assert res.to_dict()["timing"]["model_age"] == 8
    run = simulate(LoopConfig(controller="ct", speed_m_s=4.25, timing=tim))
    assert run.config.timing.model_age == 8
    assert run.summary()["config"]["timing"]["model_age"] == 8
    fresh = simulate(LoopConfig(controller="ct", speed_m_s=4.25, timing=dataclasses.replace(tim, model_age=0)))
    assert not np.array_equal(run.q_rad, fresh.q_rad)   # the age changes the run


def test_compare_rows_carry_the_age(tmp_path):
    df = compare(["dual_rate_craig"], tmp_path / "store", (4.25,), LoopConfig(), Executor(workers=0, progress=False),
                 samples=100)
    assert df["model_age"].tolist() == [8] and df["model_every"].tolist() == [8]


def test_age_zero_is_the_loop_before_the_age():
    """With the age set to 0, dual_rate_craig's run is the one of the code before the age (commit e5958a8, with
    the trajectory's ramp as products, h * h * h, as now), bit for bit: its largest error (as a hex float) and
    the digest of q(k)."""
    tim, _ = timing_for("dual_rate_craig")
    before = {1.25: ("0x1.9f5507b1a3c80p-7", "86e2e0a1e04aee6364b9ff00eae5b7e08f990238a24bf4d39ea7b8a932ce8fc3"),
              4.25: ("0x1.363b4a18e6500p-5", "d3dc9eb2054f05c398b40c68713efb2739099995068bdf6090ba5598f647168f")}
    for speed, (err_hex, q_sha) in before.items():
        r = simulate(LoopConfig(controller="ct", speed_m_s=speed, timing=dataclasses.replace(tim, model_age=0)))
        assert float(np.max(np.abs(r.q_des_rad - r.q_rad))).hex() == err_hex
        assert hashlib.sha256(np.ascontiguousarray(r.q_rad).tobytes()).hexdigest() == q_sha


def test_the_loop_uses_the_model_the_machine_latched(small):
    """Computed torque's U(k) = D(q(v)) a(k) + h(q(v), qd(v)), with v the version of the model the DES's
    servo latched at sample k (the initial model, v = -1, is that of q(0))."""
    tim, res = timing_for(small, samples=60)
    cfg = LoopConfig(controller="ct", speed_m_s=4.25, timing=tim)
    r = simulate(cfg)
    assert r.diverged_at_s is None and len(r.tau_nm) > 60
    ctx = setup(cfg).ctx
    arm = fastdyn.pack(load_robot("puma600"), 0.0, 1.0, None)
    n = ctx.spec.n
    k1, k2 = critically_damped_gains(n, cfg.omega_rad_s)
    lag = res.id_lag["servo/model->servo"]
    for k in range(60):
        v = max(k - lag[k], 0)
        q, qd = r.q_rad[v], r.qd_rad_s[v]
        acc = ctx.qdd_des[k] + k1 * (ctx.qd_des[k] - r.qd_rad_s[k]) + k2 * (ctx.q_des[k] - r.q_rad[k])
        u = fastdyn.mass_matrix(arm, q) @ acc + fastdyn.bias(arm, q, qd)
        np.testing.assert_allclose(r.tau_nm[k], u, rtol=1e-12, atol=1e-9, err_msg=f"sample {k}")


@pytest.mark.parametrize("controller", ["pid", "pid-gravity"])
def test_a_controller_without_model_terms_ignores_the_age(controller):
    # its step runs once a sample (a second call would integrate PID's error twice)
    aged = simulate(LoopConfig(robot="puma560", trajectory="puma560", controller=controller,
                               timing=Timing(model_every=4, model_age=3)))
    fresh = simulate(LoopConfig(robot="puma560", trajectory="puma560", controller=controller,
                                timing=Timing(model_every=4)))
    np.testing.assert_array_equal(aged.tau_nm, fresh.tau_nm)
    np.testing.assert_array_equal(aged.q_rad, fresh.q_rad)


@pytest.mark.parametrize("age", [-1, 1.5, True])
def test_bad_age_is_refused(age):
    with pytest.raises(ConfigError, match="--model-age"):
        Timing(model_age=age)


def test_refresh_rule():
    t = Timing(model_every=4, model_age=3)
    assert [k for k in range(16) if t.model_refresh(k)] == [0, 3, 7, 11, 15]
    assert [k for k in range(9) if Timing(model_every=4).model_refresh(k)] == [0, 4, 8]   # age 0: as before
    assert [k for k in range(12) if Timing(model_every=2, model_age=5).model_refresh(k)] == [0, 5, 7, 9, 11]
