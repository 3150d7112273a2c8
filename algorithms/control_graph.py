"""The ACTC control law of thesis Sect. 5.2 as a task graph.

(4.15) multiplied by T: A' U(k) = T qdd_d + K1 (qd_d - qd) + K2 (q_d - q) + B' + C' y_c(k),
solved for U by inverting the n x n matrix A' with Gaussian elimination (the
thesis: "(6x6) matrix inversion ... using Gaussian elimination"), then
U = A'^-1 rhs.  The steps are tagged by what they need: the measurements
(servo part) or the identified model A', B', C' (model part); the dual-rate
architecture of Craig Sect. 10.5 runs the model part at a slower rate.
"""

from __future__ import annotations

from archsim.algorithms.taskgraph import Ops, Step, TaskGraph

#: Steps that need the identified model (Theta); the others need only the measurements.
MODEL_STEPS = ("yc", "bias", "invert")
SERVO_STEPS = ("servo", "rhs", "apply")


def inversion_ops(n: int) -> Ops:
    """Gaussian elimination inverse of an n x n matrix on the augmented [A | I].

    Forward elimination, no pivoting, the identity columns treated as full:
    for pivot k = 1..n-1 and each row below it, 1 division for the factor and
    (n-k) + n multiply-adds; then back substitution for the n right-hand
    columns, each n(n-1)/2 multiply-adds and n divisions.
    """
    fwd = sum((n - k) * (2 * n - k) for k in range(1, n))
    back = n * n * (n - 1) // 2
    return Ops(mult=fwd + back, add=fwd + back, div=n * (n - 1) // 2 + n * n)


def control_graph(n: int) -> TaskGraph:
    """Per-sample ACTC control computation for an n-joint arm (Sect. 5.2, (4.15))."""
    if n < 1:
        raise ValueError("n must be >= 1")
    m = n * (n + 1) // 2
    inv = inversion_ops(n)
    steps = (
        Step("servo", "v = T qdd_d + K1 (qd_d - qd) + K2 (q_d - q)", "n", n,
             per_item=Ops(mult=3, add=4),  # 2 errors, 3 products, 2 sums per joint
             inputs=("y",), outputs=("v",)),
        Step("yc", "y_c = (qd_i qd_j), i <= j", "m", m,
             per_item=Ops(mult=1), inputs=("y",), outputs=("yc",)),
        Step("bias", "b = B' + C' y_c", "n", n,
             per_item=Ops(mult=m, add=m),  # m-term row product (m-1 adds) + B'
             inputs=("theta", "yc"), outputs=("b",), after=("yc",)),
        Step("invert", "A'^-1 by Gaussian elimination", "none", 1,
             per_item=inv, inputs=("theta",), outputs=("Ainv",)),
        Step("rhs", "r = v + b", "n", n,
             per_item=Ops(add=1), inputs=("v", "b"), outputs=("r",), after=("servo", "bias")),
        Step("apply", "U = A'^-1 r", "n", n,
             per_item=Ops(mult=n, add=n - 1), inputs=("Ainv", "r"), outputs=("U",),
             after=("invert", "rhs")),
    )
    sizes = {"y": n, "v": n, "yc": m, "b": n, "Ainv": n * n, "r": n, "U": n, "theta": n * n_params_ctl(n)}
    notes = (
        "The thesis gives 'approximately 500 multiplications and 500 additions' for the control "
        "(Sect. 5.2); this graph derives its counts from n (inversion on [A'|I] without exploiting "
        "the identity's zeros, plus the products).",
    )
    return TaskGraph("control", "Waknis 1988, Sect. 5.2, (4.15)", n, steps, sizes, notes)


def n_params_ctl(n: int) -> int:
    """Rows of Theta the controller reads: A' (n), B' (1), C' (n(n+1)/2); the y block is not needed."""
    return n + 1 + n * (n + 1) // 2
