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
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import simpy

from archsim.arch.records import INITIAL as _INITIAL, RawSchedule

_PENDING = simpy.events.PENDING
#: Generator locals that are not state: the simulation itself, the environment, constants.
_SKIP = frozenset({"self", "env"})
_TIMES = frozenset({"release_s", "release", "ready", "start", "finish"})
_PLAIN = frozenset({"d", "datum", "r", "names", "order", "dur", "cascade", "overrun"})
_EVENTS = frozenset({"ev", "older", "mine", "req"})
_EVENT_LISTS = frozenset({"deps", "evs"})


class Detector:
    """Watches a :class:`~archsim.arch.des.Simulation` at sample boundaries for a repeated state."""

    def __init__(self, sim):
        self.sim = sim
        self.active = True
        self.lock: dict | None = None
        self.seen: dict[str, int] = {}
        # Give up (simulate every sample) once this many jobs are open: a backlog that keeps
        # growing never repeats, and snapshots of it would cost more than the run.
        self.max_open = 4 * len(sim.plan.stages) + 4
        self.boundaries = 0

    def at_boundary(self, k: int) -> None:
        sim = self.sim
        if k >= sim.samples:
            self.active = False
            return
        if len(sim.open_jobs) > self.max_open:
            self.active = False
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
        tb = k * sim.T
        events: dict[int, simpy.Event] = {}

        def vrel(v):
            return "init" if v == _INITIAL else v - k

        def job_id(job):
            return None if job is None else ("job", job.stage, job.sample - k)

        def ident(obj):
            d = getattr(obj, "_arch", None)
            if isinstance(obj, simpy.Process):
                return (d[0], d[1], d[2] - k, d[3])
            if d is not None:
                if d[0] == "data":
                    return ("data", d[1], vrel(d[2]))
                return (d[0], d[1], d[2] - k) + tuple(d[3:])
            if isinstance(obj, simpy.Timeout):
                return ("timeout", obj._at - tb)
            if isinstance(obj, simpy.resources.resource.PriorityRequest):
                pk, si, order = obj.priority
                return ("req", sim.res_name[id(obj.resource)], pk - k, si, order)
            if isinstance(obj, simpy.events.Condition):
                return ("allof", tuple(ident(e) for e in obj._events))
            if isinstance(obj, simpy.PriorityResource):
                return ("resource", sim.res_name[id(obj)])
            raise RuntimeError(f"periodic snapshot: no identity for {obj!r}")

        def note(ev):
            if ev is not None and id(ev) not in events:
                events[id(ev)] = ev
                if isinstance(ev, simpy.events.Condition):
                    for e in ev._events:
                        note(e)

        def local(name, value):
            if name in _TIMES:
                return value - tb
            if name in _PLAIN:
                return value
            if name == "k":
                return value - k
            if name == "v":
                return vrel(value)
            if name in ("st", "t"):
                return value.name
            if name in ("job", "prev"):
                return job_id(value)
            if name == "ext":
                return tuple((d, vrel(v)) for d, v in value)
            if name == "prio":
                return (value[0] - k,) + tuple(value[1:])
            if name in _EVENTS:
                note(value)
                return ident(value)
            if name in _EVENT_LISTS:
                for e in value:
                    note(e)
                return tuple(ident(e) for e in value)
            if name == "reqs":
                for _, e in value:
                    note(e)
                return tuple((r, ident(e)) for r, e in value)
            raise RuntimeError(f"periodic snapshot: generator local {name!r} is not described")

        procs = []
        for proc in sim.procs:
            frame = proc._generator.gi_frame
            locs = frame.f_locals
            state = tuple((n, local(n, v)) for n, v in sorted(locs.items()) if n not in _SKIP)
            latched = ()
            if "start" in locs and "finish" not in locs:  # running: its latches read the past only
                latched = tuple(vrel(sim.newest_ready(d, locs["start"], locs["k"])) for d in locs["t"].latches)
            note(proc._target)
            procs.append(repr((ident(proc), proc._generator.gi_code.co_name, frame.f_lasti, state, latched,
                               ident(proc._target) if proc._target is not None else None)))
        procs.sort()
        queue = []
        for at, prio, _, ev in sorted(sim.env._queue, key=lambda e: e[:3]):
            note(ev)
            queue.append((at - tb, prio, ident(ev)))
        resources = []
        for name, res in sim.res.items():
            for req in list(res.users) + list(res.queue):
                note(req)
            resources.append((name, tuple(ident(r) for r in res.users), tuple(ident(r) for r in res.queue)))
        jobs = []
        for job in sim.open_jobs.values():
            note(job.done)
            for e in job.tasks_done.values():
                note(e)
            jobs.append(repr((job_id(job), job.release_s - tb, None if job.ready_s is None else job.ready_s - tb,
                              sorted(job.dropped))))
        jobs.sort()
        last = tuple((st, job_id(j), j.done.triggered) for st, j in sorted(sim.last_job.items()))
        data = self._data(k, note, vrel)
        described = sorted(repr((ident(e), e._value is not _PENDING, e.callbacks is None,
                                 getattr(e, "_count", None),
                                 tuple((cb.__func__.__name__, ident(cb.__self__)) for cb in (e.callbacks or ()))))
                           for e in events.values())
        return repr((procs, queue, resources, jobs, last, data, described))

    def _data(self, k: int, note, vrel) -> tuple:
        """Per datum, the versions a reader of a sample still to come may ask for."""
        sim = self.sim
        samples = [j.sample for j in sim.open_jobs.values()] + [j.sample for j in sim.last_job.values()] + [k]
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
            for v in range(first, sim.max_created + 1, every):
                ev = sim.events.get((d, v))
                if ev is not None:
                    note(ev)
                flags.append((v - k, v in ready, (d, v) in sim.skipped_versions,
                              None if ev is None else ev.triggered))
            out.append((d, vrel(w) if w >= 0 else "init", tuple(flags)))
        return tuple(out)


# -- extending the records ------------------------------------------------------
def _extend_rows(cols: dict, at_name: str, lock: dict, T: int, samples=(), times=(), versions=()) -> dict:
    """Rows before k1 T, the block [k1 T, k2 T) and ``copies`` more of it, then the rows from k2 T on,
    each copy and the tail shifted by p samples and p T more (a version -1, the initial one, and a
    sample -1, none, stay).  One array per column, filled in place."""
    k1, k2, p, reps = lock["from_sample"], lock["locked_at"], lock["period_samples"], lock["copies"]
    at = cols[at_name]
    pre, block, post = at < k1 * T, (at >= k1 * T) & (at < k2 * T), at >= k2 * T
    n_pre, n_block, n_post = int(pre.sum()), int(block.sum()), int(post.sum())
    total = n_pre + n_block * (reps + 1) + n_post
    out = {}
    for name, v in cols.items():
        col = np.empty(total, dtype=v.dtype)
        col[:n_pre] = v[pre]
        b = v[block]
        col[n_pre:n_pre + n_block] = b
        grid = col[n_pre + n_block:n_pre + n_block * (reps + 1)].reshape(reps, n_block)
        tail = v[post]
        step = p if (name in samples or name in versions) else p * T if name in times else 0
        if step:
            shifts = np.arange(1, reps + 1, dtype=np.int64)[:, None] * step
            grid[:] = b[None, :] + shifts
            shifted_tail = tail + reps * step
            if name in versions or name == "blocked_by":
                grid[:] = np.where(b[None, :] < 0, b[None, :], grid)
                shifted_tail = np.where(tail < 0, tail, shifted_tail)
            col[total - n_post:] = shifted_tail
        else:
            grid[:] = b[None, :]
            col[total - n_post:] = tail
        out[name] = col
    return out


class Extended(Mapping):
    """Columns of the K-sample run, built from the simulated run's on first read.

    The trace is the large record (a row per task and resource, every sample);
    a summary that needs only some rows (:func:`rows_where`) or a sum
    (:func:`busy_ticks`) is taken from the simulated rows, the same rows and the
    same integers as from the full columns.
    """

    def __init__(self, cols: dict, at_name: str, lock: dict, T: int, **shift):
        self.cols, self.at_name, self.lock, self.T, self.shift = cols, at_name, lock, T, shift
        self._full: dict | None = None

    def _get(self) -> dict:
        if self._full is None:
            self._full = _extend_rows(self.cols, self.at_name, self.lock, self.T, **self.shift)
        return self._full

    def __getitem__(self, name):
        return self._get()[name]

    def __iter__(self):
        return iter(self.cols)

    def __len__(self):
        return len(self.cols)

    def __getstate__(self):
        return {**self.__dict__, "_full": None}

    def where(self, mask: np.ndarray) -> dict:
        sub = {n: v[mask] for n, v in self.cols.items()}
        return _extend_rows(sub, self.at_name, self.lock, self.T, **self.shift)

    def copies(self) -> np.ndarray:
        """How many times each simulated row appears in the K-sample run (1, or 1 + copies in the block)."""
        at, k1, k2 = self.cols[self.at_name], self.lock["from_sample"], self.lock["locked_at"]
        block = (at >= k1 * self.T) & (at < k2 * self.T)
        return np.where(block, self.lock["copies"] + 1, 1)


def rows_where(cols: Mapping, select) -> dict:
    """The rows (all columns) for which ``select(cols) -> bool array`` holds, of plain or :class:`Extended` columns.

    ``select`` must not depend on samples or times (it is applied before the shift)."""
    if isinstance(cols, Extended):
        return cols.where(select(cols.cols))
    mask = select(cols)
    return {n: v[mask] for n, v in cols.items()}


def busy_ticks(cols: Mapping, n_labels: int) -> np.ndarray:
    """Per resource label: the summed durations (finish - start) of its trace rows, in ticks (exact)."""
    base = cols.cols if isinstance(cols, Extended) else cols
    times = (base["finish_s"] - base["start_s"]) * (cols.copies() if isinstance(cols, Extended) else 1)
    busy = np.zeros(n_labels, dtype=np.int64)
    np.add.at(busy, base["resource"], times)
    return busy


def extend(raw: RawSchedule, lock: dict, sim) -> RawSchedule:
    """The records of the full K-sample run, from those of the run of ``lock['simulated_samples']``.

    Every record is classified by the instant it was made (a trace row and a latch
    when their task finishes, a ready version when it is delivered, a job's
    release, ready and finish fields each at its own time); see docs/des.md.
    """
    T = sim.T
    trace = Extended(raw.trace_cols, "finish_s", lock, T, samples=("sample",), times=("ready_s", "start_s", "finish_s"))
    latches = _extend_rows(raw.latch_cols, "at_s", lock, T, samples=("sample",), times=("time_s", "at_s"),
                           versions=("version",))
    ready = _extend_rows(raw.ready_cols, "time_s", lock, T, times=("time_s",), versions=("version",))
    jobs = _extend_jobs(raw.job_cols, lock, T, sim)
    reps, p = lock["copies"], lock["period_samples"]
    info = dict(lock, events=raw.n_events)
    return RawSchedule(trace, latches, ready, jobs, n_events=raw.n_events,
                       end_ticks=raw.end_ticks + reps * p * T, labels=raw.labels, periodic=info)


def _extend_jobs(cols: dict, lock: dict, T: int, sim) -> dict:
    """Jobs: each field made at its own instant (release, ready + skip decision, finish), joined by (stage, sample)."""
    codes = np.array([sim.label[st.name] for st in sim.plan.stages], dtype=np.int64)
    si = np.full(len(sim.labels), -1, dtype=np.int64)
    si[codes] = np.arange(len(codes))
    K = sim.samples
    base = {"si": si[cols["stage"]], "sample": cols["sample"]}
    parts = {
        "release": ({**base, "release_s": cols["release_s"]}, "release_s", ("release_s",)),
        "ready": ({**base, "ready_s": cols["ready_s"], "skipped": cols["skipped"], "reason": cols["reason"],
                   "blocked_by": cols["blocked_by"]}, "ready_s", ("ready_s",)),
        "finish": ({**base, "finish_s": cols["finish_s"]}, "finish_s", ("finish_s",)),
    }
    n = len(codes) * K
    release = np.full(n, -1, dtype=np.int64)
    ready = np.full(n, -1, dtype=np.int64)
    finish = np.full(n, -1, dtype=np.int64)
    skipped = np.zeros(n, dtype=bool)
    blocked = np.full(n, -1, dtype=np.int64)
    reason = np.zeros(n, dtype=np.int64)
    for what, (c, at, times) in parts.items():
        if what == "finish":
            keep = c["finish_s"] >= 0
            c = {name: v[keep] for name, v in c.items()}
        ext = _extend_rows(c, at, lock, T, samples=("sample", "blocked_by"), times=times)
        idx = ext["si"] * K + ext["sample"]
        if what == "release":
            release[idx] = ext["release_s"]
        elif what == "ready":
            ready[idx], skipped[idx], reason[idx], blocked[idx] = (ext["ready_s"], ext["skipped"], ext["reason"],
                                                                   ext["blocked_by"])
        else:
            finish[idx] = ext["finish_s"]
    made = np.nonzero(release >= 0)[0]
    if (ready[made] < 0).any():
        raise RuntimeError("periodic extension: a job without its ready time (the decomposition is broken)")
    return {"stage": codes[made // K], "sample": made % K,
            "release_s": release[made], "ready_s": ready[made], "finish_s": finish[made],
            "skipped": skipped[made], "reason": reason[made], "blocked_by": blocked[made]}


__all__ = ["Detector", "extend"]
