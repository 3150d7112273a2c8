"""A job: one closed-loop simulation to run, fully resolved, with its key and its result row.

Sweeps, ``archsim compare`` and the thesis reproduction all reduce to a list of
:class:`Job`; :func:`archsim.runner.distributed.run_jobs` runs the missing ones and
returns the table.  A job is a pure function of its :class:`LoopConfig`
(seed included), so where and in which batch it runs does not change its row.

When the Timing comes from an architecture (:class:`ArchSpec`), the DES is run
here, in the submitting process, and the job carries the resolved Timing; the
key then also covers the architecture file's content and the overrides, so two
architectures that happen to give the same Timing still give two rows.  A machine
that cannot keep up (:mod:`archsim.des.keepup`, the one rule) has no Timing: its
job is not simulated and its row says ``cannot keep up`` (:func:`unsimulated_row`).
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from archsim import cache
from archsim.runner.codehash import code_sha256
from archsim.errors import ConfigError
from archsim.loop import registry
from archsim.loop.algorithm import Algorithm
from archsim.loop.config import LoopConfig
from archsim.loop.record import JOINT_LISTS, PARAM_COLUMNS
from archsim.dynamics.robot import ROBOT_DIR, file_digest
from archsim.loop.run import check_run, context, simulate
from archsim.schema import MAX_DES_SAMPLES, MAX_PROCESSORS
from archsim.runner.store import canonical_json, key_of


@dataclass(frozen=True)
class ArchSpec:
    """An architecture config and the overrides applied before scheduling it.

    Attributes
    ----------
    path : str
        A TOML file, or the stem of one in ``workloads/architectures/``; with ``table``, the name of the
        file the table would be (``<name>.toml``).
    processors : int, optional
        The architecture's parallel width: the array's PEs (``pes``) or the
        dual-rate identifier's processors (``id_pes``).  None keeps the file's.
    unit_us : float, optional
        One unit of computation (multiply + add), for every processor.  None keeps the file's.
    samples : int
        Samples the DES schedules to derive the Timing.
    controller, identifier, lag_mode : str, optional
        The algorithm mapped onto the architecture instead of the one its file
        names (``--algorithm``, ``--controller``, ``--identifier``, ``--lag-mode``);
        None keeps the file's.  The DES schedules that algorithm's task graphs and
        the loop runs it (:func:`algorithm_of`).
    robot, trajectory : str, optional
        The arm and move the loop runs instead of the file's (its op counts must
        be for as many joints).
    velocity_estimator : str, optional
        ``sensor.velocity_estimator``: a filter's step is scheduled first in the law's graph; None: the
        file's algorithm's (difference).
    law_guard : bool
        Whether the ACTC law's guard acts in the run (``law.guard_factor`` under noise, set by
        :func:`make_job` from the loop): its step is scheduled with the model terms.
    table, sha256 : optional
        An architecture given as its table (``archsim recommend``'s candidate: never written to a file)
        and the content hash of the file it would be (its text), which the key covers as a file's
        content; the spec compares by ``sha256``, not by the table.
    """

    path: str
    processors: int | None = None
    unit_us: float | None = None
    samples: int = 100
    controller: str | None = None
    identifier: str | None = None
    lag_mode: str | None = None
    robot: str | None = None
    trajectory: str | None = None
    velocity_estimator: str | None = None   # sensor.velocity_estimator: its step is scheduled with the law
    law_guard: bool = False                 # the law's guard acts (the run's noise): its step is scheduled
    table: dict | None = field(default=None, compare=False, hash=False, repr=False)
    sha256: str | None = None               # with table: its file's content hash

    def with_overrides(self, values: dict) -> "ArchSpec":
        """This spec with the loop parameters given explicitly (``run``/``compare``/``sweep``) that choose
        the algorithm or the arm: they override the file's."""
        keys = {"controller": "controller", "identifier": "identifier", "identifier.lag_mode": "lag_mode",
                "robot": "robot", "trajectory": "trajectory", "sensor.velocity_estimator": "velocity_estimator"}
        return replace(self, **{field: values[k] for k, field in keys.items() if k in values})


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
    keeps_up: bool = True      # False: the machine cannot keep up; the row is its verdict, nothing is simulated


@dataclass(frozen=True)
class ResolvedArch:
    timing: object            # archsim.loop.timing.Timing (lag and delay 0 when it cannot keep up: never run)
    key_part: dict            # what of the architecture the key covers
    columns: dict             # architecture columns of the row
    loop_values: dict         # what the loop takes from it: the algorithm, and the file's robot and trajectory
    schedule: object = None   # archsim.des.result.ScheduleSummary: the schedule, as values
    keeps_up: bool = True     # archsim.des.keepup's verdict


def resolve_arch(spec: ArchSpec) -> ResolvedArch:
    """Schedule an architecture (with overrides) once per spec and process."""
    return _resolve_arch(spec)


def algorithm_of(file_algorithm, spec: ArchSpec, where: str):
    """The file's algorithm with the spec's overrides; an identifier asked of a controller without one is an error."""
    controller = spec.controller or file_algorithm.controller
    uses = registry.controller(controller).uses_identifier
    if spec.identifier is not None and not uses:
        raise ConfigError("--identifier", spec.identifier, f"an algorithm with an identifier: {controller} (of "
                          f"{where if spec.controller is None else '--controller'}) identifies nothing; "
                          f"use --algorithm actc/{spec.identifier}")
    identifier = spec.identifier or (file_algorithm.identifier if file_algorithm.identifier else None)
    same_identifier = identifier == file_algorithm.identifier
    lag_mode = spec.lag_mode or (file_algorithm.lag_mode if same_identifier else None)
    return Algorithm(controller, identifier, lag_mode if uses else None,
                     spec.velocity_estimator or file_algorithm.velocity_estimator, spec.law_guard)


@cache.memo(maxsize=256)
def _resolve_arch(spec: ArchSpec) -> ResolvedArch:
    from archsim.arch import build_plan, keep_up, load_config, run_plan
    from archsim.des.keepup import VERDICT
    from archsim.arch.config import config_of, resolve_path
    from archsim.arch.kinds import widths  # the kinds' parallel-width keys

    path, processors, unit_us, samples = spec.path, spec.processors, spec.unit_us, spec.samples
    if spec.table is not None:  # a config given as its table: the file it would be is named, never read
        file, content_sha = Path(path), spec.sha256
        cfg = config_of(copy.deepcopy(spec.table), file.name)
    else:
        file = resolve_path(path)
        content_sha = hashlib.sha256(file.read_bytes()).hexdigest()
        cfg = load_config(str(file))
    file_robot, file_trajectory = cfg.robot, cfg.trajectory
    cfg = arch_for_robot(cfg, spec.robot)
    algorithm = algorithm_of(cfg.algorithm, spec, file.name)
    cfg = cfg.with_algorithm(algorithm)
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
    plan = build_plan(cfg)
    keeping, rule_sched = keep_up(cfg, plan)
    # By content (archsim.des.cache).  A machine that cannot keep up gets no Timing, so its K-sample schedule
    # is not made: its columns are those of the rule's own schedule (an overloaded machine's schedule costs
    # seconds: recommend's space has 71 of them).
    sched = run_plan(plan, cfg, samples, cached=True) if keeping.keeps_up else rule_sched
    # The Timing's source names the file as given; keep only its name so the key
    # does not depend on where the checkout is or how the path was spelt.
    timing = sched.timing()
    timing = replace(timing, source=timing.source.replace(cfg.where, file.name))
    if not keeping.keeps_up:  # its latency and lag grow with the samples scheduled: no Timing to run
        timing = replace(timing, lag_samples=0, lag_per_sample=(), control_delay_s=0.0,
                         source=f"{timing.source}: {VERDICT}, not simulated")
    summary = sched.summary()
    record = summary.record
    width_key = cfg.kind.width_key
    columns = {
        "plan": summary.plan,
        "architecture": cfg.name,
        "arch_sha256": content_sha,
        "processors": summary.processors,
        "unit_us": float(cfg.ops.t_mul_us + cfg.ops.t_add_us),
        "latency_s": summary.latency_s if keeping.keeps_up else None,
        "deadline_met": summary.deadline_met,
        "keeps_up": keeping.keeps_up,
        "drift_s": keeping.drift_s,
        "utilization": canonical_json(record["utilization"]),
        "schedule_json": canonical_json(record),   # for the store only: this process passes ``summary`` on
        "arch_json": canonical_json(summary.config),
    }
    if width_key:
        columns["pes"] = int(cfg.opts[width_key])
    columns["algorithm"] = algorithm.name
    columns["scheduled"] = canonical_json(record.get("scheduled", []))
    key_part = {"sha256": content_sha, "processors": processors, "unit_us": unit_us, "samples": samples,
                "algorithm": algorithm.name, "lag_mode": algorithm.lag_mode}
    if algorithm.velocity_estimator != "difference":  # (so a key without the estimator is what it was)
        key_part["velocity_estimator"] = algorithm.velocity_estimator
    if algorithm.law_guard:
        key_part["law_guard"] = True
    loop_values = dict(algorithm.loop_values())
    if spec.robot is not None and spec.robot != file_robot:
        file_trajectory = None  # the file's move is for the file's robot: the new one runs its own
    for key, override, from_file in (("robot", spec.robot, file_robot), ("trajectory", spec.trajectory, file_trajectory)):
        if override is not None or from_file is not None:
            loop_values[key] = override if override is not None else from_file
    return ResolvedArch(timing, key_part, columns, loop_values, summary, keeping.keeps_up)


def make_job(loop: LoopConfig, arch: ArchSpec | None = None, labels: dict | None = None) -> Job:
    """Resolve a config (and its architecture's Timing, if any) into a :class:`Job`; validates it.

    Raises :class:`ConfigError` for anything :func:`archsim.loop.run.simulate`
    would reject, so a bad sweep fails before anything is written.
    """
    arch_columns: dict = {}
    key_arch = None
    keeps = True
    if arch is not None:
        # the guard acts by the loop's noise and factor, for whichever law the file or the overrides run
        guard = bool(loop.noise_rad > 0 and loop.get("law.guard_factor") > 0)
        resolved = resolve_arch(replace(arch, law_guard=guard))
        loop = replace(loop.with_values(resolved.loop_values), timing=resolved.timing)
        check_arch_joints(loop.robot, resolved.schedule.joints, arch.path)
        arch_columns = dict(resolved.columns)
        key_arch = resolved.key_part
        keeps = resolved.keeps_up
    loop.validate()
    key = key_of({**loop.to_dict(), **input_files(loop)}, key_arch, code_sha256())
    return Job(loop=loop, key=key, arch_columns=arch_columns, labels=dict(labels or {}), keeps_up=keeps)


def input_files(loop: LoopConfig) -> dict:
    """``{"files_sha256": {path: sha256}}`` of the robot and trajectory files a run reads by path, else ``{}``.

    Shipped names are covered by the code fingerprint; a user's ``arm.urdf`` or
    ``my_move.toml`` is not, so its content enters the key: an edited file is
    recomputed, not served from the store.
    """
    paths = [p for p in (loop.robot, loop.resolved_trajectory()) if Path(p).suffix]
    files = {p: hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in paths}
    if not Path(loop.robot).suffix and not (ROBOT_DIR / f"{loop.robot}.toml").exists():
        version = file_digest(loop.robot, ROBOT_DIR)  # an example-robot-data arm: its package's version
        if version is not None:
            files[loop.robot] = version
    return {"files_sha256": files} if files else {}


def arch_for_robot(cfg, robot: str | None):
    """The architecture ``cfg`` for the loop's robot: its op counts follow that robot's n.

    ``None`` or the file's own robot keeps ``cfg``; a file that fixes ``joints``
    instead of naming a robot keeps its n (:func:`check_arch_joints` rejects a
    robot of another n).
    """
    if robot is None or cfg.robot is None or robot == cfg.robot:
        return cfg
    from archsim.dynamics.robot import load_robot

    return replace(cfg, robot=robot, n=load_robot(robot).n, raw={**cfg.raw, "robot": robot})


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
    docs/validation.md), and each job passes :func:`archsim.loop.run.check_run` (a lag or a hand-given
    delay not shorter than its run, friction too stiff for the step bound): once per distinct
    (robot, trajectory, speed, timing, step, plant), in the jobs' order, so the first bad job is reported
    (resolving a context reads and hashes its files: per job, 3/4 of a stored 10^5-run sweep).
    """
    seen = set()
    contexts = {}  # here, not only context()'s LRU cache: a grid of more speeds than it holds revisits each per lag
    for job in jobs:
        c = job.loop
        t = c.timing
        where = (c.robot, c.trajectory, c.speed_m_s, t.period_s)
        what = where + (t.lag_samples, t.control_delay_s, t.source, c.substep_s, c.payload_kg, c.friction_nms_rad)
        if what in seen:
            continue
        seen.add(what)
        if where not in contexts:
            contexts[where] = context(*where)
        check_run(c, contexts[where])


def row_of(job: Job) -> dict:
    """Run one job's simulation and flatten its summary into one store row (a machine that cannot keep
    up: :func:`unsimulated_row`)."""
    if not job.keeps_up:
        return unsimulated_row(job)
    summary = simulate(job.loop).summary()
    return flatten(summary, job)


def unsimulated_row(job: Job) -> dict:
    """The row of a machine that cannot keep up: its verdict, its configuration and its schedule's columns;
    no error, lag or control delay (there is no Timing to run the loop on)."""
    from archsim.version import __version__
    from archsim.des.keepup import VERDICT

    cfg = job.loop
    ctx = context(cfg.robot, cfg.trajectory, cfg.speed_m_s, cfg.timing.period_s)
    summary = {"verdict": VERDICT, "max_abs_error_rad": math.nan, "max_abs_error_arm_rad": math.nan,
               "max_abs_error_wrist_rad": math.nan, "max_error_rad": [], "rms_error_rad": [],
               "peak_torque_nm": [], "lag_samples": None, "speed_m_s": float(ctx.speed_m_s),
               "duration_s": float(ctx.t_s[-1]), "diverged_at_s": None, "failure": None, "stopped_by": None,
               "gain_median": None, "gain_max": None, "gain_bound": None, "controller": cfg.controller,
               "identifier": cfg.identifier if registry.controller(cfg.controller).uses_identifier else None,
               "robot": cfg.robot, "seed": cfg.seed, "wall_s": 0.0, "archsim_version": __version__,
               "config": cfg.to_dict()}
    return {**flatten(summary, job), "control_delay_s": math.nan}


def run_batch(jobs: list[Job]) -> list[dict]:
    """What a worker runs: the rows of a batch of jobs, in order."""
    return [row_of(job) for job in jobs]


def flatten(summary: dict, job: Job) -> dict:
    """One flat row of the run record (:data:`archsim.loop.record.RECORD`): scalar columns, per-joint
    columns, and the resolved config as JSON."""
    cfg = job.loop
    t = cfg.timing
    row = {
        "key": job.key,
        "verdict": summary["verdict"],
        "max_abs_error_rad": summary["max_abs_error_rad"],
        "max_abs_error_arm_rad": summary["max_abs_error_arm_rad"],
        "max_abs_error_wrist_rad": summary["max_abs_error_wrist_rad"],
        "max_error_rad": json.dumps(summary["max_error_rad"]),
        "rms_error_rad": json.dumps(summary["rms_error_rad"]),
        "peak_torque_nm": json.dumps(summary["peak_torque_nm"]),
        "rms_worst_rad": max(summary["rms_error_rad"]) if summary["rms_error_rad"] else math.nan,
        "lag_samples": summary["lag_samples"],
        "speed_m_s": summary["speed_m_s"],
        "duration_s": summary["duration_s"],
        "diverged_at_s": summary["diverged_at_s"],
        "failure": summary["failure"],
        "stopped_by": summary["stopped_by"],
        "gain_median": summary["gain_median"],
        "gain_max": summary["gain_max"],
        "gain_bound": summary["gain_bound"],
        "algorithm": Algorithm.of(cfg).name,
        "controller": summary["controller"],
        "identifier": summary["identifier"],
        "lag_mode": cfg.resolved_lag_mode(),
        "robot": summary["robot"],
        "trajectory": cfg.resolved_trajectory(),
        "payload_kg": cfg.payload_kg,
        "noise_rad": cfg.noise_rad,
        "period_s": t.period_s,
        "id_every": t.id_every,
        "id_mode": t.id_mode,
        "control_delay_s": t.control_delay_s,
        "model_every": t.model_every,
        "model_age": t.model_age,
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
    for name in JOINT_LISTS:
        for j, v in enumerate(summary[name], start=1):
            row[f"{name}_j{j}"] = v
    return row
