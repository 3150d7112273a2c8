"""The DES against hand computation: whole (task, resource, start, finish) traces of small cases.

Op times are 1 us per multiplication, 2 per addition, 4 per division, so each
duration below can be checked from the n = 1 task graphs (p = 4, triangle 10).  A file
naming no algorithm schedules actc with the thesis's RLS (literal): rls_graph(1) and
actc_graph(1), the law as actc_step computes it (Gaussian elimination of [A' | rhs]).
"""

from __future__ import annotations

import numpy as np
import pytest

from archsim.arch import schedule
from archsim.des.plan import Plan, Stage, Task
from archsim.des.simulation import Simulation

HEAD = """joints = 1
period_s = 0.0002
t_mul_us = 1.0
t_add_us = 2.0
t_div_us = 4.0
"""


def write(tmp_path, name, body):
    path = tmp_path / f"{name}.toml"
    path.write_text(HEAD + body)
    return str(path)


def trace_us(res, sample=0):
    tr = res.trace[res.trace["sample"] == sample]
    return sorted((r.task, r.resource, round(r.start_s * 1e6, 6), round(r.finish_s * 1e6, 6)) for r in tr.itertuples())


def test_simulation_tiny_plan_full_trace():
    # a1 (10 us) on cpu1, then a1 sends x over the bus (5 us); b1 on cpu2 waits for x (20 us);
    # c1 on cpu2 is ready at once (3 us) and goes first.  Period 100 us, 2 samples.
    plan = Plan("tiny", 1e-4, {"cpu1": "cpu", "cpu2": "cpu", "bus": "bus"}, (
        Stage("A", (Task("a1", ("cpu1",), 10.0), Task("a2", ("cpu1", "bus"), 5.0, activity="transfer", after=("a1",),
                                                      provides=("x",)))),
        Stage("B", (Task("c1", ("cpu2",), 3.0), Task("b1", ("cpu2",), 20.0, waits=(("x", 0),))), skippable=False),
    ), output_stage="B", output_tasks=("b1",))
    raw = Simulation(plan, 2).run()
    got = sorted((r["sample"], r["task"], r["resource"], round(r["start_s"] * 1e6, 6), round(r["finish_s"] * 1e6, 6))
                 for r in raw.trace)
    want = []
    for k in (0, 1):
        t0 = 100.0 * k
        want += [(k, "a1", "cpu1", t0, t0 + 10), (k, "a2", "cpu1", t0 + 10, t0 + 15), (k, "a2", "bus", t0 + 10, t0 + 15),
                 (k, "c1", "cpu2", t0, t0 + 3), (k, "b1", "cpu2", t0 + 15, t0 + 35)]
    assert got == sorted(want)
    assert raw.ready["x"] == pytest.approx({0: 15e-6, 1: 115e-6})


def test_a_freed_processor_goes_to_the_highest_priority_task_ready_at_that_instant():
    # One CPU, T = 4 ms, overloaded.  Stage "id": i0 (6 ms) then i1 (6 ms); stage "ctrl": c (1 ms),
    # waiting for nothing.  Priority (sample, stage, program order): i1 of sample 0 is (0, 0, 1), c of
    # sample 0 is (0, 1, 0).  When i0 ends at 6 ms, i1 becomes ready at that instant and c has been
    # queued since 0: i1 goes first (a non-preemptive priority scheduler choosing among the tasks
    # ready when the CPU is free).  Handing the CPU over before i1 could ask for it gave it to c.
    plan = Plan("prio", 0.004, {"cpu": "cpu"}, (
        Stage("id", (Task("i0", ("cpu",), 6000.0), Task("i1", ("cpu",), 6000.0, after=("i0",)))),
        Stage("ctrl", (Task("c", ("cpu",), 1000.0),), skippable=False),
    ), output_stage="ctrl", output_tasks=("c",))
    raw = Simulation(plan, 2, "late").run()
    got = sorted((round(r["start_s"] * 1e3, 9), r["sample"], r["task"]) for r in raw.trace)
    # i0 s0 0-6, i1 s0 6-12, c s0 12-13, i0 s1 13-19 (released at 4), i1 s1 19-25, c s1 25-26.
    assert got == [(0.0, 0, "i0"), (6.0, 0, "i1"), (12.0, 0, "c"), (13.0, 1, "i0"), (19.0, 1, "i1"), (25.0, 1, "c")]


def test_uniprocessor_separate_trace(tmp_path):
    cfg = write(tmp_path, "u", 'arch = "uniprocessor"\ncontrol_cpu = "separate"\nbus_word_us = 2.0\n')
    res = schedule(cfg, 2)
    # identifier (n = 1, p = 4): step1 4m+4a = 12; step2 16m+12a = 40; step3 4m+4a = 12; step4 4d = 16;
    # step5 4m = 4; step6 4a = 8; Theta to control: n(n+1+m) = 3 words * 2 us = 6; 7i 10m = 10;
    # 7ii 10a = 20; 7iii 10d = 40.
    # control (actc_graph, n = 1, m = n(n+1)/2 = 1): servo 3m+4a = 11; yc 1m = 1; bias (waits for Theta(k))
    # 1m+1a = 3; rhs 1a = 2; eliminate (n = 1: no row below the pivot, 0m+0a; 1 div, the singularity
    # test) = 4; apply (back substitution: n(n-1)/2 = 0 mult-adds, n = 1 div) = 4.
    want = [("step1", "identifier.cpu", 0, 12), ("step2", "identifier.cpu", 12, 52), ("step3", "identifier.cpu", 52, 64),
            ("step4", "identifier.cpu", 64, 80), ("step5", "identifier.cpu", 80, 84), ("step6", "identifier.cpu", 84, 92),
            ("theta.send", "identifier.cpu", 92, 98), ("theta.send", "bus", 92, 98),
            ("step7i", "identifier.cpu", 98, 108), ("step7ii", "identifier.cpu", 108, 128),
            ("step7iii", "identifier.cpu", 128, 168),
            ("servo", "control.cpu", 0, 11), ("yc", "control.cpu", 11, 12), ("bias", "control.cpu", 98, 101),
            ("rhs", "control.cpu", 101, 103), ("eliminate", "control.cpu", 103, 107),
            ("apply", "control.cpu", 107, 111)]
    assert trace_us(res, 0) == sorted((a, b, float(c), float(d)) for a, b, c, d in want)
    assert trace_us(res, 1) == sorted((a, b, c + 200.0, d + 200.0) for a, b, c, d in want)
    tim = res.timing()
    # Theta(k) at 98 us, then bias + rhs + eliminate + apply = 3 + 2 + 4 + 4 = 13 us
    assert tim.lag_samples == 0 and tim.control_delay_s == pytest.approx(111e-6)
    assert res.deadline_met


def test_uniprocessor_shared_is_the_sum_of_all_work(tmp_path):
    cfg = write(tmp_path, "s", 'arch = "uniprocessor"\ncontrol_cpu = "shared"\n')
    res = schedule(cfg, 2)
    # one CPU never idle within a sample: identifier 12 + 40 + 12 + 16 + 4 + 8 + 10 + 20 + 40 = 162 us,
    # control 11 + 1 + 3 + 2 + 4 + 4 = 25 us (trace above)
    assert res.latency_s == pytest.approx([187e-6, 187e-6])
    assert res.utilization["cpu"] == pytest.approx(2 * 187 / 400)


def test_array_two_pes_trace(tmp_path):
    cfg = write(tmp_path, "a", 'arch = "array"\npes = 2\nbus_word_us = 1.0\nbroadcast_word_us = 1.0\n')
    res = schedule(cfg, 1)
    # p = 4 rows over 2 PEs: 2, 2; n = 1 output: PE1 only; triangle (10) shared 5, 5, 2 mirror words each.
    want = [
        ("psi.bcast", "array.cu", 0, 4), ("psi.bcast", "array.bus", 0, 4),                 # 4 words
        ("step1.pe1", "array.pe1", 4, 16),                                                 # 4m + 4a
        ("step2.pe1", "array.pe1", 16, 36), ("step2.pe2", "array.pe2", 4, 24),             # 2 rows: 8m + 6a
        ("step3.pe1", "array.pe1", 36, 40), ("step3.pe2", "array.pe2", 24, 28),            # 2m + 1a
        ("temp.ret.pe2", "array.pe2", 28, 29), ("temp.ret.pe2", "array.bus", 28, 29),
        ("temp.ret.pe1", "array.pe1", 40, 41), ("temp.ret.pe1", "array.bus", 40, 41),
        ("step3.cu", "array.cu", 41, 45),                                                  # 1 combine + lambda
        ("temp.bcast", "array.cu", 45, 47), ("temp.bcast", "array.bus", 45, 47),           # TEMP, lambda
        ("step4.pe1", "array.pe1", 47, 55), ("step4.pe2", "array.pe2", 47, 55),            # 2 div
        ("L.ret.pe1", "array.pe1", 55, 57), ("L.ret.pe1", "array.bus", 55, 57),            # bus: PE1 first
        ("L.ret.pe2", "array.pe2", 57, 59), ("L.ret.pe2", "array.bus", 57, 59),
        ("L.bcast", "array.cu", 59, 63), ("L.bcast", "array.bus", 59, 63),
        ("step5.pe1", "array.pe1", 63, 67), ("step6.pe1", "array.pe1", 67, 75),            # 4m; 4a
        ("theta.send.pe1", "array.pe1", 75, 78), ("theta.send.pe1", "array.bus", 75, 78),  # 3 words
        ("step7i.pe1", "array.pe1", 78, 83), ("step7ii.pe1", "array.pe1", 83, 93),         # 5m; 5a
        ("step7iii.pe1", "array.pe1", 93, 113),                                            # 5d
        ("step7i.pe2", "array.pe2", 63, 68), ("step7ii.pe2", "array.pe2", 68, 78), ("step7iii.pe2", "array.pe2", 78, 98),
        ("P.mirror.pe2", "array.pe2", 98, 100), ("P.mirror.pe2", "array.bus", 98, 100),
        ("P.mirror.pe1", "array.pe1", 113, 115), ("P.mirror.pe1", "array.bus", 113, 115),
        # actc_graph(1) as on the uniprocessor; bias waits for Theta(k) from PE1 (78 us)
        ("servo", "control.cpu", 0, 11), ("yc", "control.cpu", 11, 12), ("bias", "control.cpu", 78, 81),
        ("rhs", "control.cpu", 81, 83), ("eliminate", "control.cpu", 83, 87), ("apply", "control.cpu", 87, 91),
    ]
    assert trace_us(res) == sorted((a, b, float(c), float(d)) for a, b, c, d in want)
    assert res.stage_latency_s("identifier") == pytest.approx(115e-6)
    assert res.timing().control_delay_s == pytest.approx(91e-6)


def test_bus_cost_adds_exactly_the_theta_words(tmp_path):
    base = 'arch = "uniprocessor"\ncontrol_cpu = "separate"\nrobot = "puma600"\nunit_us = 25.0\n'
    path0 = tmp_path / "b0.toml"
    path0.write_text(base + "bus_word_us = 0.0\n")
    path2 = tmp_path / "b2.toml"
    path2.write_text(base + "bus_word_us = 2.0\n")
    d0 = schedule(str(path0), 1).timing().control_delay_s
    d2 = schedule(str(path2), 1).timing().control_delay_s
    # Theta rows the controller reads: n (n + 1 + n(n+1)/2) = 6 * 28 = 168 words at 2 us
    assert d2 - d0 == pytest.approx(168 * 2e-6)


def test_jitter_stretches_by_the_drawn_amounts(tmp_path):
    body = 'arch = "uniprocessor"\ncontrol_cpu = "shared"\n'
    nominal = schedule(write(tmp_path, "j0", body), 1)
    res = schedule(write(tmp_path, "j1", body + "jitter_frac = 0.1\nseed = 7\n"), 1)
    # one CPU, never idle: latency = sum_i d_i (1 + 0.1 u_i), u_i drawn in order of task start,
    # each stretched duration on the clock's picosecond ticks (docs/des.md)
    order = nominal.trace.sort_values("start_s")
    d = np.round((order.finish_s - order.start_s).to_numpy() * 1e12)
    u = np.random.default_rng(7).random(len(d))
    assert res.latency_s[0] == float(np.sum(np.round(d * (1 + 0.1 * u)))) / 1e12
    assert nominal.latency_s[0] < res.latency_s[0] <= nominal.latency_s[0] * 1.1
    again = schedule(write(tmp_path, "j2", body + "jitter_frac = 0.1\nseed = 7\n"), 1)
    assert again.latency_s == res.latency_s  # seeded


def test_overrun_skip_shows_as_lag(tmp_path):
    # identifier 168 us > period 100 us: under "skip" every other update is dropped; the controller,
    # which latches the newest Theta at its start, sees Theta(0) at k = 1 and 2, Theta(2) at k = 3, 4, ...
    body = 'arch = "uniprocessor"\ncontrol_cpu = "separate"\ncontroller_theta = "newest"\nbus_word_us = 2.0\n'
    path = tmp_path / "skip.toml"
    path.write_text(HEAD.replace("0.0002", "0.0001") + body + 'overrun = "skip"\n')
    res = schedule(str(path), 10)
    assert res.lag == [1, 1, 2, 1, 2, 1, 2, 1, 2, 1]
    skipped = res.jobs[(res.jobs.stage == "identifier") & res.jobs.skipped]["sample"].tolist()
    assert skipped == [1, 3, 5, 7, 9]
    tim = res.timing()
    assert tim.lag_samples == 2 and tim.lag_per_sample == (2, 1)
    assert tim.lag_at(4) == 2 and tim.lag_at(5) == 1
    assert not res.deadline_met
    assert {a["action"] for a in res.actions} == {"skipped"}
    # under "late" the identifier falls behind and the lag keeps growing
    late = tmp_path / "late.toml"
    late.write_text(HEAD.replace("0.0002", "0.0001") + body + 'overrun = "late"\n')
    res_late = schedule(str(late), 20)
    assert res_late.lag[-1] > res_late.lag[10] > 2
    assert any(a["action"] == "started late" for a in res_late.actions)
