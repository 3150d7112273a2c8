"""Two rates in one controller: a slow identifier or model, a fast servo.

``variant = "identifier"`` (thesis end of Sect. 5.3.2): the identifier runs on
its own processors (``id_pes = 1``: ``identifier.cpu``; more: a CU + PEs
array as in Sect. 5.3.1, ``identifier.*``) and updates Theta every M samples;
the controller on ``control.cpu`` runs every sample with the newest Theta it
has.  M (``id_every``) is either given or ``"auto"``: the smallest M whose
M periods hold one identifier update, from a one-sample schedule.  The
identifier updates at samples 0, M, 2M, ...

``variant = "model"`` (Craig Sect. 10.5, Fig. 10.7): a fast servo on
``servo.cpu`` (servo error, rhs, U = A'^-1 r) every ``period_s``, the model
terms (y_c, B' + C' y_c, A'^-1) on ``model.cpu`` every M servo periods
(``model_every``, ``"auto"`` as above), sent to the servo over ``bus``.  The
model is not identified here (Craig's non-adaptive computed torque).
"""

from __future__ import annotations

import math

from archsim.algorithms.control_graph import MODEL_STEPS, SERVO_STEPS
from archsim.arch.array import array_identifier
from archsim.arch.des import Plan, Simulation, Stage, Task
from archsim.arch.kind import ArchConfig, ArchKind
from archsim.arch.programs import THETA_CTL, control_tasks, identifier_on_cpu, insert_after, theta_transfer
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
    if q == 1:
        resources = {"identifier.cpu": "cpu", "bus": "bus", "control.cpu": "cpu"}
        ident = identifier_on_cpu(n, "identifier.cpu", ops, tag="id", every=every)
        ident = insert_after(ident, "step6", theta_transfer(n, "identifier.cpu", "bus", cfg.link, after="step6"))
    else:
        resources, ident = array_identifier(n, q, ops, cfg.link, prefix="identifier", every=every)
        resources["control.cpu"] = "cpu"
    ctl = control_tasks(n, "control.cpu", ops, mode="newest")
    stages = (Stage("identifier", tuple(ident), every=every), Stage("control", tuple(ctl), skippable=False))
    return Plan(f"dual-rate.identifier.every{every}", T, resources, stages, output_stage="control",
                output_tasks=("apply",), lag_stage="control", lag_datum=THETA_CTL, counted=cfg.count,
                meta={"id_every": every, "id_mode": cfg.opts["id_mode"], "id_pes": q})


def _model_plan(cfg: ArchConfig, every: int) -> Plan:
    n, ops, T = cfg.n, cfg.ops, cfg.period_s
    resources = {"servo.cpu": "cpu", "model.cpu": "cpu", "bus": "bus"}
    model = control_tasks(n, "model.cpu", ops, mode="none", steps=MODEL_STEPS)
    words = n * n + n  # A'^-1 and b = B' + C' y_c
    model.append(Task("model.send", ("model.cpu", "bus"), cfg.link.transfer_us(words), kind="transfer",
                      after=tuple(t.name for t in model), provides=(MODEL_DATUM,), step="model"))
    servo = control_tasks(n, "servo.cpu", ops, mode="newest", theta=MODEL_DATUM, steps=SERVO_STEPS)
    stages = (Stage("model", tuple(model), every=every), Stage("servo", tuple(servo), skippable=False))
    return Plan(f"dual-rate.model.every{every}", T, resources, stages, output_stage="servo",
                output_tasks=("apply",), id_lag=(("servo", MODEL_DATUM),), counted=cfg.count,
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
