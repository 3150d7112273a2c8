"""The RLS identifier of thesis Sect. 5.1 (steps 1-7) as a task graph.

Model (4.20): y(k) = Theta^T psi(k) + e, Theta p x n, psi p x 1, P p x p
symmetric, with p = 2n + 1 + n(n+1)/2 (34 for n = 6).  Counts follow the
steps exactly as written; step 7 computes only one triangle of the symmetric
p x p matrices (p(p+1)/2 elements), as the thesis says, while step 2 uses the
full matrix-vector product P psi (p^2 multiplications), as Table 5.1 prints.
The steps and data keep Table 5.1's names (PHI = P psi, the code's ``p_psi``; LPHI = L PHI^T).

The ``compensated`` lag mode (:func:`archsim.algorithms.rls.compensated_target`)
adds step 1c before step 1, the measurement corrected to the newest Theta,
and starts step 7ii from P(k-N); ``literal`` is the thesis's graph.
"""

from __future__ import annotations

from archsim.algorithms.dims import n_params
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph
from archsim.contract import LAG_MODES



def regressor_ops(n: int) -> Ops:
    """psi(k) of (4.19), formed by the loop before each update (``regressor``): n(n+1)/2 products, each negated.

    Not a step of the RLS or Kalman graph (Table 5.1 has none); negations count as additions.
    """
    m = n * (n + 1) // 2
    return Ops(mult=m, add=m)


def rls_graph(n: int, lag_mode: str = "literal") -> TaskGraph:
    """Steps 1-7 of Sect. 5.1 for an n-joint arm (and step 1c in the compensated lag mode).

    Parameters
    ----------
    n : int
        Number of joints (outputs of the multivariable model).
    lag_mode : {"literal", "compensated"}
        ``literal``: the thesis's steps as written (Table 5.1).  ``compensated``:
        step 1c, ``e = e - (Theta(k-1) - Theta(k-N))^T psi``, after step 1 and before
        step 5 (it needs the newest Theta); step 7ii starts from P(k-N), the P step 2 read.
    """
    if n < 1:
        raise ValueError("n must be >= 1")
    if lag_mode not in LAG_MODES:
        raise ValueError(f"lag_mode {lag_mode!r} not in {LAG_MODES}")
    comp = lag_mode == "compensated"
    p = n_params(n)
    tri = p * (p + 1) // 2
    first = (
        Step("1", "e(k) = y(k) - Theta^T(k-N) psi(k)", "n", n,
             per_item=Ops(mult=p, add=p),  # p-term dot product (p-1 adds) + 1 subtraction
             inputs=("y", "psi", "theta"), outputs=("e",), prev=("theta",)),
    )
    if comp:
        # The correction runs where the newest Theta is: after step 1, before step 5 (in a
        # pipeline, the last stage).  The kernel applies it to y before step 1 (rls.compensated_target):
        # the same arithmetic, e - c = (y - c) - Theta(k-N)^T psi, and the same count.
        first += (
            Step("1c", "e(k) = e(k) - (Theta(k-1) - Theta(k-N))^T psi(k)", "n", n,
                 per_item=Ops(mult=p, add=2 * p),  # p differences, p-term dot product (p-1 adds), 1 subtraction
                 inputs=("e", "psi", "theta"), outputs=("e",), after=("1",), prev=("theta",),
                 note="reads the newest Theta(k-1) (step 6 of the previous update) and Theta(k-N) (as step 1)"),
        )
    steps = first + (
        Step("2", "PHI = P(k-1) psi(k)", "p", p,
             per_item=Ops(mult=p, add=p - 1),  # full row of P times psi
             inputs=("P", "psi"), outputs=("PHI",), prev=("P",)),
        Step("3", "TEMP = lambda + psi^T(k) PHI", "p", p,
             per_item=Ops(mult=1, add=1), per_part=Ops(add=-1),
             reduce_base=Ops(add=1), reduce_per_part=Ops(add=1),  # + lambda; combine partial sums
             inputs=("psi", "PHI"), outputs=("temp",), after=("2",)),
        Step("4", "L(k) = PHI / TEMP", "p", p,
             per_item=Ops(div=1),
             inputs=("PHI", "temp"), outputs=("L",), after=("2", "3"),
             note="p divisions; Table 5.1 lists them under multiplications"),
        Step("5", "EL = L(k) e^T(k)", "n", n,
             per_item=Ops(mult=p),
             inputs=("L", "e"), outputs=("EL",), after=("1c", "4") if comp else ("1", "4")),
        Step("6", "Theta(k) = Theta(k-1) + EL", "n", n,
             per_item=Ops(add=p),
             inputs=("theta", "EL"), outputs=("theta",), after=("5",)),
        Step("7i", "LPHI = L(k) PHI^T (one triangle)", "tri", tri,
             per_item=Ops(mult=1),
             inputs=("L", "PHI"), outputs=("LPHI",), after=("2", "4")),
        Step("7ii", f"P(k) = P(k-{'N' if comp else '1'}) - LPHI (one triangle)", "tri", tri,
             per_item=Ops(add=1),
             inputs=("P", "LPHI"), outputs=("P",), after=("7i",), prev=("P",) if comp else (),
             note="starts from P(k-N), the P step 2 read" if comp else ""),
        Step("7iii", "P(k) = P(k) / lambda (one triangle)", "tri", tri,
             per_item=Ops(div=1),
             inputs=("P",), outputs=("P",), after=("7ii",),
             note="p(p+1)/2 divisions by lambda; Table 5.1 lists them under multiplications"),
    )
    # lambda: the forgetting factor step 7iii divides by, which the array's CU broadcasts with TEMP
    sizes = {"y": n, "psi": p, "theta": n * p, "P": tri, "e": n, "PHI": p, "temp": 1,
             "L": p, "EL": n * p, "LPHI": tri, "lambda": 1}
    notes = (
        "Steps 4 and 7iii are divisions (PHI/TEMP, P/lambda); Table 5.1 counts them as multiplications.",
        "Table 5.1 prints a multiplication total of 2882 for n = 6, but its own column sums to 2822 "
        "(= our mult + div); the addition total 2159 agrees.",
        f"The kernel (rls.rls_step) performs {p + 1} divisions more than this graph: it recomputes "
        f"L = PHI / TEMP in its step-7 loop ({p}) and returns the gain psi^T PHI / TEMP (1); its other "
        "operations are the graph's (tests/test_graph_counts.py).",
    )
    name = "rls.compensated" if comp else "rls"
    return TaskGraph(name, "Waknis 1988, Sect. 5.1 steps 1-7, Table 5.1", n, steps, sizes, notes,
                     covariance="shared")
