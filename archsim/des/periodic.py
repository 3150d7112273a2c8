"""Periodic schedules: detect that a simulation's complete state repeats, and extend its records.

With jitter off the DES is deterministic: what happens after an instant depends
only on the state at that instant and on how many samples are left to release.
At every sample boundary t = kT (every event before kT processed, none at or
after it) the :class:`Detector` writes the complete state down *relative to the
boundary*: times minus kT, samples and data versions minus k.  When the state at
boundary k2 equals the one at k1 < k2, the schedule is periodic with period
p = k2 - k1 from k1 on, and the run of K samples is the run of K - p samples
with the records made between k1 T and k2 T inserted once more, p samples and
pT later (:func:`extend`).  The proof, what the state holds and why the
comparison needs exact (integer) times are in docs/des.md.

The state (:meth:`Detector.snapshot`) is everything the rest of the run can
read: every live SimPy process (which generator, where it is suspended, its
local variables, the event it waits for), every event such a process or a
resource refers to (triggered or not, processed or not, its callbacks in
order), the order of the pending timeouts (ties are served in that order),
each resource's holder and queue, the open jobs, each stage's last executed
job, and per datum the versions a future reader can ask for (ready, skipped,
triggered).  A generator local the snapshot does not know is an error, not
something left out.

An overloaded machine under ``late`` never repeats relative to the boundary,
but once saturated it may repeat relative to its processing front (the oldest
open job): p samples processed in D > pT a period.  :func:`drift_run` simulates
a probe of :data:`PROBE_SAMPLES` samples, the :class:`DriftDetector` looks for
such a lock, and :func:`~archsim.des.records.extend_drift` builds the K-sample
records (docs/des.md, "Saturated schedules").  The records are extended in
:mod:`archsim.des.records`.
"""

from __future__ import annotations

import simpy

from archsim.des.records import INITIAL as _INITIAL, TICKS_PER_S, RawSchedule
from archsim.des.records import extend_drift, release_limited

_PENDING = simpy.events.PENDING
#: Generator locals that are not state: the simulation itself, the environment, constants.
_SKIP = frozenset({"self", "env"})
_TIMES = frozenset({"release_ticks", "release", "ready", "start", "finish"})
_PLAIN = frozenset({"d", "datum", "r", "names", "order", "dur", "cascade", "overrun"})
_EVENTS = frozenset({"ev", "older", "mine", "req"})
_EVENT_LISTS = frozenset({"deps", "evs"})


class Detector:
    """Watches a :class:`~archsim.des.simulation.Simulation` at sample boundaries for a repeated state."""

    def __init__(self, sim):
        self.sim = sim
        self.active = True
        self.lock: dict | None = None
        self.seen: dict[str, int] = {}
        # Give up (simulate every sample) once this many jobs are open: a backlog that keeps
        # growing never repeats, and snapshots of it would cost more than the run.
        self.max_open = 4 * len(sim.plan.stages) + 4
        self.backlog = False  # gave up because of it (the drift shortcut may apply: DriftDetector)
        self.boundaries = 0

    def at_boundary(self, k: int) -> None:
        sim = self.sim
        if k >= sim.samples:
            self.active = False
            return
        if len(sim.open_jobs) > self.max_open:
            self.active = False
            self.backlog = True
            return
        sim.procs = {p for p in sim.procs if p.is_alive}
        self.boundaries += 1
        key = self.snapshot(k)
        k1 = self.seen.get(key)
        if k1 is None:
            self.seen[key] = k
            return
        p = k - k1
        reps = (sim.samples - sim.max_created - 1) // p  # extra copies of the period the horizon leaves room for
        self.active = False
        if reps >= 1:
            sim.horizon = sim.samples - reps * p
            self.lock = {"from_sample": k1, "period_samples": p, "locked_at": k, "copies": reps,
                         "simulated_samples": sim.horizon}

    # -- the state, relative to boundary k ---------------------------------------
    def snapshot(self, k: int) -> str:
        sim = self.sim
        desc = _Describer(sim, k, k * sim.T)
        procs = sorted(desc.process(proc) for proc in sim.procs)
        queue = desc.queue()
        resources = desc.resources()
        jobs = sorted(repr((desc.job_id(job), job.release_ticks - desc.tb,
                            None if job.ready_ticks is None else job.ready_ticks - desc.tb, sorted(job.dropped)))
                      for job in desc.noted_jobs(sim.open_jobs.values()))
        last = tuple((st, desc.job_id(j), j.done.triggered) for st, j in sorted(sim.last_job.items()))
        data = self._data(k, desc.note, desc.vrel)
        return repr((procs, queue, resources, jobs, last, data, desc.described()))

    def _data(self, k: int, note, vrel) -> tuple:
        sim = self.sim
        samples = [j.sample for j in sim.open_jobs.values()] + [j.sample for j in sim.last_job.values()] + [k]
        return _versions(sim, k, note, vrel, samples, sim.max_created)


def _versions(sim, k: int, note, vrel, samples: list[int], hi: int) -> tuple:
    """Per datum, the versions up to ``hi`` a reader of a sample still to come (at or after the oldest
    of ``samples``) may ask for: ready, skipped, triggered."""
    max_off = max([-off for st in sim.plan.stages for t in st.tasks for _, off in t.waits] + [0])
    lo = min(samples) - max_off - 1
    out = []
    for d in sorted(sim.producer):
        every = sim.producer[d].every
        ready = sim.ready[d]
        w = sim.version(d, lo)
        while w >= 0 and w not in ready:
            w -= every
        first = max(w, 0)
        flags = []
        for v in range(first, hi + 1, every):
            ev = sim.events.get((d, v))
            if ev is not None:
                note(ev)
            flags.append((v - k, v in ready, (d, v) in sim.skipped_versions,
                          None if ev is None else ev.triggered))
        out.append((d, vrel(w) if w >= 0 else "init", tuple(flags)))
    return tuple(out)


class _Describer:
    """Writes processes, events, queues and jobs down relative to sample ``k`` and time ``tb`` (ticks).

    ``own_release``: a process's release locals (``release_ticks``, ``release``) are written relative to
    its own sample's k T, not to ``tb`` (a saturated schedule's releases are behind it: they are read
    no more).  The events referred to are noted on the way and described by :meth:`described`.
    """

    def __init__(self, sim, k: int, tb: int, own_release: bool = False):
        self.sim, self.k, self.tb, self.own_release = sim, k, tb, own_release
        self.events: dict[int, simpy.Event] = {}
        self._idents: dict[int, tuple] = {}  # ident() by id: every object it sees is alive while it describes

    def ident(self, obj):
        key = id(obj)
        found = self._idents.get(key)
        if found is None:
            found = self._idents[key] = self._ident(obj)
        return found

    def vrel(self, v):
        return "init" if v == _INITIAL else v - self.k

    def job_id(self, job):
        return None if job is None else ("job", job.stage, job.sample - self.k)

    def _ident(self, obj):
        k, sim = self.k, self.sim
        d = getattr(obj, "_arch", None)
        if isinstance(obj, simpy.Process):
            return (d[0], d[1], d[2] - k, d[3])
        if d is not None:
            if d[0] == "data":
                return ("data", d[1], self.vrel(d[2]))
            return (d[0], d[1], d[2] - k) + tuple(d[3:])
        if isinstance(obj, simpy.Timeout):
            return ("timeout", obj._at - self.tb)
        if isinstance(obj, simpy.resources.resource.PriorityRequest):
            pk, si, order = obj.priority
            return ("req", sim.res_name[id(obj.resource)], pk - k, si, order)
        if isinstance(obj, simpy.events.Condition):
            return ("allof", tuple(self.ident(e) for e in obj._events))
        if isinstance(obj, simpy.PriorityResource):
            return ("resource", sim.res_name[id(obj)])
        raise RuntimeError(f"periodic snapshot: no identity for {obj!r}")

    def note(self, ev):
        if ev is not None and id(ev) not in self.events:
            self.events[id(ev)] = ev
            if isinstance(ev, simpy.events.Condition):
                for e in ev._events:
                    self.note(e)

    def local(self, name, value, own: int):
        if name in ("release_ticks", "release") and self.own_release:
            return ("own", value - own * self.sim.T)
        if name in _TIMES:
            return value - self.tb
        if name in _PLAIN:
            return value
        if name == "k":
            return value - self.k
        if name == "v":
            return self.vrel(value)
        if name in ("st", "t"):
            return value.name
        if name in ("job", "prev"):
            return self.job_id(value)
        if name == "ext":
            return tuple((d, self.vrel(v)) for d, v in value)
        if name == "prio":
            return (value[0] - self.k,) + tuple(value[1:])
        if name in _EVENTS:
            self.note(value)
            return self.ident(value)
        if name in _EVENT_LISTS:
            for e in value:
                self.note(e)
            return tuple(self.ident(e) for e in value)
        if name == "reqs":
            for _, e in value:
                self.note(e)
            return tuple((r, self.ident(e)) for r, e in value)
        raise RuntimeError(f"periodic snapshot: generator local {name!r} is not described")

    def process(self, proc) -> str:
        sim = self.sim
        frame = proc._generator.gi_frame
        locs = frame.f_locals
        own = proc._arch[2]
        state = tuple((n, self.local(n, v, own)) for n, v in sorted(locs.items()) if n not in _SKIP)
        if self.own_release and "ready" in locs and locs.get("ready") == locs.get("release"):
            # ready at its own release (it waited for nothing, or for what was there): a function of its
            # sample, like the release (a task ready later, at a release after the lock, is refused by
            # records.release_limited)
            state = tuple((n, ("own", v - own * sim.T) if n == "ready" else d)
                          for (n, d), v in zip(state, (locs[n] for n, _ in state)))
        latched = ()
        if "start" in locs and "finish" not in locs:  # running: its latches read the past only
            latched = tuple(self.vrel(sim.newest_ready(d, locs["start"], locs["k"])) for d in locs["t"].latches)
        self.note(proc._target)
        return repr((self.ident(proc), proc._generator.gi_code.co_name, frame.f_lasti, state, latched,
                     self.ident(proc._target) if proc._target is not None else None))

    def queue(self) -> list:
        out = []
        for at, prio, _, ev in sorted(self.sim.env._queue, key=lambda e: e[:3]):
            self.note(ev)
            out.append((at - self.tb, prio, self.ident(ev)))
        return out

    def resources(self, keep=lambda req: True) -> list:
        out = []
        for name, res in self.sim.res.items():
            users = [r for r in res.users if keep(r)]
            queued = [r for r in res.queue if keep(r)]
            for req in users + queued:
                self.note(req)
            out.append((name, tuple(self.ident(r) for r in users), tuple(self.ident(r) for r in queued)))
        return out

    def noted_jobs(self, jobs):
        """The jobs, their ``done`` and task events noted."""
        for job in jobs:
            self.note(job.done)
            for e in job.tasks_done.values():
                self.note(e)
            yield job

    def described(self) -> list:
        """Every noted event: triggered, processed, its callbacks in order (they resume in that order)."""
        return sorted(repr((self.ident(e), e._value is not _PENDING, e.callbacks is None,
                            getattr(e, "_count", None),
                            tuple((cb.__func__.__name__, self.ident(cb.__self__)) for cb in (e.callbacks or ()))))
                      for e in self.events.values())


# -- saturated schedules: the state relative to the processing front ----------------
#: Samples a drift probe simulates (docs/des.md, "Saturated schedules"): a schedule of more samples
#: that falls behind at a constant rate is this run with its period inserted.  The short probe is
#: tried first (a single CPU locks within it); a plan that needs a deeper tail gets the long one.
PROBE_SAMPLES = 48
LONG_PROBE_SAMPLES = 96


def drift_possible(sim) -> bool:
    """Whether the drift shortcut may apply: ``late``, no jitter, nothing skipped, waits only backwards."""
    return (sim.overrun == "late" and sim.jitter_frac == 0 and not sim.skipped_versions
            and sim.samples >= 2 * PROBE_SAMPLES  # fewer: the probe would cost about what it saves
            and all(off <= 0 for st in sim.plan.stages for t in st.tasks for _, off in t.waits))


class DriftDetector:
    """Watches a probe run (every job released early) at its front instants for a repeated front state.

    The front is the oldest open job's sample f; a front instant is the first event instant t after
    f changed, the state taken before it (everything before t processed, nothing at t).  The state
    (:meth:`snapshot`) has three parts: per stage, the *dormant* tail, the open jobs from a_s to the
    newest, each released and untouched (every process of it waits for an event not triggered, a
    condition none of whose events has triggered, or a queued request) and all written down alike
    relative to their own sample and release (one description per stage, and a_s - f); everything
    else (the *active* part) relative to f and t, as :class:`Detector` writes it, its release times
    relative to their own sample (they are behind it).  Looked for only once every job of the probe
    is released, with a bounded active part and a dormant tail at least ``reach`` samples deep.
    """

    def __init__(self, sim):
        self.sim = sim
        self.active = True
        self.lock: dict | None = None
        self.seen: dict[str, tuple] = {}
        self.front: int | None = None
        plan = sim.plan
        every = {d: sim.producer[d].every for d in sim.producer}
        # how far back (in samples) a job's waits reach: the jobs whose events it can wait for
        self.reach = max([-off + every[d] - 1 for st in plan.stages for t in st.tasks for d, off in t.waits] + [0])
        rel = max(list(sim.rel.values()) + list(sim.stage_rel.values()) + [0])
        last = max(((sim.horizon - 1) // st.every) * st.every for st in plan.stages)
        self.released_by = last * sim.T + rel  # every job and task of the run is released by then
        self.max_active = 4 * len(plan.stages) + 4
        self.ext = {st.name: bool(sim._external_waits(st, 0)) for st in plan.stages}
        self.tails: dict[int, str] = {}  # a dormant job's description: it stays so until the job is touched

    def at_instant(self, t: int) -> None:
        sim = self.sim
        if not sim.open_jobs:
            return
        f = min(j.sample for j in sim.open_jobs.values())
        if f == self.front:
            return
        self.front = f
        if t <= self.released_by:
            return
        state = self.snapshot(f, t)
        if state is None:
            return
        key, starts = state
        if max(starts.values()) + self.reach >= sim.horizon:  # the tail is too short for any later lock
            self.active = False
            return
        prev = self.seen.get(key)
        if prev is None:
            self.seen[key] = (f, t, starts)
            return
        f1, t1, starts1 = prev
        p, shift = f - f1, t - t1
        if (p <= 0 or shift < p * sim.T or any(p % st.every for st in sim.plan.stages)
                or max(starts1.values()) + p + self.reach > sim.horizon):
            return
        self.active = False
        self.lock = {"lock": "drift", "from_sample": f1, "period_samples": p, "locked_at": f,
                     "from_tick": t1, "locked_tick": t, "shift_ticks": shift, "period_s": shift / TICKS_PER_S,
                     "copies": (sim.samples - sim.horizon) // p, "simulated_samples": sim.horizon}

    def _dormant(self, job, procs, st) -> str | None:
        """Job ``job``'s state relative to its own sample and release, if it is dormant; else None."""
        if job.done.triggered or any(e.triggered for e in job.tasks_done.values()):
            return None
        if (job.ready_ticks is not None) if self.ext[st.name] else (job.ready_ticks != job.release_ticks):
            return None
        for proc in procs:
            target = proc._target
            if target is None or target.triggered:
                return None
            if isinstance(target, simpy.events.Condition) and any(e.triggered for e in target._events):
                return None
        known = self.tails.get(id(job))
        if known is None:
            desc = _Describer(self.sim, job.sample, job.release_ticks, own_release=True)
            known = repr((sorted(desc.process(proc) for proc in procs),
                          sorted(repr((desc.job_id(j), sorted(j.dropped))) for j in desc.noted_jobs([job])),
                          desc.described()))
            self.tails[id(job)] = known
        return known

    def snapshot(self, f: int, t: int):
        """(key, {stage: a_s}) of the state before instant t with front f, or None (no dormant tail)."""
        sim = self.sim
        by_job: dict[tuple, list] = {}
        for proc in sim.procs:
            if proc.is_alive:
                by_job.setdefault(proc._arch[1:3], []).append(proc)
        jobs = {(j.stage, j.sample): j for j in sim.open_jobs.values()}
        starts, tails, dormant = {}, [], set()
        for st in sim.plan.stages:
            mine = sorted(k for s, k in jobs if s == st.name)
            # the newest jobs lack the successors that will wait for them in a longer run: dormant, written alike
            # from the newest sample whose successors within reach all exist
            edge = sim.horizon - 1 - self.reach
            top = a = prev = None
            for k in reversed(mine):
                if prev is not None and k != prev - st.every:
                    break
                d = self._dormant(jobs[(st.name, k)], by_job.get((st.name, k), ()), st)
                if d is None or (top is not None and d != top):
                    break
                prev = k
                if k <= edge:
                    top, a = d, k
            if top is None:
                return None
            starts[st.name] = a
            dormant.update((st.name, k) for k in mine if k >= a)
            tails.append((st.name, a - f, top))
        active = [j for key, j in jobs.items() if key not in dormant]
        if len(active) > self.max_active:
            return None
        desc = _Describer(sim, f, t, own_release=True)
        names = [st.name for st in sim.plan.stages]
        procs = sorted(desc.process(proc) for key, ps in by_job.items() if key not in dormant for proc in ps)
        queue = desc.queue()
        resources = desc.resources(lambda req: (names[req.priority[1]], req.priority[0]) not in dormant)
        job_rows = sorted(repr((desc.job_id(j), j.ready_ticks - t if self.ext[j.stage] and j.ready_ticks is not None
                                else None, sorted(j.dropped))) for j in desc.noted_jobs(active))
        hi = max(a - st.every for st, a in zip(sim.plan.stages, starts.values()))
        data = _versions(sim, f, desc.note, desc.vrel, [j.sample for j in active] + [f], hi)
        return repr((procs, queue, resources, job_rows, data, tuple(tails), desc.described())), starts


def drift_run(sim) -> RawSchedule | None:
    """The K-sample records of ``sim``'s plan from a probe of :data:`PROBE_SAMPLES` samples (then, if
    that finds no lock, of :data:`LONG_PROBE_SAMPLES`, when K >= twice it) with a drift lock, or None
    (no lock: simulate every sample).  The probe's horizon H is congruent to K modulo the period (a
    second probe of the same length if the first is not)."""
    for base in (PROBE_SAMPLES, LONG_PROBE_SAMPLES):
        if sim.samples < 2 * base:
            break
        raw = _drift_probe(sim, base)
        if raw is not None:
            return raw
    return None


def _drift_probe(sim, horizon: int) -> RawSchedule | None:
    """:func:`drift_run` with probes of ``horizon`` samples (and its congruent correction)."""
    for _ in range(2):
        probe = type(sim)(sim.plan, sim.samples, sim.overrun, 0.0, 0, periodic=False)
        probe.horizon = horizon
        detector = probe.run_probe(DriftDetector(probe))
        sim.env.n_events += probe.env.n_events  # ``events`` counts what was simulated, a probe that fails too
        lock = detector.lock
        if lock is None:
            return None
        off = (sim.samples - horizon) % lock["period_samples"]
        if off:
            horizon += off
            if horizon >= sim.samples:
                return None
            continue
        raw = probe.raw_schedule()
        end = raw.end_ticks + lock["copies"] * lock["shift_ticks"]
        last_release = (max(((sim.samples - 1) // st.every) * st.every for st in sim.plan.stages) * sim.T
                        + max(list(sim.rel.values()) + list(sim.stage_rel.values())))
        jc = raw.job_cols
        if (last_release >= end or (jc["finish_s"] < 0).any() or jc["skipped"].any()
                or release_limited(raw, lock, probe)):
            return None  # the K-sample run would end at a release, or the probe is not what the proof needs
        return extend_drift(raw, lock, probe, sim.env.n_events)
    return None


__all__ = ["Detector", "DriftDetector", "busy_ticks", "drift_possible", "drift_run", "extend", "extend_drift", "rows_where"]
