"""Centralized adaptive perturbation control (``capc``, :func:`archsim.algorithms.capc.capc_step`) as a task graph.

Thesis Sect. 3.5, (3.17)-(3.20) (Lee and Chung 1984): the nominal torque by RNEA along the commanded path, the
perturbation dx, one multivariable RLS update of the 2n x 3n model [A | B] (one P of 3n x 3n), and the one-step LQ
feedback du = -K dx with K dx from a solve of the n x n system (R + B^T Q B) x = B^T Q A dx by Gaussian
elimination.  Counted on the kernel's shapes as it executes (tests/test_capc.py): a sum of K terms the code
starts at 0.0 costs K - 1 additions, a negation one addition.  Light: imported by :mod:`archsim.algorithms.shipped`.
"""

from __future__ import annotations

from archsim.algorithms.control_graph import elimination_ops
from archsim.algorithms.dynamics_graph import rnea_ops, trig_evaluations
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph

#: capc_step computes every step every sample (it keeps no model terms between samples: refreshes_model False).
MODEL_STEPS: tuple[str, ...] = ()
RLS_STEPS = ("pz", "denominator", "gain", "theta", "cov")


def n_model_params(n: int) -> int:
    """The perturbation model's parameters, A (2n x 2n) and B (2n x n): the thesis's 6n^2 (Sect. 3.11)."""
    return 6 * n * n


def rls_steps(nz: int, n_out: int, z: str, y: str, y_after: tuple[str, ...], outputs_text: str) -> tuple[Step, ...]:
    """The steps of :func:`archsim.algorithms.capc.rls_update` on an nz-vector regressor ``z`` and ``n_out``
    outputs ``y`` (the data names), one P for all outputs; ``y_after``: the steps that compute ``y``;
    ``outputs_text`` names the outputs' count in the title."""
    tri = nz * (nz + 1) // 2
    return (
        Step("pz", f"P {z}(k-1)", "p", nz, per_item=Ops(mult=nz, add=nz - 1),
             inputs=(z,), outputs=("pz",), prev=("P",)),
        Step("denominator", f"s = lambda + {z}^T P {z}", "none", 1, per_item=Ops(mult=nz, add=nz),
             inputs=(z, "pz"), outputs=("s",), after=("pz",)),
        Step("gain", f"g = P {z} / s", "p", nz, per_item=Ops(div=1), inputs=("pz", "s"), outputs=("g",),
             after=("denominator",)),
        Step("theta", f"e_r = {y}_r - Theta_r^T {z}, Theta_r += g e_r ({outputs_text})", "n", n_out,
             per_item=Ops(mult=2 * nz, add=2 * nz), inputs=(y, z, "g"), outputs=("theta",),
             after=y_after + ("gain",), prev=("theta",)),
        Step("cov", "P = (P - g (P z)^T) / lambda, upper triangle mirrored", "tri", tri,
             per_item=Ops(mult=1, add=1, div=1), inputs=("g", "pz"), outputs=("P",), after=("gain",),
             prev=("P",)),
    )


def capc_graph(n: int) -> TaskGraph:
    """Per-sample CAPC for an n-joint arm (module docstring), from the second sample on (the first has no
    data for the RLS: it starts from the nominal model's A(0), B(0))."""
    if n < 1:
        raise ValueError("n must be >= 1")
    nx, nz = 2 * n, 3 * n
    steps = (
        Step("nominal", "u_n = RNEA(q_d, qd_d, qdd_d) of the nominal model", "none", 1,
             per_item=rnea_ops(n, with_qdd=True), inputs=("path",), outputs=("un",),
             note=f"+ {trig_evaluations(n)} trig (cos, sin of q_d), not in mult/add/div"),
        Step("perturb", "dx = [q - q_d; qd - qd_d]", "n", nx, per_item=Ops(add=1),
             inputs=("q", "qd", "path"), outputs=("dx",)),
    ) + rls_steps(nz, nx, "z", "dx", ("perturb",), "2n outputs") + (
        Step("qb", "Q B (Q diagonal)", "n", nx, per_item=Ops(mult=n), inputs=("theta",), outputs=("qb",),
             after=("theta",)),
        Step("gram", "M = R + B^T Q B (upper triangle mirrored)", "none", 1,
             per_item=Ops(mult=nx * n * (n + 1) // 2, add=(nx - 1) * n * (n + 1) // 2 + n),
             inputs=("theta", "qb"), outputs=("M",), after=("qb",)),
        Step("adx", "A dx", "n", nx, per_item=Ops(mult=nx, add=nx - 1), inputs=("theta", "dx"),
             outputs=("adx",), after=("theta",)),
        Step("rhs", "b = (Q B)^T (A dx)", "n", n, per_item=Ops(mult=nx, add=nx - 1), inputs=("qb", "adx"),
             outputs=("b",), after=("qb", "adx")),
        Step("eliminate", "[M | b] to upper-triangular form (Gaussian elimination, partial pivoting)", "none", 1,
             per_item=elimination_ops(n), inputs=("M", "b"), outputs=("Mb",), after=("gram", "rhs"),
             note="1 of the divisions is the relative smallest pivot (the singularity test)"),
        Step("solve", "K dx by back substitution", "none", 1,
             per_item=Ops(mult=n * (n - 1) // 2, add=n * (n - 1) // 2, div=n), inputs=("Mb",), outputs=("kdx",),
             after=("eliminate",)),
        Step("apply", "du = -K dx, U = u_n + du", "n", n, per_item=Ops(add=2), inputs=("un", "kdx"),
             outputs=("U", "z"), after=("nominal", "solve")),
    )
    sizes = {"path": 3 * n, "q": n, "qd": n, "un": n, "dx": nx, "z": nz, "pz": nz, "s": 1, "g": nz,
             "theta": nz * nx, "P": nz * nz, "qb": nx * n, "M": n * n, "adx": nx, "b": n, "Mb": n * (n + 1),
             "kdx": n, "U": n}
    notes = (
        "Counts are capc_step's as it executes (tests/test_capc.py), from the second sample on; the first "
        "skips the RLS steps (pz .. cov).",
        f"The RLS identifies the {n_model_params(n)} parameters of A and B (the thesis's 6n^2) with one "
        f"{nz} x {nz} P; K = (R + B^T Q B)^-1 B^T Q A is never formed (2n right-hand sides): the law solves "
        "for K dx alone, one right-hand side.",
        f"nominal evaluates cos q_d, sin q_d: {trig_evaluations(n)} trig per sample, outside mult/add/div; no "
        "square root.",
    )
    return TaskGraph("capc", "archsim.algorithms.capc.capc_step; Waknis 1988, Sect. 3.5, (3.17)-(3.20); "
                     "Lee and Chung 1984", n, steps, sizes, notes)
