"""Comparing architectures: each config's schedule, then its closed loop at each speed.

One row per (configuration, speed).  The Timing of each configuration comes
from its DES schedule (:func:`archsim.experiments.jobs.resolve_arch`); the closed loop is
otherwise the same for all (``base``), so the differences in tracking are what
the architectures' timings do.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import pandas as pd

from archsim.experiments.distributed import Executor, run_jobs
from archsim.experiments.jobs import ArchSpec, Job, make_job
from archsim.loop.run import LoopConfig
from archsim.experiments.store import ResultStore

#: The thesis's speeds (Sect. 4.1.3, 5.3.2) and 2.5 m/s between them.
DEFAULT_SPEEDS = (1.25, 1.5, 2.5, 3.5, 4.25)

#: The documented columns of ``archsim compare``, in order.
COLUMNS = ("config", "architecture", "processors", "unit_us", "latency_s", "lag_samples", "deadline_met",
           "speed_m_s", "max_abs_error_rad", "rms_error_rad", "verdict")

#: Shown with them in the Markdown table: a diverged run's max error is only that of its last samples.
SHOWN = COLUMNS + ("diverged_at_s",)

#: The terminal table: the per-joint RMS list is replaced by its largest entry to keep lines short.
TERMINAL_COLUMNS = tuple("rms_worst_rad" if c == "rms_error_rad" else c for c in SHOWN)


def labels_for(configs: Sequence[str]) -> list[str]:
    """Short names for the table: file stems, or the paths as given where two stems collide."""
    stems = [Path(c).stem for c in configs]
    return [s if stems.count(s) == 1 else c for s, c in zip(stems, configs)]


def compare_jobs(configs: Sequence[str], speeds: Sequence[float] = DEFAULT_SPEEDS, base: LoopConfig = LoopConfig(),
                 samples: int = 100) -> list[Job]:
    """One job per (config, speed), configurations outer; the label ``config`` names the file."""
    jobs = []
    for path, name in zip(configs, labels_for(configs)):
        spec = ArchSpec(path, samples=samples)
        for speed in speeds:
            jobs.append(make_job(replace(base, speed_m_s=float(speed)), spec, {"config": name}))
    return jobs


def compare(configs: Sequence[str], store: ResultStore | str, speeds: Sequence[float] = DEFAULT_SPEEDS,
            base: LoopConfig = LoopConfig(), executor: Executor = Executor(), samples: int = 100) -> pd.DataFrame:
    """The compare table (:data:`COLUMNS` first, then every stored column)."""
    df = run_jobs(compare_jobs(configs, speeds, base, samples), store, executor, label="compare")
    front = [c for c in COLUMNS if c in df.columns]
    return df[front + [c for c in df.columns if c not in front]]


def verdict_grid(df: pd.DataFrame) -> pd.DataFrame:
    """Wide view: one row per configuration, one column per speed, cells ``max|e| verdict`` (or when it diverged)."""
    cells = df.assign(cell=[(f"div {d:.2f} s" if pd.notna(d) else f"{e:.3f}") + f" {'FAILS' if v == 'fails' else v}"
                            for e, v, d in zip(df["max_abs_error_rad"], df["verdict"], df["diverged_at_s"])])
    order = list(dict.fromkeys(df["config"]))
    wide = cells.pivot_table(index="config", columns="speed_m_s", values="cell", aggfunc="first")
    wide = wide.reindex(order)
    wide.columns = [f"{s:g} m/s" for s in wide.columns]
    return wide.reset_index()
