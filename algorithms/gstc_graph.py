"""GSTC (thesis Sect. 3.8) as task graphs: one joint's computation, and the n-joint total.

What :func:`archsim.algorithms.gstc.gstc_step` executes (tests/test_gstc.py counts it), per joint j: the
regressor (two negations), the RLS update on the joint's 5 parameters (Step 1), the pole assignment (3.35)
(a dense 3 x 3 Sylvester system by Gaussian elimination, Step 2), the polynomials F, G, H and r of (3.30),
(3.32), (3.33) (Step 3) and the law (3.31) (Step 4).  Nothing reads another joint: the gravity is the
identified forcing term h_j, so the n-joint graph is n joint graphs and a per-joint architecture needs no
master.  Light: imported by ``shipped.py`` (``archsim --help``).
"""

from __future__ import annotations

from archsim.algorithms.pidc_graph import rls_ops, solve_ops
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph

#: Parameters of a joint's model (3.25) with n_a = 2, d = 1: a1, a2, b0, b1, h; the design's unknowns p0, p1, q0.
NA = 2
NPAR = 2 * NA + 1
NUNK = 2 * NA - 1
#: The joint graph's steps, in order.
JOINT_STEPS = ("regressor", "rls", "design", "polynomials", "law")


def polynomial_ops(na: int = NA) -> Ops:
    """F = p0 (d = 1); G = (P - A F) / z^-1: n_a coefficients, g_i = p_(i+1) - p0 a_(i+1) (the last has no
    p term: a negation); H = B F + Q: n_a coefficients b_i p0, plus q_i on the first n_a - 1; r = F h."""
    g = Ops(na, na)
    hpoly = Ops(na, na - 1)
    return g + hpoly + Ops(mult=1)


def law_ops(na: int = NA) -> Ops:
    """u(k) = (P y_r(k+1) - G y(k) - r - (H - h0) u(k)) / h0: n_a + n_a + (n_a - 1) products and r summed,
    one division."""
    terms = 3 * na - 1
    return Ops(terms, terms, 1)


def _joint_steps(split: str, extent: int) -> tuple[Step, ...]:
    return (
        Step("regressor", "phi = [-y(k-1), -y(k-2), u(k-1), u(k-2), 1]", split, extent, per_item=Ops(add=2),
             inputs=("q_j",), outputs=("phi",), note="two negations, counted as additions"),
        Step("rls", "theta_j = [A_j, B_j, h_j], P_j: RLS with forgetting (Step 1)", split, extent,
             per_item=rls_ops(NPAR), inputs=("q_j", "phi"), outputs=("theta_j",), after=("regressor",),
             prev=("theta_j", "P_j"), note="P's upper triangle updated and mirrored"),
        Step("design", "B_j P_j + A_j Q_j = A_m (3.35): p0, p1, q0 (Step 2)", split, extent,
             per_item=solve_ops(NUNK), inputs=("theta_j",), outputs=("costs_j",), after=("rls",),
             note="the Sylvester matrix's entries are theta's and constants: no arithmetic to form it"),
        Step("polynomials", "F, G (3.30), H (3.32), r (3.33) (Step 3)", split, extent, per_item=polynomial_ops(),
             inputs=("theta_j", "costs_j"), outputs=("poly_j",), after=("design",)),
        Step("law", "H u(k) + G y(k) - P y_r(k+1) + r = 0 (3.31) (Step 4)", split, extent, per_item=law_ops(),
             inputs=("q_j", "q_dj", "poly_j"), outputs=("tau_j",), after=("polynomials",)),
    )


def _sizes(n: int) -> dict:
    return {"q_j": n, "q_dj": 2 * n, "phi": NPAR * n, "theta_j": NPAR * n, "costs_j": NUNK * n,
            "poly_j": (2 * NA + 2) * n, "tau_j": n}


def gstc_joint_graph(n: int) -> TaskGraph:
    """One joint's per-sample computation (the same for every joint; ``n`` only names the arm)."""
    if n < 1:
        raise ValueError("n must be >= 1")
    return TaskGraph("gstc.joint", "archsim.algorithms.gstc.joint_step; thesis Sect. 3.8", 1,
                     _joint_steps("none", 1), _sizes(1),
                     ("Counts are joint_step's as it executes (tests/test_gstc.py).",))


def gstc_graph(n: int) -> TaskGraph:
    """GSTC for n joints on one controller: n joint graphs, every sample; no step reads another joint."""
    if n < 1:
        raise ValueError("n must be >= 1")
    return TaskGraph("gstc", "archsim.algorithms.gstc.gstc_step; thesis Sect. 3.8", n, _joint_steps("n", n),
                     _sizes(n), ("Counts are gstc_step's as it executes (tests/test_gstc.py); negations count as "
                                 "additions.",))
