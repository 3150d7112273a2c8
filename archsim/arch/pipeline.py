"""The pipeline of thesis Sect. 5.3.2 (Fig. 5.2): modules in sequence, each one CPU or several.

Each module is a stage released one period after the previous one
(``handoff = "latched"``: "each module in the architecture does the required
computations in 16 ms", and hands its results on at the period boundary), or
as soon as its inputs arrive (``"asap"``).  A module holds groups of
processors; a group runs its steps in order, each step split over the
group's processors along the step's dimension (34 rows over 2 = 17, 17).

Data between groups move over ``pipeline.bus`` from buffer to buffer (the
bus is held, not the processors: a module's next sample can start while its
last results are moved): within a module as soon as produced; between modules
by a relay stage ``pipeline.<module>.out`` whose transfers start at the
producing module's slot end (latched).  Theta and P
flow back to the groups running steps 1 and 2 and Theta to ``control.cpu``
the same way.  Steps 1-2 and the controller do not wait for them: they latch
the newest version they have when they start, so the lag N is whatever the
schedule gives (thesis: N = 3).  A group's own recursion (step 6 reading
Theta(k-1), step 7ii reading P(k-1)) waits for its previous update.

Config: ``handoff`` and the ``[[module]]`` tables, each with its
``[[module.group]]`` tables (``steps``, ``processors``); :func:`check` parses
them (docs/architectures.md, "Writing a pipeline").  Default assignment (no
``[[module]]``): the thesis's, step 1 on one processor and step 2 on two in
module 1; steps 3-6 on one and step 7 on two in module 2 (:data:`THESIS_MODULES`).
"""

from __future__ import annotations

from archsim.algorithms.control_graph import n_law_rows
from archsim.algorithms.rls_graph import rls_graph
from archsim.algorithms.taskgraph import Step
from archsim.des.plan import Plan, Stage, Task
from archsim.arch.kind import ArchConfig, ArchKind
from archsim.arch.partition import block_split
from archsim.arch.programs import THETA_CTL, control_program, identifier_graph
from archsim.errors import ConfigError
from archsim.schema import MAX_PROCESSORS, Key

_SAMPLE_INPUTS = ("y", "psi")  # measurements: at every processor at the sample instant
BUS = "pipeline.bus"

#: Thesis Sect. 5.3.2: step 1 on one processor, step 2 on two concurrently (module 1);
#: steps 3-6 on one, step 7 on two starting with step 5 (module 2).
THESIS_MODULES = (
    ("m1", ((("1",), 1), (("2",), 2))),
    ("m2", ((("3", "4", "5", "6"), 1), (("7i", "7ii", "7iii"), 2))),
)

_STEPS = tuple(rls_graph(1).names)  # the RLS steps of Sect. 5.1 = the rows of Table 5.1
#: One ``[[module.group]]``: RLS steps run in order, each split over the group's processors.
GROUP = {
    "steps": Key("vector", required=True, item="string", choices=_STEPS,
                  allowed="a list of RLS steps from " + ", ".join(_STEPS)),
    "processors": Key("integer", default=1, low=1, high=MAX_PROCESSORS),
}
#: One ``[[module]]``: a stage of the pipeline, its groups working concurrently.
MODULE = {
    "name": Key("string"),
    "group": Key("tables", required=True, table=GROUP, allowed="a non-empty list of [[module.group]] tables"),
}


class _Group:
    def __init__(self, gid: str, module: int, procs: list[str], steps: tuple[str, ...]):
        self.gid, self.module, self.procs, self.steps = gid, module, procs, steps


def _parts(step: Step, q: int) -> list[int]:
    if step.split == "none":
        return [step.extent] + [0] * (q - 1)
    return block_split(step.extent, q)


def place_extra_steps(g, modules: tuple) -> tuple:
    """Modules with the steps of ``g`` that no ``[[module.group]]`` names (the compensated mode's
    correction ``1c``) placed in the group of the first step that uses them, right before it:
    the last stage for the correction, where the newest Theta is (docs/algorithms.md, Lag modes)."""
    named = {s for _, groups in modules for steps, _ in groups for s in steps}
    out = [[name, [[list(steps), q] for steps, q in groups]] for name, groups in modules]
    for extra in [s.name for s in g.steps if s.name not in named]:
        user = next(s.name for s in g.steps if extra in s.after and s.name in named)
        for _, groups in out:
            for grp in groups:
                if user in grp[0]:
                    grp[0].insert(grp[0].index(user), extra)
        named.add(extra)
    return tuple((name, tuple((tuple(steps), q) for steps, q in groups)) for name, groups in out)


def build(cfg: ArchConfig) -> Plan:
    n, ops, link, T = cfg.n, cfg.ops, cfg.link, cfg.period_s
    latched = cfg.opts["handoff"] == "latched"
    g = identifier_graph(cfg, "its modules compute the identifier's steps")
    modules = place_extra_steps(g, cfg.opts["modules"])
    resources: dict[str, str] = {}
    groups: list[_Group] = []
    for mi, (mname, gspecs) in enumerate(modules):
        j = 0
        for gi, (steps, q) in enumerate(gspecs):
            procs = []
            for _ in range(q):
                j += 1
                procs.append(f"pipeline.{mname}.p{j}")
                resources[procs[-1]] = "cpu"
            groups.append(_Group(f"{mname}.g{gi + 1}", mi, procs, steps))
    resources[BUS] = "bus"
    resources["control.cpu"] = "cpu"
    group_of = {s: grp for grp in groups for s in grp.steps}
    order = list(g.names)
    # the step whose output is the newest value of d in a sample
    last_out = {}
    for s in g.steps:
        for d in s.outputs:
            last_out[d] = s.name

    def producer(step: Step, d: str) -> str | None:
        """Earlier step of this sample writing d (None: d is from the previous update)."""
        before = order[: order.index(step.name)]
        cands = [x for x in before if d in g.step(x).outputs]
        return cands[-1] if cands else None

    module_tasks: dict[int, list[Task]] = {mi: [] for mi in range(len(modules))}
    relay_tasks: dict[int, list[Task]] = {mi: [] for mi in range(len(modules))}
    latches_id: list[tuple[str, str]] = []
    sent: set[tuple[str, str]] = set()  # (datum, destination) already routed

    def part_words(step: Step, d: str, items: int) -> int:
        if step.is_reduction:
            return g.sizes[d]
        return g.sizes[d] * items // step.extent

    def route(src_step: str, d: str, dst: str, dst_module: int | None, *, feedback: bool, provides: str):
        """Transfers of d from the group computing src_step to destination dst (a group id or 'control')."""
        key = (d, dst)
        if key in sent:
            return
        sent.add(key)
        src = group_of[src_step]
        step = g.step(src_step)
        parts = _parts(step, len(src.procs))
        local = f"{d}.{src_step}@{src.gid}"
        for pi, items in enumerate(parts):
            if items == 0 or (step.is_reduction and pi > 0):
                continue
            words = part_words(step, d, items)
            if d == "theta" and dst == "control":
                words = items * n_law_rows(n) if step.split == "n" else n * n_law_rows(n)
            task = Task(f"{d}.to.{dst}.{src.procs[pi].split('.')[-1]}", (BUS,), link.transfer_us(words),
                        activity="transfer", waits=((local, 0),), provides=(provides,),
                        release_s=((src.module + 1) * T if latched else None), step=src_step)
            if src.module == dst_module and not feedback:
                module_tasks[src.module].append(Task(task.name, task.resources, task.duration_us, "transfer",
                                                     after=(), waits=task.waits, provides=task.provides,
                                                     step=task.step))
            else:
                relay_tasks[src.module].append(task)

    for grp in groups:
        mtasks = module_tasks[grp.module]
        q = len(grp.procs)
        for sname in grp.steps:
            step = g.step(sname)
            parts = _parts(step, q)
            waits: list[tuple[str, int]] = []
            latches: list[str] = []
            for d in step.inputs:
                if d in _SAMPLE_INPUTS:
                    continue
                src = producer(step, d)
                if src is None:  # previous update's value: Theta or P
                    owner = group_of[last_out[d]]
                    if owner is grp:
                        waits.append((f"{d}.{last_out[d]}@{grp.gid}", -1))
                    else:
                        route(last_out[d], d, grp.gid, grp.module, feedback=True, provides=f"{d}@{grp.gid}")
                        latches.append(f"{d}@{grp.gid}")
                        latches_id.append((f"pipeline.{modules[grp.module][0]}", f"{d}@{grp.gid}"))
                    continue
                sgrp = group_of[src]
                if sgrp is grp:
                    same = g.step(src).split == step.split and g.step(src).extent == step.extent
                    if q > 1 and not same:  # all-gather inside the group
                        gathered = f"{d}.{src}@{grp.gid}:all"
                        if (d, gathered) not in sent:
                            sent.add((d, gathered))
                            sp = g.step(src)
                            for pi, items in enumerate(_parts(sp, q)):
                                if items == 0 or (sp.is_reduction and pi > 0):
                                    continue
                                mtasks.append(Task(f"{d}.gather.{grp.gid}.p{pi + 1}", (BUS,),
                                                   link.broadcast_us(part_words(sp, d, items)), activity="broadcast",
                                                   waits=((f"{d}.{src}@{grp.gid}", 0),), provides=(gathered,),
                                                   step=src))
                        waits.append((gathered, 0))
                    else:
                        waits.append((f"{d}.{src}@{grp.gid}", 0))
                else:
                    route(src, d, grp.gid, grp.module, feedback=False, provides=f"{d}@{grp.gid}:in")
                    waits.append((f"{d}@{grp.gid}:in", 0))
            provides = tuple(f"{d}.{sname}@{grp.gid}" for d in step.outputs)
            base = f"step{sname}.{grp.gid}"
            if step.is_reduction and q > 1:
                used = [pi for pi, it in enumerate(parts) if it]
                for pi in used:
                    mtasks.append(Task(f"{base}.p{pi + 1}", (grp.procs[pi],), ops.cost_us(step.part_ops(parts[pi])),
                                       waits=tuple(waits), step=sname))
                for pi in used[1:]:
                    mtasks.append(Task(f"{base}.ret.p{pi + 1}", (grp.procs[pi], BUS), link.transfer_us(1),
                                       activity="transfer", after=(f"{base}.p{pi + 1}",), step=sname))
                mtasks.append(Task(f"{base}.reduce", (grp.procs[0],), ops.cost_us(step.reduce_ops(len(used))),
                                   after=(f"{base}.p1",) + tuple(f"{base}.ret.p{pi + 1}" for pi in used[1:]),
                                   step=sname))
                mtasks.append(Task(f"{base}.bcast", (grp.procs[0], BUS), link.broadcast_us(1), activity="broadcast",
                                   after=(f"{base}.reduce",), provides=provides, step=sname))
            else:
                for pi, items in enumerate(parts):
                    if items == 0:
                        continue
                    cost = step.part_ops(items) + (step.reduce_ops(1) if step.is_reduction else step.reduce_ops(0))
                    mtasks.append(Task(f"{base}.p{pi + 1}", (grp.procs[pi],), ops.cost_us(cost),
                                       waits=tuple(waits), latches=tuple(latches), provides=provides, step=sname))
    # Theta to the controller
    route(last_out["theta"], "theta", "control", None, feedback=True, provides=THETA_CTL)
    stages = []
    for mi, (mname, _) in enumerate(modules):
        stages.append(Stage(f"pipeline.{mname}", tuple(module_tasks[mi]), release_s=(mi * T if latched else 0.0)))
        if relay_tasks[mi]:
            stages.append(Stage(f"pipeline.{mname}.out", tuple(relay_tasks[mi]), deadline=False, relay=True))
    ctl = control_program(cfg, "control.cpu", mode="newest")
    stages.append(Stage("control", tuple(ctl), skippable=False))
    return Plan(f"pipeline.{len(modules)}modules.{cfg.opts['handoff']}", T, resources, tuple(stages),
                output_stage="control", output_tasks=(ctl[-1].name,), lag_stage="control", lag_datum=THETA_CTL,
                id_lag=tuple(latches_id), counted=cfg.count,
                meta={"handoff": cfg.opts["handoff"], "modules": [m for m, _ in modules]})


def parse_modules(modules: list, where: str) -> tuple:
    """``[[module]]`` tables (already schema-checked) as ``((name, ((steps, processors), ...)), ...)``.

    Checked here: module names, each RLS step in exactly one group, modules in data-flow order.
    """
    known = rls_graph(1).names
    seen: list[str] = []
    out = []
    for i, mod in enumerate(modules):
        name = mod.get("name", f"m{i + 1}")
        if not name.isidentifier():
            raise ConfigError(f"module[{i}].name", name, "an identifier (letters, digits, _)", where)
        gout = []
        for j, grp in enumerate(mod["group"]):
            steps = grp["steps"]
            for s in steps:
                if s in seen:
                    raise ConfigError(f"module[{i}].group[{j}].steps", steps, f"each step once (step {s} repeated)", where)
                seen.append(s)
            gout.append((tuple(steps), grp["processors"]))
        out.append((name, tuple(gout)))
    missing = [s for s in known if s not in seen]
    if missing:
        raise ConfigError("module", "steps " + ", ".join(missing) + " unassigned", "every RLS step in one group", where)
    mod_of = {s: mi for mi, (_, groups) in enumerate(out) for steps, _ in groups for s in steps}
    graph = rls_graph(1)
    for s in known:
        for a in graph.step(s).after:
            if mod_of[a] > mod_of[s]:
                raise ConfigError("module", f"step {s} before step {a}", "modules in data-flow order", where)
    return tuple(out)


def check(opts: dict, period_s: float, where: str) -> dict:
    """``module`` (the ``[[module]]`` tables) becomes ``modules``, parsed; absent: :data:`THESIS_MODULES`."""
    opts = dict(opts)
    module = opts.pop("module", None)
    opts["modules"] = parse_modules(module, where) if module is not None else THESIS_MODULES
    return opts


def record(opts: dict) -> dict:
    """``modules`` written back as the ``[[module]]`` tables of a file."""
    out = {k: v for k, v in opts.items() if k != "modules"}
    out["module"] = [{"name": m, "group": [{"steps": list(s), "processors": q} for s, q in groups]}
                     for m, groups in opts["modules"]]
    return out


KIND = ArchKind(
    "pipeline",
    keys={
        "handoff": Key("choice", default="latched", choices=("latched", "asap")),
        "module": Key("tables", table=MODULE, allowed="a non-empty list of [[module]] tables"),
    },
    build=build,
    check=check,
    record=record,
)
