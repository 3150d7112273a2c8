"""A centralized self-tuner on the SIMD array's PEs: its whole per-sample graph, no identifier beside it.

The Chapter 3 controllers ``capc`` (thesis Sect. 3.5, Lee and Chung 1984) and
``alc`` (Sect. 3.4, Koivo and Guo 1983) identify their own model inside the
controller (a multivariable RLS) and need no identifier plug-in: their whole
per-sample work is one task graph.  On an array with ``law_on = "pes"`` it is
scheduled as the control law is (:func:`archsim.arch.array_law.law_on_array`,
with ``whole``): a step split over joints, outputs or parameters (``n``,
``p``, ``tri``) in blocks over the PEs, a step that cannot split (``none``) on
one PE, the transfers between them on the array's bus with the CU as the only
broadcaster, and the measurement (q, qd) broadcast at the sample instant.
Two things the law of an ACTC array has not:

- the recursion: a part of the RLS waits for the previous sample's results it
  reads (P(k-1), its Theta rows, capc's regressor z(k-1)), moved to it by the
  previous sample's job (P's triangle parts to the CU, which broadcasts P);
- the root PE: a step that cannot split and reads nothing another step
  computes (capc's nominal torque, the RNEA along the commanded path, 15.49 ms
  at 25 us) runs on ``array.pe1``, which computes nothing else, from the
  sample instant; on the law PE beside the other unsplittable steps it alone
  would hold that PE 24.45 ms a sample, and no array would keep up.

There is no Theta handed between stages, so the Timing's lag is 0 and its
control delay is the DES's latency; the loop runs the controller's own
algorithm under it.  Refused (one line: key, value, what is allowed): a
controller with a fixed model or a decentralized one (``--algorithm``), and
``law_on``, ``controller_theta`` or ``bank_split`` other than the one
setting that means something without an identifier.
"""

from __future__ import annotations

from archsim.algorithms.taskgraph import TaskGraph
from archsim.arch.array_law import law_on_array, output_tasks
from archsim.arch.interconnect import Link
from archsim.arch.kind import ArchConfig
from archsim.arch.processor import OpTimes
from archsim.arch.programs import cannot_host
from archsim.des.plan import Plan, Stage, Task
from archsim.errors import ConfigError
from archsim.loop import registry

#: The self-tuners' names of the sample's measurement (broadcast by the CU at the instant).
MEASURED = ("q", "qd")
#: The array's settings that mean something for a controller without an identifier (key -> the one value).
SETTINGS = (("law_on", "pes", "its whole graph runs on the PEs: there is no identifier for them beside a law"),
            ("controller_theta", "fresh", "no identified Theta moves between stages, none to latch"),
            ("bank_split", "output", "there is no filter bank to split"))


def self_tuners() -> list[str]:
    """The controllers an array hosts without an identifier: centralized self-tuners (capc, alc)."""
    return [c.name for c in registry.controllers()
            if c.self_tuning and c.joint_graph is None and not c.uses_identifier and c.graph is not None]


def check_hosting(cfg: ArchConfig) -> None:
    """A ConfigError unless ``cfg`` (an array whose algorithm has no identifier) can host its controller."""
    ctrl = registry.controller(cfg.algorithm.controller)
    if ctrl.name not in self_tuners():
        why = "is a decentralized controller, which runs per joint" if ctrl.joint_graph is not None else \
            "computes no identifier update: a law with a fixed model, nothing for the PEs to identify"
        raise cannot_host(cfg, f"its PEs compute an identifier, or the whole graph of a centralized self-tuner "
                               f"({', '.join(self_tuners())}); {cfg.algorithm.label} {why}")
    for key, value, why in SETTINGS:
        if cfg.opts[key] != value:
            raise ConfigError(key, cfg.opts[key], f"{value!r}: the array can host {ctrl.name} only so ({why})",
                              cfg.where)


def self_tuner_on_array(g: TaskGraph, k: int, ops: OpTimes, link: Link) -> tuple[dict[str, str], list[Task]]:
    """Resources and tasks of a self-tuner's whole graph ``g`` on a CU, k PEs and the bus (module docstring)."""
    tasks = law_on_array(g, (), k, ops, link, mode="none", measured=MEASURED, whole=True)
    return {"array.cu": "cu", **{f"array.pe{i + 1}": "pe" for i in range(k)}, "array.bus": "bus"}, tasks


def self_tuner_plan(cfg: ArchConfig) -> Plan:
    """The controller's whole graph on the array (module docstring): one stage, no Theta between stages, no lag."""
    check_hosting(cfg)
    k = cfg.opts["pes"]
    g = cfg.algorithm.control_graph(cfg.n)
    resources, tasks = self_tuner_on_array(g, k, cfg.ops, cfg.link)
    meta = {"pes": k, "law_on": "pes", "controller_theta": "fresh", "hosted": "self-tuner"}
    return Plan(f"array.k{k}", cfg.period_s, resources, (Stage("control", tuple(tasks), skippable=False),),
                output_stage="control", output_tasks=output_tasks(g, k, whole=True), counted=cfg.count, meta=meta)
