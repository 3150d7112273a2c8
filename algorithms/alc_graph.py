"""Adaptive linear control (``alc``, :func:`archsim.algorithms.alc.alc_step`) as a task graph.

Thesis Sect. 3.4, (3.7)-(3.12) (Koivo and Guo 1983), centralized: one multivariable RLS update of the
(4n+1) x n Theta of (3.7) (one P of (4n+1) x (4n+1)), the prediction c(k) of y(k+1) without B_1 u(k), and the
one-step control from the n x n system (B_1^T B_1 + R) u = B_1^T (y_r(k+1) - c(k)) by Gaussian elimination.
Counted on the kernel's shapes as it executes (tests/test_alc.py): a sum of K terms the code starts at 0.0
costs K - 1 additions.  Light: imported by :mod:`archsim.algorithms.shipped`.
"""

from __future__ import annotations

from archsim.algorithms.capc_graph import rls_steps
from archsim.algorithms.control_graph import elimination_ops
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph

#: alc_step computes every step every sample (refreshes_model False).
MODEL_STEPS: tuple[str, ...] = ()
RLS_STEPS = ("pz", "denominator", "gain", "theta", "cov")


def n_model_params(n: int) -> int:
    """(3.7)'s parameters: A_1, A_2, B_1, B_2 (n x n each) and a_0 (n): 4n^2 + n."""
    return 4 * n * n + n


def alc_graph(n: int) -> TaskGraph:
    """Per-sample ALC for an n-joint arm (module docstring), from the second sample on (the first has no data
    for the RLS: it starts from the nominal model's Theta(0))."""
    if n < 1:
        raise ValueError("n must be >= 1")
    nz = 4 * n + 1
    tri_n = n * (n + 1) // 2
    steps = rls_steps(nz, n, "psi", "q", (), "n outputs") + (
        Step("predict", "y_r(k+1) - c(k), c = a_0 + A_1 y(k) + A_2 y(k-1) + B_2 u(k-1)", "n", n,
             per_item=Ops(mult=3 * n + 1, add=3 * n + 1), inputs=("path", "q", "psi", "theta"), outputs=("c",),
             after=("theta",)),
        Step("gram", "M = B_1^T B_1 + R (upper triangle mirrored)", "none", 1,
             per_item=Ops(mult=n * tri_n, add=n * tri_n), inputs=("theta",), outputs=("M",), after=("theta",)),
        Step("rhs", "b = B_1^T (y_r(k+1) - c(k))", "n", n, per_item=Ops(mult=n, add=n - 1),
             inputs=("theta", "c"), outputs=("b",), after=("predict",)),
        Step("eliminate", "[M | b] to upper-triangular form (Gaussian elimination, partial pivoting)", "none", 1,
             per_item=elimination_ops(n), inputs=("M", "b"), outputs=("Mb",), after=("gram", "rhs"),
             note="1 of the divisions is the relative smallest pivot (the singularity test)"),
        Step("solve", "u(k) by back substitution", "none", 1,
             per_item=Ops(mult=n * (n - 1) // 2, add=n * (n - 1) // 2, div=n), inputs=("Mb",), outputs=("U",),
             after=("eliminate",)),
    )
    sizes = {"path": n, "q": n, "psi": nz, "pz": nz, "s": 1, "g": nz, "theta": nz * n, "P": nz * nz,
             "c": n, "M": n * n, "b": n, "Mb": n * (n + 1), "U": n}
    notes = (
        "Counts are alc_step's as it executes (tests/test_alc.py), from the second sample on; the first skips "
        "the RLS steps (pz .. cov).",
        f"The RLS identifies the {n_model_params(n)} parameters of (3.7) (A_1, A_2, B_1, B_2, a_0) with one "
        f"{nz} x {nz} P; the regressor's shift is moves, no arithmetic; no trig, no square root.",
    )
    return TaskGraph("alc", "archsim.algorithms.alc.alc_step; Waknis 1988, Sect. 3.4, (3.7)-(3.12); "
                     "Koivo and Guo 1983", n, steps, sizes, notes)
