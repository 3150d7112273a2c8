"""The ACTC control law of thesis Sect. 5.2 as a task graph.

(4.15) multiplied by T: A' U(k) = T qdd_d + K1 (qd_d - qd) + K2 (q_d - q) + B' + C' y_c(k),
solved for U by inverting the n x n matrix A' with Gaussian elimination (the
thesis: "(6x6) matrix inversion ... using Gaussian elimination"), then
U = A'^-1 rhs.  The steps are tagged by what they need: the measurements
(servo part) or the identified model A', B', C' (model part); the dual-rate
architecture of Craig Sect. 10.5 runs the model part at a slower rate.

:func:`control_graph` is the thesis's law (the explicit inverse; Sect. 5.2's
"approximately 500").  :func:`actc_graph` is what the loop's kernel
:func:`archsim.algorithms.actc.actc_step` computes: it never forms A'^-1 but
solves ``A' U = rhs`` by Gaussian elimination with partial pivoting every
sample (``gauss_solve``), so only y_c and b are refreshed with the model.
"""

from __future__ import annotations

from dataclasses import replace

from archsim.algorithms.taskgraph import Ops, Step, TaskGraph

#: Steps that need the identified model (Theta); the others need only the measurements.
MODEL_STEPS = ("yc", "bias", "invert")
SERVO_STEPS = ("servo", "rhs", "apply")
#: The same for :func:`actc_graph`: actc_step refreshes y_c and b with the model; it eliminates every sample.
ACTC_MODEL_STEPS = ("yc", "bias")
ACTC_SERVO_STEPS = ("servo", "rhs", "eliminate", "apply")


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
    sizes = {"y": n, "v": n, "yc": m, "b": n, "Ainv": n * n, "r": n, "U": n, "theta": n * n_law_rows(n)}
    kernel = actc_graph(n).total
    notes = (
        "The thesis gives 'approximately 500 multiplications and 500 additions' for the control "
        "(Sect. 5.2); this graph derives its counts from n (inversion on [A'|I] without exploiting "
        "the identity's zeros, plus the products).",
        f"The loop's kernel (actc.actc_step) does not invert A': it solves A' U = rhs by Gaussian elimination "
        f"with partial pivoting every sample, {kernel.mult} mult, {kernel.add} add, {kernel.div} div in all "
        f"(actc_graph); servo, yc, bias and rhs are this graph's, invert + apply are replaced by eliminate + "
        f"apply (back substitution), and the elimination is servo-rate, not model-rate.",
    )
    return TaskGraph("control", "Waknis 1988, Sect. 5.2, (4.15)", n, steps, sizes, notes)


def elimination_ops(n: int) -> Ops:
    """Forward elimination of ``gauss_solve`` on the augmented [A' | rhs] (n x (n+1)).

    For pivot column c = 0..n-1, each of the n-1-c rows below it: 1 division
    for the factor and n-c multiply-subtracts (the rest of the row, rhs
    included).  The row swaps and the pivot search are comparisons and moves,
    not counted.  Plus 1 division: the smallest pivot relative to the largest
    |entry| of A' (the singularity test).
    """
    rows = sum((n - 1 - c) * (n - c) for c in range(n))
    return Ops(mult=rows, add=rows, div=n * (n - 1) // 2 + 1)


def actc_graph(n: int) -> TaskGraph:
    """The ACTC law as :func:`archsim.algorithms.actc.actc_step` computes it, for an n-joint arm.

    Steps servo, yc, bias and rhs are :func:`control_graph`'s; A'^-1 is never
    formed: ``eliminate`` reduces [A' | rhs] to upper-triangular form and
    ``apply`` back-substitutes for U.  Model steps (refreshed every
    ``model_every`` samples): :data:`ACTC_MODEL_STEPS`.
    """
    if n < 1:
        raise ValueError("n must be >= 1")
    m = n * (n + 1) // 2
    steps = (
        Step("servo", "v = T (qdd_d + K1 (qd_d - qd) + K2 (q_d - q))", "n", n,
             per_item=Ops(mult=3, add=4), inputs=("y",), outputs=("v",)),
        Step("yc", "y_c = (qd_i qd_j), i <= j", "m", m,
             per_item=Ops(mult=1), inputs=("y",), outputs=("yc",)),
        Step("bias", "b = B' + C' y_c", "n", n,
             per_item=Ops(mult=m, add=m), inputs=("theta", "yc"), outputs=("b",), after=("yc",)),
        Step("rhs", "r = v + b", "n", n,
             per_item=Ops(add=1), inputs=("v", "b"), outputs=("r",), after=("servo", "bias")),
        Step("eliminate", "[A' | r] to upper-triangular form (Gaussian elimination, partial pivoting)", "none", 1,
             per_item=elimination_ops(n), inputs=("theta", "r"), outputs=("Ar",), after=("rhs",),
             note="1 of the divisions is the relative smallest pivot (the loop's singularity test)"),
        Step("apply", "U by back substitution", "none", 1,
             per_item=Ops(mult=n * (n - 1) // 2, add=n * (n - 1) // 2, div=n),
             inputs=("Ar",), outputs=("U",), after=("eliminate",)),
    )
    sizes = {"y": n, "v": n, "yc": m, "b": n, "r": n, "Ar": n * (n + 1), "U": n, "theta": n * n_law_rows(n)}
    notes = (
        "Counts are actc_step's as it executes (tests/test_graph_counts.py): a sum of K terms the code starts "
        "at 0.0 costs K - 1 additions; pivoting (comparisons, swaps) and A''s copy are not arithmetic.",
        "control_graph is the thesis's law (explicit inverse, Sect. 5.2); this one solves for U directly.",
    )
    return TaskGraph("actc", "archsim.algorithms.actc.actc_step; Waknis 1988, Sect. 5.2, (4.15)", n, steps, sizes,
                     notes)


def n_law_rows(n: int) -> int:
    """Rows of Theta the controller reads: A' (n), B' (1), C' (n(n+1)/2); the y block is not needed."""
    return n + 1 + n * (n + 1) // 2


#: The law's guard (archsim.algorithms.actc.inertia_plausible): a model step, after the model terms.
GUARD_STEP = "guard"


def guard_ops(n: int) -> Ops:
    """What :func:`archsim.algorithms.actc.inertia_plausible` computes when A' passes (the worst case):
    A' + A'^T on and below the diagonal (n(n+1)/2 add), less the bound on the diagonal (n add), then
    LDL^T: entry (i, j), i >= j, takes j terms of 2 mult and 1 add, and i > j 1 div."""
    terms = sum((n - j) * j for j in range(n))
    return Ops(mult=2 * terms, add=n * (n + 1) // 2 + n + terms, div=n * (n - 1) // 2)


def with_guard(g: TaskGraph) -> TaskGraph:
    """An ACTC law's graph with the guard: a model step after ``bias`` that tests the new A', before the solve."""
    if GUARD_STEP in g.names:
        return g
    n = g.n
    guard = Step(GUARD_STEP, "A' + A'^T - bound I positive definite (LDL^T), else keep the last model terms",
                 "none", 1, per_item=guard_ops(n), inputs=("theta",), outputs=("Aok",), after=("bias",),
                 note="under encoder noise only (law.guard_factor; docs/algorithms.md, The law's guard)")
    steps = []
    for s in g.steps:
        if s.name == "eliminate":
            s = replace(s, inputs=s.inputs + ("Aok",), after=s.after + (GUARD_STEP,))
        steps.append(s)
        if s.name == "bias":
            steps.append(guard)
    note = f"With the law's guard: step {GUARD_STEP} ({guard_ops(n).mult} mult, {guard_ops(n).add} add, " \
           f"{guard_ops(n).div} div) where the model terms are refreshed."
    return replace(g, steps=tuple(steps), sizes={**g.sizes, "Aok": 1}, notes=g.notes + (note,))
