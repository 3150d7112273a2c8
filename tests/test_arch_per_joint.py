"""The per-joint architecture: one processor per joint, each doing exactly its joint's graph (PIDC, Sect. 3.7)."""

from __future__ import annotations

import pytest

from archsim.arch import schedule, timing_for
from archsim.errors import ConfigError


def test_each_joint_processor_does_exactly_its_joints_graph():
    tim, res = timing_for("per_joint_pidc", samples=20)
    n, unit_us = 6, 25.0
    # By hand: a joint's PIDC per sample (tests/test_pidc.py counts the kernel): regressor 2 add; RLS on 4
    # parameters 52 mult, 34 add, 1 div; the design (dense 4 x 4 solve) 26 mult, 36 add, 10 div; the law
    # 4 mult, 8 add; + G_j 1 add: 82 + 81 + 11 = 174 ops at 12.5 us (half a unit) = 2175 us.
    joint_us = (82 + 81 + 11) * unit_us / 2
    assert joint_us == 2175.0
    trace = res.trace
    for j in range(1, n + 1):
        proc = f"per_joint.joint{j}"
        mine = trace[trace.resource == proc]
        assert set(mine.task.str.split(".").str[0]) == {f"j{j}"}      # only joint j's tasks run on it
        steps = ("regressor", "rls", "design", "law", "torque")
        assert sorted(set(mine.task)) == sorted(f"j{j}.{s}" for s in steps)
        per_sample = (mine.finish_s - mine.start_s).groupby(mine["sample"]).sum()
        assert per_sample.values == pytest.approx([joint_us * 1e-6] * len(per_sample), rel=1e-9)
        assert res.utilization[proc] == pytest.approx(joint_us / 16000.0, rel=1e-6)
    # the master: G(q), the RNEA on qd = 0 for 6 joints, 680 mult + 553 add = 1233 ops (archsim.algorithms.dynamics_graph.rnea_ops)
    from archsim.algorithms.dynamics_graph import rnea_ops
    g_us = rnea_ops(n).total * unit_us / 2
    master = trace[trace.resource == "per_joint.master"]
    assert set(master.task) == {"gravity", "send"}
    # the torque is out after G (g_us), its 6 words on the bus (1 us each) and the joints' last addition
    assert tim.control_delay_s == pytest.approx((g_us + 6 * 1.0 + 12.5) * 1e-6)
    assert res.deadline_met and tim.lag_samples == 0


def test_per_joint_refuses_a_central_controller(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('arch = "per-joint"\ncontroller = "pid"\njoints = 6\n')
    with pytest.raises(ConfigError, match="decentralized"):
        schedule(str(path), 4)


def test_ppst_on_its_per_joint_machine_needs_no_master():
    """PPST (Sect. 3.3) shares no step between joints (h takes gravity's place): six joint processors, no master."""
    tim, res = timing_for("per_joint_ppst", samples=20)
    n, unit_us = 6, 25.0
    # By hand: a joint's PPST per sample (tests/test_ppst.py counts the kernel): regressor 2 add; RLS on 5
    # parameters 75 mult, 50 add, 1 div; the design (3 x 3 solve, B(1), 1 / B(1), t0) 12 mult, 14 add, 7 div;
    # the law 6 mult, 5 add: 93 + 71 + 8 = 172 ops at 12.5 us (half a unit) = 2150 us.
    joint_us = (93 + 71 + 8) * unit_us / 2
    assert joint_us == 2150.0
    trace = res.trace
    assert set(trace.resource) == {f"per_joint.joint{j}" for j in range(1, n + 1)}
    for j in range(1, n + 1):
        proc = f"per_joint.joint{j}"
        mine = trace[trace.resource == proc]
        assert sorted(set(mine.task)) == sorted(f"j{j}.{s}" for s in ("regressor", "rls", "design", "law"))
        per_sample = (mine.finish_s - mine.start_s).groupby(mine["sample"]).sum()
        assert per_sample.values == pytest.approx([joint_us * 1e-6] * len(per_sample), rel=1e-9)
        assert res.utilization[proc] == pytest.approx(joint_us / 16000.0, rel=1e-6)
    assert tim.control_delay_s == pytest.approx(joint_us * 1e-6)
    assert res.deadline_met and tim.lag_samples == 0
