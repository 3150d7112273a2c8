"""The arm/wrist decomposition (Sect. 4.1.4, :mod:`archsim.algorithms.kalman_split`) as task graphs.

The joint groups and their sizes live here (light: no numba), the compiled
step in :mod:`archsim.algorithms.kalman_split`.  What
:func:`~archsim.algorithms.kalman_split.split_step` computes per update is the
default identifier's filter bank (:func:`archsim.algorithms.kalman_graph.kalman_graph`,
its step names and splits) with each of the n filters holding the
m_g = n_g + 1 + n_g(n_g+1)/2 parameters of its group's three-joint model
(10 for n_g = 3, against 28 for the full model), and step 0 forming one scaled
regressor per group.  A step split over parameters holds parameter index a of
every filter, as in the default bank; that needs the groups to be of one size
(the PUMA 600's 3 + 3, or a single group for n <= 3), which the graph checks.

:func:`actc_split_graph` is the decomposed law (``--controller actc-split``,
:mod:`archsim.algorithms.actc_split`): the ACTC law's graph of one group,
:func:`archsim.algorithms.control_graph.actc_graph` for n_g joints, once per group.
"""

from __future__ import annotations

from dataclasses import replace

from archsim.algorithms.control_graph import actc_graph
from archsim.algorithms.kalman_graph import kalman_graph
from archsim.algorithms.dims import n_params
from archsim.algorithms.taskgraph import Ops, TaskGraph
from archsim.errors import ConfigError

#: The arm: the first three joints (Sect. 4.1.4); the wrist: the rest.
ARM_JOINTS = 3


def groups(n: int) -> tuple[tuple[int, int], ...]:
    """The joint groups ``(start, stop)``: the arm (first three joints) and, if there are more, the wrist."""
    if n < 1:
        raise ValueError("n must be >= 1")
    arm = min(ARM_JOINTS, n)
    return ((0, arm),) + (((arm, n),) if n > arm else ())


def n_filter_params_group(n_g: int) -> int:
    """m_g = n_g + 1 + n_g(n_g+1)/2 parameters per output of a group of n_g joints (10 for three)."""
    return n_params(n_g) - n_g


def split_theta_ops(n: int) -> Ops:
    """Theta (p x n) for the controller from the groups' scaled rows (``split_theta_step``): sum n_g m_g mult."""
    return Ops(mult=sum((g1 - g0) * n_filter_params_group(g1 - g0) for g0, g1 in groups(n)))


def group_size(n: int, flag: str, name: str) -> int:
    """The size of every group; a ConfigError naming the plug-in if the groups differ (no graph splits them)."""
    parts = groups(n)
    sizes = {g1 - g0 for g0, g1 in parts}
    if len(sizes) > 1:
        raise ConfigError(flag, name, f"an arm whose groups are of one size (n <= {ARM_JOINTS} or "
                          f"n = {2 * ARM_JOINTS}) for its task graph; this arm has n = {n}: groups "
                          + " + ".join(str(g1 - g0) for g0, g1 in parts))
    return sizes.pop()


def kalman_split_graph(n: int, lag_mode: str = "compensated") -> TaskGraph:
    """One update of the decomposition's n filters, two groups of three joints (module docstring)."""
    parts = groups(n)
    n_g = group_size(n, "--identifier", "kalman-split")
    m = n_filter_params_group(n_g)
    bank = kalman_graph(n, lag_mode, m=m, regressors=len(parts), gate=False)  # split_step runs no gate
    notes = (
        "Counts are split_step's as it executes (tests/test_graph_counts.py), the default bank's "
        f"(kalman_graph) with m = {m} parameters per filter instead of {n_params(n) - n} and {len(parts)} scaled "
        "regressors in step 0 (one per joint group, " + ", ".join(f"joints {g0 + 1}-{g1}" for g0, g1 in parts) + ").",
        "Not in this graph: the loop's regressor psi (regressor_ops) and, at each model refresh, Theta for the "
        f"controller from the scaled rows (split_theta_ops: {split_theta_ops(n).mult} multiplications).",
        "With --controller actc the law solves the full n x n system, whose arm-wrist blocks are zero (actc_graph "
        "counts it whole); --controller actc-split solves one system per group (actc_split_graph).",
    )
    name = "kalman-split" if lag_mode == "compensated" else "kalman-split.literal"
    return replace(bank, name=name, source="archsim.algorithms.kalman_split (Sect. 4.1.4; docs/algorithms.md)",
                   notes=notes)


def actc_split_graph(n: int) -> TaskGraph:
    """The ACTC law on the decomposed model, one n_g-joint law per group (``actc_split_step``).

    Steps split over joints or products (servo, yc, bias, rhs) hold every group's items; the
    elimination and the back substitution, not split, do one group's system after the other.
    """
    parts = groups(n)
    one = actc_graph(group_size(n, "--controller", "actc-split"))
    copies = len(parts)
    steps = tuple(replace(s, per_item=s.per_item.scale(copies)) if s.split == "none"
                  else replace(s, extent=s.extent * copies) for s in one.steps)
    sizes = {k: v * copies for k, v in one.sizes.items()}
    notes = (
        "Counts are actc_split_step's as it executes (tests/test_kalman_split.py): actc_graph's for "
        f"{one.n} joints, {copies} times; the elimination is {copies} systems of {one.n} (actc_graph({n}) eliminates "
        f"one of {n}: {actc_graph(n).total.mult} mult in all, here {one.total.mult * copies}).",
    )
    return TaskGraph("actc-split", "archsim.algorithms.actc_split.actc_split_step; Waknis 1988, Sect. 4.1.4, 5.2",
                     n, steps, sizes, notes)
