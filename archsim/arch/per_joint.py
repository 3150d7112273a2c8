"""One processor per joint (thesis Sect. 3.6: "Arrangement of one processor per joint would be ideal").

For a decentralized controller, one whose declaration gives a ``joint_graph``
(:class:`archsim.contract.Controller`; PIDC, Sect. 3.7): ``per_joint.joint<j>``
runs joint j's graph every sample, on its own state and the joint's own
measurement.  What the controller's ``graph(n)`` computes beyond its n joint
graphs (PIDC: the nominal gravity G(q), which reads every joint's position)
runs on ``per_joint.master``, which sends each joint ``result_words`` words over
``per_joint.bus``; a joint's last step (PIDC: ``tau_j = u_j + G_j``) waits for
them, the rest of its graph runs meanwhile.  The measured positions reach the
master and the joints at the sample instant (no sensor transfer is modelled,
as in the other kinds).  The torque is out when every joint's last step is
done.  A controller with an identifier, or without a joint graph, is refused.
"""

from __future__ import annotations

from archsim.des.plan import Plan, Stage, Task
from archsim.arch.kind import ArchConfig, ArchKind
from archsim.arch.programs import cannot_host
from archsim.loop import registry
from archsim.schema import Key

MASTER, BUS = "per_joint.master", "per_joint.bus"
SHARED = "shared"


def joint_processors(n: int) -> list[str]:
    return [f"per_joint.joint{j + 1}" for j in range(n)]


def build(cfg: ArchConfig) -> Plan:
    """Joint j's graph on processor j; the controller's shared steps on the master (module docstring)."""
    ctrl = registry.controller(cfg.algorithm.controller)
    if ctrl.joint_graph is None or cfg.algorithm.identifier is not None:
        decentralized = ", ".join(c.name for c in registry.controllers() if c.joint_graph is not None)
        raise cannot_host(cfg, f"a decentralized controller, one that declares a joint graph ({decentralized}), "
                               f"without an identifier ({cfg.algorithm.label} is not)")
    n = cfg.n
    joint = ctrl.joint_graph(n)
    full = cfg.algorithm.control_graph(n)
    shared = [s for s in full.steps if s.name not in joint.names]
    last = joint.steps[-1].name
    joints = joint_processors(n)
    master, prev = [], ()
    for st in shared:
        master.append(Task(st.name, (MASTER,), cfg.ops.cost_us(st.ops), after=prev, step=st.name))
        prev = (st.name,)
    if master:
        master.append(Task("send", (MASTER, BUS), cfg.link.transfer_us(n * cfg.opts["result_words"]),
                           activity="transfer", after=prev, step="send"))
    tasks = list(master)
    for j, proc in enumerate(joints):
        prev = ()
        for st in joint.steps:
            waits_master = st.name == last and bool(master)
            tasks.append(Task(f"j{j + 1}.{st.name}", (proc,), cfg.ops.cost_us(st.ops),
                              after=prev + (("send",) if waits_master else ()), step=st.name))
            prev = (f"j{j + 1}.{st.name}",)
    resources = {**({MASTER: "cpu"} if master else {}), **{p: "cpu" for p in joints},
                 **({BUS: "bus"} if master else {})}
    outputs = tuple(f"j{j + 1}.{last}" for j in range(n))
    return Plan("per-joint", cfg.period_s, resources, (Stage("control", tuple(tasks), skippable=False),),
                output_stage="control", output_tasks=outputs, counted=cfg.count,
                meta={"joint_graph": joint.name, "shared_steps": [s.name for s in shared]})


KIND = ArchKind(
    "per-joint",
    keys={"result_words": Key("integer", default=1, low=0, why="words the master sends each joint (PIDC: G_j)")},
    build=build,
)
