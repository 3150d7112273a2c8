"""The SIMD array of thesis Sect. 5.3.1: a control unit, k PEs and a separate control processor.

Resources (dotted names as in the Gantt chart): ``array.cu``, ``array.pe1``
.. ``array.pek``, the CU-PE bus ``array.bus`` (broadcasts, partial sums and
P transfers all share it), and ``control.cpu``.  Per sample, the thesis's
Sets 1-4:

- Set 1: CU broadcasts psi(k) (p words); PE_i computes e_i (its outputs, step
  1), PHI_i (its rows of P, step 2: 34 rows over 6 PEs = 6, 6, 6, 6, 6, 4)
  and its partial scalar product TEMP_i (step 3), and returns TEMP_i (1 word).
- Set 2: CU sums TEMP = lambda + sum TEMP_i and broadcasts TEMP and lambda
  (2 words); PE_i computes L_i = PHI_i / TEMP (step 4) and returns it.
- Set 3: CU broadcasts L(k) (p words); PE_i computes its columns of EL (step
  5) and Theta (step 6), then its share of the LPHI triangle (step 7i).
- Set 4: PE_i updates its ~p(p+1)/(2k) elements of P (steps 7ii, 7iii) and
  sends the new elements to the PE holding the mirror row ("transfer of
  calculated elements of P to other triangle").

Which mapping an identifier gets follows its graph's structure
(:func:`identifier_on_array`): one covariance shared by all outputs (the RLS,
``kalman-shared``) runs as Sets 1-4 with the graph's own rows and sizes; a
bank of per-output filters runs whole filters on each PE (:func:`filter_bank`,
``bank_split = "output"``) or as Sets 1-4 with each PE holding its rows of
every filter's P (``bank_split = "parameter"``).  The control law runs on
``control.cpu`` or (``law_on``) on the PEs (:mod:`archsim.arch.array_law`).

The triangle is shared so that no LPHI element moves (see
:func:`archsim.arch.partition.triangle_assignment`); the thesis's "transfers
of LPHI elements" are therefore zero in this model.  Each PE sends its
columns of Theta (the rows the controller reads) to the control processor
over the same bus.  The recursion: PE_i's step 1 waits for its own Theta_i(k-1),
its step 2 for all of P(k-1) (its full rows, both triangles).
"""

from __future__ import annotations

from archsim.algorithms.control_graph import n_law_rows
from archsim.algorithms.taskgraph import Ops, TaskGraph
from archsim.des.plan import Plan, Stage, Task
from archsim.arch.interconnect import Link
from archsim.arch.kind import ArchConfig, ArchKind
from archsim.arch.partition import block_split, triangle_assignment
from archsim.arch.processor import OpTimes
from archsim.errors import ConfigError
from archsim.arch.array_law import LAW_ON, law_on_array, law_pe, output_tasks
from archsim.arch.array_self_tuner import self_tuner_plan
from archsim.arch.programs import THETA_CTL, cannot_host, control_program, identifier_graph, law_mode
from archsim.schema import MAX_PROCESSORS, Key


#: The steps Sets 1-4 map (Sect. 5.1's names; "0", the scaling, and "1c", the correction, when a graph has them).
SETS_STEPS = ("1", "2", "3", "4", "5", "6", "7i", "7ii", "7iii")


def sets_missing(g: TaskGraph) -> tuple[str, ...]:
    """The steps of :data:`SETS_STEPS` that ``g`` lacks (Sets 1-4 cannot map it unless none)."""
    return tuple(name for name in SETS_STEPS if name not in g.names)


def array_identifier(g: TaskGraph, k: int, ops: OpTimes, link: Link, *, prefix: str = "array", every: int = 1,
                     theta_datum: str = THETA_CTL, theta_at: str | None = None) -> tuple[dict[str, str], list[Task]]:
    """Resources and tasks of Sets 1-4 on a CU and k PEs (one update of ``g``, the steps of the RLS graph).

    The rows split over the PEs are the graph's own (step 2's extent: p for the
    RLS, m = p - n for a Kalman covariance), and the words moved are its sizes:
    TEMP_i (``temp``: 1 word for one shared P, n for a bank of n), L_i and L
    (``L``), the mirrored elements of P (``P`` over the triangle), TEMP with
    ``lambda`` if the graph has one.  A step ``0`` (the scaled regressor) runs
    on the CU before the psi broadcast, its per-row part (compensated: N Q) on
    the row owners.  ``theta_at``: the PE the control law reads Theta on (its
    own columns move nowhere); None: every PE sends its columns over the bus.
    """
    n = g.n
    s = {st.name: st for st in g.steps}
    cu, bus = f"{prefix}.cu", f"{prefix}.bus"
    pes = [f"{prefix}.pe{i + 1}" for i in range(k)]
    resources = {cu: "cu", **{pe: "pe" for pe in pes}, bus: "bus"}
    extent = s["2"].extent
    rows = block_split(extent, k)     # rows of P / elements of PHI, L (split "p")
    outs = block_split(n, k)          # outputs: columns of Theta, elements of e (split "n")
    tri, mirror = triangle_assignment(rows)
    held = {"n": outs, "p": rows, "tri": tri}
    for st in g.steps:
        if st.name != "0" and (st.split not in held or sum(held[st.split]) != st.extent):
            raise ValueError(f"{g.name} step {st.name}: split {st.split} over {st.extent} is not one Sets 1-4 map "
                             f"({extent} rows, {n} outputs, {sum(tri)} triangle elements)")

    def cost(name: str, i: int) -> float:
        return ops.cost_us(s[name].part_ops(held[s[name].split][i]))

    T: list[Task] = []
    scaling = "0" in s
    if scaling:
        shared, per_row = _scaling(g)
        T.append(Task("step0.cu", (cu,), ops.cost_us(shared), step="0"))
    p = g.sizes["psi"]
    T.append(Task("psi.bcast", (cu, bus), link.broadcast_us(p), activity="broadcast",
                  after=("step0.cu",) if scaling else (), step="0" if scaling else "1"))
    with_rows = [i for i in range(k) if rows[i] > 0]
    # Set 1 (and, lag-compensated, the innovation's correction 1c on the PE's own newest Theta columns)
    for i, pe in enumerate(pes):
        own = f"pe{i + 1}"
        if rows[i] and scaling and not per_row.is_zero():
            T.append(Task(f"step0.{own}", (pe,), ops.cost_us(_share(per_row, rows[i], extent)), step="0"))
        if outs[i]:
            T.append(Task(f"step1.{own}", (pe,), cost("1", i), after=("psi.bcast",),
                          waits=((f"{prefix}.theta.{own}", -every),), step="1"))
            if "1c" in s:
                T.append(Task(f"step1c.{own}", (pe,), cost("1c", i), after=(f"step1.{own}",),
                              waits=((f"{prefix}.theta.{own}", -every),), step="1c"))
        if rows[i]:
            T.append(Task(f"step2.{own}", (pe,), cost("2", i), after=("psi.bcast",),
                          waits=((f"{prefix}.P", -every),), step="2"))
            T.append(Task(f"step3.{own}", (pe,), cost("3", i), after=(f"step2.{own}",), step="3"))
            T.append(Task(f"temp.ret.{own}", (pe, bus), link.transfer_us(g.sizes["temp"]), activity="transfer",
                          after=(f"step3.{own}",), step="3"))
    # Set 2
    T.append(Task("step3.cu", (cu,), ops.cost_us(s["3"].reduce_ops(len(with_rows))),
                  after=tuple(f"temp.ret.pe{i + 1}" for i in with_rows), step="3"))
    T.append(Task("temp.bcast", (cu, bus), link.broadcast_us(g.sizes["temp"] + g.sizes.get("lambda", 0)),
                  activity="broadcast", after=("step3.cu",), step="4"))
    for i in with_rows:
        T.append(Task(f"step4.pe{i + 1}", (pes[i],), cost("4", i), after=("temp.bcast",), step="4"))
        T.append(Task(f"L.ret.pe{i + 1}", (pes[i], bus), link.transfer_us(g.sizes["L"] * rows[i] // extent),
                      activity="transfer", after=(f"step4.pe{i + 1}",), step="4"))
    # Set 3
    T.append(Task("L.bcast", (cu, bus), link.broadcast_us(g.sizes["L"]), activity="broadcast",
                  after=tuple(f"L.ret.pe{i + 1}" for i in with_rows), step="5"))
    ctl_rows = n_law_rows(n)
    for i, pe in enumerate(pes):
        own = f"pe{i + 1}"
        if outs[i]:
            local = pe == theta_at
            T.append(Task(f"step5.{own}", (pe,), cost("5", i),
                          after=("L.bcast", f"step{'1c' if '1c' in s else '1'}.{own}"), step="5"))
            T.append(Task(f"step6.{own}", (pe,), cost("6", i), after=(f"step5.{own}",),
                          provides=(f"{prefix}.theta.{own}",) + ((theta_datum,) if local else ()), step="6"))
            if not local:
                T.append(Task(f"theta.send.{own}", (pe, bus), link.transfer_us(outs[i] * ctl_rows), activity="transfer",
                              after=(f"step6.{own}",), provides=(theta_datum,), step="theta"))
        if tri[i]:
            T.append(Task(f"step7i.{own}", (pe,), cost("7i", i), after=("L.bcast",), step="7i"))
            # Set 4
            T.append(Task(f"step7ii.{own}", (pe,), cost("7ii", i), after=(f"step7i.{own}",), step="7ii"))
            last = f"step7iii.{own}"
            T.append(Task(last, (pe,), cost("7iii", i), after=(f"step7ii.{own}",), provides=(f"{prefix}.P",),
                          step="7iii"))
            if mirror[i]:
                words = g.sizes["P"] * mirror[i] // sum(tri)  # each mirrored element of every covariance
                T.append(Task(f"P.mirror.{own}", (pe, bus), link.transfer_us(words), activity="transfer",
                              after=(last,), provides=(f"{prefix}.P",), step="7iii"))
    return resources, T


#: How an array maps a per-output filter bank (config key ``bank_split``).
BANK_SPLITS = ("output", "parameter")


def identifier_on_array(g: TaskGraph, k: int, ops: OpTimes, link: Link, *, bank_split: str = "output",
                        **kw) -> tuple[dict[str, str], list[Task]]:
    """The identifier ``g`` on a CU and k PEs, by the structure of its covariance.

    One P shared by all outputs (the RLS): Sets 1-4, its rows split over the
    PEs.  One P per output (a filter bank): ``bank_split = "output"``, whole
    filters on each PE (:func:`filter_bank`); ``"parameter"``, Sets 1-4 with
    each PE holding its rows of every filter's P (n-word TEMP, n m-word L).
    """
    if g.covariance == "shared" or bank_split == "parameter":
        return array_identifier(g, k, ops, link, **kw)
    return filter_bank(g, k, ops, link, **kw)


def filter_bank(g: TaskGraph, k: int, ops: OpTimes, link: Link, *, prefix: str = "array", every: int = 1,
                theta_datum: str = THETA_CTL, theta_at: str | None = None) -> tuple[dict[str, str], list[Task]]:
    """Independent per-output filters (the default identifier) on a CU and k PEs.

    The CU scales the regressor once (step 0) and broadcasts it with y(k-1)
    (p words, as psi); PE i runs every step for its block of the n outputs
    (each output's filter is independent, so nothing else moves: 1/n of each
    step's work per output) and sends its rows of Theta to the control processor.  More PEs than outputs
    stay idle: the filter bank splits by output only (docs/architectures.md).  ``theta_at`` as
    :func:`array_identifier`'s.
    """
    n = g.n
    p = g.sizes["psi"]
    cu, bus = f"{prefix}.cu", f"{prefix}.bus"
    pes = [f"{prefix}.pe{i + 1}" for i in range(k)]
    resources = {cu: "cu", **{pe: "pe" for pe in pes}, bus: "bus"}
    outs = block_split(n, k)
    last = {d: s.name for s in g.steps for d in s.outputs}
    first, rest = g.steps[0], g.steps[1:]
    # Step 0 (the scaled regressor, shared by every filter) on the CU, which broadcasts it with
    # y(k-1): p words, as psi.  Its per-filter part (compensated: N Q) goes to the filters' PEs.
    shared, per_filter0 = _scaling(g)
    T: list[Task] = [Task(f"step{first.name}.cu", (cu,), ops.cost_us(shared), step=first.name),
                     Task("x.bcast", (cu, bus), link.broadcast_us(p), activity="broadcast", after=(f"step{first.name}.cu",),
                          step=first.name)]
    per_filter = {first.name: per_filter0}
    per_filter.update({s.name: s.ops for s in rest})
    ctl_rows = n_law_rows(n)
    for i, pe in enumerate(pes):
        if not outs[i]:
            continue
        tag = f"{prefix}.pe{i + 1}"
        local = pe == theta_at
        for s in g.steps:
            total = per_filter[s.name]
            if total.is_zero():
                continue
            share = _share(total, outs[i], n)
            provides = tuple(f"{tag}.{d}" for d in s.outputs if d in ("theta", "P") and last[d] == s.name)
            if local and s.name == last["theta"]:
                provides += (theta_datum,)
            T.append(Task(f"step{s.name}.pe{i + 1}", (pe,), ops.cost_us(share),
                          after=("x.bcast",) + tuple(f"step{a}.pe{i + 1}" for a in s.after if a != first.name),
                          waits=tuple((f"{tag}.{d}", -every) for d in s.prev), provides=provides, step=s.name))
        if not local:
            T.append(Task(f"theta.send.pe{i + 1}", (pe, bus), link.transfer_us(outs[i] * ctl_rows), activity="transfer",
                          after=(f"step{last['theta']}.pe{i + 1}",), provides=(theta_datum,), step="theta"))
    return resources, T


def _scaling(g: TaskGraph) -> tuple[Ops, Ops]:
    """Step 0's work split into the CU's (the scaled regressor x: one multiplication a parameter) and the rest
    (compensated: N Q, per filter or per row); a graph whose first step is not ``0`` has it all on the CU."""
    first = g.steps[0]
    shared = Ops(mult=g.sizes["x"]) if first.name == "0" else first.ops
    return shared, first.ops + Ops(mult=-shared.mult, add=-shared.add, div=-shared.div)


def _share(total: Ops, outputs: int, n: int) -> Ops:
    """The part of a step's work for ``outputs`` of the n filters (each filter does 1/n of it)."""
    parts = (total.mult * outputs, total.add * outputs, total.div * outputs)
    if any(x % n for x in parts):
        raise ValueError(f"a per-filter step's work {total} is not n = {n} equal parts")
    return Ops(*(x // n for x in parts))


def build(cfg: ArchConfig) -> Plan:
    """An identifier on the PEs (mapped by its covariance and ``bank_split``), the control law on
    ``control.cpu`` or (``law_on = "pes"``) on the PEs too; a centralized self-tuner without an identifier
    (capc, alc) as its whole graph on the PEs (:mod:`archsim.arch.array_self_tuner`)."""
    if cfg.algorithm.identifier_graph(cfg.n) is None:   # a self-tuner: its whole graph on the PEs
        return self_tuner_plan(cfg)
    k = cfg.opts["pes"]
    mode = cfg.opts["controller_theta"]
    split, law_on = cfg.opts["bank_split"], cfg.opts["law_on"]
    g = identifier_graph(cfg, "its PEs compute the identifier")
    sets = g.covariance == "shared" or split == "parameter"
    if sets and sets_missing(g):
        why = "one covariance shared by all outputs" if g.covariance == "shared" else "bank_split = 'parameter'"
        raise cannot_host(cfg, f"{why} is mapped as Sets 1-4, which need the steps {', '.join(SETS_STEPS)} "
                               f"({g.name} has no {', '.join(sets_missing(g))})")
    if law_on == "pes-reserved" and k < 2:
        raise ConfigError("pes", k, "at least 2 with law_on = 'pes-reserved' (the last PE computes only the law)",
                          cfg.where)
    id_pes = k - 1 if law_on == "pes-reserved" else k
    theta_at = law_pe(k) if law_on != "cpu" else None
    resources, ident = identifier_on_array(g, id_pes, cfg.ops, cfg.link, bank_split=split, theta_at=theta_at)
    if law_on == "cpu":
        resources["control.cpu"] = "cpu"
        ctl = control_program(cfg, "control.cpu", mode=mode)
        out = ("apply",)
    else:
        resources = {**{r: rt for r, rt in resources.items() if rt != "bus"}, law_pe(k): "pe",
                     **{r: rt for r, rt in resources.items() if rt == "bus"}}
        law = cfg.algorithm.control_graph(cfg.n)
        ctl = law_on_array(law, cfg.algorithm.model_steps, k, cfg.ops, cfg.link, mode=law_mode(cfg, mode))
        out = output_tasks(law, k)
    stages = (Stage("identifier", tuple(ident)), Stage("control", tuple(ctl), skippable=False))
    rows = block_split(g.step("2").extent if sets else g.sizes["psi"], id_pes)
    meta = {"pes": k, "rows_per_pe": rows, "controller_theta": mode}
    meta.update({key: cfg.opts[key] for key, default in (("bank_split", "output"), ("law_on", "cpu"))
                 if cfg.opts[key] != default})
    return Plan(f"array.k{k}", cfg.period_s, resources, stages, output_stage="control", output_tasks=out,
                lag_stage="control", lag_datum=THETA_CTL, counted=cfg.count, meta=meta)


KIND = ArchKind(
    "array",
    keys={
        "pes": Key("integer", default=6, low=1, high=MAX_PROCESSORS),
        "controller_theta": Key("choice", default="fresh", choices=("fresh", "newest")),
        "bank_split": Key("choice", default="output", choices=BANK_SPLITS),
        "law_on": Key("choice", default="cpu", choices=LAW_ON),
    },
    build=build,
    width_key="pes",
)
