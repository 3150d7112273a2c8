"""Independent-joint PID of one joint processor (Craig Sect. 9.10, (10.27)) as a task graph.

Each 0.875 ms a PUMA 560 joint processor "interpolate[s] the desired position
set-point, compute[s] the servo error, compute[s] the PID control law, and
command[s] a new value of torque" (Craig 9.10); velocity comes from
differencing positions (no tachometers).
"""

from __future__ import annotations

from archsim.algorithms.taskgraph import Ops, Step, TaskGraph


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
