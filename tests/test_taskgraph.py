"""Task graphs: Table 5.1 from the RLS graph, counts by hand for n = 3, the control's ~500 (Sect. 5.2)."""

from __future__ import annotations

import json

import pytest

from archsim.algorithms.control_graph import control_graph, inversion_ops
from archsim.algorithms.rls_graph import n_params, rls_graph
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


def test_optable_bad_joints(capsys):
    assert main(["optable", "--joints", "0"]) == 2
    assert "--joints" in capsys.readouterr().err
