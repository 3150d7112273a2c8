"""The velocity estimator (:mod:`archsim.algorithms.estimator`) as a step of the control law's task graph.

With ``--velocity-estimator kalman`` the control processor first filters the measured positions, per joint
(:func:`~archsim.algorithms.estimator.estimate_step`): the error's prediction ``e + T e'`` (1 mult, 1 add),
the innovation ``(q_d - q_m) - e^-`` (2 add), the two corrections (2 mult, 2 add) and the estimates
``q_d - e``, ``q_d' - e'`` (2 add): 3 multiplications and 7 additions per joint, every sample (servo rate).
:func:`with_estimator` puts that step first in a law's graph, before every step that reads a measurement,
so the DES charges it where the law runs (:meth:`archsim.loop.algorithm.Algorithm.control_graph`).
Light (no numba): the graphs are built where the parser runs.
"""

from __future__ import annotations

from dataclasses import replace

from archsim.algorithms.taskgraph import Ops, Step, TaskGraph

#: The estimators of ``sensor.velocity_estimator``, in the compiled loop's code order.
ESTIMATORS = ("difference", "kalman")
#: What a law's steps read of the measurements (the estimator writes them).
MEASURED = ("y", "q", "qd")


def estimator_ops() -> Ops:
    """One joint's arithmetic of the estimator, per sample (module docstring)."""
    return Ops(mult=3, add=7)


def estimator_step(n: int) -> Step:
    return Step("estimate", "(q^, q'^) from q_m: per-joint error-state Kalman filter (steady-state gains)", "n", n,
                per_item=estimator_ops(), inputs=("qm",), outputs=("q", "y"),
                note="read by the law only (the identifier keeps the differenced velocity: archsim.algorithms.estimator)")


def with_estimator(g: TaskGraph, estimator: str) -> TaskGraph:
    """``g`` with the estimator's step first (``difference``: ``g`` itself: differencing is the sensor's)."""
    if estimator == "difference":
        return g
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator {estimator!r} not in {ESTIMATORS}")
    steps = [estimator_step(g.n)]
    for s in g.steps:
        reads = any(d in MEASURED for d in s.inputs)
        steps.append(replace(s, after=("estimate",) + s.after) if reads else s)
    note = f"With the {estimator} velocity estimator: step estimate ({estimator_ops().mult} mult, " \
           f"{estimator_ops().add} add per joint) first, every sample."
    return replace(g, steps=tuple(steps), sizes={**g.sizes, "qm": g.n, "q": g.n, "y": g.n}, notes=g.notes + (note,))
