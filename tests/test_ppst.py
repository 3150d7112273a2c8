"""PPST (thesis Sect. 3.3): its design places the poles, its graphs count its kernel's arithmetic.

The counts use tests/test_graph_counts.py's harness (the kernel's Python source on counting numbers).  As
PIDC's, its dense 3 x 3 elimination subtracts from the Sylvester matrix's stored zeros, real arithmetic on a
processor that runs the dense solve: those subtractions count as additions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from archsim.algorithms import ppst
from archsim.algorithms.ppst_graph import JOINT_STEPS, ppst_graph, ppst_joint_graph
from archsim.algorithms.taskgraph import Ops
from archsim.loop import registry
from tests.self_tuner_counts import (assert_counted_equals_compiled, assert_reference_bitwise, count_step,
                                     joint_state, made_up_path)
from tests.test_graph_counts import arm_inputs

NS = (1, 2, 3, 6)


def _state(n: int, seed: int = 0) -> np.ndarray:
    return joint_state(n, ppst.STRIDE, ppst.SCRATCH, [-2.0, 1.0, 1e-4, 1e-4, -1e-3], (4, 5), seed)


def _consts(n: int) -> np.ndarray:
    grav = np.linspace(-20.0, 30.0, n)
    theta0 = ppst.initial_theta(np.linspace(1.0, 3.0, n), grav, 0.016, 1.0)
    return ppst.pack_consts(0.99, ppst.closed_loop_poles(10.0, 0.016), 1000.0, theta0, grav)


def _count_step(n: int):
    return count_step(ppst.ppst_step, n, _consts(n), _state(n), 2)


@pytest.mark.parametrize("n", NS)
def test_ppst_graph_is_ppst_step(n):
    code, ops, trig, u = _count_step(n)
    assert trig == 0  # no trigonometry: the nominal gravity is held, not recomputed
    assert code == 0
    assert ops == ppst_graph(n).total
    # the n-joint total is n joint graphs, nothing shared; a joint's own: 93 mult, 71 add, 8 div
    joint = ppst_joint_graph(n).total
    assert ppst_graph(n).total == joint.scale(n)
    assert joint == Ops(93, 71, 8)
    assert ppst_joint_graph(n).names == JOINT_STEPS == ppst_graph(n).names


def test_counted_run_equals_the_compiled_step():
    assert_counted_equals_compiled(ppst.ppst_step, 3, _consts(3), _state(3), 2)

def test_the_design_places_every_pole_at_the_rule_and_cancels_h():
    consts = _consts(1)
    st = _state(1)
    u = ppst.joint_step(1, consts, st[:ppst.STRIDE], st[ppst.STRIDE:], 0, 0.3, 0.31)
    a1, a2, b0, b1, h = st[0:5]
    g1, f0, f1, t0, ib = st[34:39]
    closed = np.convolve([1.0, a1, a2], [1.0, g1]) + np.concatenate([[0.0], np.convolve([b0, b1], [f0, f1])])
    want = np.concatenate([[1.0], ppst.closed_loop_poles(10.0, 0.016)[:3]])
    np.testing.assert_allclose(closed, want, atol=1e-9)
    assert np.allclose(np.roots(want), math.exp(-0.16), atol=1e-3)  # a triple root (rounding splits it)
    assert ib == 1.0 / (b0 + b1) and t0 == pytest.approx(np.sum(want) / (b0 + b1), rel=1e-12)
    # in steady state (y = y_r, u constant) the model's A(1) y_r = B(1) u + h holds: h is cancelled
    y = 0.3
    ust = (t0 * y - (f0 + f1) * y - (1.0 + g1) * h * ib) / (1.0 + g1)
    assert (1.0 + a1 + a2) * y == pytest.approx((b0 + b1) * ust + h, rel=1e-9, abs=1e-12)
    assert np.isfinite(u)


def test_a_singular_design_keeps_the_last_one():
    consts = _consts(1)
    st = _state(1)
    st[0:5] = [-2.0, 1.0, 0.0, 0.0, 0.0]  # B = 0: no design
    st[5:30] = 0.0                        # P = 0: the RLS leaves theta where it is
    before = st[34:39].copy()
    ppst.joint_step(1, consts, st[:ppst.STRIDE], st[ppst.STRIDE:], 0, 0.3, 0.31)
    assert np.array_equal(st[34:39], before)


def test_the_reference_equals_the_kernel_bit_for_bit_on_its_own():
    """201 samples of both on a made-up measured path (the oracle loop runs them closed)."""
    n = 2
    arm, _, _ = arm_inputs(n)
    path = made_up_path(201)
    consts = _consts(n)
    ref = ppst.PpstReference(consts, path)
    state = np.zeros(n * ppst.STRIDE + ppst.SCRATCH)
    assert_reference_bitwise(ppst.ppst_step, ref, arm, consts, state, path, 201)
    assert len(ref.g1_log) == 201 and ref.g1_log[-1] == [state[34], state[ppst.STRIDE + 34]]


def test_ppst_is_declared_decentralized_and_last():
    ctrl = registry.controller("ppst")
    assert ctrl.joint_graph is ppst_joint_graph and not ctrl.uses_identifier and not ctrl.refreshes_model
    names = [c.name for c in registry.controllers()]
    assert names.index("ppst") > names.index("pidc")  # the existing plug-ins keep their numbers
    assert ctrl.windows[0].key == "controller.ppst.guess_factor"
