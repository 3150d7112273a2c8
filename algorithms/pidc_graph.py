"""PIDC (thesis Sect. 3.7) as task graphs: one joint's computation, and the n-joint total.

What :func:`archsim.algorithms.pidc.pidc_step` executes (tests/test_pidc.py counts it), per joint j:
the regressor (two negations), the RLS update on the joint's 4 parameters, the pole-placement design (a
dense 4 x 4 Sylvester system by Gaussian elimination), the PID law (3.23) and the gravity added to the
torque.  The nominal gravity G(q) (the RNEA on qd = 0) reads every joint's position: it is the one step
that is not a joint's own, which a per-joint architecture runs on its master
(:mod:`archsim.arch.per_joint`).  Light: imported by ``shipped.py`` (``archsim --help``).
"""

from __future__ import annotations

from archsim.algorithms.dynamics_graph import rnea_ops, trig_evaluations
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph

#: Parameters of a joint's model (3.22): a1, a2, b0, b1; and the unknowns of its design, gamma, c0, c1, c2.
NPAR = 4
NUNK = 4
#: The joint graph's steps, in order; the last one adds the master's G_j.
JOINT_STEPS = ("regressor", "rls", "design", "law", "torque")
MODEL_STEPS: tuple[str, ...] = ()  # it keeps no model terms between samples (the RLS runs every sample)


def rls_ops(p: int = NPAR) -> Ops:
    """RLS with forgetting on p parameters: P phi, lambda + phi' P phi, the prediction, K, theta, P (triangle)."""
    tri = p * (p + 1) // 2
    mult = p * p + p + p + p + p + 2 * tri
    add = p * (p - 1) + p + (p - 1) + 1 + p + tri
    return Ops(mult, add, 1)


def solve_ops(q: int = NUNK) -> Ops:
    """Dense Gaussian elimination on q x q (with partial pivoting: comparisons, no arithmetic) and back substitution."""
    forward = sum((q - 1 - c) * (q - c) for c in range(q))
    back = q * (q - 1) // 2
    return Ops(forward + back, forward + back, q * (q - 1) // 2 + q)


def design_ops() -> Ops:
    """The Sylvester system formed (a1 - 1, a2 - a1, -a2; four right-hand sides: 4 additions), solved, and
    alpha = c0 + c1 + c2, beta0 = -(c1 + c2) (3 additions)."""
    return Ops(add=3 + 4) + solve_ops() + Ops(add=3)


def _joint_steps(split: str, extent: int) -> tuple[Step, ...]:
    return (
        Step("regressor", "phi = [-y(k-1), -y(k-2), u(k-1), u(k-2)]", split, extent, per_item=Ops(add=2),
             inputs=("q_j",), outputs=("phi",), note="two negations, counted as additions"),
        Step("rls", "theta_j, P_j: RLS with forgetting (Sect. 2.3)", split, extent, per_item=rls_ops(),
             inputs=("q_j", "phi"), outputs=("theta_j",), after=("regressor",), prev=("theta_j", "P_j"),
             note="P's upper triangle updated and mirrored"),
        Step("design", "A_j R_j + z^-1 B_j (alpha_j + beta_j) = A_mj (3.24): gamma, alpha, beta0, beta2", split,
             extent, per_item=design_ops(), inputs=("theta_j",), outputs=("gains_j",), after=("rls",)),
        Step("law", "R_j u_j = alpha_j e_j - beta_j y_j (3.23)", split, extent, per_item=Ops(mult=4, add=8),
             inputs=("q_j", "q_dj", "gains_j"), outputs=("u_j",), after=("design",)),
        Step("torque", "tau_j = u_j + G_j(q)", split, extent, per_item=Ops(add=1), inputs=("u_j", "G"),
             outputs=("tau_j",), after=("law",) + (("gravity",) if split == "n" else ())),
    )


def pidc_joint_graph(n: int) -> TaskGraph:
    """One joint's per-sample computation (the same for every joint; ``n`` only names the arm)."""
    if n < 1:
        raise ValueError("n must be >= 1")
    return TaskGraph("pidc.joint", "archsim.algorithms.pidc.joint_step; thesis Sect. 3.7, 2.6", 1,
                     _joint_steps("none", 1), {"q_j": 1, "q_dj": 1, "phi": NPAR, "theta_j": NPAR, "gains_j": 4,
                                               "u_j": 1, "G": 1, "tau_j": 1},
                     ("Counts are joint_step's as it executes (tests/test_pidc.py).",))


def pidc_graph(n: int) -> TaskGraph:
    """PIDC for n joints on one controller: n joint graphs and the nominal gravity G(q), every sample."""
    if n < 1:
        raise ValueError("n must be >= 1")
    gravity = Step("gravity", "G(q) = RNEA(q, 0, 0)", "none", 1, per_item=rnea_ops(n), inputs=("q",),
                   outputs=("G",), note=f"+ {trig_evaluations(n)} trig (cos, sin of q), not in mult/add/div")
    steps = _joint_steps("n", n)
    return TaskGraph("pidc", "archsim.algorithms.pidc.pidc_step; thesis Sect. 3.7", n, (gravity,) + steps,
                     {"q": n, "q_j": n, "q_dj": n, "phi": NPAR * n, "theta_j": NPAR * n, "gains_j": 4 * n,
                      "u_j": n, "G": n, "tau_j": n},
                     ("Counts are pidc_step's as it executes (tests/test_pidc.py); negations count as additions.",))
