"""Ensembles of jobs: K last-bit perturbed members per job, and one row per job with their spread.

Each member is a job of its own (:func:`archsim.loop.ensemble.member_config`):
its key covers its member index (member 0's is the plain run's), so the
executor (serial or Dask) runs the members like any other jobs, the store
keeps each member once and a stored member is reused.  :func:`collapse` turns
the members' rows back into one row per job: the plain run's columns (member
0, bit for bit), the ensemble's figures (:data:`ENSEMBLE_COLUMNS`) and its
verdict (``marginal`` where the members' verdicts differ; docs/spread.md).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import pandas as pd

from archsim.loop.config import LoopConfig
from archsim.loop.ensemble import figures, member_config

#: The label naming a member's index in a table of members.
MEMBER = "member"

#: What an ensemble adds to a row, after ``verdict``: K, what the verdict straddles, how many members
#: stopped early, and the median / min / max / relative range of max |e| and of the worst joint's RMS e.
ENSEMBLE_COLUMNS = ("ensemble", "straddles", "members_stopped",
                    "max_abs_error_median", "max_abs_error_min", "max_abs_error_max", "max_abs_error_spread",
                    "rms_worst_median", "rms_worst_min", "rms_worst_max")


def member_jobs(make: Callable[[LoopConfig], list], base: LoopConfig, members: int) -> list:
    """The jobs ``make(config)`` gives, for each member's config of ``base`` in turn, labelled with the member.

    ``make`` must give the jobs in the same order for every member (each member's i-th job is the
    i-th job's member).
    """
    from dataclasses import replace

    return [replace(job, labels={**job.labels, MEMBER: i})
            for i in range(members) for job in make(member_config(base, i))]


def collapse(df: pd.DataFrame, members: int) -> pd.DataFrame:
    """One row per job of a table of ``members`` members each (:func:`member_jobs`' order), in job order."""
    n_jobs = len(df) // members
    rows = []
    for j in range(n_jobs):
        group = df.iloc[[i * n_jobs + j for i in range(members)]]
        f = figures(group["max_abs_error_rad"].tolist(), group["rms_worst_rad"].tolist(), group["verdict"].tolist(),
                    group["diverged_at_s"].notna().tolist())
        e, r = f["max_abs_error_rad"], f["rms_worst_rad"]
        rows.append({"verdict": f["verdict"], "ensemble": members, "straddles": "/".join(f["straddles"]) or None,
                     "members_stopped": f["stopped"],
                     "max_abs_error_median": e["median"], "max_abs_error_min": e["min"], "max_abs_error_max": e["max"],
                     "max_abs_error_spread": e["relative_range"],
                     "rms_worst_median": r["median"], "rms_worst_min": r["min"], "rms_worst_max": r["max"]})
    plain = df.iloc[:n_jobs].drop(columns=[MEMBER]).reset_index(drop=True)
    out = plain.drop(columns=["verdict"]).join(pd.DataFrame(rows))
    return out[list(with_ensemble(plain.columns, members))]


def with_ensemble(columns: Sequence[str], members: int) -> tuple[str, ...]:
    """A command's documented columns, with :data:`ENSEMBLE_COLUMNS` after ``verdict`` when ``members`` > 1."""
    if members == 1:
        return tuple(columns)
    return tuple(c for col in columns for c in ((col,) + ENSEMBLE_COLUMNS if col == "verdict" else (col,)))
