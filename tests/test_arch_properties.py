"""Properties of every schedule the DES makes, over random architectures (hypothesis).

For random configs of every architecture kind (array with 1-12 PEs, each bank split and law placement, pipelines
of 1-4 modules with any grouping of their steps on 1-3 processors each, uniprocessors, dual-rate with random or derived
M, the hierarchy; random op and bus times, jitter, both overrun
policies; each with an algorithm it can host, docs/architectures.md), checked from the trace against the plan,
never against the simulation's own bookkeeping:

- an exclusive resource (every CPU, PE, CU and bus is a capacity-1 resource)
  never runs two tasks at once;
- no task starts before its inputs exist: its release time, the tasks of its
  job it comes after (and the previous task of its processor's program), and
  the version of each datum it waits for, which is ready when every task
  providing that version has finished (a dropped version: the older one);
- a latched datum is a version that was ready when the task started, and the
  newest one ready then;
- every task of every job that ran ran once, on exactly its resources, for its
  duration (times 1 + jitter for compute);
- the schedule's lag N_k, derived from the latches, is never negative: the
  controller never uses a Theta later than its own sample.

And an algorithm a kind cannot host is a ConfigError naming the file, never a
schedule of something else.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from archsim.arch import build_plan, load_config
from archsim.des.records import TICKS_PER_S, ticks
from archsim.des.plan import Plan
from archsim.des.simulation import Simulation
from archsim.des.result import ScheduleResult
from archsim.errors import ConfigError

EPS = 1e-12  # s; times are sums of a few hundred durations of >= 1e-9 s

_DIR = Path(tempfile.mkdtemp(prefix="archsim-arch-props-"))
RLS_STEPS = ["1", "2", "3", "4", "5", "6", "7i", "7ii", "7iii"]


# -- configs ------------------------------------------------------------------------------

def _keys(controller: str | None = None, identifier: str | None = None, lag_mode: str | None = None) -> tuple:
    return tuple(f'{k} = "{v}"' for k, v in (("controller", controller), ("identifier", identifier),
                                            ("lag_mode", lag_mode)) if v is not None)


#: The algorithm keys a file may carry: none (actc/thesis, literal), actc alone (actc/kalman,
#: compensated), each identifier with a graph in each lag mode, and the fixed-model laws.
ADAPTIVE = (_keys(), _keys("actc"), *(_keys("actc", i, m) for i in ("thesis", "kalman")
                                      for m in (None, "literal", "compensated")))
FIXED = (_keys("ct"), _keys("pid"), _keys("pid-gravity"))
FROZEN = _keys("actc", "frozen")   # actc with a fixed Theta: no identifier update to schedule
ALGORITHMS = (*ADAPTIVE, *FIXED, FROZEN)
#: What each kind (dual-rate: each variant) hosts (docs/architectures.md, "What each kind can host").
#: The uniprocessor hosts every algorithm (actc/frozen reads no Theta: nothing identifies one).
HOSTS = {
    "uniprocessor": (*ADAPTIVE, *FIXED, FROZEN),
    "array": ADAPTIVE,
    "pipeline": ADAPTIVE,
    "dual-rate.identifier": ADAPTIVE,
    "dual-rate.model": (_keys("ct"), FROZEN),
    "hierarchy": (_keys("pid"),),
}
CANNOT_HOST = {kind: tuple(a for a in ALGORITHMS if a not in hosted)
               for kind, hosted in HOSTS.items() if kind != "uniprocessor"}


def algorithm_keys(text: str) -> tuple:
    """The algorithm lines of a config, as in :data:`ALGORITHMS`."""
    return tuple(x for x in text.splitlines() if x.split(" = ")[0] in ("controller", "identifier", "lag_mode"))


def _id(x) -> str:
    """``actc/thesis/literal`` for the keys of a test case (``default`` for none)."""
    if not isinstance(x, tuple):
        return x
    return "/".join(v.split('"')[1] for v in x) or "default"


def _time(lo: float, hi: float):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def common(draw) -> list[str]:
    lines = [f"joints = {draw(st.integers(1, 6))}",
             f"period_s = {draw(st.floats(2e-5, 0.02)):.17g}",
             f'overrun = "{draw(st.sampled_from(["late", "skip"]))}"']
    if draw(st.booleans()):
        lines.append(f"unit_us = {draw(st.floats(1e-3, 50.0)):.17g}")
    else:
        lines += [f"t_mul_us = {draw(_time(1e-3, 50.0)):.17g}", f"t_add_us = {draw(_time(1e-3, 50.0)):.17g}",
                  f"t_div_us = {draw(_time(1e-3, 50.0)):.17g}"]
    lines += [f"bus_word_us = {draw(_time(1e-3, 20.0)):.17g}", f"broadcast_word_us = {draw(_time(1e-3, 20.0)):.17g}"]
    if draw(st.booleans()):
        lines += [f"jitter_frac = {draw(st.floats(0.0, 1.0)):.17g}", f"seed = {draw(st.integers(0, 2**31))}"]
    return lines


def _chunks(draw, items: list, most: int) -> list[list]:
    """``items`` cut into 1..most contiguous non-empty pieces."""
    k = draw(st.integers(1, min(most, len(items))))
    cuts = sorted(draw(st.lists(st.integers(1, len(items) - 1), min_size=k - 1, max_size=k - 1, unique=True))) \
        if k > 1 else []
    bounds = [0, *cuts, len(items)]
    return [items[a:b] for a, b in zip(bounds, bounds[1:])]


@st.composite
def architecture(draw, kind: str, variant: str | None = None, algorithms: tuple | None = None) -> tuple[str, int]:
    """(TOML text, samples to schedule) with one of ``algorithms`` (default: those the kind hosts, :data:`HOSTS`);
    ``variant`` fixes a dual-rate's."""
    lines = [f'arch = "{kind}"', *draw(common())]
    host = kind
    if kind == "uniprocessor":
        lines += [f'control_cpu = "{draw(st.sampled_from(["shared", "separate"]))}"',
                  f'controller_theta = "{draw(st.sampled_from(["fresh", "newest"]))}"']
    elif kind == "array":
        pes = draw(st.integers(1, 12))
        lines += [f"pes = {pes}", f'controller_theta = "{draw(st.sampled_from(["fresh", "newest"]))}"',
                  f'bank_split = "{draw(st.sampled_from(["output", "parameter"]))}"',
                  f'law_on = "{draw(st.sampled_from(["cpu", "pes"] + (["pes-reserved"] if pes > 1 else [])))}"']
    elif kind == "dual-rate":
        variant = variant or draw(st.sampled_from(["identifier", "model"]))
        every = draw(st.one_of(st.just('"auto"'), st.integers(1, 5).map(str)))
        lines.append(f'variant = "{variant}"')
        host = f"dual-rate.{variant}"
        if variant == "identifier":
            lines += [f"id_pes = {draw(st.integers(1, 6))}", f"id_every = {every}",
                      f'id_mode = "{draw(st.sampled_from(["skip", "period"]))}"']
        else:
            lines.append(f"model_every = {every}")
    elif kind == "hierarchy":
        period = float(next(x for x in lines if x.startswith("period_s")).split("=")[1])
        lines += [f"master_period_s = {draw(st.integers(1, 8)) * period:.17g}",
                  f"master_work_us = {draw(_time(1e-3, 1e4)):.17g}",
                  f"setpoint_words = {draw(st.integers(0, 3))}"]
    elif kind == "pipeline":
        lines.append(f'handoff = "{draw(st.sampled_from(["latched", "asap"]))}"')
        for mi, module in enumerate(_chunks(draw, RLS_STEPS, 4)):
            lines += ["", "[[module]]", f'name = "m{mi + 1}"']
            # groups: any partition of the module's steps (a group runs its steps in graph order)
            for group in _chunks(draw, draw(st.permutations(module)), 3):
                group = sorted(group, key=RLS_STEPS.index)
                lines += ["[[module.group]]", "steps = [" + ", ".join(f'"{s}"' for s in group) + "]",
                          f"processors = {draw(st.integers(1, 3))}"]
    algorithm = draw(st.sampled_from(HOSTS[host] if algorithms is None else algorithms))
    top = lines.index("") if "" in lines else len(lines)  # top-level keys before a pipeline's [[module]]s
    lines[top:top] = algorithm
    return "\n".join(lines) + "\n", draw(st.integers(1, 5))


def schedule_of(text: str, samples: int):
    path = Path(tempfile.mkstemp(suffix=".toml", dir=_DIR)[1])
    path.write_text(text)
    try:
        cfg = load_config(str(path))
        plan = build_plan(cfg)
        raw = Simulation(plan, samples, cfg.overrun, cfg.jitter_frac, cfg.seed).run()
        res = ScheduleResult.from_raw(plan, raw, samples, cfg.overrun, cfg.resolved(), str(path))
    finally:
        path.unlink()
    return cfg, plan, raw, res


# -- the checker ------------------------------------------------------------------------------

def check_schedule(plan: Plan, raw, samples: int, jitter_frac: float) -> dict:
    """Assert the properties of the module docstring; returns a few counts for reporting.

    Times are on the DES clock: the period, releases and durations on picosecond ticks.
    """
    T = ticks(plan.period_s) / TICKS_PER_S
    stages = {s.name: s for s in plan.stages}
    task_of = {(s.name, t.name): t for s in plan.stages for t in s.tasks}
    # 1. exclusive resources
    by_resource: dict[str, list] = {}
    for row in raw.trace:
        by_resource.setdefault(row["resource"], []).append((row["start_s"], row["finish_s"]))
    for resource, spans in by_resource.items():
        assert plan.resources[resource] in ("cpu", "pe", "cu", "bus")
        busy_until = -math.inf
        for start, finish in sorted(spans):
            assert start >= busy_until - EPS, f"{resource}: a task starts at {start} while another runs until {busy_until}"
            busy_until = max(busy_until, finish)
    # task instances: one per (stage, sample, task), on exactly its resources, for its duration
    rows_of: dict[tuple, list] = {}
    for row in raw.trace:
        rows_of.setdefault((row["stage"], row["sample"], row["task"]), []).append(row)
    runs = {}
    for key, rows in rows_of.items():
        stage, k, name = key
        task = task_of[(stage, name)]
        assert sorted(r["resource"] for r in rows) == sorted(task.resources), key
        assert len({(r["start_s"], r["finish_s"]) for r in rows}) == 1, key
        start, finish = rows[0]["start_s"], rows[0]["finish_s"]
        d = round(task.duration_us * 1e6) / TICKS_PER_S
        stretch = 1.0 + (jitter_frac if task.activity == "compute" else 0.0)
        assert d - EPS <= finish - start <= d * stretch + EPS, (key, finish - start, d)
        runs[key] = (start, finish)
    jobs = {(j.stage, j.sample): j for j in raw.jobs}
    for (stage, k), job in jobs.items():
        st_ = stages[stage]
        ran = [t.name for t in st_.tasks if (stage, k, t.name) in runs]
        if job.skipped:
            assert not ran, (stage, k)
        elif not st_.relay:  # a relay drops the moves of dropped data; every other job runs whole
            assert len(ran) == len(st_.tasks), (stage, k, set(t.name for t in st_.tasks) - set(ran))
    # versioned data: which stage provides each datum, and when a version is ready
    providers: dict[str, tuple[str, list[str]]] = {}
    for s in plan.stages:
        for t in s.tasks:
            for d in t.provides:
                providers.setdefault(d, (s.name, []))[1].append(t.name)

    def version(d: str, index: int) -> int:
        if index < 0:
            return -1
        every = stages[providers[d][0]].every
        return (min(index, samples - 1) // every) * every

    def ready(d: str, v: int) -> float | None:
        """When version v of d was produced: all its providers finished; None if it was not (dropped)."""
        stage, names = providers[d]
        fins = [runs[(stage, v, n)][1] for n in names if (stage, v, n) in runs]
        return max(fins) if len(fins) == len(names) else None

    def ready_bound(d: str, v: int) -> float:
        """The earliest a consumer of version v may start (a dropped version resolves with the older one)."""
        if v < 0:
            return -math.inf
        r = ready(d, v)
        if r is not None:
            return r
        stage, names = providers[d]
        present = [runs[(stage, v, n)][1] for n in names if (stage, v, n) in runs]
        return max([*present, ready_bound(d, version(d, v - 1))])

    # program order: the task before each one on its processor within the job
    program_prev = {}
    for s in plan.stages:
        last: dict[str, str] = {}
        for t in s.tasks:
            first = t.resources[0]
            if plan.resources[first] == "bus":
                continue
            if first in last:
                program_prev[(s.name, t.name)] = last[first]
            last[first] = t.name
    # 2. nothing starts before its inputs exist
    for (stage, k, name), (start, _) in runs.items():
        st_ = stages[stage]
        task = task_of[(stage, name)]
        release = k * T + ticks(st_.release_s if task.release_s is None else task.release_s) / TICKS_PER_S
        assert start >= release - EPS, (stage, k, name, "before its release")
        before = list(task.after) + ([program_prev[(stage, name)]] if (stage, name) in program_prev else [])
        for a in before:
            if (stage, k, a) in runs:
                assert start >= runs[(stage, k, a)][1] - EPS, (stage, k, name, "before", a)
        for d, off in task.waits:
            bound = ready_bound(d, version(d, k + off))
            assert start >= bound - EPS, (stage, k, name, "before", d, version(d, k + off))
    # 3. latches read the newest version ready at the start, of this sample or earlier
    for lat in raw.latches:
        k = lat["sample"]
        start = runs[(lat["stage"], k, lat["task"])][0]
        assert lat["time_s"] == start
        d, v = lat["datum"], lat["version"]
        assert v <= k, (lat, "a version of a later sample")
        if v >= 0:
            r = ready(d, v)
            assert r is not None and r <= start + EPS, (lat, r)
        for w in range(max(v + 1, 0), min(k, samples - 1) + 1):
            r = ready(d, w) if (providers[d][0], w) in jobs else None
            assert r is None or r > start - 1e-9, (lat, "a newer version was ready", w, r)
    return {"tasks": len(runs), "latches": len(raw.latches)}


def check_result(res: ScheduleResult, plan: Plan, samples: int) -> None:
    """What the closed loop gets: lags >= 0 (no Theta from a later sample) and a valid Timing."""
    assert len(res.lag) == samples and min(res.lag) >= 0, res.lag
    for lags in res.id_lag.values():
        assert min(lags) >= 0, lags
    tim = res.timing()
    assert tim.lag_samples >= 0 and tim.control_delay_s >= 0
    assert len(res.trace) == len(res.trace.drop_duplicates(["sample", "stage", "task", "resource"]))


# -- the properties ----------------------------------------------------------------------------

KINDS = ["uniprocessor", "array", "pipeline", "dual-rate", "hierarchy"]
EXAMPLES = {"uniprocessor": 150, "array": 200, "pipeline": 250, "dual-rate": 200, "hierarchy": 100}


@pytest.mark.parametrize("kind", KINDS)
def test_schedules_respect_resources_and_data(kind):
    seen = {"examples": 0, "tasks": 0, "with misses": 0, "with skips": 0, "with latches": 0, "jitter": 0}
    algorithms = set()

    @settings(max_examples=EXAMPLES[kind], deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow])
    @given(architecture(kind))
    def prop(arch):
        text, samples = arch
        cfg, plan, raw, res = schedule_of(text, samples)
        counts = check_schedule(plan, raw, samples, cfg.jitter_frac)
        check_result(res, plan, samples)
        seen["examples"] += 1
        seen["tasks"] += counts["tasks"]
        seen["with misses"] += res.misses > 0
        seen["with skips"] += bool(res.jobs.skipped.any())
        seen["with latches"] += counts["latches"] > 0
        seen["jitter"] += cfg.jitter_frac > 0
        algorithms.add(algorithm_keys(text))

    prop()
    print(f"\n{kind}: {seen}")
    # the properties were exercised, on schedules that keep up and on ones that do not
    assert seen["examples"] >= EXAMPLES[kind] and seen["with misses"] > 0 and seen["jitter"] > 0
    assert seen["with latches"] > 0
    # which hosted algorithms the draws covered depends on hypothesis's choices; each is also
    # scheduled on its own (test_every_hosted_algorithm_schedules_within_the_properties)
    assert algorithms


@pytest.mark.parametrize("host, keys", [(h, a) for h, algs in HOSTS.items() for a in algs], ids=_id)
def test_every_hosted_algorithm_schedules_within_the_properties(host, keys):
    kind, _, variant = host.partition(".")

    @settings(max_examples=3, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
    @given(architecture(kind, algorithms=(keys,), variant=variant or None))
    def prop(arch):
        text, samples = arch
        cfg, plan, raw, res = schedule_of(text, samples)
        check_schedule(plan, raw, samples, cfg.jitter_frac)
        check_result(res, plan, samples)
        assert algorithm_keys(text) == keys

    prop()


@pytest.mark.parametrize("host, keys", [(h, a) for h, algs in CANNOT_HOST.items() for a in algs], ids=_id)
def test_an_algorithm_a_kind_cannot_host_is_a_config_error_naming_the_file(host, keys):
    kind, _, variant = host.partition(".")

    @settings(max_examples=10, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
    @given(architecture(kind, variant or None, (keys,)))
    def prop(arch):
        text, _ = arch
        path = Path(tempfile.mkstemp(suffix=".toml", dir=_DIR)[1])
        path.write_text(text)
        try:
            cfg = load_config(str(path))
            with pytest.raises(ConfigError) as err:
                build_plan(cfg)
        finally:
            path.unlink()
        assert err.value.key == "--algorithm" and err.value.where == cfg.where
        message = str(err.value)
        assert message.startswith(f"{path}: ") and f"{path.stem} ({kind})" in message
        assert cfg.algorithm.label in message   # what it was given, resolved: actc/thesis (literal)

    prop()


def test_the_shipped_architectures_satisfy_the_properties():
    from archsim.arch.config import ARCH_DIR

    for path in sorted(ARCH_DIR.glob("*.toml")):
        cfg, plan, raw, res = schedule_of(path.read_text(), 8)
        counts = check_schedule(plan, raw, 8, cfg.jitter_frac)
        check_result(res, plan, 8)
        assert counts["tasks"] > 0, path.name


def test_a_late_controller_never_takes_a_later_samples_theta():
    """Found by the properties: the control CPU overruns (12.4 ms of work per 9.8 ms period), the identifier
    skips samples 1-3, and by the time the controller of sample 3 starts, Theta(4) is out.  It used to latch
    it (N_3 = -1, and the Timing silently took max(N) over a sequence with a negative lag); a job of sample
    k now reads no version newer than k, so the controller of sample 3 uses Theta(0)."""
    text = ('arch = "array"\njoints = 6\nperiod_s = 0.009765625\noverrun = "skip"\nt_mul_us = 0.001\n'
            't_add_us = 33\nt_div_us = 0.001\nbus_word_us = 0.001\nbroadcast_word_us = 0.001\npes = 2\n'
            'controller_theta = "fresh"\n')
    cfg, plan, raw, res = schedule_of(text, 5)
    assert res.lag == [0, 1, 2, 3, 0]
    assert res.timing().lag_samples == 3
    check_schedule(plan, raw, 5, cfg.jitter_frac)


# -- the checker catches what it is for ------------------------------------------------------------

def _tiny():
    text = ('arch = "uniprocessor"\njoints = 1\nperiod_s = 0.0002\ncontrol_cpu = "separate"\n'
            'controller_theta = "fresh"\nt_mul_us = 1.0\nt_add_us = 2.0\nt_div_us = 4.0\n')
    return schedule_of(text, 2)


def test_checker_rejects_two_tasks_at_once_on_one_processor():
    cfg, plan, raw, _ = _tiny()
    check_schedule(plan, raw, 2, 0.0)
    # move step2 back by half of step1 (12 us): it now overlaps step1 on identifier.cpu
    for row in raw.trace:
        if row["task"] == "step2" and row["sample"] == 0:
            row["start_s"] -= 6e-6
            row["finish_s"] -= 6e-6
    with pytest.raises(AssertionError, match="identifier.cpu"):
        check_schedule(plan, raw, 2, 0.0)


def test_checker_rejects_a_task_before_its_input():
    cfg, plan, raw, _ = _tiny()
    # the controller's bias waits for Theta(k): start it before theta.send has finished
    for row in raw.trace:
        if row["task"] in ("bias", "rhs", "eliminate", "apply") and row["sample"] == 1:
            row["start_s"] -= 20e-6
            row["finish_s"] -= 20e-6
    with pytest.raises(AssertionError, match="theta->ctl"):
        check_schedule(plan, raw, 2, 0.0)
