"""DAPC (thesis Sect. 3.9, with Sect. 2.3's M.V. law): its law, its zeros, its graphs against its kernel.

The closed loop against its NumPy reference, bit for bit, is tests/test_loop_kernel.py's (every registered
plug-in); the graphs' counts are taken with tests/test_graph_counts.py's harness.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from archsim.algorithms import dapc
from archsim.algorithms.dapc_graph import JOINT_STEPS, dapc_graph, dapc_joint_graph
from archsim.algorithms.dynamics_graph import rnea_ops, trig_evaluations
from archsim.algorithms.taskgraph import Ops
from archsim.arch import timing_for
from archsim.arch.config import ARCH_DIR
from archsim.cli import main
from archsim.contract import FAIL_SINGULAR, OK, Path
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.loop.run import failure_text
from test_graph_counts import NS, TALLY, C, V, arm_inputs, count, counted, counting_arm, path_inputs


def _consts(n: int, rule: str = "bandwidth") -> np.ndarray:
    theta0 = dapc.initial_theta(np.linspace(1.0, 3.0, n), 0.016, 1.0)
    return dapc.pack_consts(0.99, dapc.output_poles(10.0, 0.016, rule), 1000.0, theta0)


def _state(n: int, seed: int = 0) -> np.ndarray:
    """A state after some samples: theta near the double integrator's, P symmetric positive definite, a history."""
    rng = np.random.default_rng(seed)
    st = np.zeros(dapc.state_size(n))
    for j in range(n):
        o = j * dapc.STRIDE
        st[o:o + 4] = [-2.0, 1.0, 1e-4, 0.5e-4] + 1e-5 * rng.normal(size=4)
        a = rng.normal(size=(4, 4))
        st[o + 4:o + 20] = (a @ a.T + 4.0 * np.eye(4)).reshape(-1)
        st[o + 20:o + 24] = 1e-3 * rng.normal(size=4)
    return st


def _call(n: int, k: int, state, counting: bool):
    arm, q, qd = arm_inputs(n)
    path = path_inputs(n, 1)
    if not counting:
        u = np.zeros(n)
        return dapc.dapc_step(k, False, arm, _consts(n), state, q, qd, Path(*path), np.zeros((1, 1)), 0.016, u), u
    u = np.empty(n, dtype=object)
    c = count(dapc.dapc_step, k, False, counting_arm(arm), C(_consts(n)), state, C(q), C(qd),
              Path(*(C(x) for x in path)), C(np.zeros((1, 1))), 0.016, u)
    return c, u


@pytest.mark.parametrize("n", NS)
def test_dapc_graph_is_dapc_step(n):
    full, u = _call(n, 1, C(_state(n)), True)
    assert full.result == OK
    assert full.ops == dapc_graph(n).total
    assert full.trig == trig_evaluations(n)
    # the n-joint total is n joint graphs and the nominal torque; a joint's own: 55 mult, 43 add, 2 div
    joint = dapc_joint_graph(n).total
    assert dapc_graph(n).total == joint.scale(n) + rnea_ops(n, with_qdd=True)
    assert joint == Ops(55, 43, 2)
    assert dapc_joint_graph(n).names == JOINT_STEPS
    # the first sample does the same arithmetic (the RLS updates from k = 0): P(0)'s off-diagonal zeros are
    # plain 0.0, so the harness sees its P update's subtractions from them as zero_sub; they are additions
    arm, q, qd = arm_inputs(n)
    TALLY.clear()
    code = counted(dapc.dapc_step)(0, False, counting_arm(arm), C(_consts(n)), C(_state(n)), C(q), C(qd),
                                   Path(*(C(x) for x in path_inputs(n, 1))), C(np.zeros((1, 1))), 0.016,
                                   np.empty(n, dtype=object))
    t = dict(TALLY)
    assert code == OK and t.get("zero_sub", 0) == n * 6
    assert Ops(t["mult"], t["add"] + t["neg"] + t["zero_sub"], t["div"]) == dapc_graph(n).total
    code, u_compiled = _call(n, 1, _state(n), False)
    assert code == OK
    np.testing.assert_allclose(V(u), u_compiled, rtol=1e-12)


@pytest.mark.parametrize("rule", ("bandwidth", "origin"))
def test_the_law_places_the_output_poles_at_c(rule):
    """With the model exact, the closed loop of the perturbation is C(z^-1) y = 0: A y = z^-1 B du, B du = -G y."""
    c1, c2 = dapc.output_poles(10.0, 0.016, rule)
    a1, a2, b0, b1 = -1.9, 0.92, 2e-4, 1e-4
    g = np.array([c1 - a1, c2 - a2])
    # (A + z^-1 G) = C: the characteristic polynomial of y
    closed = np.array([1.0, a1, a2]) + np.concatenate([[0.0], g])
    np.testing.assert_allclose(closed, [1.0, c1, c2], atol=1e-15)
    if rule == "bandwidth":
        p = math.exp(-0.16)
        assert np.allclose(np.roots([1.0, c1, c2]), p, atol=1e-6)
    else:
        assert c1 == c2 == 0.0
    # simulated: an exact model driven by the law from y(0) = 0.01 follows C's impulse response
    y, du = [0.01, 0.01], [0.0]
    for _ in range(60):
        du.append(-(g[0] * y[-1] + g[1] * y[-2] + b1 * du[-1]) / b0)
        y.append(-a1 * y[-1] - a2 * y[-2] + b0 * du[-1] + b1 * du[-2])
    assert abs(y[-1]) < (1e-2 * 0.01 if rule == "bandwidth" else 1e-12)


def test_identified_zeros_are_bs_roots():
    theta = np.array([[-2.0, 1.0, 1e-4, 1e-4], [-2.0, 1.0, 2e-4, -1e-4], [-2.0, 1.0, -1e-4, 3e-4],
                      [-2.0, 1.0, 0.0, 1e-4]])
    z = dapc.identified_zeros(theta)
    assert np.allclose(z[:3], [-1.0, 0.5, 3.0], rtol=1e-14) and math.isinf(z[3])
    for row, zero in zip(theta[:3], z[:3]):
        assert np.allclose(np.roots(row[2:]), zero)
    # from the kernel's state
    st = _state(3)
    np.testing.assert_array_equal(dapc.identified_zeros(st),
                                  dapc.identified_zeros(st[:3 * dapc.STRIDE].reshape(3, -1)[:, :4]))


def test_a_zero_b0_is_a_failure_not_a_crash():
    n = 2
    arm, q, qd = arm_inputs(n)
    path = Path(*path_inputs(n, 1))
    consts = _consts(n)
    consts[dapc.HEAD + 2] = 0.0                           # joint 1's b0(0) = 0
    consts[dapc.HEAD + 3] = 0.0                           # and b1(0): phi has du = 0, the RLS leaves b unchanged
    state = np.zeros(dapc.state_size(n))
    u = np.zeros(n)
    assert dapc.dapc_step(0, False, arm, consts, state, q, qd, path, np.zeros((1, 1)), 0.016, u) == FAIL_SINGULAR
    assert failure_text(FAIL_SINGULAR, LoopConfig(controller="dapc")) == registry.controller("dapc").failure


def test_the_reference_equals_the_kernel_bit_for_bit_on_its_own():
    n = 2
    arm, _, _ = arm_inputs(n)
    t = np.arange(201) * 0.016
    q_des = np.stack([0.3 * np.sin(t), 0.2 * np.cos(t)], axis=1)
    path = Path(q_des, 0.3 * q_des, 0.1 * q_des)
    consts = _consts(n)
    ref = dapc.DapcReference(consts, arm, path)
    state = np.zeros(dapc.state_size(n))
    u = np.zeros(n)
    rng = np.random.default_rng(3)
    for k in range(200):
        qm = q_des[k] + 1e-3 * rng.normal(size=n)
        code = dapc.dapc_step(k, False, arm, consts, state, qm, qm, path, np.zeros((1, n)), 0.016, u)
        u_ref, code_ref = ref.torque(k, False, qm, qm, None)
        assert code == code_ref
        if code != OK:
            break
        assert np.array_equal(u, u_ref), k
        np.testing.assert_array_equal(dapc.identified_zeros(state), dapc.identified_zeros(ref.theta()))


def test_dapc_is_declared_decentralized_and_after_the_existing_controllers():
    names = [c.name for c in registry.controllers()]
    assert names.index("dapc") > names.index("pidc") > names.index("capc")
    ctrl = registry.controller("dapc")
    assert ctrl.joint_graph is dapc_joint_graph and not ctrl.uses_identifier and not ctrl.refreshes_model
    assert ctrl.windows[0].key == "controller.dapc.guess_factor"


def test_each_joint_processor_does_exactly_its_joints_graph():
    tim, res = timing_for("per_joint_dapc", samples=20)
    n, unit_us = 6, 25.0
    # By hand: a joint's DAPC per sample: perturbation 1 add; regressor 2 add; RLS on 4 parameters 52 mult,
    # 34 add, 1 div; the M.V. law 3 mult, 5 add, 1 div; + u_nj 1 add: 55 + 43 + 2 = 100 ops at 12.5 us
    # (half a unit) = 1250 us.
    joint_us = (55 + 43 + 2) * unit_us / 2
    assert joint_us == 1250.0
    trace = res.trace
    for j in range(1, n + 1):
        proc = f"per_joint.joint{j}"
        mine = trace[trace.resource == proc]
        assert set(mine.task.str.split(".").str[0]) == {f"j{j}"}
        assert sorted(set(mine.task)) == sorted(f"j{j}.{s}" for s in JOINT_STEPS)
        per_sample = (mine.finish_s - mine.start_s).groupby(mine["sample"]).sum()
        assert per_sample.values == pytest.approx([joint_us * 1e-6] * len(per_sample), rel=1e-9)
        assert res.utilization[proc] == pytest.approx(joint_us / 16000.0, rel=1e-6)
    # the master: u_n, the RNEA with qdd for 6 joints (archsim.algorithms.dynamics_graph.rnea_ops)
    un_us = rnea_ops(n, with_qdd=True).total * unit_us / 2
    master = trace[trace.resource == "per_joint.master"]
    assert set(master.task) == {"nominal", "send"}
    # the torque is out after u_n, its 6 words on the bus (1 us each) and the joints' last addition
    assert tim.control_delay_s == pytest.approx((un_us + 6 * 1.0 + 12.5) * 1e-6)


def test_archsim_schedule_runs_the_per_joint_dapc_file(capsys):
    assert main(["schedule", str(ARCH_DIR / "per_joint_dapc.toml"), "--samples", "20", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["samples"] == 20
