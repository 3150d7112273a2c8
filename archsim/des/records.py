"""What a DES run records: columns of integer clock ticks, their views in seconds, and their extension.

:class:`RawSchedule` is what :class:`archsim.des.simulation.Simulation` returns;
:class:`archsim.des.result.ScheduleResult` interprets it.  The clock counts
picoseconds (docs/des.md).  When :mod:`archsim.des.periodic` finds a schedule
periodic (relative to the sample boundary: :func:`extend`) or drifting
(relative to its processing front: :func:`extend_drift`), the records of the
K-sample run are built here from the simulated run's, each record classified by
the instant it was made.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

INITIAL = -1  # version index of the initial Theta / P (before sample 0)
TICKS_PER_S = 10**12  # the simulation clock counts picoseconds


def ticks(seconds: float) -> int:
    """Seconds as clock ticks (picoseconds), rounded to the nearest."""
    return int(round(seconds * TICKS_PER_S))


@dataclass
class JobRecord:
    """One stage job as the :class:`RawSchedule` gives it (seconds; NaN = never happened)."""

    stage: str
    sample: int
    release_s: float
    ready_s: float
    finish_s: float
    skipped: bool
    reason: str


#: Record layouts (tuples, times in ticks), in the order a simulation appends them.
TRACE_FIELDS = ("sample", "stage", "task", "step", "activity", "resource", "ready_s", "start_s", "finish_s")
LATCH_FIELDS = ("stage", "sample", "task", "datum", "version", "time_s", "at_s")
READY_FIELDS = ("datum", "version", "time_s")
JOB_FIELDS = ("stage", "sample", "release_s", "ready_s", "finish_s", "skipped", "reason", "blocked_by")
#: Columns that hold names, as indices into :attr:`RawSchedule.labels`.
LABEL_FIELDS = ("stage", "task", "step", "activity", "resource", "datum")


@dataclass
class RawSchedule:
    """What a :class:`Simulation` records; :class:`archsim.des.result.ScheduleResult` interprets it.

    Columns (int64 numpy arrays, times in ticks: :data:`TICKS_PER_S`): ``trace_cols``
    (:data:`TRACE_FIELDS`), ``latch_cols`` (:data:`LATCH_FIELDS`), ``ready_cols``
    (:data:`READY_FIELDS`), ``job_cols`` (:data:`JOB_FIELDS`; -1 = not set); names
    (:data:`LABEL_FIELDS`, a job's reason) are indices into ``labels``.  The
    properties ``trace``, ``jobs``, ``latches`` and ``ready`` give them as rows in seconds (built once).
    ``periodic`` says where the schedule locked (:mod:`archsim.des.periodic`), empty if it did not.
    """

    trace_cols: dict
    latch_cols: dict
    ready_cols: dict
    job_cols: dict
    n_events: int
    end_ticks: int
    labels: tuple[str, ...] = ()
    periodic: dict = field(default_factory=dict)

    @property
    def end_s(self) -> float:
        return self.end_ticks / TICKS_PER_S

    def decoded(self, cols: dict, name: str) -> np.ndarray:
        """A column with its names spelt out (labels; a job's reason with the sample that blocked it)."""
        values = np.array(self.labels, dtype=object)[cols[name]] if len(cols[name]) else np.array([], dtype=object)
        if name == "reason":
            for i in np.nonzero(cols["blocked_by"] >= 0)[0]:
                values[i] = f"sample {cols['blocked_by'][i]} still running"
        return values

    def _rows(self, cols: dict, times: tuple[str, ...]) -> list[dict]:
        names = list(cols)
        data = [self.decoded(cols, n).tolist() if n in LABEL_FIELDS or n == "reason" else
                [x / TICKS_PER_S for x in cols[n].tolist()] if n in times else cols[n].tolist() for n in names]
        return [dict(zip(names, row)) for row in zip(*data)]

    @cached_property
    def trace(self) -> list[dict]:
        return self._rows(self.trace_cols, ("ready_s", "start_s", "finish_s"))

    @cached_property
    def latches(self) -> list[dict]:
        return self._rows(self.latch_cols, ("time_s", "at_s"))

    @cached_property
    def ready(self) -> dict[str, dict[int, float]]:
        out: dict[str, dict[int, float]] = {}
        c = self.ready_cols
        for d, v, t in zip(self.decoded(c, "datum").tolist(), c["version"].tolist(), c["time_s"].tolist()):
            out.setdefault(d, {})[v] = t / TICKS_PER_S
        return out

    @cached_property
    def jobs(self) -> list[JobRecord]:
        c = self.job_cols
        sec = lambda x: x / TICKS_PER_S if x >= 0 else math.nan  # noqa: E731
        cols = [self.decoded(c, n).tolist() if n in ("stage", "reason") else c[n].tolist() for n in JOB_FIELDS[:7]]
        return [JobRecord(st, k, sec(r), sec(a), sec(f), bool(sk), why) for st, k, r, a, f, sk, why in zip(*cols)]


# -- extending the records ------------------------------------------------------
def task_offsets(sim) -> tuple[np.ndarray, np.ndarray]:
    """[stage label, task label] -> a task's release offset (ticks), and whether it waits for nothing (no
    predecessor, no program order, no datum): such a task is ready when it is released."""
    n = len(sim.labels)
    offset, free = np.zeros((n, n), dtype=np.int64), np.zeros((n, n), dtype=bool)
    for st in sim.plan.stages:
        programs: set[str] = set()  # processors with an earlier task of the job (bus-only moves have no program)
        for t in st.tasks:
            i = (sim.label[st.name], sim.label[t.name])
            first = t.resources[0]
            bus = sim.plan.resources[first] == "bus"
            offset[i] = sim.rel[(st.name, t.name)]
            free[i] = not t.after and not t.waits and (bus or first not in programs)
            if not bus:
                programs.add(first)
    return offset, free


def release_limited(raw: RawSchedule, lock: dict, sim) -> bool:
    """Whether a task that waits for something was ready only at its release, from the lock on (its copies'
    ready time would then be neither the front's nor the release's alone): no shortcut."""
    c = raw.trace_cols
    offset, free = task_offsets(sim)
    late = (c["finish_s"] >= lock["from_tick"]) & ~free[c["stage"], c["task"]]
    at_release = c["ready_s"] == c["sample"] * sim.T + offset[c["stage"], c["task"]]
    return bool((late & at_release).any())


def extend_drift(raw: RawSchedule, lock: dict, sim, events: int) -> RawSchedule:
    """The records of the K-sample run from those of the probe (H samples) with a drift lock.

    Made by the front (shifted by p samples and D a copy): the trace, latches, ready versions, a job's
    finish and, for a stage that waits for another's data, its ready time.  Made by the releases: a
    job's release k T + offset and, for a stage that waits for no other, its ready time (the same).
    """
    win = window(lock, sim.T)
    trace, latches, ready = _extend_streams(raw, win, (*task_offsets(sim), sim.T))
    K, T = sim.samples, sim.T
    stages = sim.plan.stages
    codes = np.array([sim.label[st.name] for st in stages], dtype=np.int64)
    si = np.full(len(sim.labels), -1, dtype=np.int64)
    si[codes] = np.arange(len(codes))
    c = raw.job_cols
    base = {"si": si[c["stage"]], "sample": c["sample"]}
    ext = np.array([bool(sim._external_waits(st, 0)) for st in stages])
    n = len(stages) * K
    fields = {}
    for name in ("ready_s", "finish_s"):
        keep = ext[base["si"]] if name == "ready_s" else np.ones(len(c[name]), dtype=bool)
        part = {"si": base["si"][keep], "sample": base["sample"][keep], name: c[name][keep]}
        rows = _extend_rows(part, name, win, samples=("sample",), times=(name,))
        col = np.full(n, -1, dtype=np.int64)
        col[rows["si"] * K + rows["sample"]] = rows[name]
        fields[name] = col
    made = np.concatenate([i * K + np.arange(0, K, st.every) for i, st in enumerate(stages)])
    stage_i, sample = made // K, made % K
    release = sample * T + np.array([sim.stage_rel[st.name] for st in stages], dtype=np.int64)[stage_i]
    ready_col = np.where(ext[stage_i], fields["ready_s"][made], release)
    jobs = {"stage": codes[stage_i], "sample": sample, "release_s": release, "ready_s": ready_col,
            "finish_s": fields["finish_s"][made], "skipped": np.zeros(len(made), dtype=bool),
            "reason": np.full(len(made), sim.label[""], dtype=np.int64),
            "blocked_by": np.full(len(made), -1, dtype=np.int64)}
    if (jobs["finish_s"] < 0).any() or (jobs["ready_s"] < 0).any():
        raise RuntimeError("drift extension: a job without its ready or finish time (the decomposition is broken)")
    info = dict(lock, events=events)
    return RawSchedule(trace, latches, ready, jobs, n_events=events,
                       end_ticks=raw.end_ticks + lock["copies"] * lock["shift_ticks"], labels=raw.labels, periodic=info)


def window(lock: dict, T: int) -> tuple[int, int, int, int, int]:
    """(lo, hi, p, dt, copies) of a lock: the block [lo, hi) of instants (ticks) is inserted ``copies``
    more times, each p samples and dt ticks later (plain: k1 T, k2 T, p, p T; drift: t1, t2, p, D)."""
    p = lock["period_samples"]
    if lock.get("lock") == "drift":
        return lock["from_tick"], lock["locked_tick"], p, lock["shift_ticks"], lock["copies"]
    return lock["from_sample"] * T, lock["locked_at"] * T, p, p * T, lock["copies"]


def _extend_rows(cols: dict, at_name: str, win: tuple, samples=(), times=(), versions=()) -> dict:
    """Rows made before lo, the block [lo, hi) and ``copies`` more of it, then the rows from hi on,
    each copy and the tail shifted by p samples and dt ticks more (a version -1, the initial one, and a
    sample -1, none, stay).  One array per column, filled in place."""
    lo, hi, p, dt, reps = win
    at = cols[at_name]
    pre, block, post = at < lo, (at >= lo) & (at < hi), at >= hi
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
        step = p if (name in samples or name in versions) else dt if name in times else 0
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

    def __init__(self, cols: dict, at_name: str, win: tuple, released: tuple | None = None, **shift):
        self.cols, self.at_name, self.win, self.shift = cols, at_name, win, shift
        self.released = released  # (offset, free, T) of a drift lock: see _released_ready
        self._full: dict | None = None

    def _rows(self, cols: dict) -> dict:
        out = _extend_rows(cols, self.at_name, self.win, **self.shift)
        return out if self.released is None else _released_ready(out, *self.released)

    def _get(self) -> dict:
        if self._full is None:
            self._full = self._rows(self.cols)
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
        return self._rows({n: v[mask] for n, v in self.cols.items()})

    def copies(self) -> np.ndarray:
        """How many times each simulated row appears in the K-sample run (1, or 1 + copies in the block)."""
        at, (lo, hi, _, _, reps) = self.cols[self.at_name], self.win
        return np.where((at >= lo) & (at < hi), reps + 1, 1)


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
    win = window(lock, T)
    trace, latches, ready = _extend_streams(raw, win)
    jobs = _extend_jobs(raw.job_cols, win, sim)
    reps, p = lock["copies"], lock["period_samples"]
    info = dict(lock, events=raw.n_events)
    return RawSchedule(trace, latches, ready, jobs, n_events=raw.n_events,
                       end_ticks=raw.end_ticks + reps * p * T, labels=raw.labels, periodic=info)


def _released_ready(cols: dict, offset: np.ndarray, free: np.ndarray, T: int) -> dict:
    """Trace rows of tasks that wait for nothing: ready at their release, k T + offset (made by the release)."""
    mine = free[cols["stage"], cols["task"]]
    if mine.any():
        cols = dict(cols)
        cols["ready_s"] = np.where(mine, cols["sample"] * T + offset[cols["stage"], cols["task"]], cols["ready_s"])
    return cols


def _extend_streams(raw: RawSchedule, win: tuple, released: tuple | None = None):
    """The trace, latches and ready versions: each row made when its task finished (or its version was delivered)."""
    trace = Extended(raw.trace_cols, "finish_s", win, released, samples=("sample",),
                     times=("ready_s", "start_s", "finish_s"))
    latches = _extend_rows(raw.latch_cols, "at_s", win, samples=("sample",), times=("time_s", "at_s"),
                           versions=("version",))
    ready = _extend_rows(raw.ready_cols, "time_s", win, times=("time_s",), versions=("version",))
    return trace, latches, ready


def _extend_jobs(cols: dict, win: tuple, sim) -> dict:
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
        ext = _extend_rows(c, at, win, samples=("sample", "blocked_by"), times=times)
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
