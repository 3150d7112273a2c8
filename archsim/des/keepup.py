"""Whether a machine keeps up with its sample period: the one rule every command applies.

A machine *cannot keep up* when some stage's jobs finish later, relative to their
release, every sample: its backlog grows without bound, so its latency, its
control delay and its lag are whatever the number of samples scheduled makes
them (``uniprocessor``: 1069.5 ms at 20 samples, 5283.5 ms at 100).  No closed
loop is run on such a Timing; "cannot keep up" is the result (docs/verdicts.md).

The rule (docs/des.md, "Keeping up"): schedule :data:`RULE_SAMPLES` samples,
whatever the caller's ``--samples``, and compare, stage by stage, the largest
span (finish - release, in integer picoseconds) of its executed jobs over the
last quarter of the samples with that over the quarter before.  A schedule that
keeps up repeats (the DES's periodic lock; any window at least as long as its
period has the same largest span), so the two are equal; one that falls behind
at a constant rate (the DES's drift lock) has grown by that rate times the
quarter's length.  With jitter the spans differ by chance: growth up to
``jitter_frac`` x the earlier quarter's span is not counted.  The drift rate
reported is the growth per sample of the stage that grows fastest: the
throughput deficit (one CPU with W > T of work a sample: W - T).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from archsim.des.records import TICKS_PER_S

#: The verdict of a machine that cannot keep up (next to tracks, degraded, fails).
VERDICT = "cannot keep up"
#: Every verdict a row of a table can have, best first: the loop's (docs/verdicts.md), then the machine's.
ALL_VERDICTS = ("tracks", "degraded", "fails", VERDICT)
#: Samples the rule schedules: 2 x the DES's long drift probe (so an overloaded machine takes the drift
#: shortcut) and quarters of 48 samples, longer than every shipped schedule's period (the hierarchy's 32).
RULE_SAMPLES = 192


@dataclass(frozen=True)
class KeepUp:
    """What the rule found: whether the machine keeps up and, if not, how fast it falls behind.

    Attributes
    ----------
    keeps_up : bool
    drift_s : float
        Seconds a sample the fastest-growing stage falls behind (0 when it keeps up).
    stage : str or None
        That stage (None when it keeps up).
    stages : dict
        Every stage's drift, s a sample (0 for a stage that keeps up).
    samples : int
        Samples the rule scheduled (:data:`RULE_SAMPLES`).
    """

    keeps_up: bool
    drift_s: float = 0.0
    stage: str | None = None
    stages: dict = field(default_factory=dict)
    samples: int = RULE_SAMPLES

    @property
    def verdict(self) -> str | None:
        """:data:`VERDICT`, or None for a machine that keeps up (its runs get the loop's verdict)."""
        return None if self.keeps_up else VERDICT

    def text(self, period_s: float) -> str:
        """One phrase: ``keeps up`` or ``cannot keep up: identifier falls behind 52.675 ms a sample ...``."""
        if self.keeps_up:
            return "keeps up"
        return (f"{VERDICT}: its {self.stage} stage falls behind {self.drift_s * 1e3:.3f} ms a sample "
                f"(period {period_s * 1e3:g} ms)")

    def to_dict(self) -> dict:
        return {"keeps_up": self.keeps_up, "verdict": self.verdict, "drift_s": self.drift_s, "stage": self.stage,
                "stages": dict(self.stages), "samples": self.samples}


def judge(res, jitter_frac: float = 0.0) -> KeepUp:
    """The rule applied to a schedule (:class:`archsim.des.result.ScheduleResult`) of :data:`RULE_SAMPLES`."""
    k = res.samples
    a, b, c = k // 2, (3 * k) // 4, k
    quarter = c - b
    stages = {}
    for name, cols in res.job_parts.items():
        ran = ~cols["skipped"] & np.isfinite(cols["finish_s"])
        finish = np.where(ran, cols["finish_s"], 0.0)  # seconds back to the DES's exact ticks
        span = np.round(finish * TICKS_PER_S).astype(np.int64) - np.round(cols["release_s"] * TICKS_PER_S).astype(np.int64)
        samples = cols["sample"]
        early = span[ran & (samples >= a) & (samples < b)]
        late = span[ran & (samples >= b) & (samples < c)]
        if not len(early) or not len(late):
            stages[name] = 0.0
            continue
        growth = int(late.max()) - int(early.max())
        allowed = jitter_frac * int(early.max())
        stages[name] = growth / TICKS_PER_S / quarter if growth > allowed else 0.0
    worst = max(stages, key=stages.get, default=None)
    if worst is None or stages[worst] <= 0:
        return KeepUp(True, 0.0, None, stages, k)
    return KeepUp(False, stages[worst], worst, stages, k)
