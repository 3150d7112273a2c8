"""The periodic shortcut of the DES (archsim/des/periodic.py, docs/des.md) against the full simulation.

With jitter off, a simulation that stops once its complete state repeats and
extends its records by the period must give exactly what simulating every
sample gives: the same raw records (bit for bit), hence the same trace, jobs,
misses, latencies, lags, utilisation and Timing.  With jitter on it must not
take the shortcut.  And schedules are cached by content (archsim/des/cache.py).
"""

from __future__ import annotations

import dataclasses
import re
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from archsim.arch import build_plan, load_config
from archsim.des import cache as schedule_cache
from archsim.des.plan import Plan, Stage, Task
from archsim.des.simulation import Simulation
from archsim.des.periodic import PROBE_SAMPLES
from archsim.des.result import ScheduleResult
from test_arch_properties import FIXED, FROZEN, architecture

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(p.stem for p in (ROOT / "workloads" / "architectures").glob("*.toml"))
#: Shipped architectures whose schedule never repeats relative to the sample boundary: one CPU that falls further
#: behind every sample, at a constant rate (the drift shortcut, from K >= 2 x PROBE_SAMPLES on).
BACKLOG = {"uniprocessor"}


def both(cfg, plan, samples: int):
    """(full, shortcut) raw schedules and results of one plan."""
    out = []
    for periodic in (False, True):
        raw = Simulation(plan, samples, cfg.overrun, cfg.jitter_frac, cfg.seed, periodic=periodic).run()
        out.append((raw, ScheduleResult.from_raw(plan, raw, samples, cfg.overrun, {}, "test")))
    return out


def assert_same(full, short):
    (raw_a, res_a), (raw_b, res_b) = full, short
    for name in ("trace_cols", "latch_cols", "ready_cols", "job_cols"):
        a, b = getattr(raw_a, name), getattr(raw_b, name)
        assert list(a) == list(b)
        for col in a:
            assert a[col].dtype == b[col].dtype, (name, col)
            assert np.array_equal(a[col], b[col]), (name, col)
    assert raw_a.end_ticks == raw_b.end_ticks
    assert res_a.timing() == res_b.timing()
    assert res_a.misses == res_b.misses and res_a.deadline_met == res_b.deadline_met
    assert res_a.latency_s == res_b.latency_s or np.array_equal(res_a.latency_s, res_b.latency_s, equal_nan=True)
    assert res_a.lag == res_b.lag and res_a.id_lag == res_b.id_lag
    assert res_a.utilization == res_b.utilization and res_a.actions == res_b.actions
    pd.testing.assert_frame_equal(res_a.trace, res_b.trace)
    pd.testing.assert_frame_equal(res_a.jobs, res_b.jobs)
    da, db = res_a.to_dict(), res_b.to_dict()
    for volatile in ("events", "wall_s", "periodic"):
        da.pop(volatile, None)
        db.pop(volatile, None)
    assert da == db


@pytest.mark.parametrize("name", SHIPPED)
def test_shortcut_equals_full_simulation_on_shipped_architectures(name):
    cfg = load_config(name)
    assert cfg.jitter_frac == 0
    plan = build_plan(cfg)
    full, short = both(cfg, plan, 150)
    assert not full[0].periodic  # periodic=False simulates every sample
    assert_same(full, short)
    if name in BACKLOG:
        assert short[0].periodic.get("lock") == "drift"
    else:
        lock = short[0].periodic
        assert lock and lock["simulated_samples"] < 150 and short[0].n_events < full[0].n_events
        assert lock["locked_at"] == lock["from_sample"] + lock["period_samples"]


def test_shortcut_lengths_are_exact_for_any_horizon():
    """Around the lock: the horizon leaves room for 0, 1, 2 ... more periods."""
    cfg = load_config("dual_rate_identifier")
    plan = build_plan(cfg)
    for samples in range(12, 30):
        assert_same(*both(cfg, plan, samples))


def _no_jitter(text: str) -> str:
    return re.sub(r"(?m)^jitter_frac = .*$", "jitter_frac = 0", text)


_DIR = tempfile.mkdtemp(prefix="archsim-periodic-")


def _plan_of(text: str):
    path = Path(tempfile.mkstemp(suffix=".toml", dir=_DIR)[1])
    path.write_text(text)
    try:
        cfg = load_config(str(path))
        return cfg, build_plan(cfg)
    finally:
        path.unlink()


@pytest.mark.parametrize("kind", ["uniprocessor", "array", "pipeline", "dual-rate", "hierarchy"])
def test_shortcut_equals_full_simulation_on_generated_architectures(kind):
    seen = {"examples": 0, "locked": 0}

    @settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
    @given(architecture(kind))
    def prop(arch):
        cfg, plan = _plan_of(_no_jitter(arch[0]))
        full, short = both(cfg, plan, 40)
        assert_same(full, short)
        seen["examples"] += 1
        seen["locked"] += bool(short[0].periodic)

    prop()
    print(f"\n{kind}: {seen}")
    assert seen["examples"] >= 12 and seen["locked"] > 0


def test_no_shortcut_with_jitter(tmp_path):
    path = tmp_path / "jit.toml"
    path.write_text((ROOT / "workloads" / "architectures" / "array_thesis.toml").read_text()
                    + "\njitter_frac = 0.05\nseed = 3\n")
    cfg = load_config(str(path))
    plan = build_plan(cfg)
    raw = Simulation(plan, 30, cfg.overrun, cfg.jitter_frac, cfg.seed).run()
    assert not raw.periodic
    # every sample simulated: as many events as with the shortcut switched off, and every job ran
    off = Simulation(plan, 30, cfg.overrun, cfg.jitter_frac, cfg.seed, periodic=False).run()
    assert raw.n_events == off.n_events
    assert sorted(set(raw.job_cols["sample"].tolist())) == list(range(30))
    # the same plan without jitter does take it
    assert Simulation(plan, 30, cfg.overrun, 0.0, cfg.seed).run().periodic


# -- the cache ------------------------------------------------------------------------------------

def test_cache_returns_equal_schedules_and_is_keyed_by_content(tmp_path, monkeypatch):
    monkeypatch.setenv("ARCHSIM_CACHE", str(tmp_path))
    schedule_cache.clear_memo()
    cfg = load_config("array_thesis")
    plan = build_plan(cfg)
    fresh = Simulation(plan, 50, cfg.overrun, cfg.jitter_frac, cfg.seed).run()
    first = schedule_cache.simulate_cached(plan, 50, cfg.overrun, cfg.jitter_frac, cfg.seed)
    files = list((tmp_path / "schedules").glob("*.pkl"))
    assert len(files) == 1
    assert schedule_cache.simulate_cached(plan, 50, cfg.overrun, cfg.jitter_frac, cfg.seed) is first  # memo
    schedule_cache.clear_memo()
    from_disk = schedule_cache.simulate_cached(plan, 50, cfg.overrun, cfg.jitter_frac, cfg.seed)
    assert from_disk is not first
    for raw in (first, from_disk):
        assert_same((fresh, ScheduleResult.from_raw(plan, fresh, 50, cfg.overrun, {}, "")),
                    (raw, ScheduleResult.from_raw(plan, raw, 50, cfg.overrun, {}, "")))
    # the same content under another name and path: a hit
    again = build_plan(load_config(str(ROOT / "workloads" / "architectures" / "array_thesis.toml")))
    key = schedule_cache.schedule_key(plan, 50, cfg.overrun, cfg.jitter_frac, cfg.seed)
    assert schedule_cache.schedule_key(again, 50, cfg.overrun, cfg.jitter_frac, cfg.seed) == key
    # a changed config, or other settings: a miss, and a schedule of its own
    changed = tmp_path / "array5.toml"
    text = (ROOT / "workloads" / "architectures" / "array_thesis.toml").read_text()
    changed.write_text(re.sub(r"(?m)^pes = \d+", "pes = 5", text))
    cfg5 = load_config(str(changed))
    plan5 = build_plan(cfg5)
    assert schedule_cache.schedule_key(plan5, 50, cfg5.overrun, cfg5.jitter_frac, cfg5.seed) != key
    assert schedule_cache.schedule_key(plan, 51, cfg.overrun, cfg.jitter_frac, cfg.seed) != key
    assert schedule_cache.schedule_key(plan, 50, "skip", cfg.jitter_frac, cfg.seed) != key
    five = schedule_cache.simulate_cached(plan5, 50, cfg5.overrun, cfg5.jitter_frac, cfg5.seed)
    assert len(list((tmp_path / "schedules").glob("*.pkl"))) == 2
    assert not np.array_equal(five.trace_cols["resource"], first.trace_cols["resource"])
    schedule_cache.clear_memo()


def test_cache_off_and_a_broken_file(tmp_path, monkeypatch):
    cfg = load_config("pipeline_thesis")
    plan = build_plan(cfg)
    monkeypatch.setenv("ARCHSIM_CACHE", "off")
    schedule_cache.clear_memo()
    assert schedule_cache.cache_dir() is None
    schedule_cache.simulate_cached(plan, 20)
    monkeypatch.setenv("ARCHSIM_CACHE", str(tmp_path))
    schedule_cache.clear_memo()
    key = schedule_cache.schedule_key(plan, 20, "late", 0.0, 0)
    (tmp_path / "schedules").mkdir()
    (tmp_path / "schedules" / f"{key}.pkl").write_bytes(b"not a pickle")
    raw = schedule_cache.simulate_cached(plan, 20)  # scheduled again, and the file rewritten
    assert raw.trace_cols["sample"].max() == 19
    schedule_cache.clear_memo()
    assert schedule_cache.simulate_cached(plan, 20).end_ticks == raw.end_ticks
    schedule_cache.clear_memo()


def test_sweep_schedules_each_architecture_once(tmp_path, monkeypatch):
    """The jobs of a sweep over speeds resolve their architecture through the cache: one DES run of each schedule."""
    from archsim.runner import jobs

    monkeypatch.setenv("ARCHSIM_CACHE", str(tmp_path))
    schedule_cache.clear_memo()
    jobs._resolve_arch.cache_clear()
    calls = []
    real = schedule_cache.Simulation.run

    def counting(self):
        calls.append(self.plan.name)
        return real(self)

    monkeypatch.setattr(schedule_cache.Simulation, "run", counting)
    spec = jobs.ArchSpec("pipeline_thesis")
    jobs.resolve_arch(spec)
    jobs._resolve_arch.cache_clear()  # a new process would start here: the disk cache answers
    schedule_cache.clear_memo()
    jobs.resolve_arch(spec)
    # the schedule of its samples and the keep-up rule's (archsim.des.keepup): each simulated once
    assert calls == ["pipeline.2modules.latched"] * 2
    jobs._resolve_arch.cache_clear()
    schedule_cache.clear_memo()


# -- saturated schedules: the drift shortcut (archsim/des/periodic.py, DriftDetector) ------------

def one_cpu(work_us: float, period_s: float = 0.016, tasks: int = 1) -> Plan:
    """One CPU, one stage of ``tasks`` tasks in a chain (``work_us`` in all); each job waits for the previous one."""
    ts = tuple(Task(f"t{i}", ("cpu",), work_us / tasks, after=(f"t{i - 1}",) if i else (),
                    waits=(("x", -1),) if i == 0 else (), provides=("x",) if i == tasks - 1 else ())
               for i in range(tasks))
    return Plan("one", period_s, {"cpu": "cpu"}, (Stage("s", ts, skippable=False),), output_stage="s",
                output_tasks=(ts[-1].name,))


def both_plan(plan: Plan, samples: int, overrun: str = "late", jitter_frac: float = 0.0):
    out = []
    for periodic in (False, True):
        raw = Simulation(plan, samples, overrun, jitter_frac, 0, periodic=periodic).run()
        out.append((raw, ScheduleResult.from_raw(plan, raw, samples, overrun, {}, "test")))
    return out


@pytest.mark.parametrize("samples", [200, 777])
@pytest.mark.parametrize("tasks", [1, 3])
def test_drift_on_one_overloaded_cpu_matches_the_hand_computed_latency(samples, tasks):
    """Work W = 25 ms every T = 16 ms on one CPU under ``late``: job k starts when k - 1 is done, so its
    torque is out at (k + 1) W and its latency is (k + 1) W - k T (ticks: W = 25e9, T = 16e9)."""
    plan = one_cpu(25000.0, tasks=tasks)
    full, short = both_plan(plan, samples)
    assert_same(full, short)
    lock = short[0].periodic
    assert lock["lock"] == "drift" and lock["period_samples"] == 1
    W, T = 25 * 10**9, 16 * 10**9
    if tasks == 1:
        assert lock["shift_ticks"] == W
    assert lock["simulated_samples"] + lock["copies"] == samples
    k = np.arange(samples, dtype=np.int64)
    chain = tasks * int(round(25000.0 / tasks * 10**6))  # the chain of rounded task durations, in ticks
    expected = ((k + 1) * chain - k * T) / 1e12
    assert np.array_equal(np.asarray(short[1].latency_s), expected)
    # every job is running when its successor is ready (the last: one period after its own ready time)
    assert short[1].misses == samples
    assert short[0].n_events < full[0].n_events


def two_stages(cpus: int) -> Plan:
    """An identifier (waits for its own Theta(k-1)) and a controller (waits for Theta(k), and on two CPUs its
    identifier waits for the controller's u(k-1)): 17 + 9 ms of work every 16 ms, one front."""
    ident_cpu, ctl_cpu = ("cpu", "cpu") if cpus == 1 else ("cpu1", "cpu2")
    waits = (("theta", -1),) if cpus == 1 else (("theta", -1), ("u", -1))
    ident = Stage("identifier", (Task("update", (ident_cpu,), 12000.0, waits=waits),
                                 Task("theta", (ident_cpu,), 5000.0, after=("update",), provides=("theta",))))
    ctl = Stage("control", (Task("law", (ctl_cpu,), 6000.0, waits=(("theta", 0),)),
                            Task("out", (ctl_cpu,), 3000.0, after=("law",), provides=("u",))), skippable=False)
    resources = {"cpu": "cpu"} if cpus == 1 else {"cpu1": "cpu", "cpu2": "cpu"}
    return Plan(f"two.{cpus}", 0.016, resources, (ident, ctl), output_stage="control", output_tasks=("out",))


@pytest.mark.parametrize("samples", [200, 777])
@pytest.mark.parametrize("cpus", [1, 2])
def test_drift_on_two_overloaded_stages(cpus, samples):
    full, short = both_plan(two_stages(cpus), samples)
    assert_same(full, short)
    lock = short[0].periodic
    assert lock["lock"] == "drift" and lock["shift_ticks"] > lock["period_samples"] * 16 * 10**9
    assert short[0].n_events < full[0].n_events


def test_drift_cost_does_not_grow_with_the_samples():
    """Only the probe is simulated: the same events for 200 and 5000 samples (``events`` counts them)."""
    plan = one_cpu(25000.0)
    a = Simulation(plan, 200, "late").run()
    b = Simulation(plan, 5000, "late").run()
    assert a.periodic["lock"] == b.periodic["lock"] == "drift"
    assert a.n_events == b.n_events == b.periodic["events"]
    assert len(b.job_cols["sample"]) == 5000 and b.job_cols["finish_s"][-1] == 5000 * 25 * 10**9
    full = Simulation(plan, 5000, "late", periodic=False).run()
    assert b.n_events * 10 < full.n_events
    for name in ("trace_cols", "latch_cols", "ready_cols", "job_cols"):
        for col in getattr(full, name):
            assert np.array_equal(getattr(full, name)[col], getattr(b, name)[col]), (name, col)


def test_no_drift_with_jitter_or_skip():
    plan = one_cpu(25000.0)
    raw = Simulation(plan, 300, "late", 0.05, 7).run()
    assert not raw.periodic
    assert raw.n_events == Simulation(plan, 300, "late", 0.05, 7, periodic=False).run().n_events
    assert Simulation(plan, 300, "late").run().periodic  # the same plan without jitter takes it
    full, short = both_plan(plan, 300, "skip")
    assert_same(full, short)
    assert short[0].periodic.get("lock") != "drift"


@pytest.mark.parametrize("samples", [50, 200, 777, pytest.param(5000, marks=pytest.mark.slow)])
def test_uniprocessor_backlog_equals_full_simulation(samples):
    """One CPU, 68.7 ms of work a 16 ms sample under late: it falls behind with one processing front
    (a freed CPU goes to the highest-priority task ready at that instant, the program's next one, not
    to a newer sample's servo queued before it), so from 2 x PROBE_SAMPLES samples on the drift shortcut
    is taken (its short probe locks)."""
    cfg = load_config("uniprocessor")
    plan = build_plan(cfg)
    full, short = both(cfg, plan, samples)
    assert_same(full, short)
    assert (short[0].periodic.get("lock") == "drift") == (samples >= 2 * PROBE_SAMPLES)


def _overloaded(plan: Plan, factor: float) -> Plan:
    """The plan with its period cut to its busiest resource's work per sample over ``factor``."""
    busy: dict[str, float] = {}
    for st in plan.stages:
        for t in st.tasks:
            for r in t.resources:
                busy[r] = busy.get(r, 0.0) + t.duration_us / st.every
    return dataclasses.replace(plan, period_s=max(busy.values()) * 1e-6 / factor)


@pytest.mark.parametrize("group", ["every kind", "uniprocessor without identifier"])
def test_drift_equals_full_simulation_on_generated_overloaded_architectures(group):
    """The generators of tests/test_arch_properties.py, ``late``, no jitter, the period cut below the work."""
    seen = {"examples": 0, "drift": 0}
    kinds = st.sampled_from(["uniprocessor", "array", "pipeline", "dual-rate", "hierarchy"]).flatmap(architecture) \
        if group == "every kind" else architecture("uniprocessor", algorithms=(*FIXED, FROZEN))

    @settings(max_examples=20 if group == "every kind" else 12, deadline=None, derandomize=True,
              phases=[Phase.generate], suppress_health_check=[HealthCheck.too_slow])
    @given(kinds, st.floats(1.05, 6.0), st.sampled_from([2 * PROBE_SAMPLES, 250, 333]))
    def prop(arch, factor, samples):
        text = re.sub(r'(?m)^overrun = .*$', 'overrun = "late"', _no_jitter(arch[0]))
        cfg, plan = _plan_of(text)
        plan = _overloaded(plan, factor)
        full, short = both_plan(plan, samples)
        assert_same(full, short)
        seen["examples"] += 1
        seen["drift"] += short[0].periodic.get("lock") == "drift"

    prop()
    print(f"\noverloaded, {group}: {seen}")
    assert seen["examples"] >= 8
    if group != "every kind":  # a controller alone (its one stage, one CPU): one front
        assert seen["drift"] > 0
