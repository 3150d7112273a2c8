"""A job: one closed-loop simulation to run, fully resolved, with its key and its result row.

Sweeps, ``archsim compare`` and the thesis reproduction all reduce to a list of
:class:`Job`; :func:`archsim.experiments.distributed.run_jobs` runs the missing ones and
returns the table.  A job is a pure function of its :class:`LoopConfig`
(seed included), so where and in which batch it runs does not change its row.

When the Timing comes from an architecture (:class:`ArchSpec`), the DES is run
here, in the submitting process, and the job carries the resolved Timing; the
key then also covers the architecture file's content and the overrides, so two
architectures that happen to give the same Timing still give two rows.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

from archsim.experiments.codehash import code_sha256
from archsim.errors import ConfigError
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.loop.run import context, simulate
from archsim.schema import MAX_DES_SAMPLES, MAX_PROCESSORS
from archsim.experiments.store import canonical_json, key_of


@dataclass(frozen=True)
class ArchSpec:
    """An architecture config and the overrides applied before scheduling it.

    Attributes
    ----------
    path : str
        A TOML file, or the stem of one in ``archsim.workloads/architectures/``.
    processors : int, optional
        The architecture's parallel width: the array's PEs (``pes``) or the
        dual-rate identifier's processors (``id_pes``).  None keeps the file's.
    unit_us : float, optional
        One unit of computation (multiply + add), for every processor.  None keeps the file's.
    samples : int
        Samples the DES schedules to derive the Timing.
    """

    path: str
    processors: int | None = None
    unit_us: float | None = None
    samples: int = 100


@dataclass(frozen=True)
class Job:
    """One simulation: resolved config, key, architecture columns, and labels.

    ``arch_columns`` go into the stored row (they are a function of the key);
    ``labels`` (e.g. the compare table's ``config``) are added to the returned
    table only, so the same simulation requested under two names is stored once.
    """

    loop: LoopConfig
    key: str
    arch_columns: dict = field(default_factory=dict)
    labels: dict = field(default_factory=dict)


@dataclass(frozen=True)
class ResolvedArch:
    timing: object            # archsim.loop.timing.Timing
    key_part: dict            # what of the architecture the key covers
    columns: dict             # architecture columns of the row


def resolve_arch(spec: ArchSpec) -> ResolvedArch:
    """Schedule an architecture (with overrides) once per spec and process."""
    return _resolve_arch(spec.path, spec.processors, spec.unit_us, spec.samples)


@lru_cache(maxsize=256)
def _resolve_arch(path: str, processors: int | None, unit_us: float | None, samples: int) -> ResolvedArch:
    from archsim.arch import build_plan, load_config, run_plan
    from archsim.arch.config import resolve_path
    from archsim.arch.kinds import widths  # the kinds' parallel-width keys

    file = resolve_path(path)
    content_sha = hashlib.sha256(file.read_bytes()).hexdigest()
    cfg = load_config(str(file))
    if unit_us is not None:
        if not (isinstance(unit_us, (int, float)) and math.isfinite(unit_us) and unit_us > 0):
            raise ConfigError("--unit-us", unit_us, "a time > 0 us")
        cfg = cfg.with_unit(float(unit_us))
    if processors is not None:
        width_key = cfg.kind.width_key
        if width_key is None:
            raise ConfigError("--processors", processors,
                              f"an architecture with a parallel width ({', '.join(widths())}), not {cfg.arch}",
                              str(file))
        if isinstance(processors, bool) or not isinstance(processors, int) or not 1 <= processors <= MAX_PROCESSORS:
            raise ConfigError("--processors", processors, f"an integer in 1..{MAX_PROCESSORS}")
        cfg = replace(cfg, opts={**cfg.opts, width_key: processors})
    if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= MAX_DES_SAMPLES:
        raise ConfigError("--samples", samples, f"an integer in 1..{MAX_DES_SAMPLES}")
    sched = run_plan(build_plan(cfg), cfg, samples)
    # The Timing's source names the file as given; keep only its name so the key
    # does not depend on where the checkout is or how the path was spelt.
    timing = sched.timing()
    timing = replace(timing, source=timing.source.replace(cfg.where, file.name))
    summary = sched.to_dict()
    for volatile in ("wall_s", "source"):
        summary.pop(volatile, None)
    summary.get("config", {}).pop("file", None)
    width_key = cfg.kind.width_key
    columns = {
        "architecture": summary["architecture"],
        "arch_name": cfg.name,
        "arch_sha256": content_sha,
        "processors": int(summary["processors"]),
        "unit_us": float(cfg.ops.t_mul_us + cfg.ops.t_add_us),
        "latency_s": summary["latency_s"],
        "deadline_met": bool(summary["deadline_met"]),
        "utilization": canonical_json(summary["utilization"]),
        "schedule_json": canonical_json(summary),
        "arch_json": canonical_json(summary.get("config", {})),
    }
    if width_key:
        columns["arch_width"] = int(cfg.opts[width_key])
    key_part = {"sha256": content_sha, "processors": processors, "unit_us": unit_us, "samples": samples}
    return ResolvedArch(timing, key_part, columns)


def make_job(loop: LoopConfig, arch: ArchSpec | None = None, labels: dict | None = None) -> Job:
    """Resolve a config (and its architecture's Timing, if any) into a :class:`Job`; validates it.

    Raises :class:`ConfigError` for anything :func:`archsim.loop.run.simulate`
    would reject, so a bad sweep fails before anything is written.
    """
    arch_columns: dict = {}
    key_arch = None
    if arch is not None:
        resolved = resolve_arch(arch)
        check_arch_joints(loop.robot, json.loads(resolved.columns["arch_json"]).get("n"), arch.path)
        loop = replace(loop, timing=resolved.timing)
        arch_columns = dict(resolved.columns)
        key_arch = resolved.key_part
    loop.validate()
    key = key_of(loop.to_dict(), key_arch, code_sha256())
    return Job(loop=loop, key=key, arch_columns=arch_columns, labels=dict(labels or {}))


def check_arch_joints(robot: str, arch_n: int | None, arch_path: str) -> None:
    """The architecture's op counts are for n joints: the loop's robot must have as many."""
    if arch_n is None:
        return
    from archsim.dynamics.robot import load_robot

    robot_n = load_robot(robot).n
    if robot_n != arch_n:
        raise ConfigError("--robot", robot, f"a robot with {arch_n} joints, as {arch_path} counts its operations for "
                          f"(this one has {robot_n})")


def check_lags(jobs: list[Job]) -> None:
    """Reject what ``simulate`` would reject in a worker, before anything is submitted.

    Every distinct robot/trajectory/speed/period is resolved (a speed the
    trajectory cannot reach, a period or speed that makes too long a run:
    docs/validation.md), and each job's lag must be shorter than its run.
    """
    for job in jobs:
        c = job.loop
        ctx = context(c.robot, c.trajectory, c.speed_m_s, c.timing.period_s)
        n_samples = len(ctx.t_s) - 1
        if c.timing.lag_samples >= n_samples:
            raise ConfigError("--lag", c.timing.lag_samples, f"a lag shorter than the run ({n_samples} samples"
                              + (f" at {c.speed_m_s:g} m/s)" if c.speed_m_s is not None else ")"))


#: Parameter key -> the column of a row that shows it; every other key gets a column of its own name.
PARAM_COLUMNS = {
    "robot": "robot", "trajectory": "trajectory", "speed_m_s": "speed_m_s", "seed": "seed",
    "controller": "controller", "identifier": "identifier", "plant.payload_kg": "payload_kg",
    "plant.noise_rad": "noise_rad", "timing.period_s": "period_s", "timing.lag_samples": "lag_samples",
    "timing.id_every": "id_every", "timing.id_mode": "id_mode", "timing.control_delay_s": "control_delay_s",
    "timing.model_every": "model_every",
}


def row_of(job: Job) -> dict:
    """Run one job's simulation and flatten its summary into one store row."""
    summary = simulate(job.loop).summary()
    return flatten(summary, job)


def run_batch(jobs: list[Job]) -> list[dict]:
    """What a worker runs: the rows of a batch of jobs, in order."""
    return [row_of(job) for job in jobs]


def flatten(summary: dict, job: Job) -> dict:
    """One flat row: scalar columns, per-joint columns, and the resolved config as JSON."""
    cfg = job.loop
    t = cfg.timing
    row = {
        "key": job.key,
        "verdict": summary["verdict"],
        "max_abs_error_rad": summary["max_abs_error_rad"],
        "max_error_rad": json.dumps(summary["max_error_rad"]),
        "rms_error_rad": json.dumps(summary["rms_error_rad"]),
        "peak_torque_nm": json.dumps(summary["peak_torque_nm"]),
        "rms_worst_rad": max(summary["rms_error_rad"]) if summary["rms_error_rad"] else math.nan,
        "lag_samples": summary["lag_samples"],
        "speed_m_s": summary["speed_m_s"],
        "duration_s": summary["duration_s"],
        "diverged_at_s": summary["diverged_at_s"],
        "failure": summary["failure"],
        "gain_median": summary["gain_median"],
        "gain_max": summary["gain_max"],
        "gain_bound": summary["gain_bound"],
        "controller": summary["controller"],
        "identifier": summary["identifier"],
        "robot": summary["robot"],
        "trajectory": cfg.trajectory,
        "payload_kg": cfg.payload_kg,
        "noise_rad": cfg.noise_rad,
        "period_s": t.period_s,
        "id_every": t.id_every,
        "id_mode": t.id_mode,
        "control_delay_s": t.control_delay_s,
        "model_every": t.model_every,
        "timing_source": t.source,
        "seed": summary["seed"],
        "archsim_version": summary["archsim_version"],
        "code_sha256": code_sha256(),  # of the process that ran it (a worker), checked by run_jobs
        "config_json": canonical_json(summary["config"]),
        "wall_s": summary["wall_s"],
    }
    for key in registry.params():
        if key not in PARAM_COLUMNS:
            value = cfg.get(key)
            if registry.param(key).attr is not None or key in summary["config"]["options"]:
                row[key] = value
    row.update(job.arch_columns)
    for name, values in (("max_error", summary["max_error_rad"]), ("rms_error", summary["rms_error_rad"]),
                         ("peak_torque", summary["peak_torque_nm"])):
        for j, v in enumerate(values, start=1):
            row[f"{name}_j{j}"] = v
    return row
