"""Independent-joint PID of one joint processor (Craig Sect. 9.10, (10.27)) as a task graph.

Each 0.875 ms a PUMA 560 joint processor "interpolate[s] the desired position
set-point, compute[s] the servo error, compute[s] the PID control law, and
command[s] a new value of torque" (Craig 9.10); velocity comes from
differencing positions (no tachometers).

:func:`pid_graph` is that joint processor's cycle.  The closed loop's PID
(:func:`archsim.algorithms.baselines.pid_step`) runs the same law for all n
joints on one controller, without the set-point interpolation (the path gives
q_d, qd_d every sample) and with the measured velocity (``e' = qd_d - qd``, no
differencing): :func:`pid_loop_graph`; with the nominal gravity added
(``pid_gravity_step``, Craig (10.28)): :func:`pid_gravity_graph`.
"""

from __future__ import annotations

from archsim.algorithms.dynamics_graph import rnea_ops, trig_evaluations
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph

#: Model steps of the loop's PID graphs: none; pid_gravity_step computes G(q) every sample (it ignores refresh).
LOOP_MODEL_STEPS: tuple[str, ...] = ()


def pid_graph() -> TaskGraph:
    """One joint's servo cycle; the counts are per joint (the hierarchy runs one per processor)."""
    steps = (
        Step("interp", "qd = qd + s (qd1 - qd0); s += ds", "none", 1, per_item=Ops(mult=1, add=2),
             inputs=("setpoint",), outputs=("qd",)),
        Step("error", "e = qd - q", "none", 1, per_item=Ops(add=1), inputs=("qd", "q"), outputs=("e",),
             after=("interp",)),
        Step("rate", "de = (e - e_prev) / T", "none", 1, per_item=Ops(mult=1, add=1), inputs=("e",),
             outputs=("de",), after=("error",)),
        Step("integral", "ie += T e", "none", 1, per_item=Ops(mult=1, add=1), inputs=("e",),
             outputs=("ie",), after=("error",)),
        Step("law", "tau = Kp e + Kd de + Ki ie", "none", 1, per_item=Ops(mult=3, add=2),
             inputs=("e", "de", "ie"), outputs=("tau",), after=("rate", "integral")),
    )
    return TaskGraph("pid", "Craig 9.10, (10.27)", 1, steps, {"setpoint": 1, "tau": 1})


def _loop_steps(n: int, gravity: bool) -> tuple[Step, ...]:
    law = "tau = Kp e + Kd e' + Ki ie" + (" + G" if gravity else "")
    return (
        Step("error", "e = q_d - q", "n", n, per_item=Ops(add=1), inputs=("q",), outputs=("e",)),
        Step("rate", "e' = qd_d - qd", "n", n, per_item=Ops(add=1), inputs=("qd",), outputs=("de",)),
        Step("integral", "ie += T e", "n", n, per_item=Ops(mult=1, add=1), inputs=("e",), outputs=("ie",),
             after=("error",)),
        Step("apply", law, "n", n, per_item=Ops(mult=3, add=2 + int(gravity)),
             inputs=("e", "de", "ie") + (("G",) if gravity else ()), outputs=("tau",),
             after=("error", "rate", "integral") + (("gravity",) if gravity else ())),
    )


def pid_loop_graph(n: int) -> TaskGraph:
    """The loop's independent-joint PID (``pid_step``, Craig (10.27)) for n joints on one controller.

    Per joint :func:`pid_graph`'s error, integral and law; its rate is one
    subtraction (measured velocity) instead of a difference quotient, and there
    is no interpolation: 2 multiplications and 2 additions fewer per joint.
    """
    if n < 1:
        raise ValueError("n must be >= 1")
    notes = ("Counts are pid_step's as it executes (tests/test_graph_counts.py).",)
    return TaskGraph("pid.loop", "archsim.algorithms.baselines.pid_step; Craig (10.27)", n, _loop_steps(n, False),
                     {"q": n, "qd": n, "e": n, "de": n, "ie": n, "tau": n}, notes)


def pid_gravity_graph(n: int) -> TaskGraph:
    """PID plus the nominal gravity G(q) = RNEA(q, 0, 0) (``pid_gravity_step``, Craig (10.28)), every sample."""
    if n < 1:
        raise ValueError("n must be >= 1")
    steps = _loop_steps(n, True)
    gravity = Step("gravity", "G(q) = RNEA(q, 0, 0)", "none", 1, per_item=rnea_ops(n), inputs=("q",),
                   outputs=("G",),
                   note=f"+ {trig_evaluations(n)} trig (cos, sin of q), not in mult/add/div; the full RNEA on "
                        "qd = 0 (the kernel calls fastdyn.bias with zeros: no term is skipped)")
    notes = ("Counts are pid_gravity_step's as it executes (tests/test_graph_counts.py); negations count as "
             "additions.",)
    return TaskGraph("pid-gravity", "archsim.algorithms.baselines.pid_gravity_step; Craig (10.28)", n,
                     steps[:3] + (gravity,) + steps[3:],
                     {"q": n, "qd": n, "e": n, "de": n, "ie": n, "G": n, "tau": n}, notes)
