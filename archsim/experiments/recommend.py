"""Recommending an architecture: per speed, the cheapest candidate of a space that tracks.

Every candidate of the space (:mod:`archsim.experiments.space`: a complete
architecture file with the algorithm it runs) is scheduled once by the DES; a
candidate that cannot keep up with the sample period (:mod:`archsim.des.keepup`,
the rule every command applies) is not simulated.  The others become sweep jobs
(:func:`archsim.experiments.sweep.sweep_jobs`: one per speed and condition)
and run through :func:`archsim.runner.distributed.run_jobs` into the
result store, so a second run, or one interrupted, reuses what is stored.

Per speed the worst case over the conditions (one, or the ``--robust`` set) is
what counts: a candidate *meets* the requirement when none of its runs
diverged and its largest max |e| is within ``requirement_rad`` (by default the
tracks threshold, 0.05 rad, docs/verdicts.md).  Under ``--robust`` every
condition with encoder noise runs under :data:`ROBUST_SEEDS` noise seeds, and
each candidate's fraction of seeds that meet the requirement is reported; it
meets it only under every seed (:data:`SEED_FRACTION`).  The recommendation is the
cheapest that meets it (ties: the smaller error, then the name); the Pareto
front of cost against error leaves diverged runs out.  Cost is processors x
(25 us / unit): the number of the thesis's 25 us processors (Sect. 5.3.1)
with the same total speed (docs/recommend.md).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field, replace

import pandas as pd

from archsim.errors import ConfigError
from archsim.runner.distributed import Executor, Progress, run_jobs
from archsim.runner.jobs import ArchSpec, resolve_arch
from archsim.experiments.space import Candidate
from archsim.experiments.sweep import parse_grid, points, sweep_jobs
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.loop.ensemble import figures, member_config
from archsim.loop.metrics import THRESHOLDS, VERDICTS

#: The unit of computation cost is counted in: the thesis's 25 us (Sect. 5.3.1) costs 1 a processor.
REFERENCE_UNIT_US = 25.0
#: Samples of the schedule that gives the Timing ("auto"): at least as many as every other command schedules
#: by default, so ``archsim compare`` of a written file gives the identical row (the loop carries a
#: last-bit difference in the control delay to ~1e-5..1e-2 of max |e|), ...
MIN_SAMPLES = 100
#: ... at least this many periods of its slowest rate (id_every, model_every, the lag's cycle), so the
#: cycle detection (its second half must repeat) sees it settle, ...
RATE_CYCLES = 8
#: ... and at most this many.
MAX_AUTO_SAMPLES = 1024
#: ``--robust default``: the thesis's encoder noise (Sect. 4.3), an unknown 5 kg payload (docs/plant.md)
#: and a nominal model 20 % light, each against none.
ROBUST_DEFAULT = (("plant.noise_rad", "0,0.001"), ("plant.payload_kg", "0,5"), ("model.scale", "0.8,1"))
#: ``--robust``: each condition with encoder noise runs under this many noise seeds (``--robust-seeds``):
#: seed 0 alone said 29 of 100 seeds were one (issue 18: the default identifier at 1.25 m/s, 0.001 rad) ...
ROBUST_SEEDS = 8
#: ... and a candidate meets the requirement only if it does under this fraction of them: all.  A machine
#: that a rare noise sequence makes diverge is no machine to build (docs/recommend.md, Robust mode).
SEED_FRACTION = 1.0
#: Keys a condition may not set: the architecture, its schedule or the algorithm fix them, or the speeds do.
NOT_CONDITIONS = ("controller", "identifier", "identifier.lag_mode", "speed_m_s")


def cost(processors: int, unit_us: float) -> float:
    """processors x (25 us / unit_us): thesis-speed processors of the same total speed (docs/recommend.md)."""
    return float(processors) * REFERENCE_UNIT_US / float(unit_us)


# --- conditions ------------------------------------------------------------------------------

def robust_texts(items: list[str], fixed: dict) -> dict[str, tuple[str, str]]:
    """``--robust`` arguments as ``{key: (where, values)}`` for :func:`archsim.experiments.sweep.parse_grid`.

    An item is ``default`` (:data:`ROBUST_DEFAULT`) or ``KEY=VALUES[;KEY=VALUES...]``; KEY is a
    parameter's dotted key or its flag without the dashes (``payload-kg``); VALUES as in a sweep.
    ``fixed``: the parameters given otherwise (a key may not be both).
    """
    out: dict[str, tuple[str, str]] = {}
    for item in items:
        parts = ROBUST_DEFAULT if item.strip() == "default" else [p.partition("=")[::2] for p in item.split(";")]
        for key, text in parts:
            key, text = key.strip(), text.strip()
            where = f"--robust {key}"
            if not key or not text:
                raise ConfigError("--robust", item, "default or KEY=VALUES[;KEY=VALUES], e.g. plant.payload_kg=0,5")
            p = _param(key, item)
            if p.key in out:
                raise ConfigError("--robust", item, f"each key once ({p.key} is given twice)")
            if p.key in fixed:
                raise ConfigError("--robust", item, f"a key not also given as {registry.param(p.key).flag}")
            out[p.key] = (where, text)
    return out


def _param(key: str, item: str):
    table = registry.params()
    p = table.get(key) or next((q for q in table.values() if f"--{key}" in (q.flag, *q.aliases)), None)
    allowed = ("a condition of the run: a sweepable parameter of the plant or the loop (plant.noise_rad, "
               "plant.payload_kg, model.scale, seed, ...), not one the architecture, its schedule, the algorithm "
               "or --speeds fix")
    if p is None:
        raise ConfigError("--robust", item, allowed + "; keys: archsim params")
    if not p.sweepable or p.key in NOT_CONDITIONS or p.key.startswith("timing."):
        raise ConfigError("--robust", item, allowed)
    return p


def condition_grid(texts: dict[str, tuple[str, str]]) -> dict[str, list]:
    """The conditions' grid (parsed and checked as a sweep's)."""
    return parse_grid(texts) if texts else {}


def seeded_conditions(grid: dict[str, list], base: LoopConfig, seeds: int) -> tuple[dict[str, list], list[tuple]]:
    """``(grid, conditions)``: the grid with ``seeds`` noise seeds from ``base.seed`` on (unless it sweeps the
    seed itself), and its points, in the grid's order, but for a noise-free point under any seed but the
    first (the seed draws the encoder noise only: the same run)."""
    if seeds > 1 and "seed" not in grid:
        grid = {**grid, "seed": [int(base.seed) + i for i in range(seeds)]}
    keys = list(grid)
    first = grid["seed"][0] if "seed" in grid else None
    conditions = []
    for p in points(grid):
        if "seed" in p and p["seed"] != first and not p.get("plant.noise_rad", base.noise_rad) > 0:
            continue
        conditions.append(tuple(p[k] for k in keys))
    return grid, conditions


# --- scheduling the candidates ---------------------------------------------------------------

@dataclass(frozen=True)
class Scheduled:
    """One candidate after its schedule: the columns of the table and its jobs (none if it cannot keep up)."""

    candidate: str
    samples: int
    keeps_up: bool
    columns: dict
    jobs: tuple = ()
    error: tuple | None = None   # a ConfigError as (key, value, allowed, where), re-raised where it was submitted


def arch_spec(candidate: Candidate, samples: int = 100) -> ArchSpec:
    """The candidate as the simulator takes it: its config as a table (no file), keyed by its file's content."""
    return ArchSpec(candidate.file_name, samples=samples, table=candidate.table, sha256=candidate.sha)


def auto_samples(spec: ArchSpec) -> int:
    """The samples the candidate's schedule needs (:data:`MIN_SAMPLES`, :data:`RATE_CYCLES`); one that cannot
    keep up needs no more than :data:`MIN_SAMPLES` (it is not simulated)."""
    k = MIN_SAMPLES
    while True:
        res = resolve_arch(replace(spec, samples=k))
        if not res.keeps_up or k >= MAX_AUTO_SAMPLES:
            return k
        t = res.timing
        need = RATE_CYCLES * max(t.id_every, t.model_every, len(t.lag_per_sample) or 1)
        if k >= need and res.schedule.settled:
            return k
        k = min(MAX_AUTO_SAMPLES, max(need, 2 * k))


def schedule_candidate(candidate: Candidate, grid: dict, base: LoopConfig,
                       samples: int | None, conditions: list[tuple], members: int = 1) -> Scheduled:
    """Schedule one candidate and, if it keeps up, make its jobs (one per condition and speed, and ensemble
    member: ``members`` > 1, labelled ``member``; docs/spread.md).

    Runs in this process or on a Dask worker (the candidate goes to the DES as its config, no file);
    a ConfigError comes back as :attr:`Scheduled.error`.
    """
    try:
        spec = arch_spec(candidate)
        k = samples or auto_samples(spec)
        spec = replace(spec, samples=k)
        res = resolve_arch(spec)
        t = res.timing
        c = res.columns
        columns = {"architecture": c["plan"], "processors": int(c["processors"]),
                   "unit_us": float(c["unit_us"]), "latency_s": c["latency_s"], "deadline_met": bool(c["deadline_met"]),
                   "keeps_up": bool(c["keeps_up"]), "drift_s": float(c["drift_s"]),
                   "timing_lag_samples": int(t.lag_samples), "timing_control_delay_s": float(t.control_delay_s),
                   "id_every": int(t.id_every), "model_every": int(t.model_every), "period_s": float(t.period_s)}
        if not c["keeps_up"]:
            return Scheduled(candidate.name, k, False, columns)
        keys = [key for key in grid if key != "speed_m_s"]
        index = {cond: i for i, cond in enumerate(conditions)}
        labelled = tuple(replace(job, labels={"config": candidate.name, "condition": index[cond],
                                              **({"member": i} if members > 1 else {})})
                         for i in range(members)
                         for job, point in zip(sweep_jobs(grid, member_config(base, i), spec, k), points(grid))
                         if (cond := tuple(point[key] for key in keys)) in index)
        return Scheduled(candidate.name, k, True, columns, labelled)
    except ConfigError as exc:
        return Scheduled(candidate.name, 0, False, {}, (), (exc.key, exc.value, exc.allowed, exc.where))


def schedule_all(cands: list[Candidate], grid: dict, base: LoopConfig, samples: int | None,
                 conditions: list[tuple], client=None, progress: bool = True, members: int = 1) -> list[Scheduled]:
    """:func:`schedule_candidate` for every candidate, here or on ``client``'s workers, in candidate order."""
    bar = Progress(len(cands), "recommend: schedules", enabled=progress)
    if client is None:
        out = []
        for cand in cands:
            out.append(schedule_candidate(cand, grid, base, samples, conditions, members))
            bar.update(1)
    else:
        from dask.distributed import as_completed

        futures = client.map(schedule_candidate, cands, grid=grid, base=base, samples=samples,
                             conditions=conditions, members=members, pure=False)
        try:
            for _ in as_completed(futures):
                bar.update(1)
            out = [f.result() for f in futures]
        except BaseException:
            client.cancel(futures)
            raise
    for cand, sched in zip(cands, out):
        if sched.error is not None:
            key, value, allowed, _ = sched.error
            raise ConfigError(f"family[{cand.family}] ({cand.name}): {key}", value, allowed, cand.where or None)
    return out


@contextlib.contextmanager
def cluster_for(executor: Executor):
    """``(client, executor)``: one Dask cluster for the schedules and the simulations (None, executor if serial)."""
    if executor.serial:
        yield None, executor
        return
    from archsim.runner.distributed import connect, disconnect  # noqa: PLC0415 - Dask: only for a cluster

    client, local = connect(executor)
    try:
        yield client, replace(executor, scheduler=executor.scheduler or local.scheduler_address)
    finally:
        disconnect(client, local)


# --- the search ------------------------------------------------------------------------------

@dataclass
class Search:
    """What :func:`search` found: the table of every candidate at every speed, and the choice per speed."""

    table: pd.DataFrame            # one row per (candidate, speed), worst case over the conditions
    choices: list[dict]            # one per speed (:func:`choose`)
    conditions: list[dict]         # the condition set: {key: value} each
    scheduled: list[Scheduled]
    runs: pd.DataFrame = field(repr=False, default=None)   # every simulation's row


def search(cands: list[Candidate], speeds: list[float], base: LoopConfig, store, executor: Executor = Executor(),
           robust: dict | None = None, samples: int | None = None,
           requirement_rad: float = THRESHOLDS.tracks_rad, members: int = 1, seeds: int = ROBUST_SEEDS) -> Search:
    """Schedule every candidate, run those that keep up at every speed and condition, and choose.

    ``members`` > 1: each run is an ensemble of that many last-bit perturbed members (docs/spread.md)
    and a candidate is judged by its worst member, so a marginal one does not meet the requirement.

    ``robust``: ``{key: (where, values)}`` of the condition set (:func:`robust_texts`); None: one condition,
    ``base`` itself.  With ``robust``, ``seeds`` noise seeds (:func:`seeded_conditions`).  ``samples``: DES
    samples for every candidate; None = "auto" (:func:`auto_samples`).
    """
    if not cands:
        raise ConfigError("--space", "no candidates", "a space with at least one candidate")
    check_speeds(base, speeds)
    cond_grid = condition_grid(robust or {})
    if robust is not None:
        cond_grid, conditions = seeded_conditions(cond_grid, base, seeds)
    else:
        conditions = [()]
    grid = {**cond_grid, "speed_m_s": list(speeds)}
    with cluster_for(executor) as (client, run_executor):
        scheduled = schedule_all(cands, grid, base, samples, conditions, client, executor.progress, members)
        jobs = [job for s in scheduled for job in s.jobs]
        runs = run_jobs(jobs, store, run_executor, label="recommend") if jobs else pd.DataFrame()
    table = summarise(cands, scheduled, runs, speeds, requirement_rad)
    return Search(table, [choose(table, s, requirement_rad) for s in speeds],
                  [dict(zip(cond_grid, c)) for c in conditions], scheduled, runs)


def check_speeds(base: LoopConfig, speeds: list[float]) -> None:
    """A speed the trajectory cannot reach is an error before anything is scheduled (run_jobs checks the rest)."""
    from archsim.loop.run import context

    for speed in speeds:
        try:
            context(base.robot, base.trajectory, float(speed), base.timing.period_s)
        except ConfigError as exc:
            if exc.key != "--speed":
                raise
            raise ConfigError("--speeds", speed, exc.allowed) from None


def _effective(error: float, diverged: bool) -> float:
    return math.inf if diverged or not math.isfinite(error) else float(error)


def summarise(cands: list[Candidate], scheduled: list[Scheduled], runs: pd.DataFrame, speeds: list[float],
              requirement_rad: float = THRESHOLDS.tracks_rad) -> pd.DataFrame:
    """One row per (simulated candidate, speed): its worst case over the conditions, and how many of the
    noise seeds meet the requirement (:func:`seed_counts`)."""
    info = {c.name: (c, s) for c, s in zip(cands, scheduled) if s.keeps_up}
    rows = []
    if len(runs):
        runs = runs.assign(diverged=runs["diverged_at_s"].notna() | runs["failure"].notna())
        runs = runs.assign(effective=[_effective(e, d) for e, d in zip(runs["max_abs_error_rad"], runs["diverged"])])
        for (name, speed), group in runs.groupby(["config", "speed_m_s"], sort=False):
            cand, sched = info[name]
            worst = group.loc[group["effective"].idxmax()] if group["effective"].notna().any() else group.iloc[0]
            rows.append({
                "config": name, "kind": cand.kind, "family": cand.family,
                "architecture": sched.columns["architecture"], "processors": sched.columns["processors"],
                "unit_us": sched.columns["unit_us"], "cost": cost(sched.columns["processors"], sched.columns["unit_us"]),
                "algorithm": cand.algorithm, "lag_mode": cand.lag_mode,
                "lag_samples": int(worst["lag_samples"]), "control_delay_s": float(worst["control_delay_s"]),
                "latency_s": sched.columns["latency_s"], "period_s": sched.columns["period_s"],
                "speed_m_s": float(speed), "max_abs_error_rad": float(worst["max_abs_error_rad"]),
                "verdict": max(group["verdict"], key=VERDICTS.index), "diverged": bool(group["diverged"].any()),
                "diverged_at_s": worst["diverged_at_s"], "failure": worst["failure"],
                "conditions": int(group["condition"].nunique()), "worst_condition": int(worst["condition"]),
                "robot": worst["robot"], "trajectory": worst["trajectory"], "samples": sched.samples,
                **seed_counts(group, requirement_rad),
                **(ensemble_columns(group) if "member" in group.columns else {}),
            })
    table = pd.DataFrame(rows)
    if len(table):
        table = table.sort_values(["speed_m_s", "cost", "max_abs_error_rad", "config"], kind="stable")
    return table.reset_index(drop=True)


def seed_counts(group: pd.DataFrame, requirement_rad: float) -> dict:
    """``seeds``: the noise seeds among a candidate's runs at one speed (1 without noise), ``seeds_meeting``:
    under how many every run (every condition, and member) meets the requirement; a noise-free run counts
    under every seed."""
    noisy = group["noise_rad"] > 0
    seeds = sorted(set(group.loc[noisy, "seed"])) or [None]

    def ok(runs) -> bool:
        return not runs["diverged"].any() and bool((runs["max_abs_error_rad"] <= requirement_rad).all())

    meeting = sum(ok(group[~noisy | (group["seed"] == s)] if s is not None else group) for s in seeds)
    return {"seeds": len(seeds), "seeds_meeting": int(meeting)}


def ensemble_columns(group: pd.DataFrame) -> dict:
    """An ensemble candidate's figures at one speed: per member its worst case over the conditions, then
    their spread and verdict (:func:`archsim.loop.ensemble.figures`); ``max_abs_error_rad`` stays the
    worst member's, which is what :func:`meets` judges."""
    per_member = group.groupby("member", sort=True)
    f = figures(per_member["max_abs_error_rad"].max().tolist(), [None] * per_member.ngroups,
                [max(v, key=VERDICTS.index) for _, v in per_member["verdict"]], per_member["diverged"].any().tolist())
    e = f["max_abs_error_rad"]
    return {"verdict": f["verdict"], "ensemble": f["members"], "straddles": "/".join(f["straddles"]) or None,
            "members_stopped": f["stopped"], "max_abs_error_median": e["median"], "max_abs_error_min": e["min"],
            "max_abs_error_max": e["max"]}


def meets(row, requirement_rad: float) -> bool:
    """No run diverged and every max |e| is within the requirement: under noise seeds, under
    :data:`SEED_FRACTION` of them (all, so the same rule)."""
    if row.get("seeds", 1) > 1:
        return row["seeds_meeting"] >= math.ceil(SEED_FRACTION * row["seeds"] - 1e-9)
    return not row["diverged"] and row["max_abs_error_rad"] <= requirement_rad


def exclusions(records: list[dict], requirement_rad: float) -> dict:
    """Why the simulated candidates that do not meet the requirement do not: ``diverged`` (some run did),
    ``over_requirement`` (max |e| over it); ``some_seeds``: of those, how many meet it under some noise
    seeds but not all."""
    out = {"diverged": 0, "over_requirement": 0, "some_seeds": 0}
    for r in records:
        if meets(r, requirement_rad):
            continue
        out["diverged" if r["diverged"] else "over_requirement"] += 1
        out["some_seeds"] += int(r.get("seeds", 1) > 1 and r["seeds_meeting"] > 0)
    return out


def choose(table: pd.DataFrame, speed: float, requirement_rad: float) -> dict:
    """The recommendation at one speed (module docstring), its margins, the next cheaper and the Pareto front."""
    rows = table[table["speed_m_s"] == float(speed)] if len(table) else table
    out = {"speed_m_s": float(speed), "requirement_rad": float(requirement_rad), "found": False, "best": None,
           "next_cheaper": None, "pareto": [], "simulated": int(len(rows)), "excluded": exclusions([], 0.0)}
    if not len(rows):
        return out
    records = rows.to_dict("records")
    out["excluded"] = exclusions(records, requirement_rad)
    ok = [r for r in records if meets(r, requirement_rad)]
    if ok:
        best = min(ok, key=lambda r: (r["cost"], r["max_abs_error_rad"], r["config"]))
        out["found"] = True
    else:
        best = min(records, key=lambda r: (_effective(r["max_abs_error_rad"], r["diverged"]), r["cost"], r["config"]))
    out["best"] = best
    cheaper = [r for r in records if r["cost"] < best["cost"]]
    if cheaper:
        top = max(r["cost"] for r in cheaper)
        out["next_cheaper"] = min((r for r in cheaper if r["cost"] == top),
                                  key=lambda r: (_effective(r["max_abs_error_rad"], r["diverged"]), r["config"]))
    out["pareto"] = pareto(records)
    return out


def pareto(records: list[dict]) -> list[dict]:
    """The candidates no other beats on both cost and error, cheapest first; diverged runs left out."""
    front, lowest = [], math.inf
    for r in sorted((r for r in records if not r["diverged"]), key=lambda r: (r["cost"], r["max_abs_error_rad"],
                                                                              r["config"])):
        if r["max_abs_error_rad"] < lowest:
            front.append(r)
            lowest = r["max_abs_error_rad"]
    return front


