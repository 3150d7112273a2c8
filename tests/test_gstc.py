"""GSTC (thesis Sect. 3.8): its design assigns the poles, its graphs count its kernel's arithmetic.

The counts use tests/test_graph_counts.py's harness (the kernel's Python source on counting numbers).
As PIDC's, its dense 3 x 3 elimination subtracts from the Sylvester matrix's stored zeros, real arithmetic
on a processor that runs the dense solve, so those subtractions count as additions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from archsim.algorithms import gstc
from archsim.algorithms.gstc_graph import JOINT_STEPS, gstc_graph, gstc_joint_graph
from archsim.algorithms.taskgraph import Ops
from archsim.arch import timing_for
from archsim.loop import registry
from tests.self_tuner_counts import (assert_counted_equals_compiled, assert_reference_bitwise, count_step,
                                     joint_state, made_up_path)
from tests.test_graph_counts import arm_inputs

NS = (1, 2, 3, 6)


def _state(n: int, seed: int = 0) -> np.ndarray:
    return joint_state(n, gstc.STRIDE, gstc.SCRATCH, [-2.0, 1.0, 1e-4, 1e-4, -1e-3], (7,), seed)


def _consts(n: int) -> np.ndarray:
    d, g = np.linspace(1.0, 3.0, n), np.linspace(-20.0, 20.0, n)
    theta0 = gstc.initial_theta(d, g, 0.016, 1.0)
    return gstc.pack_consts(0.99, gstc.closed_loop_poles(10.0, 0.016), 1000.0, theta0, g)


def _count_step(n: int):
    return count_step(gstc.gstc_step, n, _consts(n), _state(n), 1)


@pytest.mark.parametrize("n", NS)
def test_gstc_graph_is_gstc_step(n):
    code, ops, trig, _ = _count_step(n)
    assert trig == 0  # no trigonometry: the nominal gravity is held, not recomputed
    assert code == 0
    assert ops == gstc_graph(n).total
    # the n-joint total is n joint graphs and nothing else; a joint's own: 96 mult, 71 add, 8 div
    joint = gstc_joint_graph(n).total
    assert gstc_graph(n).total == joint.scale(n)
    assert joint == Ops(96, 71, 8)
    assert gstc_joint_graph(n).names == JOINT_STEPS == gstc_graph(n).names


def test_counted_run_equals_the_compiled_step():
    assert_counted_equals_compiled(gstc.gstc_step, 3, _consts(3), _state(3), 1)

def test_the_design_assigns_both_poles_and_the_law_solves_3_31():
    consts = _consts(1)
    st = _state(1)
    y, yr, yr1 = 0.3, 0.31, 0.32
    y1, u1 = st[30], st[32]
    u, ok = gstc.joint_step(1, consts, st[:gstc.STRIDE], st[gstc.STRIDE:], 0, y, yr, yr1)
    assert ok
    a1, a2, b0, b1, h = st[0:5]
    p0, p1, q0 = st[34:37]
    closed = np.convolve([b0, b1], [p0, p1]) + q0 * np.array([1.0, a1, a2])  # B P + A Q (3.35)
    want = np.concatenate([[1.0], gstc.closed_loop_poles(10.0, 0.016)])
    np.testing.assert_allclose(closed, want, atol=1e-12)
    assert np.allclose(np.roots(want), math.exp(-0.16), atol=1e-6)
    # (3.30) P = A F + z^-1 G, (3.32) H = B F + Q, (3.33) r = F h, then (3.31) holds
    g0, g1 = p1 - p0 * a1, -p0 * a2
    np.testing.assert_allclose(np.convolve([1.0, a1, a2], [p0]) + np.array([0.0, g0, g1]), [p0, p1, 0.0],
                               atol=1e-12)
    lhs = (b0 * p0 + q0) * u + b1 * p0 * u1 + g0 * y + g1 * y1 - (p0 * yr1 + p1 * yr) + p0 * h
    assert abs(lhs) < 1e-9 * max(1.0, abs(u))


def test_the_initial_guess_holds_the_arm_at_rest():
    """At k = 0 with y(-1) = y(-2) = q_0 and u(-1) = u(-2) = G_j(q_0), theta(0) predicts y(0) = q_0 exactly."""
    d, g = np.array([2.0]), np.array([37.0])
    th = gstc.initial_theta(d, g, 0.016, 1.0)[0]
    y = 0.7
    pred = -th[0] * y - th[1] * y + th[2] * g[0] + th[3] * g[0] + th[4]
    assert pred == pytest.approx(y, abs=1e-15)


def test_the_reference_equals_the_kernel_bit_for_bit_on_its_own():
    """200 samples of both on a made-up measured path (the oracle loop runs them closed)."""
    n = 2
    arm, _, _ = arm_inputs(n)
    path = made_up_path(202)
    consts = _consts(n)
    ref = gstc.GstcReference(consts, arm, path)
    state = np.zeros(n * gstc.STRIDE + gstc.SCRATCH)
    assert_reference_bitwise(gstc.gstc_step, ref, arm, consts, state, path, 200)


def test_gstc_is_declared_decentralized_and_last():
    ctrl = registry.controller("gstc")
    assert ctrl.joint_graph is gstc_joint_graph and not ctrl.uses_identifier and not ctrl.refreshes_model
    names = [c.name for c in registry.controllers()]
    assert names.index("gstc") > names.index("pidc")  # appended: the existing plug-ins keep their numbers
    assert ctrl.windows[0].key == "controller.gstc.guess_factor"


def test_each_joint_processor_does_exactly_its_joints_graph():
    tim, res = timing_for("per_joint_gstc", samples=20)
    n, unit_us = 6, 25.0
    # By hand: a joint's GSTC per sample (counted above): regressor 2 add; RLS on 5 parameters 75 mult,
    # 50 add, 1 div; the design (dense 3 x 3 solve) 11 mult, 11 add, 6 div; F, G, H, r 5 mult, 3 add; the
    # law 5 mult, 5 add, 1 div: 96 + 71 + 8 = 175 ops at 12.5 us (half a unit) = 2187.5 us.
    joint_us = (96 + 71 + 8) * unit_us / 2
    assert joint_us == 2187.5
    trace = res.trace
    for j in range(1, n + 1):
        proc = f"per_joint.joint{j}"
        mine = trace[trace.resource == proc]
        assert sorted(set(mine.task)) == sorted(f"j{j}.{s}" for s in JOINT_STEPS)  # only joint j's graph
        per_sample = (mine.finish_s - mine.start_s).groupby(mine["sample"]).sum()
        assert per_sample.values == pytest.approx([joint_us * 1e-6] * len(per_sample), rel=1e-9)
        assert res.utilization[proc] == pytest.approx(joint_us / 16000.0, rel=1e-6)
    assert set(trace.resource) == {f"per_joint.joint{j}" for j in range(1, n + 1)}  # no master, no bus
    assert tim.control_delay_s == pytest.approx(joint_us * 1e-6)  # the joints run in parallel
    assert res.deadline_met and tim.lag_samples == 0
