"""The PUMA 560 controller of Craig Sect. 9.10 (Fig. 9.14): a master over one processor per joint.

``hierarchy.master`` (an LSI-11) computes set-points every ``master_period_s``
(28 ms: VAL interpretation, inverse kinematics, trajectory via points; its
cost is the config's ``master_work_us``, Craig gives no figure) and sends
them over ``hierarchy.bus``; each ``hierarchy.joint<i>`` (a 6503) runs the
PID cycle of :func:`archsim.algorithms.pid_graph.pid_graph` every ``period_s``
(0.875 ms), with the newest set-point it has.  The Timing's ``period_s`` is
the joint servo period and ``model_every`` the set-point refresh ratio
(28 / 0.875 = 32).
"""

from __future__ import annotations

from archsim.algorithms.pid_graph import pid_graph
from archsim.des.plan import Plan, Stage, Task
from archsim.arch.kind import ArchConfig, ArchKind
from archsim.arch.programs import cannot_host
from archsim.errors import ConfigError
from archsim.schema import Key

SETPOINT = "setpoint"


def build(cfg: ArchConfig) -> Plan:
    """The joint processors run PID, one per joint: the algorithm must be ``pid``."""
    if cfg.algorithm.name != "pid":
        raise cannot_host(cfg, f"pid (one PID per joint processor; {cfg.algorithm.label} needs a central model"
                               + (" and an identifier)" if cfg.algorithm.identifier else ")"))
    n, T = cfg.n, cfg.period_s
    every = int(round(cfg.opts["master_period_s"] / T))
    joints = [f"hierarchy.joint{i + 1}" for i in range(n)]
    resources = {"hierarchy.master": "cpu", **{j: "cpu" for j in joints}, "hierarchy.bus": "bus"}
    master = (
        Task("setpoints", ("hierarchy.master",), float(cfg.opts["master_work_us"]), step="master"),
        Task("setpoints.send", ("hierarchy.master", "hierarchy.bus"),
             cfg.link.transfer_us(n * cfg.opts["setpoint_words"]), activity="transfer", after=("setpoints",),
             provides=(SETPOINT,), step="setpoint"),
    )
    pid_us = cfg.ops.cost_us(pid_graph().total)
    # Each joint processor's cycle (pid_graph: set-point interpolation + the PID law) stands for the
    # loop's PID of that joint (the algorithm's graph, named by it).
    law = cfg.algorithm.control_graph(n).name
    servo = tuple(Task(f"pid.j{i + 1}", (j,), pid_us, latches=(SETPOINT,), step=law) for i, j in enumerate(joints))
    stages = (Stage("master", master, every=every), Stage("joints", servo, skippable=False))
    return Plan("hierarchy", T, resources, stages, output_stage="joints", output_tasks=tuple(t.name for t in servo),
                id_lag=(("joints", SETPOINT),), counted=cfg.count,
                meta={"model_every": every, "model_every_means": "set-point refresh, in servo periods",
                      "master_period_s": cfg.opts["master_period_s"]})


def check(opts: dict, period_s: float, where: str) -> dict:
    """The master runs every M joint periods: ``master_period_s`` must be an integer multiple M >= 1 of ``period_s``."""
    ratio = opts["master_period_s"] / period_s
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise ConfigError("master_period_s", opts["master_period_s"],
                          f"an integer multiple of period_s = {period_s}", where)
    return opts


KIND = ArchKind(
    "hierarchy",
    keys={
        "master_period_s": Key("number", default=0.028, low=0, low_open=True),
        "master_work_us": Key("number", default=20000.0, low=0),
        "setpoint_words": Key("integer", default=1, low=0),
    },
    build=build,
    period_s=0.000875,  # the 6503's servo cycle (Craig Sect. 9.10)
    check=check,
)
