"""A centralized self-tuner (capc, alc) hosted on the SIMD array: its whole graph on the PEs, no identifier.

The DES schedule against hand computation (every op 1 us, every word 1 us on the bus, so a duration is a
count): each PE's busy time is its share of each split step plus the unsplittable steps it holds plus the
words it sends; every op of the graph is scheduled exactly once; the recursion (P(k-1), Theta(k-1)) is
waited for; the Timing has no lag and the DES's latency as its delay; and the refusals.
"""

from __future__ import annotations

import dataclasses

import pytest

from archsim.algorithms.alc_graph import alc_graph
from archsim.algorithms.capc_graph import capc_graph
from archsim.arch import build_plan, keep_up, load_config, schedule
from archsim.arch.array_law import output_tasks
from archsim.arch.array_self_tuner import self_tuner_on_array, self_tuners
from archsim.arch.interconnect import Link
from archsim.arch.processor import OpTimes
from archsim.cli import main
from archsim.des.plan import Plan, Stage
from archsim.des.result import ScheduleResult
from archsim.des.simulation import Simulation
from archsim.errors import ConfigError
from archsim.loop.algorithm import Algorithm
from archsim.workloads import ROOT as WORKLOADS

ONE = OpTimes(1.0, 1.0, 1.0)
LINK = Link(1.0, 1.0)
CAPC_FILE = str(WORKLOADS / "architectures" / "array_capc.toml")
ALC_FILE = str(WORKLOADS / "architectures" / "array_alc.toml")


def scheduled(g, k, samples=1, period_s=1e-2):
    resources, tasks = self_tuner_on_array(g, k, ONE, LINK)
    plan = Plan("t", period_s, resources, (Stage("control", tuple(tasks), skippable=False),),
                output_stage="control", output_tasks=output_tasks(g, k, whole=True))
    raw = Simulation(plan, samples, periodic=False).run()
    return ScheduleResult.from_raw(plan, raw, samples, "late", {}, "test"), tasks


def busy_us(res, sample=0) -> dict[tuple[str, str], float]:
    t = res.trace[res.trace["sample"] == sample]
    d = (t["finish_s"] - t["start_s"]) * 1e6
    return {key: round(float(v), 9) for key, v in d.groupby([t["resource"], t["activity"]]).sum().items()}


def test_alc_on_two_pes_by_hand():
    """alc, n = 2 (nz = 4n + 1 = 9 regressors, 9 x 9 P, its triangle 45), k = 2: no root, every split over
    both PEs in blocks (9 rows = 5 + 4, 2 outputs = 1 + 1, 45 triangle elements = 23 + 22), the unsplittable
    steps (s, M, elimination, back substitution) on the last PE."""
    g = alc_graph(2)
    st = {s.name: s for s in g.steps}
    res, _ = scheduled(g, 2)

    def ops(name, items=None):
        return (st[name].ops if items is None else st[name].part_ops(items)).total

    # pz: 9 mult + 8 add a row; gain: 1 div a row; theta: 36 an output; cov: 3 an element; predict: 14 an
    # output; rhs: 3 an output
    assert (ops("pz", 5), ops("pz", 4), ops("gain", 5), ops("theta", 1), ops("cov", 23), ops("cov", 22),
            ops("predict", 1), ops("rhs", 1)) == (85, 68, 5, 36, 69, 66, 14, 3)
    pe1 = 85 + 5 + 36 + 69 + 14 + 3
    pe2 = 68 + 4 + 36 + 66 + 14 + 3 + ops("denominator") + ops("gram") + ops("eliminate") + ops("solve")
    # PE 1 sends: its P z rows to the law PE (5), its gain rows to the CU (5), its Theta columns to the law
    # PE for M (18 words x 1/2 = 9), its b element (1), and its triangle of P to the CU for the next sample's
    # P z (81 words x 23/45 = 41).  PE 2: s to the CU (1), its gain rows (4), its triangle (81 x 22/45 = 39).
    # The CU broadcasts q (2), s (1), g (9) and P (81).
    assert busy_us(res) == {
        ("array.pe1", "compute"): pe1, ("array.pe1", "transfer"): 5 + 5 + 9 + 1 + 41,
        ("array.pe2", "compute"): pe2, ("array.pe2", "transfer"): 1 + 4 + 39,
        ("array.cu", "broadcast"): 2 + 1 + 9 + 81, ("array.bus", "broadcast"): 93.0,
        ("array.bus", "transfer"): 61 + 44,
    }
    assert pe1 + pe2 == g.total.total


@pytest.mark.parametrize("graph, k", [(alc_graph(2), 2), (capc_graph(2), 3), (capc_graph(3), 4),
                                      (capc_graph(6), 7), (alc_graph(6), 4)])
def test_every_op_of_the_graph_is_scheduled_once(graph, k):
    res, tasks = scheduled(graph, k)
    t = res.trace[(res.trace["sample"] == 0) & (res.trace["activity"] == "compute")]
    assert t["resource"].str.startswith("array.pe").all()
    d = ((t["finish_s"] - t["start_s"]) * 1e6).groupby(t["step"]).sum()
    for s in graph.steps:       # each step's parts add up to the step, once
        assert d[s.name] == pytest.approx(s.ops.total, abs=1e-6), s.name
    assert d.sum() == pytest.approx(graph.total.total, abs=1e-6)
    assert len(t) == sum(1 for x in tasks if x.activity == "compute")


def test_capc_root_pe_holds_the_nominal_torque_alone():
    """capc, n = 2, k = 3: the nominal torque (RNEA along the path, which nothing else feeds) on PE 1 with
    nothing else but sending u_n (2 words); the splits over PEs 2 and 3."""
    g = capc_graph(2)
    res, _ = scheduled(g, 3)
    b = busy_us(res)
    assert b[("array.pe1", "compute")] == g.step("nominal").ops.total
    assert b[("array.pe1", "transfer")] == 2
    t = res.trace[res.trace["resource"] == "array.pe1"]
    assert set(t["step"]) == {"nominal"} and t["start_s"].min() == 0.0
    st = {s.name: s for s in g.steps}
    pe2 = sum(st[name].part_ops(items).total for name, items in
              (("perturb", 2), ("pz", 3), ("gain", 3), ("theta", 2), ("cov", 11), ("qb", 2), ("adx", 2),
               ("rhs", 1), ("apply", 1)))
    assert b[("array.pe2", "compute")] == pe2
    assert b[("array.pe1", "compute")] + pe2 + b[("array.pe3", "compute")] == g.total.total


def test_the_recursion_waits_for_the_previous_sample():
    """With a period shorter than the work, sample 1's P z waits for sample 0's P broadcast and each Theta
    part for its own previous part (the unlagged RLS inside the controller)."""
    g = alc_graph(2)
    res, _ = scheduled(g, 2, samples=3, period_s=50e-6)
    t = res.trace.set_index(["sample", "task", "resource"])
    for k in (1, 2):
        p_out = t.loc[(k - 1, "cov.P.bcast", "array.cu"), "finish_s"]
        for pe in ("pe1", "pe2"):
            assert t.loc[(k, f"pz.{pe}", f"array.{pe}"), "start_s"] >= p_out
            assert t.loc[(k, f"theta.{pe}", f"array.{pe}"), "start_s"] >= \
                t.loc[(k - 1, f"theta.{pe}", f"array.{pe}"), "finish_s"]


@pytest.mark.parametrize("path, fewest", [(CAPC_FILE, 7), (ALC_FILE, 4)])
def test_shipped_file_is_the_fewest_pes_that_keep_up(path, fewest):
    cfg = load_config(path)
    assert cfg.opts["pes"] == fewest
    ok, res = keep_up(cfg)
    assert ok.keeps_up and max(res.latency_s) <= cfg.period_s
    # one PE fewer falls further behind every sample (the keep-up rule says so too, but judging an
    # overloaded schedule costs seconds; capc's 6 PEs have less than a period of work each: its recursion,
    # from one torque's regressor z(k) through the RLS and the LQ solve to the next torque, is longer than T)
    fewer = dataclasses.replace(cfg, opts={**cfg.opts, "pes": fewest - 1})
    lat = schedule(fewer, samples=12).latency_s
    assert lat[-1] > lat[-2] > lat[-3] > lat[-4] > cfg.period_s


def test_timing_has_no_lag_and_the_des_latency_as_delay():
    res = schedule(CAPC_FILE, samples=20)
    tim = res.timing()
    assert tim.lag_samples == 0 and tim.lag_per_sample in ((), (0,))
    assert tim.control_delay_s == max(res.latency_s) == res.to_dict()["latency_s"]
    assert res.scheduled == {"control": list(capc_graph(6).names)}
    assert res.plan.lag_stage is None and [st.name for st in res.plan.stages] == ["control"]


def test_self_tuners_hosted():
    assert self_tuners() == ["capc", "alc"]


@pytest.mark.parametrize("key, value", [("law_on", "cpu"), ("law_on", "pes-reserved"),
                                        ("controller_theta", "newest"), ("bank_split", "parameter")])
def test_refuses_a_setting_that_means_nothing_without_an_identifier(key, value):
    cfg = load_config(CAPC_FILE)
    bad = dataclasses.replace(cfg, opts={**cfg.opts, key: value})
    with pytest.raises(ConfigError) as exc:
        build_plan(bad)
    assert exc.value.key == key and exc.value.value == value
    assert "can host capc" in exc.value.allowed and "\n" not in str(exc.value)


@pytest.mark.parametrize("algorithm, why", [("pidc", "decentralized"), ("dapc", "decentralized"),
                                            ("ct", "fixed model"), ("pid", "fixed model")])
def test_refuses_a_controller_it_cannot_host(algorithm, why):
    cfg = load_config(CAPC_FILE).with_algorithm(Algorithm.parse(algorithm))
    with pytest.raises(ConfigError) as exc:
        build_plan(cfg)
    assert exc.value.key == "--algorithm" and "can host" in exc.value.allowed and why in exc.value.allowed
    assert "capc, alc" in exc.value.allowed


def test_actc_on_the_array_is_unchanged_by_the_self_tuner_path():
    cfg = load_config("array_shared_law_on_pes")
    names = {t.name for st in build_plan(cfg).stages for t in st.tasks}
    assert not any(name.endswith(".done") for name in names)
    assert not any(d.endswith(".done") for st in build_plan(cfg).stages for t in st.tasks for d, _ in t.waits)


def test_cli_schedule_exits_0(capsys):
    assert main(["schedule", CAPC_FILE]) == 0
    out = capsys.readouterr().out
    assert "keeps up          yes" in out and "lag N             0" in out


def test_cli_refusal_is_one_line(capsys):
    assert main(["schedule", "array_thesis", "--algorithm", "capc"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "law_on = 'cpu'" in err[0] and "'pes'" in err[0]
