"""PIDC (thesis Sect. 3.7): its design places the poles, its graphs count its kernel's arithmetic.

The counts use tests/test_graph_counts.py's harness (the kernel's Python source on counting numbers).
One convention is PIDC's own: its dense 4 x 4 elimination subtracts from the Sylvester matrix's stored
zeros, real arithmetic on a processor that runs the dense solve, so those subtractions count as
additions (the harness's ``count`` refuses them, to make a graph decide: this one does).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from archsim.algorithms import pidc
from archsim.algorithms.dynamics_graph import rnea_ops, trig_evaluations
from archsim.algorithms.pidc_graph import JOINT_STEPS, pidc_graph, pidc_joint_graph
from archsim.algorithms.taskgraph import Ops
from archsim.loop import registry
from tests.self_tuner_counts import (assert_counted_equals_compiled, assert_reference_bitwise, count_step,
                                     joint_state, made_up_path)
from tests.test_graph_counts import arm_inputs

NS = (1, 2, 3, 6)


def _state(n: int, seed: int = 0) -> np.ndarray:
    return joint_state(n, pidc.STRIDE, pidc.SCRATCH, [-2.0, 1.0, 1e-4, 1e-4], (4, 4), seed)


def _consts(n: int) -> np.ndarray:
    theta0 = pidc.initial_theta(np.linspace(1.0, 3.0, n), 0.016, 1.0)
    return pidc.pack_consts(0.99, pidc.closed_loop_poles(10.0, 0.016), 1000.0, theta0)


def _count_step(n: int):
    return count_step(pidc.pidc_step, n, _consts(n), _state(n), 1)


@pytest.mark.parametrize("n", NS)
def test_pidc_graph_is_pidc_step(n):
    code, ops, trig, u = _count_step(n)
    assert code == 0
    assert ops == pidc_graph(n).total
    assert trig == trig_evaluations(n)
    # the n-joint total is n joint graphs and the gravity; a joint's own: 82 mult, 81 add, 11 div
    joint = pidc_joint_graph(n).total
    assert pidc_graph(n).total == joint.scale(n) + rnea_ops(n)
    assert joint == Ops(82, 81, 11)
    assert pidc_joint_graph(n).names == JOINT_STEPS


def test_counted_run_equals_the_compiled_step():
    assert_counted_equals_compiled(pidc.pidc_step, 3, _consts(3), _state(3), 1)

def test_the_design_places_every_pole_at_the_rule():
    consts = _consts(1)
    st = _state(1)
    pidc.joint_step(1, consts, st[:pidc.STRIDE], st[pidc.STRIDE:], 0, 0.3, 0.31)
    a1, a2, b0, b1 = st[0:4]
    gamma, alpha, beta0, beta2 = st[24:28]
    closed = (np.convolve(np.convolve([1.0, a1, a2], [1.0, -1.0]), [1.0, gamma])
              + np.concatenate([[0.0], np.convolve([b0, b1], [alpha + beta0, -(beta0 + beta2), beta2]), ]))
    want = np.concatenate([[1.0], pidc.closed_loop_poles(10.0, 0.016)])
    np.testing.assert_allclose(closed, want, atol=1e-9)
    assert np.allclose(np.roots(want), math.exp(-0.16), atol=1e-3)  # a quadruple root (rounding splits it)


def test_exp_neg_is_the_exponential():
    for x in (0.0, 0.16, 0.5, 1.0, 3.7, 20.0):
        assert pidc.exp_neg(x) == pytest.approx(math.exp(-x), rel=1e-14)


def test_the_reference_equals_the_kernel_bit_for_bit_on_its_own():
    """200 samples of both on a made-up measured path (the oracle loop runs them closed)."""
    n = 2
    arm, _, _ = arm_inputs(n)
    path = made_up_path(201)
    consts = _consts(n)
    ref = pidc.PidcReference(consts, arm, path)
    state = np.zeros(n * pidc.STRIDE + pidc.SCRATCH)
    assert_reference_bitwise(pidc.pidc_step, ref, arm, consts, state, path, 200)


def test_pidc_is_declared_decentralized_and_last():
    ctrl = registry.controller("pidc")
    assert ctrl.joint_graph is pidc_joint_graph and not ctrl.uses_identifier and not ctrl.refreshes_model
    names = [c.name for c in registry.controllers()]
    assert names.index("pidc") == names.index("capc") + 1  # after capc: the existing plug-ins keep their numbers
    assert ctrl.windows[0].key == "controller.pidc.guess_factor"
