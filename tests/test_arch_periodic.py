"""The periodic shortcut of the DES (archsim/arch/periodic.py, docs/des.md) against the full simulation.

With jitter off, a simulation that stops once its complete state repeats and
extends its records by the period must give exactly what simulating every
sample gives: the same raw records (bit for bit), hence the same trace, jobs,
misses, latencies, lags, utilisation and Timing.  With jitter on it must not
take the shortcut.  And schedules are cached by content (archsim/arch/cache.py).
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings

from archsim.arch import build_plan, load_config
from archsim.arch import cache as schedule_cache
from archsim.arch.des import Simulation
from archsim.arch.result import ScheduleResult
from test_arch_properties import architecture

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(p.stem for p in (ROOT / "workloads" / "architectures").glob("*.toml"))
#: Shipped architectures whose schedule never repeats: one CPU that falls further behind every sample.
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
        assert not short[0].periodic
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
    monkeypatch.setenv("ARCHSIM_SCHEDULE_CACHE", str(tmp_path / "cache"))
    schedule_cache.clear_memo()
    cfg = load_config("array_thesis")
    plan = build_plan(cfg)
    fresh = Simulation(plan, 50, cfg.overrun, cfg.jitter_frac, cfg.seed).run()
    first = schedule_cache.simulate_cached(plan, 50, cfg.overrun, cfg.jitter_frac, cfg.seed)
    files = list((tmp_path / "cache").glob("*.pkl"))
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
    assert len(list((tmp_path / "cache").glob("*.pkl"))) == 2
    assert not np.array_equal(five.trace_cols["resource"], first.trace_cols["resource"])
    schedule_cache.clear_memo()


def test_cache_off_and_a_broken_file(tmp_path, monkeypatch):
    cfg = load_config("pipeline_thesis")
    plan = build_plan(cfg)
    monkeypatch.setenv("ARCHSIM_SCHEDULE_CACHE", "off")
    schedule_cache.clear_memo()
    assert schedule_cache.cache_dir() is None
    schedule_cache.simulate_cached(plan, 20)
    monkeypatch.setenv("ARCHSIM_SCHEDULE_CACHE", str(tmp_path))
    schedule_cache.clear_memo()
    key = schedule_cache.schedule_key(plan, 20, "late", 0.0, 0)
    (tmp_path / f"{key}.pkl").write_bytes(b"not a pickle")
    raw = schedule_cache.simulate_cached(plan, 20)  # scheduled again, and the file rewritten
    assert raw.trace_cols["sample"].max() == 19
    schedule_cache.clear_memo()
    assert schedule_cache.simulate_cached(plan, 20).end_ticks == raw.end_ticks
    schedule_cache.clear_memo()


def test_sweep_schedules_each_architecture_once(tmp_path, monkeypatch):
    """The jobs of a sweep over speeds resolve their architecture through the cache: one DES run."""
    from archsim.experiments import jobs

    monkeypatch.setenv("ARCHSIM_SCHEDULE_CACHE", str(tmp_path))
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
    assert calls == ["pipeline.2modules.latched"]
    jobs._resolve_arch.cache_clear()
    schedule_cache.clear_memo()
