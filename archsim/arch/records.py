"""What a DES run records: columns of integer clock ticks, and their views in seconds.

:class:`RawSchedule` is what :class:`archsim.arch.des.Simulation` returns (and
:mod:`archsim.arch.periodic` extends); :class:`archsim.arch.result.ScheduleResult`
interprets it.  The clock counts picoseconds (docs/des.md).
"""

from __future__ import annotations

import math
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
TRACE_FIELDS = ("sample", "stage", "task", "step", "kind", "resource", "ready_s", "start_s", "finish_s")
LATCH_FIELDS = ("stage", "sample", "task", "datum", "version", "time_s", "at_s")
READY_FIELDS = ("datum", "version", "time_s")
JOB_FIELDS = ("stage", "sample", "release_s", "ready_s", "finish_s", "skipped", "reason", "blocked_by")
#: Columns that hold names, as indices into :attr:`RawSchedule.labels`.
LABEL_FIELDS = ("stage", "task", "step", "kind", "resource", "datum")


@dataclass
class RawSchedule:
    """What a :class:`Simulation` records; :class:`archsim.arch.result.ScheduleResult` interprets it.

    Columns (int64 numpy arrays, times in ticks: :data:`TICKS_PER_S`): ``trace_cols``
    (:data:`TRACE_FIELDS`), ``latch_cols`` (:data:`LATCH_FIELDS`), ``ready_cols``
    (:data:`READY_FIELDS`), ``job_cols`` (:data:`JOB_FIELDS`; -1 = not set); names
    (:data:`LABEL_FIELDS`, a job's reason) are indices into ``labels``.  The
    properties ``trace``, ``jobs``, ``latches`` and ``ready`` give them as rows in seconds (built once).
    ``periodic`` says where the schedule locked (:mod:`archsim.arch.periodic`), empty if it did not.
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
