"""The sizes of the ACTC model (4.14), (4.19), for everything that needs them without numba.

``n_params(n)`` is p = 2n + 1 + n(n+1)/2: the length of the regressor psi (4.19)
and the rows of Theta (4.20) (34 for n = 6).  The position model (4.34) and
Koivo and Guo's model (3.7) have sizes of their own
(:func:`archsim.algorithms.position_model.n_position_params`,
:func:`archsim.algorithms.koivo_guo.n_koivo_guo_params`); the rows of Theta the
control law reads are :func:`archsim.algorithms.control_graph.n_law_rows`.
This module imports nothing, so the task graphs (imported by ``archsim --help``)
take the sizes from it without importing the compiled regressor.
"""

from __future__ import annotations


def n_products(n: int) -> int:
    """n(n+1)/2, the velocity products y_i y_j (i <= j) of (4.14)."""
    return n * (n + 1) // 2


def n_params(n: int) -> int:
    """p = 2n + 1 + n(n+1)/2: y, U, the constant -1 and the velocity products (4.19); the length of psi."""
    return 2 * n + 1 + n_products(n)
