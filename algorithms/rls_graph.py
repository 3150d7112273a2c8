"""The RLS identifier of thesis Sect. 5.1 (steps 1-7) as a task graph.

Model (4.20): y(k) = Theta^T psi(k) + e, Theta p x n, psi p x 1, P p x p
symmetric, with p = 2n + 1 + n(n+1)/2 (34 for n = 6).  Counts follow the
steps exactly as written; step 7 computes only one triangle of the symmetric
p x p matrices (p(p+1)/2 elements), as the thesis says, while step 2 uses the
full matrix-vector product P psi (p^2 multiplications), as Table 5.1 prints.
"""

from __future__ import annotations

from archsim.algorithms.taskgraph import Ops, Step, TaskGraph


def n_params(n: int) -> int:
    """p = 2n + 1 + n(n+1)/2: y, U, the constant -1 and the velocity products (4.19)."""
    return 2 * n + 1 + n * (n + 1) // 2


def rls_graph(n: int) -> TaskGraph:
    """Steps 1-7 of Sect. 5.1 for an n-joint arm.

    Parameters
    ----------
    n : int
        Number of joints (outputs of the multivariable model).
    """
    if n < 1:
        raise ValueError("n must be >= 1")
    p = n_params(n)
    tri = p * (p + 1) // 2
    steps = (
        Step("1", "e(k) = y(k) - Theta^T(k-1) psi(k)", "n", n,
             per_item=Ops(mult=p, add=p),  # p-term dot product (p-1 adds) + 1 subtraction
             inputs=("y", "psi", "theta"), outputs=("e",), prev=("theta",)),
        Step("2", "PHI = P(k-1) psi(k)", "p", p,
             per_item=Ops(mult=p, add=p - 1),  # full row of P times psi
             inputs=("P", "psi"), outputs=("phi",), prev=("P",)),
        Step("3", "TEMP = lambda + psi^T(k) PHI", "p", p,
             per_item=Ops(mult=1, add=1), per_part=Ops(add=-1),
             reduce_base=Ops(add=1), reduce_per_part=Ops(add=1),  # + lambda; combine partial sums
             inputs=("psi", "phi"), outputs=("temp",), after=("2",)),
        Step("4", "L(k) = PHI / TEMP", "p", p,
             per_item=Ops(div=1),
             inputs=("phi", "temp"), outputs=("L",), after=("2", "3"),
             note="p divisions; Table 5.1 lists them under multiplications"),
        Step("5", "EL = L(k) e^T(k)", "n", n,
             per_item=Ops(mult=p),
             inputs=("L", "e"), outputs=("EL",), after=("1", "4")),
        Step("6", "Theta(k) = Theta(k-1) + EL", "n", n,
             per_item=Ops(add=p),
             inputs=("theta", "EL"), outputs=("theta",), after=("5",)),
        Step("7i", "LPHI = L(k) PHI^T (one triangle)", "tri", tri,
             per_item=Ops(mult=1),
             inputs=("L", "phi"), outputs=("LPHI",), after=("2", "4")),
        Step("7ii", "P(k) = P(k-1) - LPHI (one triangle)", "tri", tri,
             per_item=Ops(add=1),
             inputs=("P", "LPHI"), outputs=("P",), after=("7i",)),
        Step("7iii", "P(k) = P(k) / lambda (one triangle)", "tri", tri,
             per_item=Ops(div=1),
             inputs=("P",), outputs=("P",), after=("7ii",),
             note="p(p+1)/2 divisions by lambda; Table 5.1 lists them under multiplications"),
    )
    sizes = {"y": n, "psi": p, "theta": n * p, "P": tri, "e": n, "phi": p, "temp": 1,
             "L": p, "EL": n * p, "LPHI": tri}
    notes = (
        "Steps 4 and 7iii are divisions (PHI/TEMP, P/lambda); Table 5.1 counts them as multiplications.",
        "Table 5.1 prints a multiplication total of 2882 for n = 6, but its own column sums to 2822 "
        "(= our mult + div); the addition total 2159 agrees.",
    )
    return TaskGraph("rls", "Waknis 1988, Sect. 5.1 steps 1-7, Table 5.1", n, steps, sizes, notes)
