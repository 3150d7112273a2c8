"""The SIMD array of Sect. 5.3.1 against the thesis's claims (T7)."""

from __future__ import annotations

import dataclasses

import pytest

from archsim.arch import build_plan, load_config, run_plan, schedule
from archsim.arch.partition import block_split, triangle_assignment


def array(k: int, unit_us: float = 25.0, bus_word_us: float | None = None, **opts):
    cfg = load_config("array_thesis").with_unit(unit_us)
    cfg = dataclasses.replace(cfg, opts={**cfg.opts, "pes": k, **opts})
    if bus_word_us is not None:
        cfg = dataclasses.replace(cfg, link=dataclasses.replace(cfg.link, bus_word_us=bus_word_us,
                                                                broadcast_word_us=bus_word_us))
    return cfg


def id_latency_ms(cfg) -> float:
    return run_plan(build_plan(cfg), cfg, 1).stage_latency_s("identifier") * 1e3


def test_partition_as_the_thesis():
    assert block_split(34, 6) == [6, 6, 6, 6, 6, 4]        # "6 elements each except PE_6 which computes 4"
    load, sent = triangle_assignment(block_split(34, 6))
    assert sum(load) == 595 and max(load) - min(load) <= 1  # "approximately 100 elements of P_i"
    assert sum(sent) == 595 - (5 * 21 + 10)                 # every off-diagonal-block element crosses once


def test_six_pes_fit_16ms_at_25us_and_miss_at_40us():
    ok = schedule(array(6, 25.0), 20)
    assert ok.deadline_met and ok.misses == 0
    assert ok.stage_latency_s("identifier") < 0.016
    assert ok.processors == [f"array.pe{i}" for i in range(1, 7)] + ["control.cpu"]   # 6 PEs + 1 control
    at30 = schedule(array(6, 30.0), 20)
    assert at30.deadline_met                                 # thesis: 25 to 30 us
    bad = schedule(array(6, 40.0), 20)
    assert not bad.deadline_met and bad.misses > 0
    assert id_latency_ms(array(6, 40.0)) > 16.0


def test_fresh_controller_waits_for_theta_k():
    res = schedule(array(6), 10)
    tim = res.timing()
    theta_ready = res.trace[res.trace.task.str.startswith("theta.send")].groupby("sample").finish_s.max()
    bias_start = res.trace[res.trace.task == "bias"].groupby("sample").start_s.min()
    assert (bias_start >= theta_ready - 1e-12).all()
    assert tim.lag_samples == 0
    assert tim.control_delay_s > res.stage_latency_s("identifier")


def test_newest_controller_uses_previous_theta():
    res = schedule(array(6, controller_theta="newest"), 10)
    tim = res.timing()
    assert tim.lag_samples == 1 and res.lag[1:] == [1] * 9
    # the control law alone, actc_graph(6) (m = 21): servo 18m+24a, yc 21m, bias 126m+126a, rhs 6a,
    # eliminate (5*6 + 4*5 + 3*4 + 2*3 + 1*2 = 70 mult-adds, 15 + 1 div) 70m+70a+16d,
    # apply (15 mult-adds, 6 div) 15m+15a+6d: (250 + 241 + 22) ops at 12.5 us = 6.4125 ms
    assert tim.control_delay_s == pytest.approx((250 + 241 + 22) * 12.5e-6)


def test_sweep_over_k():
    lat = {k: id_latency_ms(array(k)) for k in range(1, 13)}
    # latency falls with every PE up to 9 (more rows per PE than 4 until then) ...
    assert all(lat[k + 1] < lat[k] for k in range(1, 9))
    # ... then only where ceil(34 / k) drops (k = 12, 17, 34): k = 10, 11 gain < 0.5 ms each
    assert lat[9] - lat[11] < 0.5 and lat[11] - lat[12] > 0.5
    # fewest PEs for the identifier to fit 16 ms: 5 at 25 us, 6 at 30 us; the thesis: "about 5 to 8"
    fit25 = min(k for k in lat if lat[k] < 16.0)
    fit30 = min(k for k in range(1, 13) if id_latency_ms(array(k, 30.0)) < 16.0)
    assert (fit25, fit30) == (5, 6)
    assert 5 <= fit25 <= fit30 <= 8
    # with slow transfers (10 us a word), adding PEs stops paying: latency rises from 9 to 11 PEs
    slow = {k: id_latency_ms(array(k, bus_word_us=10.0)) for k in (9, 10, 11)}
    assert slow[9] < slow[10] < slow[11]


def test_transfers_grow_with_k():
    words = []
    for k in (2, 6, 12):
        res = run_plan(build_plan(array(k)), array(k), 1)
        bus = res.trace[res.trace.resource == "array.bus"]
        words.append(float((bus.finish_s - bus.start_s).sum()))
    assert words[0] < words[1] < words[2]
