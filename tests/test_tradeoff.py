"""The trade-off (archsim.experiments.tradeoff) on constructed search tables: the cheapest machine per
algorithm, "cannot keep up" rows, op counts equal to the graphs' totals, the generated text naming the
winner (one case where one processor per joint wins, one where it loses), and the plot's PNG."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from archsim.algorithms.dapc_graph import dapc_graph
from archsim.experiments.space import candidates, load_space
from archsim.experiments.tradeoff import (CANNOT_KEEP_UP, NONE_KEEPS_UP, Tradeoff, adaptive, build_table,
                                          like_with_like, markdown, op_counts, own_periods_ms, per_joint_outcome, space_algorithms,
                                          structure, with_structure)
from archsim.loop.algorithm import Algorithm

SPEEDS = (1.25, 4.25)


def _row(config, algorithm, cost, speed, error, diverged=False, kind="array", lag_mode=None, processors=None,
         delay_s=0.002):
    verdict = "fails" if diverged or error > 0.2 else "tracks" if error <= 0.05 else "degraded"
    return {"config": config, "kind": kind, "family": 0, "architecture": kind, "processors": processors or int(cost),
            "unit_us": 25.0, "cost": float(cost), "algorithm": algorithm, "lag_mode": lag_mode, "lag_samples": 0,
            "control_delay_s": delay_s, "latency_s": delay_s, "period_s": 0.016, "speed_m_s": float(speed),
            "max_abs_error_rad": float(error), "verdict": verdict, "diverged": diverged,
            "diverged_at_s": 0.5 if diverged else None, "failure": None, "robot": "puma600", "trajectory": "thesis"}


def _search(rows) -> pd.DataFrame:
    """A table as recommend's summarise returns it, from ``(config, algorithm, cost, {speed: error}, kwargs)``."""
    out = []
    for config, algorithm, cost, errors, *kw in rows:
        for speed, error in errors.items():
            diverged = error is None
            out.append(_row(config, algorithm, cost, speed, math.inf if diverged else error, diverged,
                            **(kw[0] if kw else {})))
    return pd.DataFrame(out)


#: Per joint wins: dapc tracks on 7 processors, the centralized adaptive machines track only from cost 8.
WINS = _search([
    ("per-joint_25us_dapc", "dapc", 7, {1.25: 0.02, 4.25: 0.04}, {"kind": "per-joint"}),
    ("per-joint_25us_gstc", "gstc", 6, {1.25: 0.3, 4.25: None}, {"kind": "per-joint", "delay_s": 0.001}),
    ("array_pes8_kalman-shared", "actc/kalman-shared", 8, {1.25: 0.03, 4.25: 0.045}, {"lag_mode": "compensated"}),
    ("array_pes4_kalman-shared", "actc/kalman-shared", 4, {1.25: 0.09, 4.25: 0.15}, {"lag_mode": "compensated"}),
    ("dual-rate_model_25us_ct", "ct", 2, {1.25: 0.03, 4.25: 0.06}, {"kind": "dual-rate"}),
])
#: Per joint loses: the same per-joint machines, a centralized adaptive array that tracks at cost 4.
LOSES = _search([
    ("per-joint_25us_dapc", "dapc", 7, {1.25: 0.02, 4.25: 0.3}, {"kind": "per-joint"}),
    ("array_pes4_kalman-shared", "actc/kalman-shared", 4, {1.25: 0.03, 4.25: 0.045}, {"lag_mode": "compensated"}),
    ("array_pes6_kalman-shared", "actc/kalman-shared", 6, {1.25: 0.02, 4.25: 0.04}, {"lag_mode": "compensated"}),
])
ALGORITHMS = ["actc/kalman-shared", "ct", "dapc", "gstc", "capc"]
CONDITIONS = {"robot": "puma600", "trajectory": "thesis", "period_ms": 16.0, "unit_us": 25.0, "noise_rad": 0.0,
              "payload_kg": 0.0, "model_scale": 1.0}


def _tradeoff(search: pd.DataFrame) -> Tradeoff:
    return Tradeoff(build_table(search, ALGORITHMS, SPEEDS), with_structure(search), SPEEDS, CONDITIONS)


def test_each_algorithm_gets_its_cheapest_machine_that_keeps_up():
    table = _tradeoff(WINS).table.set_index("algorithm")
    shared = table.loc["actc/kalman-shared"]
    assert shared["machine"] == "array_pes4_kalman-shared"   # the cheaper, though it is degraded
    assert shared["cost"] == 4 and shared["processors"] == 4 and shared["lag_mode"] == "compensated"
    assert shared["max_abs_error_rad_v1.25"] == 0.09 and shared["verdict_v4.25"] == "degraded"
    assert shared["control_delay_ms"] == pytest.approx(2.0) and shared["latency_ms"] == pytest.approx(2.0)
    gstc = table.loc["gstc"]
    assert gstc["verdict_v4.25"] == "fails" and bool(gstc["diverged_v4.25"]) and not gstc["diverged_v1.25"]


def test_a_tie_in_cost_goes_to_the_smaller_worst_error_then_the_name():
    search = _search([("b", "dapc", 7, {1.25: 0.02, 4.25: 0.3}), ("a", "dapc", 7, {1.25: 0.04, 4.25: 0.1}),
                      ("c", "dapc", 7, {1.25: 0.01, 4.25: None}), ("d", "dapc", 7, {1.25: 0.04, 4.25: 0.1})])
    assert build_table(search, ["dapc"], SPEEDS)["machine"].tolist() == ["a"]


def test_an_algorithm_no_machine_keeps_up_with_is_said_so():
    row = _tradeoff(WINS).table.set_index("algorithm").loc["capc"]
    assert row["machine"] == NONE_KEEPS_UP
    assert all(row[f"verdict_v{v:g}"] == CANNOT_KEEP_UP for v in SPEEDS)
    assert math.isnan(row["cost"]) and math.isnan(row["processors"]) and math.isnan(row["max_abs_error_rad_v1.25"])
    assert row["mult"] > 0   # its op counts are the graphs', whether or not a machine keeps up


def test_op_counts_are_the_graphs_totals():
    table = _tradeoff(WINS).table.set_index("algorithm")
    d = dapc_graph(6).total
    assert (table.loc["dapc", "mult"], table.loc["dapc", "add"], table.loc["dapc", "div"]) == (d.mult, d.add, d.div)
    alg = Algorithm.parse("actc/kalman-shared", "compensated")
    ident, law = alg.identifier_graph(6).total, alg.control_graph(6).total
    assert table.loc["actc/kalman-shared", "mult"] == ident.mult + law.mult
    assert table.loc["actc/kalman-shared", "div"] == ident.div + law.div
    # the thesis's RLS costs more compensated than as written: the lag mode's graph is counted
    assert op_counts("actc/thesis", "compensated", 6)["add"] > op_counts("actc/thesis", "literal", 6)["add"]


def test_structure_and_adaptive_come_from_the_declarations():
    assert [structure(a) for a in ("dapc", "pidc", "gstc", "ppst")] == ["decentralized"] * 4
    assert [structure(a) for a in ("capc", "alc", "actc/kalman", "ct", "pid")] == ["centralized"] * 5
    assert [adaptive(a) for a in ("dapc", "capc", "actc/kalman", "actc/thesis")] == [True] * 4
    assert [adaptive(a) for a in ("ct", "pid", "pid-gravity", "actc/frozen")] == [False] * 4


def test_the_text_names_the_winner_where_one_processor_per_joint_wins():
    o = per_joint_outcome(with_structure(WINS), 1.25)
    assert o["outcome"] == "wins" and o["decentralized"]["algorithm"] == "dapc"
    assert o["centralized"]["config"] == "array_pes8_kalman-shared"   # ct is cheaper but not adaptive
    text = _tradeoff(WINS).markdown()
    assert "At 1.25 m/s" in text and "one processor per joint wins" in text
    assert "In all, one processor per joint wins at 1.25 and 4.25 m/s." in text
    assert "Cheaper still is the non-adaptive ct on dual-rate_model_25us_ct (cost 2)" in text
    assert "No machine of the space keeps up at 25 us with the centralized capc." in text
    assert "gstc on per-joint_25us_gstc tracks at no speed" in text


def test_the_text_names_the_winner_where_one_processor_per_joint_loses():
    text = _tradeoff(LOSES).markdown()
    assert "On the cost of keeping up alone one processor per joint loses: its cheapest, dapc at cost 7, is 1.75 times" in text
    assert "In all, one processor per joint loses at 1.25 and 4.25 m/s." in text
    assert "the cheapest adaptive machine that tracks is actc/kalman-shared on array_pes4_kalman-shared (cost 4), and no " \
           "decentralized machine tracks" in text   # at 4.25 m/s
    assert "dapc on per-joint_25us_dapc tracks at 1.25 m/s" in text


def test_the_markdown_states_the_conditions_and_holds_every_row():
    text = _tradeoff(WINS).markdown()
    head = text.splitlines()[2]
    for words in ("PUMA 600", "trajectory thesis", "T = 16 ms", "unit 25 us", "noise-free", "no payload"):
        assert words in head
    assert all(f"| {a} |" in text for a in ALGORITHMS)
    assert "inf **fails** (diverged)" in text and f"**{CANNOT_KEEP_UP}**" in text
    assert markdown(build_table(WINS, ALGORITHMS, SPEEDS), with_structure(WINS), SPEEDS, CONDITIONS) == text


def test_neither_tracks_is_no_win():
    search = _search([("p", "dapc", 7, {1.25: 0.3}), ("q", "actc/kalman-shared", 4, {1.25: 0.1})])
    assert per_joint_outcome(with_structure(search), 1.25)["outcome"] == "neither tracks"


def test_the_space_is_at_one_unit_and_one_period():
    space = like_with_like(load_space("all"), 25.0, 0.016)
    cands = candidates(space, "puma600")
    assert {c.options["unit_us"] for c in cands} == {25.0} and {c.options["period_s"] for c in cands} == {0.016}
    hierarchy = [c for c in cands if c.kind == "hierarchy"]
    assert hierarchy and all(c.options["master_period_s"] == pytest.approx(0.032) for c in hierarchy)
    assert own_periods_ms(load_space("all"), 0.016) == {"dual-rate": [4.0], "hierarchy": [0.875]}
    assert own_periods_ms(space, 0.016) == {}
    line = Tradeoff(pd.DataFrame(), pd.DataFrame(), SPEEDS, {**CONDITIONS, "own_periods_ms": {"dual-rate": [4.0]}}).title()
    assert "T = 16 ms for every machine (the space's own periods, dual-rate 4 ms, set to it: like with like)" in line
    names = space_algorithms(space)
    assert {"actc/thesis", "actc/kalman-shared", "ct", "pid", "pidc", "gstc", "ppst", "dapc", "capc",
            "alc"} <= set(names) and len(names) == len(set(names))


def test_the_plot_writes_a_png(tmp_path):
    from archsim.report.tradeoff_plot import plot_cost_vs_error

    out = tmp_path / "cost_vs_error.png"
    plot_cost_vs_error(_tradeoff(WINS), str(out))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table_only = tmp_path / "table.png"
    plot_cost_vs_error(_tradeoff(LOSES).table, str(table_only))
    assert table_only.stat().st_size > 1000


@pytest.mark.slow
def test_end_to_end_on_the_chapter3_space(tmp_path):
    """One real search (the Chapter 3 space, one speed, in this process): every row is filled from it."""
    from archsim.experiments.tradeoff import tradeoff
    from archsim.runner.distributed import Executor
    from archsim.runner.store import ResultStore

    result = tradeoff(ResultStore(str(tmp_path / "store")), Executor(workers=0, progress=False), speeds=(1.25,),
                      space="chapter3")
    table = result.table.set_index("algorithm")
    assert list(table.index) == ["pidc", "gstc", "ppst", "dapc", "capc", "alc"]
    assert (table.loc[["pidc", "gstc", "ppst", "dapc"], "structure"] == "decentralized").all()
    assert (table.loc[["pidc", "gstc", "ppst", "dapc"], "kind"] == "per-joint").all()
    kept = table[table["machine"] != NONE_KEEPS_UP]
    assert set(kept["machine"]) <= set(result.candidates["config"])
    assert "Where one processor per joint wins and where it loses" in result.markdown()


def test_the_self_tuners_and_the_delay_say_where_per_joint_wins_and_loses():
    text = _tradeoff(WINS).markdown()
    assert ("Among the self-tuners alone (Chapter 3's controllers), 2 of 2 decentralized and 0 of 1 centralized keep "
            "up on some machine of the space: on keeping up, one processor per joint wins.") in text
    assert ("torque 2 ms after its sample; one processor per joint wins on delay with gstc and loses on it with "
            "dapc.") in text
    search = _search([("per-joint_25us_dapc", "dapc", 7, {1.25: 0.3}, {"kind": "per-joint"}),
                      ("uniprocessor_25us_capc", "capc", 1, {1.25: 0.3}, {"kind": "uniprocessor"})])
    lost = markdown(build_table(search, ["dapc", "gstc", "capc"], (1.25,)), with_structure(search), (1.25,),
                    CONDITIONS)
    assert "1 of 2 decentralized and 1 of 1 centralized keep up" in lost and "one processor per joint loses." in lost
