"""DAPC (thesis Sect. 3.9, Fig. 3.2) as task graphs: one joint's computation, and the n-joint total.

What :func:`archsim.algorithms.dapc.dapc_step` executes (tests/test_dapc.py counts it), per joint j: the
position perturbation y_j = q_j - q_dj, the regressor (two negations), the RLS update on the joint's 4
parameters (PIDC's, :func:`archsim.algorithms.pidc_graph.rls_ops`), the minimum-variance law of Sect. 2.3
(G from C - A, one division by b0) and the torque u_nj + du_j.  The nominal torque u_n (the RNEA of the
commanded q_d, qd_d, qdd_d) needs the whole arm's model: it is the one step that is not a joint's own, which a
per-joint architecture runs on its master (:mod:`archsim.arch.per_joint`).  Light: imported by ``shipped.py``.
"""

from __future__ import annotations

from archsim.algorithms.dynamics_graph import rnea_ops, trig_evaluations
from archsim.algorithms.pidc_graph import rls_ops
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph

#: Parameters of a joint's perturbation model: a1, a2, b0, b1 (4n for the arm, as PIDC's).
NPAR = 4
#: The joint graph's steps, in order; the last one adds the master's u_nj.
JOINT_STEPS = ("perturb", "regressor", "rls", "law", "torque")
MODEL_STEPS: tuple[str, ...] = ()  # it keeps no model terms between samples (the RLS runs every sample)


def law_ops() -> Ops:
    """The M.V. law with d = 0: g0 = c1 - a1, g1 = c2 - a2 (2 additions), du = -(g0 y + g1 y(k-1)
    + b1 du(k-1)) / b0 (3 multiplications, 2 additions, 1 negation, 1 division)."""
    return Ops(mult=3, add=2 + 2 + 1, div=1)


def _joint_steps(split: str, extent: int) -> tuple[Step, ...]:
    return (
        Step("perturb", "y_j = q_j - q_dj", split, extent, per_item=Ops(add=1), inputs=("q_j", "q_dj"),
             outputs=("y_j",)),
        Step("regressor", "phi = [-y(k-1), -y(k-2), du(k-1), du(k-2)]", split, extent, per_item=Ops(add=2),
             inputs=("y_j",), outputs=("phi",), note="two negations, counted as additions"),
        Step("rls", "theta_j, P_j: RLS with forgetting (2.3)-(2.5)", split, extent, per_item=rls_ops(NPAR),
             inputs=("y_j", "phi"), outputs=("theta_j",), after=("perturb", "regressor"), prev=("theta_j", "P_j"),
             note="P's upper triangle updated and mirrored"),
        Step("law", "B_j du_j = -G_j y_j, z^-1 G_j = C - A_j (2.13)-(2.15), (2.18)", split, extent,
             per_item=law_ops(), inputs=("y_j", "theta_j"), outputs=("du_j",), after=("rls",)),
        Step("torque", "tau_j = u_nj + du_j", split, extent, per_item=Ops(add=1), inputs=("du_j", "u_n"),
             outputs=("tau_j",), after=("law",) + (("nominal",) if split == "n" else ())),
    )


_SIZES = {"q_j": 1, "q_dj": 1, "y_j": 1, "phi": NPAR, "theta_j": NPAR, "du_j": 1, "u_n": 1, "tau_j": 1}


def dapc_joint_graph(n: int) -> TaskGraph:
    """One joint's per-sample computation (the same for every joint; ``n`` only names the arm)."""
    if n < 1:
        raise ValueError("n must be >= 1")
    return TaskGraph("dapc.joint", "archsim.algorithms.dapc.joint_step; thesis Sect. 3.9, 2.3", 1,
                     _joint_steps("none", 1), dict(_SIZES),
                     ("Counts are joint_step's and dapc_step's per joint as they execute (tests/test_dapc.py).",))


def dapc_graph(n: int) -> TaskGraph:
    """DAPC for n joints on one controller: the nominal torque and n joint graphs, every sample."""
    if n < 1:
        raise ValueError("n must be >= 1")
    nominal = Step("nominal", "u_n = RNEA(q_d, qd_d, qdd_d) of the nominal model (3.15)", "none", 1,
                   per_item=rnea_ops(n, with_qdd=True), inputs=("path",), outputs=("u_n",),
                   note=f"+ {trig_evaluations(n)} trig (cos, sin of q_d), not in mult/add/div")
    sizes = {k: v * n for k, v in _SIZES.items()}
    sizes["path"] = 3 * n
    return TaskGraph("dapc", "archsim.algorithms.dapc.dapc_step; thesis Sect. 3.9, 2.3", n,
                     (nominal,) + _joint_steps("n", n), sizes,
                     ("Counts are dapc_step's as it executes (tests/test_dapc.py); negations count as additions.",
                      "The nominal torque depends on the commanded path only: a machine could compute it ahead.",))
