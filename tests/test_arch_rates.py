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
    # model terms: yc 21m, bias 126m+126a, invert 235m+235a+51d = 794 ops * 12.5 us = 9.93 ms (+42 words)
    assert res.stage_latency_s("model") == pytest.approx(794 * 12.5e-6 + 42e-6)
    assert tim.model_every == 3
    # servo part: servo 18m+24a, rhs 6a, apply 36m+30a = 114 ops
    assert tim.control_delay_s == pytest.approx(114 * 12.5e-6)
    assert res.deadline_met


def test_puma560_hierarchy():
    tim, res = timing_for("hierarchy_puma560", samples=96)
    assert tim.period_s == 0.000875 and tim.model_every == 32     # 28 ms / 0.875 ms
    pid = pid_graph().total
    assert (pid.mult, pid.add) == (6, 7)
    assert tim.control_delay_s == pytest.approx((6 * 100 + 7 * 10) * 1e-6)   # 6503: 100 us mult, 10 us add
    assert len(res.processors) == 7 and res.deadline_met
    assert res.utilization["hierarchy.joint1"] == pytest.approx(670 / 875, rel=1e-6)


def test_hierarchy_misses_when_the_master_is_slow(tmp_path):
    path = tmp_path / "h.toml"
    path.write_text('arch = "hierarchy"\njoints = 6\nmaster_work_us = 30000.0\nt_mul_us = 100.0\nt_add_us = 10.0\n')
    res = schedule(str(path), 96)
    assert not res.deadline_met and res.jobs[res.jobs.missed].stage.unique().tolist() == ["master"]
