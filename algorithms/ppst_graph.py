"""PPST (thesis Sect. 3.3) as task graphs: one joint's computation, and the n-joint total.

What :func:`archsim.algorithms.ppst.ppst_step` executes (tests/test_ppst.py counts it), per joint j: the
regressor (two negations), the RLS update on the joint's 5 parameters (A, B and h of (3.2)), the design
(the 3 x 3 Sylvester system of (3.5) by Gaussian elimination, t0 = A_m(1) / B(1)) and the control (3.3)
with h cancelled in it.  Nothing reads another joint: the n-joint graph is n joint graphs, and a per-joint
architecture needs no master (:mod:`archsim.arch.per_joint`).  Light: imported by ``shipped.py``.
"""

from __future__ import annotations

from archsim.algorithms.pidc_graph import rls_ops, solve_ops
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph

#: Parameters of a joint's model (3.2): a1, a2, b0, b1, h; and the unknowns of its design (3.5), g1, f0, f1.
NPAR = 5
NUNK = 3
#: The joint graph's steps, in order; the last one gives the torque.
JOINT_STEPS = ("regressor", "rls", "design", "law")


def design_ops() -> Ops:
    """The right-hand side of (3.5) (m1 - a1, m2 - a2), B(1) = b0 + b1, the 3 x 3 solve, 1 / B(1) and
    t0 = A_m(1) / B(1)."""
    return Ops(add=2 + 1) + solve_ops(NUNK) + Ops(mult=1, div=1)


def law_ops() -> Ops:
    """r = (1 + g1) h / B(1) (2 mult, 1 add) and u = t0 y_r - f0 y - f1 y(k-1) - r - g1 u(k-1) (4 mult, 4 add)."""
    return Ops(mult=6, add=5)


def _joint_steps(split: str, extent: int) -> tuple[Step, ...]:
    return (
        Step("regressor", "phi = [-y(k-1), -y(k-2), u(k-1), u(k-2), 1]", split, extent, per_item=Ops(add=2),
             inputs=("q_j",), outputs=("phi",), note="two negations, counted as additions"),
        Step("rls", "theta_j = [a1, a2, b0, b1, h], P_j: RLS with forgetting (Sect. 2.3)", split, extent,
             per_item=rls_ops(NPAR), inputs=("q_j", "phi"), outputs=("theta_j",), after=("regressor",),
             prev=("theta_j", "P_j"), note="P's upper triangle updated and mirrored"),
        Step("design", "A_j G_j + z^-1 B_j F_j = A_m (3.5): g1, f0, f1; t0 = A_m(1) / B_j(1)", split, extent,
             per_item=design_ops(), inputs=("theta_j",), outputs=("design_j",), after=("rls",)),
        Step("law", "G_j u_j = t0 y_rj(k+1) - F_j y_j - G_j(1) h_j / B_j(1) (3.3)", split, extent,
             per_item=law_ops(), inputs=("q_j", "q_dj", "theta_j", "design_j"), outputs=("tau_j",),
             after=("design",)),
    )


def ppst_joint_graph(n: int) -> TaskGraph:
    """One joint's per-sample computation (the same for every joint; ``n`` only names the arm)."""
    if n < 1:
        raise ValueError("n must be >= 1")
    return TaskGraph("ppst.joint", "archsim.algorithms.ppst.joint_step; thesis Sect. 3.3", 1,
                     _joint_steps("none", 1), {"q_j": 1, "q_dj": 1, "phi": NPAR, "theta_j": NPAR, "design_j": 5,
                                               "tau_j": 1},
                     ("Counts are joint_step's as it executes (tests/test_ppst.py).",))


def ppst_graph(n: int) -> TaskGraph:
    """PPST for n joints on one controller: n joint graphs, every sample (no step shared between joints)."""
    if n < 1:
        raise ValueError("n must be >= 1")
    return TaskGraph("ppst", "archsim.algorithms.ppst.ppst_step; thesis Sect. 3.3", n, _joint_steps("n", n),
                     {"q_j": n, "q_dj": n, "phi": NPAR * n, "theta_j": NPAR * n, "design_j": 5 * n, "tau_j": n},
                     ("Counts are ppst_step's as it executes (tests/test_ppst.py); negations count as additions.",))
