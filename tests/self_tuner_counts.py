"""What the per-joint self-tuners' tests share (PIDC, GSTC, PPST): a state after some samples, and their step
at k = 1 counted by tests/test_graph_counts.py's harness and run compiled on the same inputs.

One convention is theirs: the dense elimination of each joint's design subtracts from the Sylvester matrix's
stored zeros, real arithmetic on a processor that runs the dense solve, so those subtractions (and the
negations) count as additions.
"""

from __future__ import annotations

import numpy as np

from archsim.algorithms.taskgraph import Ops
from archsim.contract import Path
from tests.test_graph_counts import TALLY, C, V, arm_inputs, counted, counting_arm, path_inputs


def joint_state(n: int, stride: int, scratch: int, theta: list[float], tails: tuple[int, ...], seed: int = 0) -> np.ndarray:
    """A state after some samples: each joint's theta near ``theta`` (the double integrator's), P symmetric
    positive definite, then its blocks of ``tails`` lengths (history, gains or design) random."""
    rng = np.random.default_rng(seed)
    p = len(theta)
    st = np.zeros(n * stride + scratch)
    for j in range(n):
        o = j * stride
        st[o:o + p] = np.asarray(theta) + 1e-3 * rng.normal(size=p)
        a = rng.normal(size=(p, p))
        st[o + p:o + p + p * p] = (a @ a.T + p * np.eye(p)).reshape(-1)
        at = o + p + p * p
        for size in tails:
            st[at:at + size] = rng.normal(size=size)
            at += size
    return st


def count_step(step, n: int, consts, state, path_seed: int = 1):
    """``step`` at k = 1 on counting numbers: (code, its Ops, trig evaluations, the torque's values)."""
    arm, q, qd = arm_inputs(n)
    path = path_inputs(n, path_seed)
    u = np.empty(n, dtype=object)
    TALLY.clear()
    code = counted(step)(1, False, counting_arm(arm), C(consts), C(state), C(q), C(qd),
                         Path(*(C(x) for x in path)), C(np.zeros((1, n))), 0.016, u)
    t = dict(TALLY)
    assert t.get("sqrt", 0) == 0
    ops = Ops(t.get("mult", 0), t.get("add", 0) + t.get("neg", 0) + t.get("zero_sub", 0), t.get("div", 0))
    return code, ops, t.get("trig", 0), V(u)


def assert_counted_equals_compiled(step, n: int, consts, state, path_seed: int = 1) -> None:
    """The counted run gives the compiled step's torque (the harness runs the kernel's own arithmetic)."""
    arm, q, qd = arm_inputs(n)
    path = Path(*path_inputs(n, path_seed))
    u = np.zeros(n)
    assert step(1, False, arm, consts, state.copy(), q, qd, path, np.zeros((1, n)), 0.016, u) == 0
    np.testing.assert_allclose(count_step(step, n, consts, state.copy(), path_seed)[3], u, rtol=1e-10)


def made_up_path(samples: int) -> Path:
    """A two-joint commanded path of ``samples`` instants (q, and q again for its rates)."""
    t = np.arange(samples) * 0.016
    q_des = np.stack([0.3 * np.sin(t), 0.2 * np.cos(t)], axis=1)
    return Path(q_des, q_des, q_des)


def assert_reference_bitwise(step, ref, arm, consts, state, path: Path, samples: int) -> None:
    """``samples`` samples of the compiled ``step`` and its NumPy reference ``ref`` on the made-up measured
    path (the commanded one plus seeded noise): both succeed and give the same torque, bit for bit."""
    n = path.q.shape[1]
    u = np.zeros(n)
    rng = np.random.default_rng(3)
    for k in range(samples):
        qm = path.q[k] + 0.01 * rng.normal(size=n)
        code = step(k, False, arm, consts, state, qm, qm, path, np.zeros((1, n)), 0.016, u)
        u_ref, code_ref = ref.torque(k, False, qm, qm, None)
        assert code == code_ref == 0
        assert np.array_equal(u, u_ref), k
