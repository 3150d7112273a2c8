"""A sweep's jobs made as variants of one job (archsim.experiments.sweep.JobVariants) are the jobs made point by point.

The oracle is the path every sweep took before: for each grid point, the
point's LoopConfig and ArchSpec, then ``make_job`` (its key being
``key_of({**loop.to_dict(), **input_files(loop)}, arch, code)``).  The same
key for the same run is what lets a store written before find its rows.
"""

import gc
from dataclasses import replace

import pytest

import archsim.runner.jobs as jobs_module
from archsim.errors import ConfigError
from archsim.runner.codehash import code_files, code_sha256
from archsim.runner.jobs import ArchSpec, input_files, make_job, resolve_arch
from archsim.runner.store import key_of
from archsim.experiments.sweep import ARCH_PARAMS, parse_grid, points, sweep_jobs
from archsim.loop.config import LoopConfig
from archsim.loop.timing import Timing


def one_by_one(grid, base=LoopConfig(), arch=None, samples=100, overrides=None):
    """The jobs as sweep_jobs made them point by point (and as a store written before holds their keys)."""
    out = []
    for point in points(grid):
        cfg = base.with_values({k: v for k, v in point.items() if k not in ARCH_PARAMS})
        spec = None
        if arch is not None:
            spec = ArchSpec(arch, point.get("processors"), point.get("unit_us"), samples).with_overrides(
                {**(overrides or {}), **point})
        out.append(make_job(cfg, spec))
    return out


def direct_key(job, spec=None):
    """The key from its definition (docs/sweeps.md, Keys), not from make_job."""
    arch = None if spec is None else resolve_arch(spec).key_part
    return key_of({**job.loop.to_dict(), **input_files(job.loop)}, arch, code_sha256())


GRIDS = {
    "the bench's": ({"timing.lag_samples": "0,1", "speed_m_s": "1.25,2.5", "plant.noise_rad": "0.001",
                     "seed": "0:24"}, {}),
    "algorithms and options": ({"controller": "actc,ct", "identifier": "kalman,thesis", "identifier.lag_mode":
                                "literal,compensated", "identifier.kalman.q_factor": "10,100",
                                "plant.payload_kg": "0,2.5", "seed": "0:1"}, {}),
    "every timing key": ({"timing.id_mode": "skip,period", "timing.lag_samples": "0,2", "timing.id_every": "1,3",
                          "timing.period_s": "0.008,0.016", "timing.control_delay_s": "0,0.004",
                          "timing.model_every": "1,2", "speed_m_s": "1.5"}, {}),
    "the other plain keys": ({"plant.friction_nms_rad": "0,0.5", "plant.substep_s": "0.001,0.002",
                              "model.scale": "0.9,1.1", "servo.omega_rad_s": "8,10", "identifier.input":
                              "applied,computed", "speed_m_s": "1,2"}, {}),
    "a base of its own": ({"timing.id_every": "1,2", "seed": "3:5", "speed_m_s": "2"},
                          {"base": replace(LoopConfig(identifier="thesis", model_scale=1.2, noise_rad=0.002),
                                           timing=Timing(lag_per_sample=(1, 3, 2)))}),
    "an architecture": ({"processors": "4,6", "unit_us": "10,20", "speed_m_s": "1.25,2.5", "seed": "0:2"},
                        {"arch": "array_thesis", "samples": 20}),
    "an architecture, its algorithm overridden": ({"identifier": "kalman,thesis", "plant.noise_rad": "0,0.001",
                                                   "speed_m_s": "1.5"},
                                                  {"arch": "array_thesis", "samples": 20,
                                                   "overrides": {"controller": "actc"}}),
}


@pytest.mark.parametrize("name", list(GRIDS))
def test_variants_are_the_jobs_made_point_by_point(name):
    texts, kw = GRIDS[name]
    grid = parse_grid(texts)
    fast, slow = sweep_jobs(grid, **kw), one_by_one(grid, **kw)
    assert len(fast) == len(slow) == len(points(grid))
    assert [j.key for j in fast] == [j.key for j in slow]
    assert fast == slow  # loop, key, architecture columns and labels, in grid order
    for job, point in zip(fast[::7], points(grid)[::7]):
        spec = None
        if "arch" in kw:
            spec = ArchSpec(kw["arch"], point.get("processors"), point.get("unit_us"), kw["samples"]).with_overrides(
                {**kw.get("overrides", {}), **point})
        assert job.key == direct_key(job, spec)
        assert job.loop.to_dict() == slow[fast.index(job)].loop.to_dict()
    assert len({j.key for j in fast}) == len({j.key for j in slow}) > 1
    assert sweep_jobs(grid, **kw) == fast  # deterministic


def test_one_make_job_per_algorithm_not_per_point(monkeypatch):
    calls = []
    real = jobs_module.make_job
    monkeypatch.setattr(jobs_module, "make_job", lambda *a, **kw: calls.append(a) or real(*a, **kw))
    grid = parse_grid({"identifier": "kalman,thesis", "timing.lag_samples": "0:3", "seed": "0:99",
                       "speed_m_s": "1,2"})
    jobs = sweep_jobs(grid)
    assert len(jobs) == 1600 and len(calls) == 2


@pytest.mark.parametrize("grid", [
    {"plant.payload_kg": [0.0, -1.0], "seed": [0, 1]},
    {"seed": [0, 1], "plant.noise_rad": [0.0, float("nan")]},
    {"timing.id_every": [1, 0], "speed_m_s": [1.0, 2.0]},
    {"timing.lag_samples": [0, -2]},
    {"identifier": ["kalman", "thesis"], "identifier.lag_mode": ["literal", "sideways"]},
    {"identifier.kalman.q_factor": [10.0, -1.0], "seed": [0, 1]},
    {"speed_m_s": [1.0, True]},
    {"seed": [0, 1.5]},
])
def test_a_bad_value_is_the_error_it_was(grid):
    with pytest.raises(ConfigError) as slow:
        one_by_one(grid)
    with pytest.raises(ConfigError) as fast:
        sweep_jobs(grid)
    assert str(fast.value) == str(slow.value)
    assert len(str(fast.value).splitlines()) == 1
    assert gc.isenabled()  # sweep_jobs builds with the collector off, and turns it back on


def test_a_bad_base_is_the_error_it_was():
    base = replace(LoopConfig(), omega_rad_s=-1.0)
    with pytest.raises(ConfigError) as slow:
        one_by_one(parse_grid({"seed": "0:3"}), base)
    with pytest.raises(ConfigError) as fast:
        sweep_jobs(parse_grid({"seed": "0:3"}), base)
    assert str(fast.value) == str(slow.value) and "--omega" in str(fast.value)


def test_the_sweep_module_is_outside_the_code_fingerprint():
    # Keys hold the fingerprint: the job-building code lives where editing it keeps every stored key.
    covered = {rel for rel, _ in code_files()}
    assert "archsim/experiments/sweep.py" not in covered
    assert "archsim/runner/jobs.py" in covered
