"""Dual-rate (reduced-rate identifier, Craig's dual-rate computed torque) and the PUMA 560 hierarchy."""

from __future__ import annotations

import pytest

from archsim.algorithms.pid_graph import pid_graph
from archsim.arch import schedule, timing_for


def test_reduced_rate_identifier_every_derived():
    tim, res = timing_for("dual_rate_identifier", samples=40)
    # one processor: (2193 + 2159 + 629) ops * 12.5 us = 62.3 ms (+ Theta transfer) -> 4 periods of 16 ms
    assert res.stage_latency_s("identifier") == pytest.approx((2193 + 2159 + 629) * 12.5e-6 + 168e-6)
    assert tim.id_every == 4
    # updates at 0, 4, 8, ...; Theta(4j) leaves after step 6, (204+204+1156+1122+34+34+34+204+204) ops
    # * 12.5 us + 168 us = 40.1 ms after 4j T, so the controller uses it from sample 4j + 3
    theta_ms = (204 + 204 + 1156 + 1122 + 34 + 34 + 34 + 204 + 204) * 12.5e-3 + 0.168
    assert 2 * 16 < theta_ms < 3 * 16
    assert res.lag[3:8] == [3, 4, 5, 6, 3]
    assert tim.lag_per_sample == (4, 5, 6, 3) and tim.lag_samples == 6   # indexed by k % 4
    assert [tim.lag_at(k) for k in range(8, 12)] == [4, 5, 6, 3]
    assert res.deadline_met and len(res.processors) == 2


def test_reduced_rate_identifier_given_every(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text('arch = "dual-rate"\nvariant = "identifier"\nid_every = 6\nid_pes = 6\n')
    tim, res = timing_for(str(path), samples=36)
    assert tim.id_every == 6
    assert res.deadline_met
    assert len(res.processors) == 7   # 6 PEs + control


def test_craig_dual_rate():
    tim, res = timing_for("dual_rate_craig", samples=40)
    assert tim.period_s == 0.004
    # model terms of ct_graph(6) on model.cpu:
    # mass = CRBA: per link k = 5..1 the subtree (7 R = 56m+28a, |p|^2 and p.h 4m+2a, inertia diagonal
    #   12m+10a, off-diagonal 6m+2a + 3 negations, accumulation 2m+20a) 80m+65a, times 5 = 400m+325a;
    #   the subtree masses 4a; 1 negation per column 6a; the carry across a joint (2 R 16m+8a, 1 cross
    #   6m+3a, 3a = 22m+14a), n(n-1)/2 = 15 crossings = 330m+210a: 730m+545a = 1275 ops;
    # bias = RNEA (qdd = 0): forward per link (3 cross 18m+9a, 6a, 3 R^T 24m+18a, 2m+3a, 3 cross 18m+9a,
    #   3m+6a, 9m+6a, 2 cross 12m+6a, 9m+12a) 95m+75a, times 6 = 570m+450a; backward per link but the first
    #   (2 R 16m+8a, 1 cross 6m+3a, 9a) 22m+20a, times 5 = 110m+100a; -g 3a: 680m+553a = 1233 ops;
    # (1275 + 1233) ops * 12.5 us = 31.35 ms, then D and h (36 + 6 = 42 words at 1 us) to the servo
    assert res.stage_latency_s("model") == pytest.approx((1275 + 1233) * 12.5e-6 + 42e-6)
    assert tim.model_every == 8          # ceil(31.392 ms / 4 ms)
    # servo part: servo 12m+24a, apply (U = D a + h) 36m+36a = 108 ops * 12.5 us = 1.35 ms
    assert tim.control_delay_s == pytest.approx(108 * 12.5e-6)
    assert res.deadline_met              # 1.35 ms < 4 ms, 31.392 ms < 8 * 4 ms
    # model(8j) is out at 32j + 31.392 ms, before sample 8j + 8 starts (32j + 32 ms): the servo of sample
    # k >= 8 latches the model of sample 8 (k // 8 - 1), 8 + k % 8 samples old
    assert res.id_lag["servo/model->servo"][8:24] == [8, 9, 10, 11, 12, 13, 14, 15] * 2


def test_puma560_hierarchy():
    tim, res = timing_for("hierarchy_puma560", samples=96)
    assert tim.period_s == 0.000875 and tim.model_every == 32     # 28 ms / 0.875 ms
    # each joint processor's cycle: interp 1m+2a, error 1a, rate 1m+1a, integral 1m+1a, law 3m+2a
    pid = pid_graph().total
    assert (pid.mult, pid.add) == (6, 7)
    assert tim.control_delay_s == pytest.approx((6 * 100 + 7 * 10) * 1e-6)   # 6503: 100 us mult, 10 us add
    # the PUMA 560 of App. I has 3 joints: the master + 3 joint processors; the master's 20 ms + 3 set-point
    # words at 10 us = 20.03 ms fit its 28 ms
    assert res.processors == ["hierarchy.master", "hierarchy.joint1", "hierarchy.joint2", "hierarchy.joint3"]
    assert res.deadline_met
    assert res.utilization["hierarchy.joint1"] == pytest.approx(670 / 875, rel=1e-6)
    # 96 samples = 3 master periods; the send holds the master too
    assert res.utilization["hierarchy.master"] == pytest.approx(3 * (20000 + 3 * 10) / (96 * 875), rel=1e-6)


def test_hierarchy_misses_when_the_master_is_slow(tmp_path):
    path = tmp_path / "h.toml"
    path.write_text('arch = "hierarchy"\ncontroller = "pid"\njoints = 6\nmaster_work_us = 30000.0\n'
                    't_mul_us = 100.0\nt_add_us = 10.0\n')
    res = schedule(str(path), 96)
    # master 30 ms + 6 words > its 28 ms; a joint's 670 us fits 875 us
    assert not res.deadline_met and res.jobs[res.jobs.missed].stage.unique().tolist() == ["master"]
