"""The von Neumann baseline: identifier and control on one CPU, or control on its own CPU.

``control_cpu = "shared"``: one processor ``cpu`` runs steps 1-7 of Sect. 5.1
and then the control law of Sect. 5.2 each sample (Theta stays in its
memory).  ``"separate"``: ``identifier.cpu`` runs steps 1-7, sends Theta over
``bus`` to ``control.cpu``.  The identifier's recursion waits for its own
Theta(k-1), P(k-1); the controller waits for Theta(k) (``controller_theta =
"fresh"``, N = 0) or uses the newest it has (``"newest"``).
"""

from __future__ import annotations

from archsim.des.plan import Plan, Stage, Task
from archsim.arch.kind import ArchConfig, ArchKind
from archsim.arch.programs import THETA_CTL, control_program, identifier_on_cpu, insert_after, theta_transfer
from archsim.schema import Key


def build(cfg: ArchConfig) -> Plan:
    """Any algorithm: its identifier update (if it has one) and its control law."""
    n, ops = cfg.n, cfg.ops
    mode = cfg.opts["controller_theta"]
    g = cfg.algorithm.identifier_graph(n)
    ctl_cpu = "cpu" if cfg.opts["control_cpu"] == "shared" else "control.cpu"
    if cfg.opts["control_cpu"] == "shared":
        resources = {"cpu": "cpu"}
        ident = identifier_on_cpu(g, "cpu", ops, tag="id") if g is not None else []
        # Theta is already in the CPU's memory: step 6 delivers it to the controller
        ident = [Task(t.name, t.resources, t.duration_us, t.activity, t.after, t.waits,
                      t.provides + ((THETA_CTL,) if t.step == "6" else ()), t.latches, t.release_s, t.step)
                 for t in ident]
    else:
        resources = {"identifier.cpu": "cpu", "control.cpu": "cpu", "bus": "bus"}
        ident = identifier_on_cpu(g, "identifier.cpu", ops, tag="id") if g is not None else []
        if ident:
            ident = insert_after(ident, "step6", theta_transfer(n, "identifier.cpu", "bus", cfg.link, after="step6"))
    ctl = control_program(cfg, ctl_cpu, mode=mode)
    stages = ((Stage("identifier", tuple(ident)),) if ident else ()) + (Stage("control", tuple(ctl), skippable=False),)
    lag = dict(lag_stage="control", lag_datum=THETA_CTL) if ident else {}
    return Plan(f"uniprocessor.{cfg.opts['control_cpu']}", cfg.period_s, resources, stages,
                output_stage="control", output_tasks=(ctl[-1].name,), counted=cfg.count,
                meta={"controller_theta": mode}, **lag)


KIND = ArchKind(
    "uniprocessor",
    keys={
        "control_cpu": Key("choice", default="shared", choices=("shared", "separate")),
        "controller_theta": Key("choice", default="fresh", choices=("fresh", "newest")),
    },
    build=build,
)
