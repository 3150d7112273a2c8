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

The triangle is shared so that no LPHI element moves (see
:func:`archsim.arch.partition.triangle_assignment`); the thesis's "transfers
of LPHI elements" are therefore zero in this model.  Each PE sends its
columns of Theta (the rows the controller reads) to the control processor
over the same bus.  The recursion: PE_i's step 1 waits for its own Theta_i(k-1),
its step 2 for all of P(k-1) (its full rows, both triangles).
"""

from __future__ import annotations

from archsim.algorithms.control_graph import n_params_ctl
from archsim.algorithms.taskgraph import Ops, TaskGraph
from archsim.arch.des import Plan, Stage, Task
from archsim.arch.interconnect import Link
from archsim.arch.kind import ArchConfig, ArchKind
from archsim.arch.partition import block_split, triangle_assignment
from archsim.arch.processor import OpTimes
from archsim.arch.programs import THETA_CTL, control_program, identifier_graph
from archsim.schema import MAX_PROCESSORS, Key


def array_identifier(g: TaskGraph, k: int, ops: OpTimes, link: Link, *, prefix: str = "array", every: int = 1,
                     theta_datum: str = THETA_CTL) -> tuple[dict[str, str], list[Task]]:
    """Resources and tasks of Sets 1-4 on a CU and k PEs (one update of the RLS graph ``g``)."""
    n = g.n
    p = g.sizes["psi"]
    cu, bus = f"{prefix}.cu", f"{prefix}.bus"
    pes = [f"{prefix}.pe{i + 1}" for i in range(k)]
    resources = {cu: "cu", **{pe: "pe" for pe in pes}, bus: "bus"}
    rows = block_split(p, k)     # rows of P / elements of PHI, L (split "p")
    outs = block_split(n, k)     # outputs: columns of Theta, elements of e (split "n")
    tri, mirror = triangle_assignment(rows)
    s = {st.name: st for st in g.steps}
    cost = ops.cost_us
    T: list[Task] = []
    T.append(Task("psi.bcast", (cu, bus), link.broadcast_us(p), kind="broadcast", step="1"))
    with_rows = [i for i in range(k) if rows[i] > 0]
    # Set 1 (and, lag-compensated, the innovation's correction 1c on the PE's own newest Theta columns)
    for i, pe in enumerate(pes):
        if outs[i]:
            T.append(Task(f"step1.pe{i + 1}", (pe,), cost(s["1"].part_ops(outs[i])), after=("psi.bcast",),
                          waits=((f"{prefix}.theta.pe{i + 1}", -every),), step="1"))
            if "1c" in s:
                T.append(Task(f"step1c.pe{i + 1}", (pe,), cost(s["1c"].part_ops(outs[i])),
                              after=(f"step1.pe{i + 1}",), waits=((f"{prefix}.theta.pe{i + 1}", -every),),
                              step="1c"))
        if rows[i]:
            T.append(Task(f"step2.pe{i + 1}", (pe,), cost(s["2"].part_ops(rows[i])), after=("psi.bcast",),
                          waits=((f"{prefix}.P", -every),), step="2"))
            T.append(Task(f"step3.pe{i + 1}", (pe,), cost(s["3"].part_ops(rows[i])), after=(f"step2.pe{i + 1}",),
                          step="3"))
            T.append(Task(f"temp.ret.pe{i + 1}", (pe, bus), link.transfer_us(1), kind="transfer",
                          after=(f"step3.pe{i + 1}",), step="3"))
    # Set 2
    T.append(Task("step3.cu", (cu,), cost(s["3"].reduce_ops(len(with_rows))),
                  after=tuple(f"temp.ret.pe{i + 1}" for i in with_rows), step="3"))
    T.append(Task("temp.bcast", (cu, bus), link.broadcast_us(2), kind="broadcast", after=("step3.cu",), step="4"))
    for i in with_rows:
        T.append(Task(f"step4.pe{i + 1}", (pes[i],), cost(s["4"].part_ops(rows[i])), after=("temp.bcast",), step="4"))
        T.append(Task(f"L.ret.pe{i + 1}", (pes[i], bus), link.transfer_us(rows[i]), kind="transfer",
                      after=(f"step4.pe{i + 1}",), step="4"))
    # Set 3
    T.append(Task("L.bcast", (cu, bus), link.broadcast_us(p), kind="broadcast",
                  after=tuple(f"L.ret.pe{i + 1}" for i in with_rows), step="5"))
    ctl_rows = n_params_ctl(n)
    for i, pe in enumerate(pes):
        if outs[i]:
            T.append(Task(f"step5.pe{i + 1}", (pe,), cost(s["5"].part_ops(outs[i])),
                          after=("L.bcast", f"step{'1c' if '1c' in s else '1'}.pe{i + 1}"), step="5"))
            T.append(Task(f"step6.pe{i + 1}", (pe,), cost(s["6"].part_ops(outs[i])), after=(f"step5.pe{i + 1}",),
                          provides=(f"{prefix}.theta.pe{i + 1}",), step="6"))
            T.append(Task(f"theta.send.pe{i + 1}", (pe, bus), link.transfer_us(outs[i] * ctl_rows), kind="transfer",
                          after=(f"step6.pe{i + 1}",), provides=(theta_datum,), step="theta"))
        if tri[i]:
            T.append(Task(f"step7i.pe{i + 1}", (pe,), cost(s["7i"].part_ops(tri[i])), after=("L.bcast",), step="7i"))
            # Set 4
            T.append(Task(f"step7ii.pe{i + 1}", (pe,), cost(s["7ii"].part_ops(tri[i])),
                          after=(f"step7i.pe{i + 1}",), step="7ii"))
            last = f"step7iii.pe{i + 1}"
            T.append(Task(last, (pe,), cost(s["7iii"].part_ops(tri[i])), after=(f"step7ii.pe{i + 1}",),
                          provides=(f"{prefix}.P",), step="7iii"))
            if mirror[i]:
                T.append(Task(f"P.mirror.pe{i + 1}", (pe, bus), link.transfer_us(mirror[i]), kind="transfer",
                              after=(last,), provides=(f"{prefix}.P",), step="7iii"))
    return resources, T


def identifier_on_array(g: TaskGraph, k: int, ops: OpTimes, link: Link, **kw) -> tuple[dict[str, str], list[Task]]:
    """The identifier ``g`` on a CU and k PEs: Sets 1-4 for the RLS; a filter bank for per-output filters."""
    if g.name.startswith("rls"):
        return array_identifier(g, k, ops, link, **kw)
    return filter_bank(g, k, ops, link, **kw)


def filter_bank(g: TaskGraph, k: int, ops: OpTimes, link: Link, *, prefix: str = "array", every: int = 1,
                theta_datum: str = THETA_CTL) -> tuple[dict[str, str], list[Task]]:
    """Independent per-output filters (the default identifier) on a CU and k PEs.

    The CU scales the regressor once (step 0) and broadcasts it with y(k-1)
    (p words, as psi); PE i runs every step for its block of the n outputs
    (each output's filter is independent, so nothing else moves: 1/n of each
    step's work per output) and sends its rows of Theta to the control processor.  More PEs than outputs
    stay idle: the filter bank splits by output only (docs/architectures.md).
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
    shared = Ops(mult=g.sizes["x"]) if first.name == "0" else first.ops
    T: list[Task] = [Task(f"step{first.name}.cu", (cu,), ops.cost_us(shared), step=first.name),
                     Task("x.bcast", (cu, bus), link.broadcast_us(p), kind="broadcast", after=(f"step{first.name}.cu",),
                          step=first.name)]
    per_filter = {first.name: first.ops + Ops(mult=-shared.mult, add=-shared.add, div=-shared.div)}
    per_filter.update({s.name: s.ops for s in rest})
    ctl_rows = n_params_ctl(n)
    for i, pe in enumerate(pes):
        if not outs[i]:
            continue
        tag = f"{prefix}.pe{i + 1}"
        for s in g.steps:
            total = per_filter[s.name]
            if total.is_zero():
                continue
            share = _share(total, outs[i], n)
            T.append(Task(f"step{s.name}.pe{i + 1}", (pe,), ops.cost_us(share),
                          after=("x.bcast",) + tuple(f"step{a}.pe{i + 1}" for a in s.after if a != first.name),
                          waits=tuple((f"{tag}.{d}", -every) for d in s.prev),
                          provides=tuple(f"{tag}.{d}" for d in s.outputs if d in ("theta", "P") and last[d] == s.name),
                          step=s.name))
        T.append(Task(f"theta.send.pe{i + 1}", (pe, bus), link.transfer_us(outs[i] * ctl_rows), kind="transfer",
                      after=(f"step{last['theta']}.pe{i + 1}",), provides=(theta_datum,), step="theta"))
    return resources, T


def _share(total: Ops, outputs: int, n: int) -> Ops:
    """The part of a step's work for ``outputs`` of the n filters (each filter does 1/n of it)."""
    parts = (total.mult * outputs, total.add * outputs, total.div * outputs)
    if any(x % n for x in parts):
        raise ValueError(f"a per-filter step's work {total} is not n = {n} equal parts")
    return Ops(*(x // n for x in parts))


def build(cfg: ArchConfig) -> Plan:
    """An identifier on the PEs, the control law on ``control.cpu``."""
    k = cfg.opts["pes"]
    mode = cfg.opts["controller_theta"]
    g = identifier_graph(cfg, "its PEs compute the identifier")
    resources, ident = identifier_on_array(g, k, cfg.ops, cfg.link)
    resources["control.cpu"] = "cpu"
    ctl = control_program(cfg, "control.cpu", mode=mode)
    stages = (Stage("identifier", tuple(ident)), Stage("control", tuple(ctl), skippable=False))
    rows = block_split(g.sizes["psi"], k)
    return Plan(f"array.k{k}", cfg.period_s, resources, stages, output_stage="control", output_tasks=("apply",),
                lag_stage="control", lag_datum=THETA_CTL, counted=cfg.count,
                meta={"pes": k, "rows_per_pe": rows, "controller_theta": mode})


KIND = ArchKind(
    "array",
    keys={
        "pes": Key("integer", default=6, low=1, high=MAX_PROCESSORS),
        "controller_theta": Key("choice", default="fresh", choices=("fresh", "newest")),
    },
    build=build,
    width_key="pes",
)
