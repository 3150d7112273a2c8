"""The von Neumann baseline: identifier and control on one CPU, or control on its own CPU.

``control_cpu = "shared"``: one processor ``cpu`` runs steps 1-7 of Sect. 5.1
and then the control law of Sect. 5.2 each sample (Theta stays in its
memory).  ``"separate"``: ``identifier.cpu`` runs steps 1-7, sends Theta over
``bus`` to ``control.cpu``.  The identifier's recursion waits for its own
Theta(k-1), P(k-1); the controller waits for Theta(k) (``controller_theta =
"fresh"``, N = 0) or uses the newest it has (``"newest"``).
"""

from __future__ import annotations

from archsim.arch.des import Plan, Stage, Task
from archsim.arch.kind import ArchConfig, ArchKind
from archsim.arch.programs import THETA_CTL, control_tasks, identifier_on_cpu, insert_after, theta_transfer
from archsim.schema import Key


def build(cfg: ArchConfig) -> Plan:
    n, ops = cfg.n, cfg.ops
    mode = cfg.opts["controller_theta"]
    if cfg.opts["control_cpu"] == "shared":
        resources = {"cpu": "cpu"}
        ident = identifier_on_cpu(n, "cpu", ops, tag="id")
        # Theta is already in the CPU's memory: step 6 delivers it to the controller
        ident = [Task(t.name, t.resources, t.duration_us, t.kind, t.after, t.waits,
                      t.provides + ((THETA_CTL,) if t.step == "6" else ()), t.latches, t.release_s, t.step)
                 for t in ident]
        ctl = control_tasks(n, "cpu", ops, mode=mode)
    else:
        resources = {"identifier.cpu": "cpu", "control.cpu": "cpu", "bus": "bus"}
        ident = identifier_on_cpu(n, "identifier.cpu", ops, tag="id")
        ident = insert_after(ident, "step6", theta_transfer(n, "identifier.cpu", "bus", cfg.link, after="step6"))
        ctl = control_tasks(n, "control.cpu", ops, mode=mode)
    stages = (
        Stage("identifier", tuple(ident)),
        Stage("control", tuple(ctl), skippable=False),
    )
    return Plan(f"uniprocessor.{cfg.opts['control_cpu']}", cfg.period_s, resources, stages,
                output_stage="control", output_tasks=("apply",), lag_stage="control", lag_datum=THETA_CTL,
                counted=cfg.count, meta={"controller_theta": mode})


KIND = ArchKind(
    "uniprocessor",
    keys={
        "control_cpu": Key("choice", default="shared", choices=("shared", "separate")),
        "controller_theta": Key("choice", default="fresh", choices=("fresh", "newest")),
    },
    build=build,
)
