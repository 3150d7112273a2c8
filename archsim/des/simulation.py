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

Time is kept in integer picoseconds (:data:`TICKS_PER_S`), so sums of
durations are exact and a schedule that repeats repeats bit for bit; the
:class:`RawSchedule` gives seconds.  With jitter off the simulation stops
once its complete state repeats and extends its records by the period
(:mod:`archsim.des.periodic`, docs/des.md).
"""

from __future__ import annotations

import bisect
import math
from heapq import heappush
from dataclasses import dataclass, field

import numpy as np
import simpy

from archsim.des.periodic import Detector, drift_possible, drift_run
from archsim.des.plan import POLICIES, Plan, Stage, Task
from archsim.des.records import (INITIAL as _INITIAL, JOB_FIELDS, LATCH_FIELDS, READY_FIELDS, TRACE_FIELDS, RawSchedule,
                                 extend, ticks)

_RELEASE_BASE = -(10**18)  # event ids of job releases: before every other event of their instant
_LATE = 2  # after SimPy's NORMAL (1): a processor freed at t is handed on after every other event at t


class _CountingEnvironment(simpy.Environment):
    """SimPy environment that counts processed events and orders job releases first.

    A job's release timeout gets the event id ``release_key`` (negative): among
    events of the same instant and priority it goes first, stage by stage and
    sample by sample, as if every release had been scheduled at t = 0.
    """

    def __init__(self):
        super().__init__()
        self.n_events = 0
        self._next_key: int | None = None

    def schedule(self, event, priority=simpy.events.NORMAL, delay=0):
        if self._next_key is None:
            eid = next(self._eid)
        else:
            eid, self._next_key = self._next_key, None
        heappush(self._queue, (self._now + delay, priority, eid, event))

    def release_timeout(self, delay: int, key: int) -> simpy.Timeout:
        self._next_key = key
        to = self.timeout(delay)
        to._at = self._now + delay
        return to

    def step(self):
        self.n_events += 1
        super().step()


@dataclass
class _Job:
    stage: str
    sample: int
    release_ticks: int        # ticks, as every time of a running simulation
    ready_ticks: int | None = None
    finish_ticks: int | None = None
    skipped: bool = False
    reason: str = ""
    blocked_by: int | None = None  # skipped because this sample of the stage was still running
    done: simpy.Event | None = None
    tasks_done: dict = field(default_factory=dict)
    program_prev: dict = field(default_factory=dict)
    dropped: set = field(default_factory=set)


class Simulation:
    """Run a :class:`Plan` for ``samples`` sample periods.

    ``periodic`` (default on; never taken with jitter): stop once the schedule's
    complete state repeats and extend the records by its period
    (:mod:`archsim.des.periodic`); off, every sample is simulated.
    """

    def __init__(self, plan: Plan, samples: int, overrun: str = "late", jitter_frac: float = 0.0, seed: int = 0,
                 periodic: bool = True):
        if overrun not in POLICIES:
            raise ValueError(f"overrun {overrun!r} not in {POLICIES}")
        self.plan = plan
        self.samples = int(samples)
        self.horizon = self.samples  # jobs of samples >= horizon are not created (lowered once periodic)
        self.overrun = overrun
        self.jitter_frac = float(jitter_frac)
        self.periodic = bool(periodic) and self.jitter_frac == 0
        self.rng = np.random.default_rng(seed)
        self.env = _CountingEnvironment()
        self.T = ticks(plan.period_s)
        if self.T <= 0:
            raise ValueError(f"period {plan.period_s} s is below one clock tick")
        self.res = {name: simpy.PriorityResource(self.env, capacity=1) for name in plan.resources}
        self.res_name = {id(r): name for name, r in self.res.items()}
        self.dur = {(st.name, t.name): int(round(t.duration_us * 10**6)) for st in plan.stages for t in st.tasks}
        self.rel = {(st.name, t.name): ticks(st.release_s if t.release_s is None else t.release_s)
                    for st in plan.stages for t in st.tasks}
        self.stage_rel = {st.name: ticks(st.release_s) for st in plan.stages}
        self.trace: list[tuple] = []
        self.jobs: list[_Job] = []
        self.latches: list[tuple] = []
        self.ready_log: list[tuple] = []
        self.ready: dict[str, dict[int, int]] = {}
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
        self._log: dict[str, tuple[list[int], list[int]]] = {}
        self.skipped_versions: set[tuple[str, int]] = set()
        self.last_job: dict[str, _Job] = {}
        self.stage_index = {st.name: i for i, st in enumerate(plan.stages)}
        self.labels: list[str] = []
        self.label: dict[str, int] = {}
        for name in ["", "input skipped", *plan.resources]:
            self._code(name)
        for st in plan.stages:
            self._code(st.name)
            for t in st.tasks:
                for name in (t.name, t.step, t.activity, *t.resources, *t.provides, *t.latches, *(d for d, _ in t.waits)):
                    self._code(name)
        self.procs: set = set()          # live processes (for the periodic detector's snapshot)
        self.open_jobs: dict[int, _Job] = {}  # created, neither finished nor skipped
        self.max_created = -1            # newest sample a job was created for

    def _code(self, name: str) -> int:
        if name not in self.label:
            self.label[name] = len(self.labels)
            self.labels.append(name)
        return self.label[name]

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
            ev._arch = ("data", datum, v)
            if v == _INITIAL:
                ev.succeed()
            self.events[key] = ev
        return self.events[key]

    def newest_ready(self, datum: str, now: int, upto: int | None = None) -> int:
        """Newest version ready at time ``now`` (ties count as ready), and not later than sample ``upto``.

        A job of sample k reads no version newer than k: a controller running
        late must not take a Theta identified from a later sample than its own
        (the closed loop cannot use parameters from the future; the lag N_k
        would be negative).
        """
        times, best = self._log.get(datum, ([], []))
        i = bisect.bisect_right(times, now)
        v = best[i - 1] if i else _INITIAL
        if upto is None or v <= upto:
            return v
        ready = self.ready[datum]
        step = self.producer[datum].every
        for w in range(self.version(datum, upto), -1, -step):  # only when the reader is behind: found at once
            t = ready.get(w)
            if t is not None and t <= now:
                return w
        return _INITIAL

    def _record_ready(self, datum: str, v: int):
        self.ready[datum][v] = self.env.now
        self.ready_log.append((self.label[datum], v, self.env.now))
        times, best = self._log.setdefault(datum, ([], []))
        times.append(self.env.now)  # appended in time order: prefix maxima answer newest_ready
        best.append(max(v, best[-1]) if best else v)

    # -- processes ---------------------------------------------------------
    def _process(self, gen, desc: tuple):
        proc = self.env.process(gen)
        proc._arch = desc
        self.procs.add(proc)
        return proc

    def _timeout(self, delay: int) -> simpy.Timeout:
        to = self.env.timeout(delay)
        to._at = self.env.now + delay
        return to

    def _new_job(self, st: Stage, k: int):
        self.max_created = max(self.max_created, k)
        self._process(self._job(st, k), ("job", st.name, k, ""))

    def run(self) -> RawSchedule:
        for st in self.plan.stages:
            self._new_job(st, 0)
        detector = Detector(self) if self.periodic and self.samples > 1 else None
        env = self.env
        if detector is None:
            env.run()
        else:
            boundary = self.T
            while detector.active:
                t = env.peek()
                if t == math.inf:
                    break
                while t >= boundary and detector.active:
                    detector.at_boundary(boundary // self.T)
                    boundary += self.T
                env.step()
            if detector.backlog and drift_possible(self):  # falling behind: a probe may find it does so periodically
                raw = drift_run(self)
                if raw is not None:
                    return raw
            env.run()
        raw = self.raw_schedule()
        if detector is not None and detector.lock is not None:
            raw = extend(raw, detector.lock, self)
        return raw

    def run_probe(self, detector):
        """Run to the end (horizon as set), showing ``detector`` every instant before its events are processed."""
        for st in self.plan.stages:
            self._new_job(st, 0)
        env, last = self.env, None
        while detector.active:
            t = env.peek()
            if t == math.inf:
                break
            if t != last:
                detector.at_instant(t)
                last = t
            env.step()
        env.run()
        return detector

    def raw_schedule(self) -> RawSchedule:
        """The records of what was simulated."""
        cols = self._columns()
        return RawSchedule(*cols, n_events=self.env.n_events, end_ticks=int(self.env.now), labels=tuple(self.labels))

    def _columns(self):
        def cols(rows: list[tuple], names: tuple[str, ...]) -> dict:
            data = np.array(rows, dtype=np.int64).reshape(len(rows), len(names))
            return {name: data[:, i].copy() for i, name in enumerate(names)}

        order = sorted(self.jobs, key=lambda j: (self.stage_index[j.stage], j.sample))  # as extend() gives them
        jobs = [(self.label[j.stage], j.sample, j.release_ticks, -1 if j.ready_ticks is None else j.ready_ticks,
                 -1 if j.finish_ticks is None else j.finish_ticks, j.skipped, self.label[j.reason if j.blocked_by is None else ""],
                 -1 if j.blocked_by is None else j.blocked_by) for j in order]
        job_cols = cols(jobs, JOB_FIELDS)
        job_cols["skipped"] = job_cols["skipped"].astype(bool)
        return cols(self.trace, TRACE_FIELDS), cols(self.latches, LATCH_FIELDS), cols(self.ready_log, READY_FIELDS), job_cols

    def _external_waits(self, st: Stage, k: int) -> list[tuple[str, int]]:
        out = []
        for t in st.tasks:
            for d, off in t.waits:
                if self.producer[d].name != st.name:
                    out.append((d, self.version(d, k + off)))
        return out

    def _job(self, st: Stage, k: int):
        env = self.env
        release_ticks = k * self.T + self.stage_rel[st.name]
        if release_ticks > env.now:
            yield env.release_timeout(release_ticks - env.now, _RELEASE_BASE + self.stage_index[st.name] * 10**9 + k)
        if k + st.every < self.horizon:
            self._new_job(st, k + st.every)
        job = _Job(st.name, k, release_ticks, done=env.event())
        job.done._arch = ("done", st.name, k)
        self.jobs.append(job)
        self.open_jobs[id(job)] = job
        ext = self._external_waits(st, k)
        if st.skippable and not st.relay:
            if ext:
                yield simpy.AllOf(env, [self.event(d, v) for d, v in ext])
            job.ready_ticks = env.now
            prev = self.last_job.get(st.name)
            cascade = any((d, v) in self.skipped_versions for d, v in ext)
            overrun = prev is not None and not prev.done.triggered
            if cascade or (overrun and self.overrun == "skip" and st.deadline):
                job.skipped = True
                if cascade:
                    job.reason = "input skipped"
                else:
                    job.reason, job.blocked_by = f"sample {prev.sample} still running", prev.sample
                del self.open_jobs[id(job)]
                self._skip(st, k, prev)
                return
            self._spawn(st, k, job, prev)
        else:
            prev = self.last_job.get(st.name)
            self._spawn(st, k, job, prev)
            if ext:
                yield simpy.AllOf(env, [self.event(d, v) for d, v in ext])
            job.ready_ticks = env.now

    def _skip(self, st: Stage, k: int, prev: _Job | None):
        """Dropped job: its data versions resolve when the previous job's do, never as 'ready'."""
        provided = {d for t in st.tasks for d in t.provides}
        for d in sorted(provided):
            self.skipped_versions.add((d, k))
            older = self.event(d, self.version(d, k - 1))
            mine = self.event(d, k)
            self._process(self._chain(older, mine), ("chain", st.name, k, d))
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
            job.tasks_done[t.name] = ev = env.event()
            ev._arch = ("tdone", st.name, k, t.name)
            first = t.resources[0]
            if self.plan.resources[first] == "bus":  # bus-only moves are not part of a program
                continue
            if first in last_on:
                job.program_prev[t.name] = last_on[first]
            last_on[first] = t.name
        for order, t in enumerate(st.tasks):
            self._process(self._task(st, k, job, t, order), ("task", st.name, k, t.name))
        providers: dict[str, list[str]] = {}
        for t in st.tasks:
            for d in t.provides:
                providers.setdefault(d, []).append(t.name)
        for d, names in providers.items():
            self._process(self._deliver(d, k, [job.tasks_done[x] for x in names], job, names),
                          ("deliver", st.name, k, d))
        self._process(self._finish(job), ("finish", st.name, k, ""))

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
        job.finish_ticks = self.env.now
        self.open_jobs.pop(id(job), None)
        job.done.succeed()

    def _task(self, st: Stage, k: int, job: _Job, t: Task, order: int):
        env = self.env
        release = k * self.T + self.rel[(st.name, t.name)]
        if release > env.now:
            yield self._timeout(release - env.now)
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
        dur = self.dur[(st.name, t.name)]
        if self.jitter_frac > 0 and t.activity == "compute":
            dur = int(round(dur * (1.0 + self.jitter_frac * float(self.rng.random()))))
        if dur > 0:
            yield self._timeout(dur)
        finish = env.now
        # The processor is handed on at the end of the instant, after everything that finishing makes
        # ready at it (the program's next task, a waiting stage) has asked for it: the highest-priority
        # ready task gets it, as on a non-preemptive priority scheduler.
        freed = simpy.Event(env)
        freed.callbacks.append(lambda _ev, reqs=tuple(reqs): [self.res[r].release(q) for r, q in reqs])
        freed._ok, freed._value = True, None
        env.schedule(freed, priority=_LATE)
        for d in t.latches:  # read at the start; looked up now so ties at the start instant count as ready
            v = self.newest_ready(d, start, k)
            self.latches.append((self.label[st.name], k, self.label[t.name], self.label[d], v, start, finish))
        names = self.label
        for r, _ in reqs:
            self.trace.append((k, names[st.name], names[t.name], names[t.step], names[t.activity], names[r], ready, start,
                               finish))
        job.tasks_done[t.name].succeed()
