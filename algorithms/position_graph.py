"""What forming the position-output model's regressor costs (thesis (4.34)), derived from n like Table 5.1.

psi(k) = [Y(k-1); -Y(k-2); U(k-2); 1; V(k-2)] (:func:`archsim.algorithms.position_model.position_regressor`):
n negations of Y(k-2), n differences Y(k-1) - Y(k-2) and n scalings by 1/T (the forward-Euler
velocities of (4.23)), and the n(n+1)/2 products of (4.26).  The identification that follows is
Table 5.1's steps 1-7 with p = 3n + 1 + n(n+1)/2 parameters per output (16 for n = 3), which
:mod:`archsim.algorithms.rls_graph` counts for the velocity model's p.
"""

from __future__ import annotations

from archsim.algorithms.dims import n_products
from archsim.algorithms.position_model import n_position_params
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph


def regressor_ops(n: int) -> Ops:
    """n + n(n+1)/2 multiplications, 2n additions (n differences, n negations; negations count as additions)."""
    return Ops(mult=n + n_products(n), add=2 * n)


def position_regressor_graph(n: int) -> TaskGraph:
    """The regressor of (4.34) as a task graph of two steps (velocities, then products)."""
    if n < 1:
        raise ValueError("n must be >= 1")
    m = n_products(n)
    steps = (
        Step("psi.v", "v = (Y(k-1) - Y(k-2)) / T; copy Y(k-1), -Y(k-2), U(k-2)", "n", n,
             per_item=Ops(mult=1, add=2),  # a difference, a scaling by 1/T, a negation per joint
             inputs=("Y1", "Y2", "U2"), outputs=("v", "psi")),
        Step("psi.V", "V(k-2) = products v_i v_j, i <= j (4.26)", "m", m,
             per_item=Ops(mult=1), inputs=("v",), outputs=("psi",), after=("psi.v",)),
    )
    sizes = {"Y1": n, "Y2": n, "U2": n, "v": n, "psi": n_position_params(n)}
    return TaskGraph("position.regressor", "Waknis 1988, Sect. 4.2, (4.23), (4.26)-(4.27), (4.34)", n, steps, sizes,
                     ("The 1/T^2 of (4.27) is applied as 1/T to each velocity before the products: n multiplications "
                      "instead of n(n+1)/2.",))
