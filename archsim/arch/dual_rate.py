"""Two rates in one controller: a slow identifier or model, a fast servo.

``variant = "identifier"`` (thesis end of Sect. 5.3.2): the identifier runs on
its own processors (``id_pes = 1``: ``identifier.cpu``; more: a CU + PEs
array as in Sect. 5.3.1, ``identifier.*``) and updates Theta every M samples;
the controller on ``control.cpu`` runs every sample with the newest Theta it
has.  M (``id_every``) is either given or ``"auto"``: the smallest M whose
M periods hold one identifier update, from a one-sample schedule.  The
identifier updates at samples 0, M, 2M, ...

``variant = "model"`` (Craig Sect. 10.5, Fig. 10.7): a fast servo on
``servo.cpu`` every ``period_s``, the model terms of the control law (its
``model_steps``: D(q) and h(q, qd) for computed torque) on ``model.cpu``
every M servo periods (``model_every``, ``"auto"`` as above), sent to the
servo over ``bus``; the servo uses the newest it has, so the loop's Timing gets
the model's age (``model_age``: from the state it was computed from to its first
use) from the schedule.  The model is not identified here (Craig's non-adaptive
computed torque): an algorithm with an identifier cannot be hosted.
"""

from __future__ import annotations

import math

from archsim.arch.array import identifier_on_array
from archsim.des.plan import Plan, Stage, Task
from archsim.des.simulation import Simulation
from archsim.arch.kind import ArchConfig, ArchKind
from archsim.arch.programs import (THETA_CTL, cannot_host, control_program, control_tasks, identifier_graph,
                                   identifier_on_cpu, insert_after, theta_transfer)
from archsim.schema import MAX_PROCESSORS, Key

MODEL_DATUM = "model->servo"


def _slots_needed(plan: Plan, stage: str) -> int:
    """Periods one job of ``stage`` needs when run alone (its every = 1), at least 1."""
    raw = Simulation(plan, 1).run()
    job = next(j for j in raw.jobs if j.stage == stage)
    span = job.finish_s - job.release_s
    return max(1, math.ceil(span / plan.period_s - 1e-9))


def _identifier_plan(cfg: ArchConfig, every: int) -> Plan:
    n, ops, T = cfg.n, cfg.ops, cfg.period_s
    q = cfg.opts["id_pes"]
    g = identifier_graph(cfg, "its slow processors compute the identifier")
    if q == 1:
        resources = {"identifier.cpu": "cpu", "bus": "bus", "control.cpu": "cpu"}
        ident = identifier_on_cpu(g, "identifier.cpu", ops, tag="id", every=every)
        ident = insert_after(ident, "step6", theta_transfer(n, "identifier.cpu", "bus", cfg.link, after="step6"))
    else:
        resources, ident = identifier_on_array(g, q, ops, cfg.link, prefix="identifier", every=every)
        resources["control.cpu"] = "cpu"
    ctl = control_program(cfg, "control.cpu", mode="newest")
    stages = (Stage("identifier", tuple(ident), every=every), Stage("control", tuple(ctl), skippable=False))
    return Plan(f"dual-rate.identifier.every{every}", T, resources, stages, output_stage="control",
                output_tasks=("apply",), lag_stage="control", lag_datum=THETA_CTL, counted=cfg.count,
                meta={"id_every": every, "id_mode": cfg.opts["id_mode"], "id_pes": q})


def _model_plan(cfg: ArchConfig, every: int) -> Plan:
    n, T = cfg.n, cfg.period_s
    alg = cfg.algorithm
    if alg.identifier_graph(n) is not None:
        raise cannot_host(cfg, f"a fixed model (no processor for {alg.label}'s identifier)")
    graph = alg.control_graph(n)
    model_steps = tuple(s for s in graph.names if s in alg.model_steps)
    if not model_steps:
        raise cannot_host(cfg, f"a law with model terms to refresh ({alg.label} has none)")
    resources = {"servo.cpu": "cpu", "model.cpu": "cpu", "bus": "bus"}
    model = control_program(cfg, "model.cpu", mode="none", steps=model_steps)
    words = n * n + n  # the n x n matrix of the law (A'^-1 or D) and its n-vector (B' + C' y_c or h)
    model.append(Task("model.send", ("model.cpu", "bus"), cfg.link.transfer_us(words), activity="transfer",
                      after=tuple(t.name for t in model), provides=(MODEL_DATUM,), step="model"))
    servo_steps = tuple(s for s in graph.names if s not in model_steps)
    servo = control_tasks(graph, model_steps, "servo.cpu", cfg.ops, mode="newest", theta=MODEL_DATUM,
                          steps=servo_steps)
    stages = (Stage("model", tuple(model), every=every), Stage("servo", tuple(servo), skippable=False))
    return Plan(f"dual-rate.model.every{every}", T, resources, stages, output_stage="servo",
                output_tasks=(servo[-1].name,), model_latch=("servo", MODEL_DATUM), counted=cfg.count,
                meta={"model_every": every})


def build(cfg: ArchConfig) -> Plan:
    if cfg.opts["variant"] == "identifier":
        make, key, stage = _identifier_plan, "id_every", "identifier"
    else:
        make, key, stage = _model_plan, "model_every", "model"
    every = cfg.opts[key]
    if every == "auto":
        every = _slots_needed(make(cfg, 1), stage)
    plan = make(cfg, every)
    plan.meta[f"{key}_source"] = "derived from the schedule" if cfg.opts[key] == "auto" else "config"
    return plan


KIND = ArchKind(
    "dual-rate",
    keys={
        "variant": Key("choice", default="identifier", choices=("identifier", "model")),
        "id_pes": Key("integer", default=1, low=1, high=MAX_PROCESSORS),
        "id_every": Key("auto_or_int", default="auto", low=1),
        "model_every": Key("auto_or_int", default="auto", low=1),
        "id_mode": Key("choice", default="skip", choices=("skip", "period")),
    },
    build=build,
    width_key="id_pes",
)
