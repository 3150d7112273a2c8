"""Comparing architectures: each config's schedule, then its closed loop at each speed.

One row per (configuration, speed).  Each configuration runs the algorithm
its file names (or the one given, ``overrides``): the DES schedules that
algorithm's task graphs and its Timing drives the loop that runs it
(:func:`archsim.runner.jobs.make_job`); the rest of the closed loop is
the same for all (``base``).  The rows say which algorithm and which graphs
(``algorithm``, ``controller``, ``identifier``, ``lag_mode``, ``scheduled``),
so a table of two architectures doing different work says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import pandas as pd

from archsim.runner.distributed import Executor, run_jobs
from archsim.runner.ensemble import collapse, member_jobs, with_ensemble
from archsim.runner.jobs import ArchSpec, Job, make_job
from archsim.loop.config import LoopConfig
from archsim.runner.store import ResultStore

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
    spread and their verdict (:mod:`archsim.runner.ensemble`).
    """
    jobs = member_jobs(lambda cfg: compare_jobs(configs, speeds, cfg, samples, overrides), base, ensemble)
    df = run_jobs(jobs, store, executor, label="compare")
    if ensemble > 1:
        df = collapse(df, ensemble)
    front = [c for c in with_ensemble(COLUMNS, ensemble) if c in df.columns]
    return df[front + [c for c in df.columns if c not in front]]


