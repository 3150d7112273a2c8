"""Task graphs: Table 5.1 from the RLS graph, counts by hand for n = 3, the control's ~500 (Sect. 5.2);
the lag modes, the Kalman graph's correspondence with the RLS graph, the loop's controllers' graphs
(their counts against the kernels: tests/test_graph_counts.py)."""

from __future__ import annotations

import json

import pytest

from archsim.algorithms.control_graph import (ACTC_MODEL_STEPS, ACTC_SERVO_STEPS, MODEL_STEPS, SERVO_STEPS,
                                              actc_graph, control_graph, inversion_ops)
from archsim.algorithms.ct_graph import MODEL_STEPS as CT_MODEL_STEPS
from archsim.algorithms.ct_graph import SERVO_STEPS as CT_SERVO_STEPS
from archsim.algorithms.ct_graph import ct_graph
from archsim.algorithms.kalman_graph import kalman_graph, n_filter_params
from archsim.algorithms.pid_graph import pid_graph, pid_gravity_graph, pid_loop_graph
from archsim.algorithms.dims import n_params
from archsim.algorithms.rls_graph import rls_graph
from archsim.algorithms.taskgraph import Ops
from archsim.cli import main

# Waknis 1988, Table 5.1 (n = 6, p = 34): (multiplications, additions) as printed.
# Steps 4 and 7iii are divisions (PHI/TEMP, P/lambda) that the table lists as multiplications.
TABLE_5_1 = {
    "1": (204, 204), "2": (1156, 1122), "3": (34, 34), "4": (34, 0), "5": (204, 0), "6": (0, 204),
    "7i": (595, 0), "7ii": (0, 595), "7iii": (595, 0),
}
TABLE_5_1_TOTAL = (2882, 2159)  # as printed; the multiplication column sums to 2822


def test_p_from_n():
    assert n_params(6) == 34          # Sect. 5.1: Theta is 34 x 6
    assert n_params(3) == 13          # 2*3 + 1 + 6


def test_table_5_1_rows_come_out_of_the_graph():
    g = rls_graph(6)
    for row in g.rows():
        thesis_mult, thesis_add = TABLE_5_1[row["step"]]
        assert row["mult"] + row["div"] == thesis_mult, row["step"]
        assert row["add"] == thesis_add, row["step"]
    assert g.step("4").ops.div == 34 and g.step("7iii").ops.div == 595


def test_table_5_1_total_misprint_is_documented():
    t = rls_graph(6).total
    assert t.add == TABLE_5_1_TOTAL[1]
    assert t.mult + t.div == sum(m for m, _ in TABLE_5_1.values()) == 2822
    assert t.mult + t.div != TABLE_5_1_TOTAL[0]  # 2882 printed: a misprint, said in notes and docs
    assert any("2882" in note and "2822" in note for note in rls_graph(6).notes)


def test_counts_by_hand_for_n3():
    # n = 3: p = 13, triangle 13*14/2 = 91
    g = rls_graph(3)
    hand = {"1": (39, 39, 0), "2": (169, 156, 0), "3": (13, 13, 0), "4": (0, 0, 13), "5": (39, 0, 0),
            "6": (0, 39, 0), "7i": (91, 0, 0), "7ii": (0, 91, 0), "7iii": (0, 0, 91)}
    assert {r["step"]: (r["mult"], r["add"], r["div"]) for r in g.rows()} == hand


def test_split_parts_add_up_to_the_total():
    g = rls_graph(6)
    from archsim.arch.partition import block_split

    for k in range(1, 9):
        for s in g.steps:
            if s.split == "none":
                continue
            parts = block_split(s.extent, k)
            total = sum((s.part_ops(i) for i in parts), start=type(s.ops)()) + s.reduce_ops(sum(1 for i in parts if i))
            assert total == s.ops, (s.name, k)


def test_inversion_counts_by_hand():
    # n = 2 on [A | I] (2 x 4): pivot 1, row 2: 1 division, (1 + 2) multiply-adds; back substitution for
    # 2 columns: each 1 multiply-add and 2 divisions.
    assert inversion_ops(2) == (3 + 2, 3 + 2, 1 + 4)
    assert inversion_ops(3) == (14 + 9, 14 + 9, 3 + 9)


def test_control_is_about_500_and_500():
    # Sect. 5.2: "approximately 500 multiplications and 500 additions" (n = 6). Derived: 436 mult + 51 div,
    # 421 add; within 20 % (the thesis gives no breakdown; docs/architectures.md explains the count).
    t = control_graph(6).total
    assert (t.mult, t.add, t.div) == (436, 421, 51)
    assert t.mult + t.div == pytest.approx(500, rel=0.05)
    assert t.add == pytest.approx(500, rel=0.20)


def test_control_counts_by_hand_for_n3():
    # m = 6 velocity products; servo 3n mult 4n add; bias n*m each; rhs n add; apply n^2 mult, n(n-1) add
    rows = {r["step"]: (r["mult"], r["add"], r["div"]) for r in control_graph(3).rows()}
    assert rows == {"servo": (9, 12, 0), "yc": (6, 0, 0), "bias": (18, 18, 0), "invert": (23, 23, 12),
                    "rhs": (0, 3, 0), "apply": (9, 6, 0)}


def test_optable_json_and_csv(capsys):
    assert main(["optable", "--format", "json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["n"] == 6 and d["p"] == 34
    rls = [r for r in d["rows"] if r["graph"] == "rls"]
    assert [r["step"] for r in rls] == list(TABLE_5_1)
    assert all({"step", "mult", "add", "div"} <= set(r) for r in d["rows"])
    assert d["totals"]["rls"] == {"mult": 2193, "add": 2159, "div": 629}
    assert any("2882" in n for n in d["notes"])
    assert main(["optable", "--joints", "3", "--format", "csv"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("graph,step,mult,add,div")
    assert lines[2].startswith("rls,2,169,156,0")
    assert main(["optable", "--robot", "puma560"]) == 0
    assert "n = 3 joints, p = 13" in capsys.readouterr().out


def test_optable_lists_any_algorithms_graphs(capsys):
    from archsim.algorithms.kalman_shared_graph import kalman_shared_graph

    assert main(["optable", "--algorithm", "actc/kalman-shared", "--lag-mode", "literal", "--format", "json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["totals"]) == {"kalman-shared.literal", "actc"}
    assert d["totals"]["kalman-shared.literal"] == dict(kalman_shared_graph(6, "literal").total._asdict())
    assert main(["optable", "--algorithm", "pid", "--format", "json"]) == 0  # a fixed-model law: no identifier
    assert set(json.loads(capsys.readouterr().out)["totals"]) == {"pid.loop"}
    assert main(["optable", "--lag-mode", "literal"]) == 2
    assert "--lag-mode" in capsys.readouterr().err
    assert main(["optable", "--algorithm", "actc/nope"]) == 2
    assert "--algorithm = 'actc/nope'" in capsys.readouterr().err


def test_optable_bad_joints(capsys):
    assert main(["optable", "--joints", "0"]) == 2
    assert "--joints" in capsys.readouterr().err


# --- the loop's algorithms: lag modes, the Kalman graph's correspondence with RLS, the controllers ----


def all_graphs(n):
    return [rls_graph(n), rls_graph(n, "compensated"), kalman_graph(n, "literal"), kalman_graph(n, "compensated"),
            control_graph(n), actc_graph(n), ct_graph(n), pid_loop_graph(n), pid_gravity_graph(n)]


def test_literal_rls_graph_is_the_thesis_graph():
    for n in (1, 3, 6):
        assert rls_graph(n, "literal").steps == rls_graph(n).steps
        assert rls_graph(n, "literal").name == "rls"
    with pytest.raises(ValueError, match="lag_mode"):
        rls_graph(6, "newest")
    with pytest.raises(ValueError, match="lag_mode"):
        kalman_graph(6, "thesis")


def test_compensated_rls_adds_step_1c():
    lit, comp = rls_graph(6), rls_graph(6, "compensated")
    assert comp.names == ("1", "1c") + lit.names[1:]
    # rls.py: the correction costs n p multiplications and 2 n p additions (n = 6, p = 34)
    assert comp.total == lit.total + Ops(mult=204, add=408)
    c1 = comp.step("1c")
    assert (c1.split, c1.extent, c1.outputs) == ("n", 6, ("e",))
    # after step 1 and before step 5: where the newest Theta is (a pipeline's last stage)
    assert "theta" in c1.inputs and c1.after == ("1",) and comp.step("5").after == ("1c", "4")
    assert comp.step("1").inputs == lit.step("1").inputs
    assert comp.step("7ii").prev == ("P",) and lit.step("7ii").prev == ()  # P(k-N), the P step 2 read
    for s in lit.steps:
        assert comp.step(s.name).ops == s.ops, s.name


def test_kalman_counts_by_hand_for_n1():
    # n = 1: m = 3 parameters per filter, a 6-element triangle; literal mode
    g = kalman_graph(1, "literal")
    assert n_filter_params(1) == 3
    # step 3: x^T PHI (3 mult, 2 add) + R (1 add), the innovation gate (e e and chi2 s: 2 mult; s = e^2 / chi2
    # where it acts: 1 div) and the gain (1 div)
    hand = {"0": (3, 0, 0), "1": (3, 4, 0), "2": (12, 9, 0), "3": (5, 3, 2), "4": (0, 0, 6), "5": (3, 0, 0),
            "6": (0, 3, 0), "7i": (6, 0, 0), "7ii": (0, 6, 0), "7iii": (0, 3, 0)}
    assert {r["step"]: (r["mult"], r["add"], r["div"]) for r in g.rows()} == hand


def test_kalman_graph_has_the_rls_graph_shape():
    for mode in ("literal", "compensated"):
        rls, kf = rls_graph(6, mode), kalman_graph(6, mode)
        assert kf.names == ("0",) + rls.names
        for s in rls.steps:
            k = kf.step(s.name)
            assert set(s.after) <= set(k.after) <= set(s.after) | {"0", "1c"}, s.name
            assert k.split == s.split or (s.name == "7iii" and k.split == "p"), s.name
            assert set(k.outputs) <= set(s.outputs) | {"NQ"}, s.name
        assert {s.extent for s in kf.steps if s.split == "p"} == {n_filter_params(6)}


def test_controller_graphs_are_tagged_and_end_in_apply():
    for g, model, servo in ((control_graph(6), MODEL_STEPS, SERVO_STEPS),
                            (actc_graph(6), ACTC_MODEL_STEPS, ACTC_SERVO_STEPS),
                            (ct_graph(6), CT_MODEL_STEPS, CT_SERVO_STEPS)):
        assert sorted(model + servo) == sorted(g.names), g.name
        assert g.steps[-1].name == "apply" and g.steps[-1].outputs == ("U",)
    for g in (pid_loop_graph(6), pid_gravity_graph(6)):
        assert g.steps[-1].name == "apply" and g.steps[-1].outputs == ("tau",)


def test_loop_pid_is_the_joint_cycle_without_interpolation_or_differencing():
    loop, joint = pid_loop_graph(1), pid_graph()
    for name in ("error", "integral"):
        assert loop.step(name).ops == joint.step(name).ops
    assert loop.step("apply").ops == joint.step("law").ops
    assert joint.step("rate").ops == loop.step("rate").ops + Ops(mult=1)  # the difference quotient's 1/T
    assert pid_gravity_graph(6).total == pid_loop_graph(6).total + pid_gravity_graph(6).step("gravity").ops + Ops(add=6)


@pytest.mark.parametrize("n", [1, 2, 6])
def test_every_graph_reads_what_it_waits_for(n):
    """A step's ``after`` lists exactly the latest earlier producer of each datum it reads; all data have sizes."""
    for g in all_graphs(n):
        for i, s in enumerate(g.steps):
            wanted = set()
            for d in s.inputs:
                producers = [e.name for e in g.steps[:i] if d in e.outputs]
                if producers:
                    wanted.add(producers[-1])
            assert set(s.after) == wanted, (g.name, s.name)
            assert set(s.inputs + s.outputs) <= set(g.sizes), (g.name, s.name)


@pytest.mark.parametrize("n", [1, 6])
def test_every_graphs_split_parts_add_up(n):
    from archsim.arch.partition import block_split

    for g in all_graphs(n):
        for k in range(1, 9):
            for s in g.steps:
                if s.split == "none":
                    continue
                parts = block_split(s.extent, k)
                used = sum(1 for i in parts if i)
                total = sum((s.part_ops(i) for i in parts), start=Ops()) + s.reduce_ops(used)
                assert total == s.ops, (g.name, s.name, k)
