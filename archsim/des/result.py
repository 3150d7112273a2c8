"""The result of scheduling an architecture: trace, latencies, lags, misses, and the Timing.

One :class:`ScheduleResult` per run.  Its :meth:`~ScheduleResult.timing` is
the :class:`archsim.loop.timing.Timing` the closed loop takes, derived from the
schedule, never from the config: the lag N_k is the version of Theta the
controller latched at sample k, the control delay the largest time from a
sample instant to its torque output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from archsim.des.records import LABEL_FIELDS, TICKS_PER_S, TRACE_FIELDS, RawSchedule, ticks
from archsim.des.plan import Plan
from archsim.des.records import busy_ticks, rows_where
from archsim.loop.timing import Timing


#: The longest cycle a per-sample sequence is searched for, in samples (:func:`cycle_of`): a Timing's
#: ``lag_per_sample`` holds at most this many values.
MAX_CYCLE = 64


def cycle_of(values: list[int]) -> int | None:
    """The one rule for "this per-sample sequence repeats": the shortest period c of the second half of
    ``values``, with c <= :data:`MAX_CYCLE` and c <= half of that half (c = 1 for a half of one value),
    else None (a lag that keeps growing, or a cycle too long to be a Timing's pattern)."""
    tail = values[len(values) // 2:]
    for c in range(1, min(MAX_CYCLE, max(len(tail) // 2, 1)) + 1):
        if all(tail[i] == tail[i + c] for i in range(len(tail) - c)):
            return c
    return None


def steady_pattern(values: list[int]) -> tuple[int, tuple[int, ...]]:
    """(max, cycle) of a per-sample sequence once it has settled.

    The cycle c is :func:`cycle_of` ``values``; the pattern is returned indexed by ``k % c`` (as
    :meth:`Timing.lag_at` reads it), or empty when c = 1 (a constant).  A sequence with no period (a lag
    that keeps growing) gives its maximum and an empty pattern.
    """
    if not values:
        return 0, ()
    n = len(values)
    c = cycle_of(values)
    if c is None:
        return int(max(values)), ()
    if c == 1:
        return int(values[-1]), ()
    pattern = [0] * c
    for k in range(n - c, n):
        pattern[k % c] = int(values[k])
    return int(max(pattern)), tuple(pattern)


def first_use_ages(lag: list[int]) -> list[int]:
    """Per version of a latched datum, in order: samples from the version's own sample to the first that reads it.

    ``lag`` is the per-sample lag of the latch (k minus the version read at k); the initial
    version (before t = 0) has no sample of its own and no age.
    """
    ages, last = [], None
    for k, n in enumerate(lag):
        v = k - n
        if v >= 0 and v != last:
            ages.append(int(n))
        last = v
    return ages


@dataclass
class ScheduleResult:
    """Everything one schedule produced.

    Attributes
    ----------
    trace : pandas.DataFrame
        One row per (task, resource): sample, stage, task, step, activity,
        resource, ready_s, start_s, finish_s (seconds from t = 0; sample k
        starts at k * period_s).  Built from the raw columns when first read.
    jobs : pandas.DataFrame
        One row per stage job: stage, sample, release_s, ready_s, finish_s,
        skipped, missed, reason (a table of ``job_parts``, built when first read).
    latency_s : list of float
        Per sample: torque output time minus the sample instant.
    lag : list of int
        Per sample: N_k, the controller's parameter lag (0 if it waits for Theta(k)).
    id_lag : dict
        Per identifier latch (stage/datum): its per-sample lag.
    periodic : dict
        Where the DES found the schedule periodic and stopped (empty: every sample simulated).
    """

    plan: Plan
    samples: int
    overrun: str
    config: dict
    raw: RawSchedule
    job_parts: dict  # stage -> its jobs' columns (numpy), in sample order; ``jobs`` is their table
    latency_s: list[float]
    lag: list[int]
    id_lag: dict[str, list[int]]
    utilization: dict[str, float]
    n_events: int
    end_s: float
    wall_s: float = 0.0
    scheduled: dict = field(default_factory=dict)  # graph role -> its steps the plan schedules (arch.scheduled_graphs)
    source: str = ""
    actions: list[dict] = field(default_factory=list)
    _trace: pd.DataFrame | None = field(default=None, repr=False)
    _jobs: pd.DataFrame | None = field(default=None, repr=False)

    @property
    def jobs(self) -> pd.DataFrame:
        if self._jobs is None:
            frames = [pd.DataFrame({"stage": np.full(len(c["sample"]), st, dtype=object), **c})
                      for st, c in self.job_parts.items()]
            self._jobs = (pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=JOB_COLUMNS))
            self._jobs = self._jobs[list(JOB_COLUMNS)]
        return self._jobs

    @property
    def periodic(self) -> dict:
        return dict(self.raw.periodic)

    @property
    def trace(self) -> pd.DataFrame:
        if self._trace is None:
            c = self.raw.trace_cols
            data = {n: (c[n] / TICKS_PER_S if n.endswith("_s") else self.raw.decoded(c, n) if n in LABEL_FIELDS
                        else c[n]) for n in TRACE_FIELDS}
            trace = pd.DataFrame(data, columns=list(TRACE_FIELDS))
            self._trace = trace.sort_values(["start_s", "resource", "sample"], kind="stable").reset_index(drop=True)
        return self._trace

    @classmethod
    def from_raw(cls, plan: Plan, raw: RawSchedule, samples: int, overrun: str, config: dict, source: str):
        T = ticks(plan.period_s)
        tr = raw.trace_cols
        code = {name: i for i, name in enumerate(raw.labels)}
        # latency: torque out
        out = rows_where(tr, lambda c: (c["stage"] == code.get(plan.output_stage, -1))
                         & np.isin(c["task"], [code.get(t, -1) for t in plan.output_tasks]))
        fin = np.full(samples, -1, dtype=np.int64)
        np.maximum.at(fin, out["sample"], out["finish_s"])
        lat_ticks = fin - np.arange(samples, dtype=np.int64) * T
        latency = np.where(fin >= 0, lat_ticks / TICKS_PER_S, math.nan).tolist()
        la = raw.latch_cols

        def lag_of(stage: str | None, datum: str | None) -> list[int]:
            if stage is None:
                return [0] * samples
            sel = np.nonzero((la["stage"] == code.get(stage, -1)) & (la["datum"] == code.get(datum, -1)))[0]
            if not len(sel):  # the consumer waited for the fresh version (hard dependency)
                return [0] * samples
            sel = sel[np.argsort(la["time_s"][sel], kind="stable")]
            ks, first = np.unique(la["sample"][sel], return_index=True)
            lag = np.zeros(samples, dtype=np.int64)
            lag[ks] = ks - la["version"][sel][first]
            return lag.tolist()

        lag = lag_of(plan.lag_stage, plan.lag_datum)
        id_lag = {f"{s}/{d}": lag_of(s, d) for s, d in plan.id_lag + ((plan.model_latch,) if plan.model_latch else ())}
        jobs, actions = _jobs_and_actions(plan, raw, code, T, overrun)
        horizon = max(samples * T, raw.end_ticks)
        busy = busy_ticks(tr, len(raw.labels))  # integer ticks: exact in any order
        util = {r: int(busy[code[r]]) / horizon for r in plan.resources}
        return cls(plan, samples, overrun, config, raw, jobs, latency, lag, id_lag, util,
                   raw.n_events, raw.end_s, source=source, actions=actions)

    # -- summaries ---------------------------------------------------------
    @property
    def period_s(self) -> float:
        return self.plan.period_s

    @property
    def processors(self) -> list[str]:
        """Resources counted as processors (config ``count``, default: CPUs and PEs)."""
        if self.plan.counted:
            return [r for r in self.plan.resources if any(r == c or r.startswith(c + ".") or
                                                          (c.endswith("*") and r.startswith(c[:-1]))
                                                          for c in self.plan.counted)]
        return [r for r, resource_type in self.plan.resources.items() if resource_type in ("cpu", "pe")]

    @property
    def misses(self) -> int:
        return int(sum(int(c["missed"].sum()) for c in self.job_parts.values()))

    @property
    def deadline_met(self) -> bool:
        return self.misses == 0 and not any(bool(c["skipped"].any()) for c in self.job_parts.values())

    def stage_latency_s(self, stage: str) -> float:
        """Largest finish minus release of a stage's executed jobs."""
        c = self.job_parts.get(stage)
        ran = ~c["skipped"] if c is not None else None
        return float((c["finish_s"][ran] - c["release_s"][ran]).max()) if c is not None and ran.any() else math.nan

    @property
    def model_age(self) -> int:
        """Samples from the state the servo's model terms were computed from to their first use, once
        settled (the largest over the settled cycle); 0 without a model latch."""
        if self.plan.model_latch is None:
            return 0
        return steady_pattern(first_use_ages(self.id_lag["/".join(self.plan.model_latch)]))[0]

    @property
    def settled(self) -> bool:
        """Whether the controller's per-sample lag has settled into a cycle (:func:`cycle_of`): the Timing's
        pattern is then that cycle's."""
        return cycle_of(self.lag) is not None

    def timing(self) -> Timing:
        """The :class:`Timing` this schedule hands the closed loop."""
        lag_max, pattern = steady_pattern(self.lag)
        meta = self.plan.meta
        delay = max((x for x in self.latency_s if not math.isnan(x)), default=0.0)
        return Timing(
            period_s=float(self.plan.period_s),
            lag_samples=int(lag_max),
            lag_per_sample=tuple(int(x) for x in pattern),
            id_every=int(meta.get("id_every", 1)),
            id_mode=str(meta.get("id_mode", "skip")),
            control_delay_s=float(max(delay, 0.0)),
            model_every=int(meta.get("model_every", 1)),
            model_age=int(self.model_age),
            source=self.source,
        )

    def to_dict(self) -> dict:
        """JSON-ready summary (the ``archsim schedule --json`` output)."""
        tim = self.timing()
        lat = [x for x in self.latency_s if not math.isnan(x)]
        stages = {}
        for st in self.plan.stages:
            c = self.job_parts.get(st.name)
            n = len(c["sample"]) if c is not None else 0
            stages[st.name] = {
                "jobs": n, "skipped": int(c["skipped"].sum()) if n else 0, "missed": int(c["missed"].sum()) if n else 0,
                "max_span_s": self.stage_latency_s(st.name) if n and (~c["skipped"]).any() else None,
                "every": st.every,
            }
        return {
            "architecture": self.plan.name,
            "source": self.source,
            "algorithm": self.config.get("algorithm"),
            "scheduled": list(self.scheduled),
            "scheduled_steps": self.scheduled,
            "samples": self.samples,
            "period_s": float(self.period_s),
            "latency_s": float(max(lat)) if lat else None,
            "latency_mean_s": float(sum(lat) / len(lat)) if lat else None,
            "lag_samples": int(tim.lag_samples),
            "lag_per_sample": [int(x) for x in self.lag],
            "identifier_lag_samples": {k: int(max(v)) if v else 0 for k, v in self.id_lag.items()},
            "control_delay_s": float(tim.control_delay_s),
            "deadline_met": bool(self.deadline_met),
            "misses": self.misses,
            "overrun": self.overrun,
            "actions": self.actions[:50],
            "actions_total": len(self.actions),
            "processors": len(self.processors),
            "processor_names": self.processors,
            "utilization": {k: round(v, 6) for k, v in self.utilization.items()},
            "stages": stages,
            "timing": tim.to_dict(),
            "events": int(self.n_events),
            "periodic": self.periodic,
            "wall_s": float(self.wall_s),
            "meta": {k: v for k, v in self.plan.meta.items()},
            "config": self.config,
        }

    def summary(self) -> ScheduleSummary:
        """This schedule as a :class:`ScheduleSummary` (a record without the host's or the path's entries)."""
        record = self.to_dict()
        for volatile in ("wall_s", "source"):
            record.pop(volatile, None)
        if "config" in record:  # a copy: the schedule's own config keeps its file
            record["config"] = {k: v for k, v in record["config"].items() if k != "file"}
        return ScheduleSummary(record["architecture"], int(record["processors"]), record["latency_s"],
                               bool(record["deadline_met"]), self.settled, record.get("config", {}).get("n"), record)


@dataclass(frozen=True)
class ScheduleSummary:
    """What the runs of one schedule need of it, as values (:meth:`ScheduleResult.summary`): one process
    passes this object on; the store keeps :attr:`record` as JSON for persistence only.

    ``record`` is :meth:`ScheduleResult.to_dict` without what depends on the host or the path (``wall_s``,
    ``source``, the config's ``file``); ``joints`` the n the config's op counts are for.
    """

    plan: str
    processors: int
    latency_s: float | None
    deadline_met: bool
    settled: bool
    joints: int | None
    record: dict = field(compare=False, hash=False, repr=False)

    @property
    def config(self) -> dict:
        """The architecture's resolved settings (the record's ``config``)."""
        return self.record.get("config", {})


JOB_COLUMNS = ("stage", "sample", "release_s", "ready_s", "finish_s", "skipped", "missed", "reason")


def _jobs_and_actions(plan: Plan, raw: RawSchedule, code: dict, T: int, overrun: str) -> tuple[dict, list[dict]]:
    """The jobs table (misses by the overrun rule of :mod:`archsim.des.simulation`) and the policy's actions.

    Job k of a stage misses if it is still running when the stage's next job is
    ready (the last job: at the same offset from its release, one ``every`` later).
    """
    c = raw.job_cols
    stage_col = c["stage"]
    reasons = raw.decoded(c, "reason")
    sec = lambda x: np.where(x >= 0, x / TICKS_PER_S, math.nan)  # noqa: E731
    parts, actions = {}, []
    for st in plan.stages:
        sel = np.nonzero(stage_col == code.get(st.name, -1))[0]
        if not len(sel):
            continue
        sel = sel[np.argsort(c["sample"][sel], kind="stable")]
        ready, finish, skipped = c["ready_s"][sel], c["finish_s"][sel], c["skipped"][sel]
        nxt = np.append(ready[1:], ready[-1:] + st.every * T)
        missed = ~skipped & (finish > nxt) if st.deadline else np.zeros(len(sel), dtype=bool)
        samples = c["sample"][sel]
        acted = np.nonzero(missed | skipped)[0]
        if len(acted):  # one action per late or skipped job: as lists, not element by element
            ks, nexts = samples[acted].tolist(), samples[np.minimum(acted + 1, len(sel) - 1)].tolist()
            by_s = ((finish[acted] - nxt[acted]) / TICKS_PER_S).tolist()
            why = reasons[sel[acted]].tolist()
            for j, (i, was_skipped) in enumerate(zip(acted.tolist(), skipped[acted].tolist())):
                if was_skipped:
                    actions.append({"stage": st.name, "sample": ks[j], "action": "skipped", "reason": why[j]})
                elif overrun == "late" and i + 1 < len(sel):
                    actions.append({"stage": st.name, "sample": nexts[j], "action": "started late", "by_s": by_s[j]})
        parts[st.name] = {"sample": samples, "release_s": sec(c["release_s"][sel]), "ready_s": sec(ready),
                          "finish_s": sec(finish), "skipped": skipped, "missed": missed, "reason": reasons[sel]}
    return parts, actions
