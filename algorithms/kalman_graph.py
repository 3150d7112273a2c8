"""archsim's default identifier (one Kalman filter per joint, :mod:`archsim.algorithms.kalman`) as a task graph.

What :func:`archsim.algorithms.kalman.kalman_step` computes per update (with
:func:`~archsim.algorithms.kalman.kf_step` and, in the compensated lag mode,
:func:`~archsim.algorithms.kalman.compensated_dy` and the N Q scaling), with
the step names and dependency shape of the RLS graph
(:func:`archsim.algorithms.rls_graph.rls_graph`) wherever there is an
analogue, so that an assignment of RLS steps to processors maps this graph
too.  n independent filters of m = n + 1 + n(n+1)/2 = p - n parameters
(28 for n = 6): rows (n, m), P (n, m, m).  Notation: ``x`` the scaled
regressor (kalman.py's ``phi``: psi without its y block, scaled), ``PHI_j =
(P_j + Q_j) x`` (its ``pphi``), ``s_j`` the innovation variance (RLS's TEMP),
``K_j = PHI_j / s_j`` the gain (RLS's L).

============  =====================================  ==================
step          computes                               split (extent)
============  =====================================  ==================
``0``         x = S psi[n:] (+ N Q, compensated)     parameters p (m)
``1c``        dy' = dy - (rows(k-1) - rows(k-N)) x   outputs n (n)
``1``         e_j = dy_j - rows_j(k-N) x             outputs n (n)
``2``         PHI_j = (P_j(k-N) + Q_j) x             parameters p (m)
``3``         s_j = R_j + x^T PHI_j (a reduction)    parameters p (m)
``4``         K_j = PHI_j / s_j                      parameters p (m)
``5``, ``6``  rows_j += K_j e_j                      outputs n (n)
``7i``        K_j PHI_j^T (one triangle)             triangle (m(m+1)/2)
``7ii``       P_j = P_j - K_j PHI_j^T                triangle (m(m+1)/2)
``7iii``      P_j += Q_j on the diagonal             parameters p (m)
============  =====================================  ==================

A step split over parameters holds parameter index a of *every* filter (row
a of each P_j), a triangle element (a, b >= a) of every filter's triangle:
so the SIMD array of Sect. 5.3.1 (:mod:`archsim.arch.array`) maps it with p
-> m, its PEs holding the same rows of all n covariances; only the sizes
change (TEMP is n words, one s_j per filter; L is n m), and step 7iii is
split over rows (the diagonal) rather than over the triangle.
"""

from __future__ import annotations

from archsim.algorithms.dims import n_params
from archsim.contract import LAG_MODES
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph


def n_filter_params(n: int) -> int:
    """m = n + 1 + n(n+1)/2 parameters per output: Theta's rows without the identity block (p - n)."""
    return n_params(n) - n


def kalman_theta_ops(n: int) -> Ops:
    """Theta (p x n) for the controller from the scaled rows (``kalman_theta``): n m multiplications.

    Not a step of the update: the loop calls it when the controller's model is
    refreshed (the thesis's RLS holds Theta directly and needs none).
    """
    return Ops(mult=n * n_filter_params(n))


def kalman_graph(n: int, lag_mode: str = "compensated", m: int | None = None, regressors: int = 1,
                 gate: bool = True) -> TaskGraph:
    """One update of the n per-output Kalman filters (module docstring), in ``lag_mode``.

    Parameters
    ----------
    n : int
        Number of joints = outputs = filters.
    lag_mode : {"compensated", "literal"}
        As the identifier's ``--lag-mode`` (its default: compensated).  Compensated
        adds step 1c (the innovation corrected to the newest rows), N Q in step 0,
        and steps 2, 7ii and 7iii start from P(k-N) + N Q.
    m, regressors : int, optional
        Parameters per filter (default n + 1 + n(n+1)/2) and the number of scaled regressors x of that
        length that step 0 forms (1; the arm/wrist decomposition, :mod:`archsim.algorithms.kalman_split_graph`,
        has one per joint group, each filter reading its group's).
    gate : bool
        Whether the kernel has the innovation gate (the bank's; the decomposition runs none).
    """
    if n < 1:
        raise ValueError("n must be >= 1")
    if lag_mode not in LAG_MODES:
        raise ValueError(f"lag_mode {lag_mode!r} not in {LAG_MODES}")
    comp = lag_mode == "compensated"
    m = n_filter_params(n) if m is None else m
    tri = m * (m + 1) // 2
    q_in = ("NQ",) if comp else ()  # literal: Q is a constant, no datum
    steps = [
        Step("0", "x = S psi[n:] (scaled regressor)" + ("; NQ = N Q" if comp else ""), "p", m,
             per_item=Ops(mult=regressors + (n if comp else 0)),  # a scale per parameter (+ N Q_ja every filter)
             inputs=("psi",), outputs=("x",) + q_in),
    ]
    steps.append(Step("1", "e_j = y_j - y_j(k-1) - rows_j(k-N) x", "n", n,
                      per_item=Ops(mult=m, add=m + 1),  # dy, m-term dot (m-1 adds), 1 subtraction
                      inputs=("y", "psi", "theta", "x"), outputs=("e",), after=("0",), prev=("theta",)))
    if comp:
        # After step 1, before step 5: where the newest rows are (a pipeline's last stage).  The kernel
        # corrects dy before the prediction (kalman.compensated_dy): the same arithmetic and count.
        steps.append(Step("1c", "e_j = e_j - (rows_j(k-1) - rows_j(k-N)) x", "n", n,
                          per_item=Ops(mult=m, add=2 * m),  # m differences, m-term dot (m-1 adds), 1 subtraction
                          inputs=("e", "theta", "x"), outputs=("e",), after=("0", "1"), prev=("theta",),
                          note="reads the newest rows(k-1) (step 6 of the previous update) and rows(k-N) (as step 1)"))
    p_base = "P_j(k-N)" if comp else "P_j(k-1)"
    q_term = "N Q_j" if comp else "Q_j"
    steps += [
        Step("2", f"PHI_j = (P_j(k-N) + {q_term}) x, every j", "p", m,
             per_item=Ops(mult=n * (m + 1), add=n * m),  # per filter: Q_aa x_a + an m-term row product
             inputs=("P", "x") + q_in, outputs=("PHI",), after=("0",), prev=("P",)),
        Step("3", "s_j = R_j + x^T PHI_j; the innovation gate; g_j = x^T PHI_j / s_j", "p", m,
             per_item=Ops(mult=n, add=n), per_part=Ops(add=-n),
             # + R_j, the gate (e_j^2, chi2 s_j and, where it acts, s_j = e_j^2 / chi2), the gain;
             # combine n partial sums
             reduce_base=Ops(mult=2 * n if gate else 0, add=n, div=2 * n if gate else n), reduce_per_part=Ops(add=n),
             inputs=("x", "PHI"), outputs=("temp",), after=("0", "2"),
             note="n of the divisions are the gain g_j, the loop's identifier diagnostic; the gate's 2 n "
                  "multiplications and n divisions are counted as if it acted on every output (a machine budgets "
                  "for them; noise-free it is off and does none: docs/algorithms.md, Safeguards)"),
        Step("4", "K_j = PHI_j / s_j, every j", "p", m,
             per_item=Ops(div=2 * n),
             inputs=("PHI", "temp"), outputs=("L",), after=("2", "3"),
             note="kf_step divides PHI_j by s_j twice, for the rows update and again for the covariance "
                  "update: both counted here"),
        Step("5", "EL_j = K_j e_j", "n", n,
             per_item=Ops(mult=m), inputs=("L", "e"), outputs=("EL",), after=("1c", "4") if comp else ("1", "4")),
        Step("6", "rows_j(k) = rows_j(k-1) + EL_j", "n", n,
             per_item=Ops(add=m), inputs=("theta", "EL"), outputs=("theta",), after=("5",)),
        Step("7i", "LPHI_j = K_j PHI_j^T (one triangle), every j", "tri", tri,
             per_item=Ops(mult=n), inputs=("L", "PHI"), outputs=("LPHI",), after=("2", "4")),
        Step("7ii", f"P_j(k) = {p_base} - LPHI_j (one triangle)", "tri", tri,
             per_item=Ops(add=n), inputs=("P", "LPHI"), outputs=("P",), after=("7i",),
             prev=("P",) if comp else (),
             note="starts from P(k-N), the P step 2 read" if comp else ""),
        Step("7iii", f"P_j(k) = P_j(k) + {q_term} (diagonal)", "p", m,
             per_item=Ops(add=n), inputs=("P",) + q_in, outputs=("P",),
             after=(("0",) if comp else ()) + ("7ii",)),
    ]
    sizes = {"y": n, "psi": n_params(n), "x": regressors * m, "theta": n * m, "P": n * tri, "e": n, "PHI": n * m, "temp": n,
             "L": n * m, "EL": n * m, "LPHI": n * tri}
    if comp:
        sizes.update({"NQ": n * m})
    notes = (
        "Counts are kalman_step's as it executes (checked by tests/test_graph_counts.py): a sum of K terms "
        "the code starts at 0.0 costs K - 1 additions (Table 5.1's convention); no negations, no square roots.",
        "Step names follow the RLS graph: 1 innovation, 2 P x, 3 innovation variance (TEMP), 4 gain, 5-6 rows "
        "update, 7i-7iii covariance update (7iii adds Q where RLS divides by lambda); 0 (the scaling) and, "
        "compensated, 1c (the correction) are new.",
        "The safeguards (archsim.algorithms.safeguard): the innovation gate is in step 3 (worst case); the "
        "covariance cap and the parameter projection are comparisons, no arithmetic.",
        f"Not in this graph: the loop's regressor psi (regressor_ops) and, at each model refresh, Theta for the "
        f"controller from the scaled rows (kalman_theta_ops: {kalman_theta_ops(n).mult} multiplications).",
    )
    name = "kalman" if comp else "kalman.literal"  # the identifier's own mode gets the bare name
    return TaskGraph(name, "archsim.algorithms.kalman (docs/algorithms.md)", n, tuple(steps), sizes, notes)
