"""The discrete-event simulation of a plan: per-sample jobs of tasks on SimPy resources.

An architecture is compiled into a :class:`Plan`: named resources
(processors, the array's control unit, buses) and :class:`Stage` s, each a
template of :class:`Task` s that is instantiated once per sample (or every
``every`` samples).  A :class:`Simulation` holds no configuration of its own.

Data between tasks are *versioned data*: a task ``provides`` a datum (for
example ``"theta->ctl"``, Theta as delivered to the control processor) and
version k of it is ready when every task providing it in the job of sample
k has finished.  A task may

- ``wait`` for the newest version <= k + offset of a datum (a hard
  dependency: the unlagged recursion waits for Theta(k-1), P(k-1)), and
- ``latch`` a datum: it reads whatever version is ready when it starts, but
  none newer than k (a soft dependency: the pipeline's controller at k uses
  the newest Theta it has, which is Theta(k - N)); the simulation records that
  version, and the lag N_k >= 0 follows from the schedule.

Overrun (deadline) rule: job k of a stage *misses* if it has not finished
when job k + every of the same stage becomes ready (its release time has come
and the data it waits for from other stages are there): the processor would
have to start the next sample's work before this one is done (thesis Sect.
5.3.2: "each module ... does the required computations in 16 ms").  Policy
``"late"``: the next job queues and starts late.  Policy ``"skip"``: the next
job of a skippable stage is dropped (its data keep their older version, and a
job whose input from another stage was dropped is dropped too); stages that
output torque are never skipped.

Within a job, a processor runs its tasks in the order they are listed (its
program: each task waits for the previous one on the same first resource).
Resources are SimPy ``PriorityResource`` s served by (sample, stage, program
order), so an earlier sample's work goes first and traces are deterministic.  Jitter stretches each compute task by ``1 + jitter_frac * u``,
``u ~ U[0, 1)`` drawn from ``numpy.random.default_rng(seed)`` in order of
task start.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np
import simpy

KINDS = ("compute", "broadcast", "transfer")
RESOURCE_KINDS = ("cpu", "pe", "cu", "bus")
POLICIES = ("late", "skip")
_INITIAL = -1  # version index of the initial Theta / P (before sample 0)


@dataclass(frozen=True)
class Task:
    """One piece of work of a stage's per-sample job.

    Attributes
    ----------
    name : str
        Unique within its stage (``"step2.pe3"``).
    resources : tuple of str
        Acquired in this order and held for the whole duration; the first is
        the processor it runs on (a transfer holds its sender and the bus).
    duration_us : float
        Nominal duration.
    kind : {"compute", "broadcast", "transfer"}
    after : tuple of str
        Tasks of the same job that must finish first.
    waits : tuple of (str, int)
        ``(datum, offset)``: the newest version <= k + offset must be ready.
    provides, latches : tuple of str
        Data this task delivers / reads at its start (see module docstring).
    release_s : float or None
        Earliest start, seconds after the sample instant; None = the stage's.
    step : str
        The task-graph step it computes (``"2"``, ``"invert"``), for reports.
    """

    name: str
    resources: tuple[str, ...]
    duration_us: float
    kind: str = "compute"
    after: tuple[str, ...] = ()
    waits: tuple[tuple[str, int], ...] = ()
    provides: tuple[str, ...] = ()
    latches: tuple[str, ...] = ()
    release_s: float | None = None
    step: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"task {self.name}: kind {self.kind!r} not in {KINDS}")
        if not self.resources:
            raise ValueError(f"task {self.name}: no resource")
        if self.duration_us < 0:
            raise ValueError(f"task {self.name}: negative duration")


@dataclass(frozen=True)
class Stage:
    """A group of tasks instantiated every ``every`` samples, released at ``k T + release_s``."""

    name: str
    tasks: tuple[Task, ...]
    release_s: float = 0.0
    every: int = 1
    skippable: bool = True
    deadline: bool = True
    relay: bool = False  # moves data between stages: a task whose input was skipped is dropped

    def __post_init__(self):
        names = [t.name for t in self.tasks]
        if len(set(names)) != len(names):
            raise ValueError(f"stage {self.name}: duplicate task names")
        for t in self.tasks:
            for a in t.after:
                if a not in names:
                    raise ValueError(f"stage {self.name}: task {t.name} after unknown {a}")


@dataclass(frozen=True)
class Plan:
    """A compiled architecture: resources, stages and what the Timing is read from.

    Attributes
    ----------
    resources : dict
        Resource name -> kind (cpu, pe, cu, bus), in display order.
    output_stage, output_tasks :
        The torque is out when these tasks of the stage's job have finished
        (per-sample latency and control delay).
    lag_stage, lag_datum :
        The controller's latch of Theta: N_k = k - version latched.
    id_lag : tuple of (stage, datum)
        Latches of the identifier's own Theta / P (steps 1-2), reported.
    """

    name: str
    period_s: float
    resources: dict[str, str]
    stages: tuple[Stage, ...]
    output_stage: str
    output_tasks: tuple[str, ...]
    lag_stage: str | None = None
    lag_datum: str | None = None
    id_lag: tuple[tuple[str, str], ...] = ()
    counted: tuple[str, ...] = ()
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        for r, kind in self.resources.items():
            if kind not in RESOURCE_KINDS:
                raise ValueError(f"resource {r}: kind {kind!r}")
        for st in self.stages:
            for t in st.tasks:
                for r in t.resources:
                    if r not in self.resources:
                        raise ValueError(f"task {st.name}.{t.name} uses unknown resource {r}")


class _CountingEnvironment(simpy.Environment):
    """SimPy environment that counts processed events (for the benchmark)."""

    def __init__(self):
        super().__init__()
        self.n_events = 0

    def step(self):
        self.n_events += 1
        super().step()


@dataclass
class _Job:
    stage: str
    sample: int
    release_s: float
    ready_s: float = math.nan
    finish_s: float = math.nan
    skipped: bool = False
    reason: str = ""
    done: simpy.Event | None = None
    tasks_done: dict = field(default_factory=dict)
    program_prev: dict = field(default_factory=dict)
    dropped: set = field(default_factory=set)


@dataclass
class RawSchedule:
    """What a :class:`Simulation` records; :class:`archsim.arch.result.ScheduleResult` interprets it."""

    trace: list[dict]
    jobs: list[_Job]
    latches: list[dict]
    ready: dict[str, dict[int, float]]
    n_events: int
    end_s: float


class Simulation:
    """Run a :class:`Plan` for ``samples`` sample periods."""

    def __init__(self, plan: Plan, samples: int, overrun: str = "late", jitter_frac: float = 0.0, seed: int = 0):
        if overrun not in POLICIES:
            raise ValueError(f"overrun {overrun!r} not in {POLICIES}")
        self.plan = plan
        self.samples = int(samples)
        self.overrun = overrun
        self.jitter_frac = float(jitter_frac)
        self.rng = np.random.default_rng(seed)
        self.env = _CountingEnvironment()
        self.res = {name: simpy.PriorityResource(self.env, capacity=1) for name in plan.resources}
        self.trace: list[dict] = []
        self.jobs: list[_Job] = []
        self.latches: list[dict] = []
        self.ready: dict[str, dict[int, float]] = {}
        self.producer: dict[str, Stage] = {}
        for st in plan.stages:
            for t in st.tasks:
                for d in t.provides:
                    if d in self.producer and self.producer[d].name != st.name:
                        raise ValueError(f"datum {d} provided by two stages")
                    self.producer[d] = st
                    self.ready.setdefault(d, {})
            for t in st.tasks:
                for d, _ in t.waits:
                    if d not in self.producer and d not in {x for s in plan.stages for y in s.tasks for x in y.provides}:
                        raise ValueError(f"task {st.name}.{t.name} waits for {d}, which nothing provides")
        self.events: dict[tuple[str, int], simpy.Event] = {}
        self._log: dict[str, tuple[list[float], list[int]]] = {}
        self.skipped_versions: set[tuple[str, int]] = set()
        self.last_job: dict[str, _Job] = {}
        self.stage_index = {st.name: i for i, st in enumerate(plan.stages)}

    # -- versioned data ----------------------------------------------------
    def version(self, datum: str, index: int) -> int:
        """Newest version <= index the producer stage makes (``-1`` = initial)."""
        st = self.producer[datum]
        if index < 0:
            return _INITIAL
        v = (min(index, self.samples - 1) // st.every) * st.every
        return v

    def event(self, datum: str, v: int) -> simpy.Event:
        key = (datum, v)
        if key not in self.events:
            ev = self.env.event()
            if v == _INITIAL:
                ev.succeed()
            self.events[key] = ev
        return self.events[key]

    def newest_ready(self, datum: str, now: float, upto: int | None = None) -> int:
        """Newest version ready at time ``now`` (ties count as ready), and not later than sample ``upto``.

        A job of sample k reads no version newer than k: a controller running
        late must not take a Theta identified from a later sample than its own
        (the closed loop cannot use parameters from the future; the lag N_k
        would be negative).
        """
        times, best = self._log.get(datum, ([], []))
        i = bisect.bisect_right(times, now + 1e-12)
        v = best[i - 1] if i else _INITIAL
        if upto is None or v <= upto:
            return v
        ready = self.ready[datum]
        step = self.producer[datum].every
        for w in range(self.version(datum, upto), -1, -step):  # only when the reader is behind: found at once
            t = ready.get(w)
            if t is not None and t <= now + 1e-12:
                return w
        return _INITIAL

    def _record_ready(self, datum: str, v: int):
        self.ready[datum][v] = self.env.now
        times, best = self._log.setdefault(datum, ([], []))
        times.append(self.env.now)  # appended in time order: prefix maxima answer newest_ready
        best.append(max(v, best[-1]) if best else v)

    # -- processes ---------------------------------------------------------
    def run(self) -> RawSchedule:
        T = self.plan.period_s
        for st in self.plan.stages:
            for k in range(0, self.samples, st.every):
                self.env.process(self._job(st, k, k * T + st.release_s))
        self.env.run()
        return RawSchedule(self.trace, self.jobs, self.latches, self.ready, self.env.n_events, self.env.now)

    def _external_waits(self, st: Stage, k: int) -> list[tuple[str, int]]:
        out = []
        for t in st.tasks:
            for d, off in t.waits:
                if self.producer[d].name != st.name:
                    out.append((d, self.version(d, k + off)))
        return out

    def _job(self, st: Stage, k: int, release_s: float):
        env = self.env
        job = _Job(st.name, k, release_s, done=env.event())
        self.jobs.append(job)
        if release_s > env.now:
            yield env.timeout(release_s - env.now)
        ext = self._external_waits(st, k)
        if st.skippable and not st.relay:
            if ext:
                yield simpy.AllOf(env, [self.event(d, v) for d, v in ext])
            job.ready_s = env.now
            prev = self.last_job.get(st.name)
            cascade = any((d, v) in self.skipped_versions for d, v in ext)
            overrun = prev is not None and not prev.done.triggered
            if cascade or (overrun and self.overrun == "skip" and st.deadline):
                job.skipped = True
                job.reason = "input skipped" if cascade else f"sample {prev.sample} still running"
                self._skip(st, k, prev)
                return
            self._spawn(st, k, job, prev)
        else:
            prev = self.last_job.get(st.name)
            self._spawn(st, k, job, prev)
            if ext:
                yield simpy.AllOf(env, [self.event(d, v) for d, v in ext])
            job.ready_s = env.now

    def _skip(self, st: Stage, k: int, prev: _Job | None):
        """Dropped job: its data versions resolve when the previous job's do, never as 'ready'."""
        provided = {d for t in st.tasks for d in t.provides}
        for d in provided:
            self.skipped_versions.add((d, k))
            older = self.event(d, self.version(d, k - 1))
            mine = self.event(d, k)
            self.env.process(self._chain(older, mine))
        # the stage's 'last executed job' stays prev

    def _chain(self, older: simpy.Event, mine: simpy.Event):
        yield older
        if not mine.triggered:
            mine.succeed()

    def _spawn(self, st: Stage, k: int, job: _Job, prev: _Job | None):
        env = self.env
        self.last_job[st.name] = job
        last_on: dict[str, str] = {}
        for t in st.tasks:
            job.tasks_done[t.name] = env.event()
            first = t.resources[0]
            if self.plan.resources[first] == "bus":  # bus-only moves are not part of a program
                continue
            if first in last_on:
                job.program_prev[t.name] = last_on[first]
            last_on[first] = t.name
        for order, t in enumerate(st.tasks):
            env.process(self._task(st, k, job, t, order))
        providers: dict[str, list[str]] = {}
        for t in st.tasks:
            for d in t.provides:
                providers.setdefault(d, []).append(t.name)
        for d, names in providers.items():
            env.process(self._deliver(d, k, [job.tasks_done[x] for x in names], job, names))
        env.process(self._finish(job))

    def _deliver(self, datum: str, k: int, evs: list[simpy.Event], job: _Job, names: list[str]):
        yield simpy.AllOf(self.env, evs)
        ev = self.event(datum, k)
        if any(n in job.dropped for n in names):  # a relay dropped it: no new version
            self.skipped_versions.add((datum, k))
            older = self.event(datum, self.version(datum, k - 1))
            if not older.triggered:
                yield older
        else:
            self._record_ready(datum, k)
        if not ev.triggered:
            ev.succeed()

    def _finish(self, job: _Job):
        yield simpy.AllOf(self.env, list(job.tasks_done.values()))
        job.finish_s = self.env.now
        job.done.succeed()

    def _task(self, st: Stage, k: int, job: _Job, t: Task, order: int):
        env = self.env
        T = self.plan.period_s
        release = k * T + (st.release_s if t.release_s is None else t.release_s)
        if release > env.now:
            yield env.timeout(release - env.now)
        deps = [job.tasks_done[a] for a in t.after]
        if job.program_prev.get(t.name):  # a processor runs its tasks of a job in program order
            deps.append(job.tasks_done[job.program_prev[t.name]])
        deps += [self.event(d, self.version(d, k + off)) for d, off in t.waits]
        if deps:
            yield simpy.AllOf(env, deps)
        ready = env.now
        if st.relay and any((d, self.version(d, k + off)) in self.skipped_versions for d, off in t.waits):
            job.dropped.add(t.name)
            job.tasks_done[t.name].succeed()
            return
        prio = (k, self.stage_index[st.name], order)
        reqs = []
        for r in t.resources:
            req = self.res[r].request(priority=prio)
            yield req
            reqs.append((r, req))
        start = env.now
        dur_s = t.duration_us * 1e-6
        if self.jitter_frac > 0 and t.kind == "compute":
            dur_s *= 1.0 + self.jitter_frac * float(self.rng.random())
        if dur_s > 0:
            yield env.timeout(dur_s)
        for r, req in reqs:
            self.res[r].release(req)
        finish = env.now
        for d in t.latches:  # read at the start; looked up now so ties at the start instant count as ready
            v = self.newest_ready(d, start, k)
            self.latches.append({"stage": st.name, "sample": k, "task": t.name, "datum": d,
                                 "version": v, "time_s": start})
        for r, _ in reqs:
            self.trace.append({"sample": k, "stage": st.name, "task": t.name, "step": t.step,
                               "kind": t.kind, "resource": r, "ready_s": ready,
                               "start_s": start, "finish_s": finish})
        job.tasks_done[t.name].succeed()
