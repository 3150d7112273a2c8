"""The array's mappings against hand computation (issue 18, part 3): whole traces of tiny cases.

- a graph with one covariance shared by all outputs is mapped as Sets 1-4 by its structure, not its name,
  with its own rows (m = p - n for a Kalman P) and a step 0 on the CU;
- the filter bank split by parameter (``bank_split = "parameter"``): the PEs beyond n help;
- the control law on the PEs (``law_on = "pes"``), its unsplittable steps on the last PE.

Every op costs 1 us, every word 1 us on the bus, so each duration below is a count.
"""

from __future__ import annotations

import dataclasses

import pytest

from archsim.algorithms.kalman_graph import kalman_graph
from archsim.algorithms.rls_graph import rls_graph
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph
from archsim.arch import build_plan, load_config, schedule
from archsim.arch.array import identifier_on_array, sets_missing
from archsim.arch.array_law import law_on_array, output_tasks
from archsim.des.plan import Plan, Stage, Task
from archsim.des.simulation import Simulation
from archsim.arch.interconnect import Link
from archsim.arch.processor import OpTimes
from archsim.arch.programs import THETA_CTL
from archsim.errors import ConfigError
from archsim.loop.algorithm import Algorithm

ONE = OpTimes(1.0, 1.0, 1.0)
LINK = Link(1.0, 1.0)


def shared_graph(covariance: str = "shared") -> TaskGraph:
    """kalman-shared's structure (the RLS's steps, m rows, a step 0), n = 2 outputs, m = 2 rows, p = 4."""
    n, m = 2, 2
    tri = m * (m + 1) // 2
    steps = (
        Step("0", "x, N Q", "p", m, per_item=Ops(mult=2), outputs=("x",)),
        Step("1", "e", "n", n, per_item=Ops(mult=m, add=m + 1), after=("0",), prev=("theta",)),
        Step("1c", "e corrected", "n", n, per_item=Ops(mult=m, add=2 * m), after=("0", "1"), prev=("theta",)),
        Step("2", "PHI", "p", m, per_item=Ops(mult=m + 1, add=m), after=("0",), prev=("P",)),
        Step("3", "s", "p", m, per_item=Ops(mult=1, add=1), per_part=Ops(add=-1), reduce_base=Ops(add=1, div=1),
             reduce_per_part=Ops(add=1), after=("0", "2")),
        Step("4", "K", "p", m, per_item=Ops(div=1), after=("2", "3")),
        Step("5", "EL", "n", n, per_item=Ops(mult=m), after=("1c", "4")),
        Step("6", "rows", "n", n, per_item=Ops(add=m), outputs=("theta",), after=("5",)),
        Step("7i", "LPHI", "tri", tri, per_item=Ops(mult=1), after=("2", "4")),
        Step("7ii", "P - LPHI", "tri", tri, per_item=Ops(add=1), outputs=("P",), after=("7i",)),
        Step("7iii", "P + Q (diagonal)", "p", m, per_item=Ops(add=1), outputs=("P",), after=("7ii",)),
    )
    sizes = {"psi": 4, "x": m, "theta": n * m, "P": tri, "temp": 1, "L": m}
    return TaskGraph("synthetic", "test", n, steps, sizes, covariance=covariance)


def run_alone(resources, tasks, stage="identifier", period_s=1e-3):
    plan = Plan("t", period_s, resources, (Stage(stage, tuple(tasks)),), output_stage=stage,
                output_tasks=(tasks[-1].name,))
    return Simulation(plan, 1).run()


def trace(raw, stage=None):
    return sorted((r["task"], r["resource"], round(r["start_s"] * 1e6, 6), round(r["finish_s"] * 1e6, 6))
                  for r in raw.trace if stage is None or r["stage"] == stage)


def rows(spec: dict) -> list:
    """``{task: (start, finish, resources...)}`` as trace rows (a transfer: one row per resource it holds)."""
    return sorted((task, res, float(a), float(b)) for task, (a, b, *held) in spec.items() for res in held)


def test_a_shared_covariance_is_mapped_as_sets_by_its_own_rows():
    # m = 2 rows over 2 PEs (1, 1), outputs 1, 1; the triangle's 3 elements: 1 on pe1, 2 on pe2 (the
    # off-diagonal one), whose new P(1, 2) goes to pe1 (1 word).  Step 0: x on the CU (m = 2 mult), N Q on
    # the row owners (1 mult each, from release).  Step 1: m mult + m+1 add = 5; 1c: m + 2m = 6; 2: (m+1) + m
    # = 5; 3: 1 mult; CU: 2 partial sums combined + 1, the gain's division = 3; 4: 1 div; 5: m = 2; 6: m = 2;
    # Theta columns to the controller: n + 1 + n(n+1)/2 = 6 words each; 7i, 7ii: 1 a triangle element;
    # 7iii: 1 a diagonal element (split over rows, not over the triangle).
    res, tasks = identifier_on_array(shared_graph(), 2, ONE, LINK)
    cu, bus, pe1, pe2 = "array.cu", "array.bus", "array.pe1", "array.pe2"
    want = {
        "step0.cu": (0, 2, cu), "psi.bcast": (2, 6, cu, bus),   # psi: p = 4 words
        "step0.pe1": (0, 1, pe1), "step0.pe2": (0, 1, pe2),
        "step1.pe1": (6, 11, pe1), "step1.pe2": (6, 11, pe2), "step1c.pe1": (11, 17, pe1), "step1c.pe2": (11, 17, pe2),
        "step2.pe1": (17, 22, pe1), "step2.pe2": (17, 22, pe2), "step3.pe1": (22, 23, pe1), "step3.pe2": (22, 23, pe2),
        "temp.ret.pe1": (23, 24, pe1, bus), "temp.ret.pe2": (24, 25, pe2, bus),   # TEMP_i: 1 word (one P)
        "step3.cu": (25, 28, cu), "temp.bcast": (28, 29, cu, bus),              # TEMP, no lambda: 1 word
        "step4.pe1": (29, 30, pe1), "step4.pe2": (29, 30, pe2),
        "L.ret.pe1": (30, 31, pe1, bus), "L.ret.pe2": (31, 32, pe2, bus), "L.bcast": (32, 34, cu, bus),  # L: m
        "step5.pe1": (34, 36, pe1), "step5.pe2": (34, 36, pe2), "step6.pe1": (36, 38, pe1), "step6.pe2": (36, 38, pe2),
        "theta.send.pe1": (38, 44, pe1, bus), "theta.send.pe2": (44, 50, pe2, bus),  # pe2 waits for the bus
        "step7i.pe1": (44, 45, pe1), "step7ii.pe1": (45, 46, pe1), "step7iii.pe1": (46, 47, pe1),
        "step7i.pe2": (50, 52, pe2), "step7ii.pe2": (52, 54, pe2), "step7iii.pe2": (54, 55, pe2),
        "P.mirror.pe2": (55, 56, pe2, bus),
    }
    assert trace(run_alone(res, tasks)) == rows(want)
    # the covariance decides, not the name: called one P per output, the same graph goes to the filter bank
    # (whole filters on each PE), which cannot cut its one P's work into n filters' shares
    with pytest.raises(ValueError, match="not n = 2 equal parts"):
        identifier_on_array(shared_graph("per-output"), 2, ONE, LINK)
    _, split = identifier_on_array(shared_graph("per-output"), 2, ONE, LINK, bank_split="parameter")
    assert split == tasks
    assert rls_graph(6).covariance == "shared" and kalman_graph(6).covariance == "per-output"


def test_a_graph_without_the_sets_steps_is_refused_for_them():
    g = shared_graph()
    short = dataclasses.replace(g, steps=tuple(s for s in g.steps if s.name not in ("7i", "7ii", "7iii")))
    assert sets_missing(g) == () and sets_missing(short) == ("7i", "7ii", "7iii")
    with pytest.raises(ValueError, match="covariance"):
        TaskGraph("x", "test", 1, (), covariance="diagonal")


HEAD = """arch = "array"
joints = 2
period_s = 0.001
t_mul_us = 1.0
t_add_us = 1.0
t_div_us = 1.0
bus_word_us = 1.0
broadcast_word_us = 1.0
controller = "actc"
identifier = "kalman"
lag_mode = "literal"
"""


def write(tmp_path, body: str) -> str:
    path = tmp_path / "a.toml"
    path.write_text(HEAD + body)
    return str(path)


def test_the_filter_bank_split_by_parameter_uses_every_pe(tmp_path):
    # kalman_graph(2, literal): m = 6 parameters a filter, triangle 21; 6 rows over 3 PEs (2, 2, 2), the 2
    # outputs on pe1 and pe2, pe3 none (by output it would stay idle).  Triangle: 7 elements each, 4 of
    # them mirrored, for each of the n = 2 filters: 8 words.  Step 0: the CU's m = 6 scalings, nothing
    # per filter (literal).  Per PE: step 1 (one output) m + m+1 = 13; step 2 (2 rows) 2 n(2m+1) = 52;
    # step 3 2(2n) - n = 6; CU: 3 x n partial sums combined, + R_j, the n gains = 3n + n... = 8, and the
    # innovation gate's 2n multiplications and n divisions, budgeted in full (kalman_graph): 14; step 4
    # 2 rows x 2n div = 8; 5: m = 6; 6: m = 6; 7i, 7ii: 7 x n = 14; 7iii: 2 rows x n = 4.
    cfg = load_config(write(tmp_path, 'pes = 3\nbank_split = "parameter"\n'))
    res = schedule(cfg, 1)
    cu, bus, pe1, pe2, pe3 = "array.cu", "array.bus", "array.pe1", "array.pe2", "array.pe3"
    want = {
        "step0.cu": (0, 6, cu), "psi.bcast": (6, 14, cu, bus),   # psi: p = 8 words
        "step1.pe1": (14, 27, pe1), "step2.pe1": (27, 79, pe1), "step3.pe1": (79, 85, pe1),
        "step1.pe2": (14, 27, pe2), "step2.pe2": (27, 79, pe2), "step3.pe2": (79, 85, pe2),
        "step2.pe3": (14, 66, pe3), "step3.pe3": (66, 72, pe3),
        "temp.ret.pe3": (72, 74, pe3, bus), "temp.ret.pe1": (85, 87, pe1, bus), "temp.ret.pe2": (87, 89, pe2, bus),
        "step3.cu": (89, 103, cu), "temp.bcast": (103, 105, cu, bus),       # TEMP: n = 2 words, one s_j a filter
        "step4.pe1": (105, 113, pe1), "step4.pe2": (105, 113, pe2), "step4.pe3": (105, 113, pe3),
        "L.ret.pe1": (113, 117, pe1, bus), "L.ret.pe2": (117, 121, pe2, bus), "L.ret.pe3": (121, 125, pe3, bus),
        "L.bcast": (125, 137, cu, bus),                                   # L: n m = 12 words
        "step5.pe1": (137, 143, pe1), "step6.pe1": (143, 149, pe1), "theta.send.pe1": (149, 155, pe1, bus),
        "step5.pe2": (137, 143, pe2), "step6.pe2": (143, 149, pe2), "theta.send.pe2": (155, 161, pe2, bus),
        "step7i.pe1": (155, 169, pe1), "step7ii.pe1": (169, 183, pe1), "step7iii.pe1": (183, 187, pe1),
        "step7i.pe2": (161, 175, pe2), "step7ii.pe2": (175, 189, pe2), "step7iii.pe2": (189, 193, pe2),
        "step7i.pe3": (137, 151, pe3), "step7ii.pe3": (151, 165, pe3), "step7iii.pe3": (165, 169, pe3),
        "P.mirror.pe3": (169, 177, pe3, bus), "P.mirror.pe1": (187, 195, pe1, bus),
        "P.mirror.pe2": (195, 203, pe2, bus),
    }
    got = sorted((r.task, r.resource, round(r.start_s * 1e6, 6), round(r.finish_s * 1e6, 6))
                 for r in res.trace[res.trace.stage == "identifier"].itertuples())
    assert got == rows(want)
    assert res.plan.meta["bank_split"] == "parameter" and res.plan.meta["rows_per_pe"] == [2, 2, 2]
    by_output = schedule(load_config(write(tmp_path, "pes = 3\n")), 1)
    assert not (by_output.trace[by_output.trace.stage == "identifier"].resource == pe3).any()


def test_the_law_on_the_pes_with_its_unsplittable_steps_on_the_last():
    # actc-predict's law for n = 2 (m = 3) on 3 PEs: joints over (1, 1, 0), velocity products (1, 1, 1),
    # predict / eliminate / apply on pe3.  Theta(k) is ready at 50 us (a stand-in identifier).
    # predict: 2 pieces of (m + nm + n^2 + 3n + 1 = 20 mult, nm + n^2 + 4n + 2 = 20 add, n + 1 = 3 div) and
    # 1 div = 87; reference 3 mult + 6 add + 2 add + 1 div = 12 a joint; servo 3 + 4 = 7; yc 1; bias m + m
    # = 6; rhs 1; eliminate (n = 2: 2 mult-adds, 1 + 1 div) 6; apply (1 mult-add, 2 div) 4.
    # Words: y 2 (broadcast at the instant), the predicted y 2 (pe3 -> CU -> all), yc 1 each to the CU
    # and 3 broadcast (its split is not the joints'), r 1 each from pe1, pe2 to pe3.
    law = Algorithm.parse("actc-predict/kalman", None).control_graph(2)
    ctl = law_on_array(law, ("yc", "bias"), 3, ONE, LINK, mode="fresh")
    cu, bus, pe1, pe2, pe3 = "array.cu", "array.bus", "array.pe1", "array.pe2", "array.pe3"
    resources = {"id.cpu": "cpu", cu: "cu", pe1: "pe", pe2: "pe", pe3: "pe", bus: "bus"}
    plan = Plan("t", 1e-3, resources, (Stage("identifier", (Task("id", ("id.cpu",), 50.0, provides=(THETA_CTL,)),)),
                                       Stage("control", tuple(ctl), skippable=False)),
                output_stage="control", output_tasks=output_tasks(law, 3), lag_stage="control", lag_datum=THETA_CTL)
    raw = Simulation(plan, 1).run()
    want = {
        "y.bcast": (0, 2, cu, bus), "predict": (2, 89, pe3), "predict.send": (89, 91, pe3, bus),
        "predict.bcast": (91, 93, cu, bus),
        "reference.pe1": (0, 12, pe1), "reference.pe2": (0, 12, pe2),
        "servo.pe1": (93, 100, pe1), "servo.pe2": (93, 100, pe2),
        "yc.pe1": (100, 101, pe1), "yc.pe2": (100, 101, pe2), "yc.pe3": (91, 92, pe3),
        "yc.ret.pe3": (93, 94, pe3, bus), "yc.ret.pe1": (101, 102, pe1, bus), "yc.ret.pe2": (102, 103, pe2, bus),
        "yc.bcast": (103, 106, cu, bus),
        "bias.pe1": (106, 112, pe1), "bias.pe2": (106, 112, pe2),   # Theta(k) was there at 50 us
        "rhs.pe1": (112, 113, pe1), "rhs.pe2": (112, 113, pe2),
        "rhs.ret.pe1": (113, 114, pe1, bus), "rhs.ret.pe2": (114, 115, pe2, bus),
        "eliminate": (115, 121, pe3), "apply": (121, 125, pe3),
    }
    assert trace(raw, "control") == rows(want)
    assert output_tasks(law, 3) == ("apply",)
    latches = [(r["task"], r["version"]) for r in raw.latches]
    assert latches == [("bias.pe1", 0)]   # one latch of Theta(k): the lag datum, N = 0


def test_law_on_the_pes_drops_the_control_processor(tmp_path):
    cfg = load_config(write(tmp_path, 'pes = 3\nlaw_on = "pes"\n'))
    plan = build_plan(cfg)
    assert "control.cpu" not in plan.resources and plan.output_tasks == ("apply",)
    assert schedule(cfg, 3).processors == ["array.pe1", "array.pe2", "array.pe3"]
    reserved = build_plan(load_config(write(tmp_path, 'pes = 3\nlaw_on = "pes-reserved"\n')))
    ident = {r for t in reserved.stages[0].tasks for r in t.resources}
    assert "array.pe3" not in ident and list(reserved.resources) == ["array.cu", "array.pe1", "array.pe2",
                                                                     "array.pe3", "array.bus"]
    with pytest.raises(ConfigError, match="pes-reserved"):
        build_plan(load_config(write(tmp_path, 'pes = 1\nlaw_on = "pes-reserved"\n')))
    with pytest.raises(ConfigError, match="law_on"):
        load_config(write(tmp_path, 'law_on = "gpu"\n'))
