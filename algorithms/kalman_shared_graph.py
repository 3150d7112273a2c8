"""The shared-covariance Kalman filter (:mod:`archsim.algorithms.kalman_shared`) as a task graph.

What :func:`~archsim.algorithms.kalman_shared.kalman_shared_step` computes per
update, with the step names and the dependency shape of the thesis's RLS
(:func:`archsim.algorithms.rls_graph.rls_graph`): one covariance P~ of m x m
(m = p - n = 28 for n = 6) shared by the n outputs, one gain vector, n
innovations.  It maps onto the SIMD array's Sets 1-4 (Sect. 5.3.1) as the RLS
does, with m rows of P in place of p.  Notation as the bank's graph
(:mod:`archsim.algorithms.kalman_graph`): ``x`` the scaled regressor,
``PHI = (P~ + Q~) x``, ``s = 1 + x^T PHI`` (the RLS's TEMP with lambda = 1:
the outputs are normalised to unit measurement noise), ``K = PHI / s`` (L).

============  =====================================  ==================
step          computes                               split (extent)
============  =====================================  ==================
``0``         x = S psi[n:] (+ N Q~, compensated)    parameters p (m)
``1``         e_j = dy_j - rows_j(k-N) x             outputs n (n)
``1c``        e_j -= (rows_j(k-1) - rows_j(k-N)) x   outputs n (n)
``2``         PHI = (P~(k-N) + Q~) x                 parameters p (m)
``3``         s = 1 + x^T PHI; g = x^T PHI / s       parameters p (m)
``4``         K = PHI / s                            parameters p (m)
``5``, ``6``  rows_j += K e_j                        outputs n (n)
``7i``        K PHI^T (one triangle)                 triangle (m(m+1)/2)
``7ii``       P~ = P~ - K PHI^T                      triangle (m(m+1)/2)
``7iii``      P~ += Q~ on the diagonal               parameters p (m)
============  =====================================  ==================
"""

from __future__ import annotations

from archsim.algorithms.kalman_graph import n_filter_params
from archsim.algorithms.dims import n_params
from archsim.contract import LAG_MODES
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph


def kalman_shared_graph(n: int, lag_mode: str = "compensated") -> TaskGraph:
    """One update of the shared-covariance filter (module docstring), in ``lag_mode``.

    Parameters
    ----------
    n : int
        Number of joints = outputs.
    lag_mode : {"compensated", "literal"}
        Compensated adds step 1c (the innovation corrected to the newest rows), N Q~ in step 0,
        and steps 2, 7ii and 7iii start from P~(k-N) + N Q~.
    """
    if n < 1:
        raise ValueError("n must be >= 1")
    if lag_mode not in LAG_MODES:
        raise ValueError(f"lag_mode {lag_mode!r} not in {LAG_MODES}")
    comp = lag_mode == "compensated"
    m = n_filter_params(n)
    tri = m * (m + 1) // 2
    q_in = ("NQ",) if comp else ()
    steps = [
        Step("0", "x = S psi[n:] (scaled regressor)" + ("; NQ = N Q~" if comp else ""), "p", m,
             per_item=Ops(mult=2 if comp else 1), inputs=("psi",), outputs=("x",) + q_in),
        Step("1", "e_j = y_j - y_j(k-1) - rows_j(k-N) x", "n", n,
             per_item=Ops(mult=m, add=m + 1),  # dy, an m-term dot (m - 1 adds), 1 subtraction
             inputs=("y", "psi", "theta", "x"), outputs=("e",), after=("0",), prev=("theta",)),
    ]
    if comp:
        steps.append(Step("1c", "e_j = e_j - (rows_j(k-1) - rows_j(k-N)) x", "n", n,
                          per_item=Ops(mult=m, add=2 * m),  # m differences, m-term dot, 1 subtraction
                          inputs=("e", "theta", "x"), outputs=("e",), after=("0", "1"), prev=("theta",),
                          note="reads the newest rows(k-1) (step 6 of the previous update) and rows(k-N)"))
    p_base = "P~(k-N)" if comp else "P~(k-1)"
    q_term = "N Q~" if comp else "Q~"
    steps += [
        Step("2", f"PHI = (P~(k-N) + {q_term}) x", "p", m,
             per_item=Ops(mult=m + 1, add=m),  # Q_aa x_a + an m-term row product
             inputs=("P", "x") + q_in, outputs=("PHI",), after=("0",), prev=("P",)),
        Step("3", "s = 1 + x^T PHI; g = x^T PHI / s", "p", m,
             per_item=Ops(mult=1, add=1), per_part=Ops(add=-1),
             reduce_base=Ops(add=1, div=1), reduce_per_part=Ops(add=1),  # + 1, the gain; combine partial sums
             inputs=("x", "PHI"), outputs=("temp",), after=("0", "2"),
             note="the division is the gain g, the loop's identifier diagnostic"),
        Step("4", "K = PHI / s", "p", m, per_item=Ops(div=1), inputs=("PHI", "temp"), outputs=("L",),
             after=("2", "3")),
        Step("5", "EL_j = K e_j", "n", n, per_item=Ops(mult=m), inputs=("L", "e"), outputs=("EL",),
             after=("1c", "4") if comp else ("1", "4")),
        Step("6", "rows_j(k) = rows_j(k-1) + EL_j", "n", n, per_item=Ops(add=m), inputs=("theta", "EL"),
             outputs=("theta",), after=("5",)),
        Step("7i", "LPHI = K PHI^T (one triangle)", "tri", tri, per_item=Ops(mult=1), inputs=("L", "PHI"),
             outputs=("LPHI",), after=("2", "4")),
        Step("7ii", f"P~(k) = {p_base} - LPHI (one triangle)", "tri", tri, per_item=Ops(add=1),
             inputs=("P", "LPHI"), outputs=("P",), after=("7i",), prev=("P",) if comp else (),
             note="starts from P~(k-N), the P~ step 2 read" if comp else ""),
        Step("7iii", f"P~(k) = P~(k) + {q_term} (diagonal)", "p", m, per_item=Ops(add=1),
             inputs=("P",) + q_in, outputs=("P",), after=(("0",) if comp else ()) + ("7ii",)),
    ]
    sizes = {"y": n, "psi": n_params(n), "x": m, "theta": n * m, "P": tri, "e": n, "PHI": m, "temp": 1,
             "L": m, "EL": n * m, "LPHI": tri}
    if comp:
        sizes["NQ"] = m
    notes = (
        "Counts are kalman_shared_step's as it executes (checked by tests/test_graph_counts.py): a sum of K "
        "terms the code starts at 0.0 costs K - 1 additions (Table 5.1's convention).",
        "The RLS's steps with m = p - n rows (the identity block is fixed) and TEMP = 1 + x^T PHI (normalised "
        "outputs, no forgetting: 7iii adds Q~ where RLS divides by lambda); 0 (the scaling) and, compensated, "
        "1c (the correction) are new.",
        "Not in this graph: the loop's regressor psi (regressor_ops) and, at each model refresh, Theta for the "
        "controller from the scaled rows (kalman_theta_ops).",
    )
    name = "kalman-shared" if comp else "kalman-shared.literal"
    return TaskGraph(name, "archsim.algorithms.kalman_shared (docs/algorithms.md)", n, tuple(steps), sizes, notes,
                     covariance="shared")
