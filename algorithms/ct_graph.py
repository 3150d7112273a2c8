"""Computed torque with the fixed nominal model (``ct``, :func:`archsim.algorithms.baselines.ct_step`) as a task graph.

``U = D(q) (qdd_d + K1 (qd_d - qd) + K2 (q_d - q)) + h(q, qd)`` (Craig
(10.6)-(10.7)); D by the composite rigid body algorithm
(:func:`archsim.dynamics.fastdyn.mass_matrix`), h by recursive Newton-Euler
with qdd = 0 (:func:`archsim.dynamics.fastdyn.bias`).  The kernel refreshes D
and h every ``model_every`` samples (the model part, Craig Sect. 10.5) and
computes the acceleration and U every sample (the servo part), as the steps
are tagged here, in the manner of :mod:`archsim.algorithms.control_graph`.
"""

from __future__ import annotations

from archsim.algorithms.dynamics_graph import crba_ops, rnea_ops, trig_evaluations
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph

#: Steps ct_step computes only when the model is refreshed; the others every sample.
MODEL_STEPS = ("mass", "bias")
SERVO_STEPS = ("servo", "apply")


def ct_graph(n: int) -> TaskGraph:
    """Per-sample computed torque for an n-joint arm (module docstring)."""
    if n < 1:
        raise ValueError("n must be >= 1")
    trig = f"+ {trig_evaluations(n)} trig (cos, sin of q), not in mult/add/div"
    steps = (
        Step("mass", "D(q) (composite rigid body algorithm)", "none", 1, per_item=crba_ops(n),
             inputs=("q",), outputs=("D",), note=trig),
        Step("bias", "h(q, qd) = RNEA(q, qd, 0)", "none", 1, per_item=rnea_ops(n),
             inputs=("q", "qd"), outputs=("h",), note=trig),
        Step("servo", "a = qdd_d + K1 (qd_d - qd) + K2 (q_d - q)", "n", n,
             per_item=Ops(mult=2, add=4),  # 2 errors, 2 products, 2 sums per joint
             inputs=("q", "qd"), outputs=("a",)),
        Step("apply", "U = D a + h", "n", n,
             per_item=Ops(mult=n, add=n),  # n-term row product (n-1 adds) + h
             inputs=("D", "a", "h"), outputs=("U",), after=("mass", "bias", "servo")),
    )
    sizes = {"q": n, "qd": n, "D": n * n, "h": n, "a": n, "U": n}
    notes = (
        "Counts are ct_step's as it executes (tests/test_graph_counts.py): a sum of K terms the code starts at "
        "0.0 costs K - 1 additions; negations count as additions; multiplications by the constant zeros of "
        "fastdyn's joint offsets are counted (the code performs them).",
        f"mass and bias each evaluate cos q, sin q: {2 * trig_evaluations(n)} trig per model refresh, outside "
        "mult/add/div; no square root (fastdyn's Cholesky belongs to forward dynamics, the plant, not the law).",
    )
    return TaskGraph("ct", "archsim.algorithms.baselines.ct_step; Craig (10.6)-(10.7), Sect. 10.5", n, steps,
                     sizes, notes)
