"""Comparing architectures: each config's schedule, then its closed loop at each speed.

One row per (configuration, speed).  Each configuration runs the algorithm
its file names (or the one given, ``overrides``): the DES schedules that
algorithm's task graphs and its Timing drives the loop that runs it
(:func:`archsim.experiments.jobs.make_job`); the rest of the closed loop is
the same for all (``base``).  The rows say which algorithm and which graphs
(``algorithm``, ``controller``, ``identifier``, ``lag_mode``, ``scheduled``),
so a table of two architectures doing different work says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import pandas as pd

from archsim.experiments.distributed import Executor, run_jobs
from archsim.experiments.ensemble import collapse, member_jobs, with_ensemble
from archsim.experiments.jobs import ArchSpec, Job, make_job
from archsim.loop.config import LoopConfig
from archsim.experiments.store import ResultStore

#: The thesis's speeds (Sect. 4.1.3, 5.3.2) and 2.5 m/s between them.
DEFAULT_SPEEDS = (1.25, 1.5, 2.5, 3.5, 4.25)

#: The documented columns of ``archsim compare``, in order.  ``architecture`` is the config's own
#: ``name``, ``plan`` what the DES built of it; ``processors`` counts every processor, ``pes`` is the
#: parallel width ``sweep --processors`` sets (array, dual-rate identifier; empty for the others).
COLUMNS = ("config", "architecture", "plan", "robot", "trajectory", "algorithm", "controller", "identifier",
           "lag_mode", "scheduled", "period_s", "noise_rad", "payload_kg", "processors", "pes", "unit_us",
           "latency_s", "lag_samples", "deadline_met", "keeps_up", "drift_s", "speed_m_s", "max_abs_error_rad",
           "max_abs_error_arm_rad", "max_abs_error_wrist_rad", "rms_error_rad", "verdict",
           "diverged_at_s", "failure")

#: Shown in the Markdown table (a diverged run's max error is only that of the samples before it stopped).
SHOWN = COLUMNS

#: The terminal's first table, one row per configuration (what its schedule gives); the conditions all
#: rows share are left out (the conditions line states them).  The runs are the grid below it.
TERMINAL_COLUMNS = ("config", "architecture", "robot", "trajectory", "algorithm", "lag_mode", "period_ms",
                    "noise_rad", "payload_kg", "processors", "unit_us", "latency_ms", "lag", "deadline",
                    "behind_ms")


def labels_for(configs: Sequence[str]) -> list[str]:
    """Short names for the table: file stems, or the paths as given where two stems collide."""
    stems = [Path(c).stem for c in configs]
    return [s if stems.count(s) == 1 else c for s, c in zip(stems, configs)]


def compare_jobs(configs: Sequence[str], speeds: Sequence[float] = DEFAULT_SPEEDS, base: LoopConfig = LoopConfig(),
                 samples: int = 100, overrides: dict | None = None) -> list[Job]:
    """One job per (config, speed), configurations outer; the label ``config`` names the file.

    ``overrides``: loop parameters given explicitly that choose the algorithm or the arm
    (controller, identifier, identifier.lag_mode, robot, trajectory); the files' own otherwise.
    """
    jobs = []
    for path, name in zip(configs, labels_for(configs)):
        spec = ArchSpec(path, samples=samples).with_overrides(overrides or {})
        for speed in speeds:
            jobs.append(make_job(replace(base, speed_m_s=float(speed)), spec, {"config": name}))
    return jobs


def compare(configs: Sequence[str], store: ResultStore | str, speeds: Sequence[float] = DEFAULT_SPEEDS,
            base: LoopConfig = LoopConfig(), executor: Executor = Executor(), samples: int = 100,
            overrides: dict | None = None, ensemble: int = 1) -> pd.DataFrame:
    """The compare table (:data:`COLUMNS` first, then every stored column).

    ``ensemble`` > 1: every (config, speed) runs that many last-bit perturbed members (through the
    executor, each stored under its own key) and its row holds the plain run's columns, the members'
    spread and their verdict (:mod:`archsim.experiments.ensemble`).
    """
    jobs = member_jobs(lambda cfg: compare_jobs(configs, speeds, cfg, samples, overrides), base, ensemble)
    df = run_jobs(jobs, store, executor, label="compare")
    if ensemble > 1:
        df = collapse(df, ensemble)
    front = [c for c in with_ensemble(COLUMNS, ensemble) if c in df.columns]
    return df[front + [c for c in df.columns if c not in front]]


def stop_code(stopped_by, diverged_at_s) -> str | None:
    """How the grid marks a run that stopped: ``id`` (its identifier's update failed), ``div`` (diverged)."""
    if pd.isna(diverged_at_s):
        return None
    return "id" if stopped_by == "identifier" else "div"


def verdict_grid(df: pd.DataFrame) -> pd.DataFrame:
    """Wide view: one row per configuration, one column per speed, cells ``max|e| verdict`` (or what stopped
    the run and when: ``div 0.61 s``, ``id 1.57 s``, :func:`stop_code`)."""
    stops = df["stopped_by"] if "stopped_by" in df.columns else [None] * len(df)
    spreads = (zip(df["max_abs_error_min"], df["max_abs_error_max"], df["straddles"]) if "ensemble" in df.columns
               else [(None, None, None)] * len(df))
    cells = df.assign(cell=[v if pd.isna(e) and pd.isna(d) else  # not simulated: the verdict is all there is
                            (f"{stop_code(b, d)} {d:.2f} s" if pd.notna(d) else f"{e:.3f}")
                            + (f" ({lo:.3f}-{hi:.3f})" if lo is not None and pd.notna(lo) and pd.isna(d) else "")
                            + f" {'FAILS' if v == 'fails' else v}" + (f" {s}" if isinstance(s, str) else "")
                            for e, v, d, b, (lo, hi, s) in zip(df["max_abs_error_rad"], df["verdict"],
                                                              df["diverged_at_s"], stops, spreads)])
    order = list(dict.fromkeys(df["config"]))
    wide = cells.pivot_table(index="config", columns="speed_m_s", values="cell", aggfunc="first")
    wide = wide.reindex(order)
    wide.columns = [f"{s:g} m/s" for s in wide.columns]
    return wide.reset_index()
