"""compare's output: the per-configuration table, the verdict grid, what its stop codes mean, and the
terminal report that puts them together (``--format table``).

The runs are :mod:`archsim.experiments.compare`'s; the command (:mod:`archsim.commands.compare`) hands
their table here.
"""

from __future__ import annotations

import pandas as pd

from archsim.report.conditions import conditions_line, per_row_columns, wrapped
from archsim.report.tables import text_table


#: The terminal's first table, one row per configuration (what its schedule gives); the conditions all
#: rows share are left out (the conditions line states them).  The runs are the grid below it.
TERMINAL_COLUMNS = ("config", "architecture", "robot", "trajectory", "algorithm", "lag_mode", "period_ms",
                    "noise_rad", "payload_kg", "processors", "unit_us", "latency_ms", "lag", "deadline",
                    "behind_ms")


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


def with_algorithm_labels(df):
    """The table with each row's ``config`` naming its algorithm too, for the plots' legends."""
    def label(config, algorithm, lag_mode):
        mode = f", {lag_mode}" if isinstance(lag_mode, str) else ""
        return f"{config} ({algorithm}{mode})" if isinstance(algorithm, str) else config

    return df.assign(config=[label(c, a, m) for c, a, m in zip(df["config"], df.get("algorithm", [None] * len(df)),
                                                              df.get("lag_mode", [None] * len(df)))])


def terminal_report(df, colour: bool = False) -> str:
    """What ``--format table`` prints: the conditions line, one row per configuration, the verdict grid."""
    grid = verdict_grid(df)
    parts = [wrapped(conditions_line(df)), "", text_table(per_config(df), TERMINAL_COLUMNS), "",
             text_table(grid, list(grid.columns), colour=colour)]
    notes = stop_notes(df)
    if "behind_ms" in parts[2].splitlines()[0]:
        notes.append("behind_ms = how much later, each sample, a machine that cannot keep up finishes "
                     "(its latency grows without bound: no Timing, not simulated; docs/verdicts.md)")
    return "\n".join(parts + ([""] + notes if notes else []))


def per_config(df):
    """One row per configuration: what its schedule gives (:data:`TERMINAL_COLUMNS`, times in ms), the
    conditions it does not share with every other row, and its ``architecture`` (the file's ``name``)
    only where that is not the ``config`` label already."""
    first = df.drop_duplicates("config")
    out = first.assign(period_ms=first["period_s"] * 1e3, latency_ms=first["latency_s"] * 1e3,
                       lag=first["lag_samples"], deadline=first["deadline_met"])
    behind = first["keeps_up"].eq(False) if "keeps_up" in first.columns else None
    if behind is not None and behind.any():  # ms a sample a machine that cannot keep up falls further behind
        out = out.assign(behind_ms=(first["drift_s"] * 1e3).where(behind))
    cols = [c for c in per_row_columns(df, TERMINAL_COLUMNS) if c in out.columns]
    if df["period_s"].nunique(dropna=False) == 1:
        cols.remove("period_ms")
    if "architecture" in cols and (out["architecture"] == out["config"]).all():
        cols.remove("architecture")
    return out[cols].reset_index(drop=True)


def stop_notes(df) -> list[str]:
    """What the grid's ``id`` and ``div`` mean in this table: each code with the failures it stands for."""
    codes: dict[str, list[str]] = {}
    for by, d, failure in zip(df.get("stopped_by", [None] * len(df)), df["diverged_at_s"], df["failure"]):
        code = stop_code(by, d)
        if code is not None and isinstance(failure, str) and failure not in codes.setdefault(code, []):
            codes[code].append(failure)
    what = {"id": "the identifier's update failed at T s", "div": "the loop diverged at T s"}
    return [f"{code + ' T s':<8} = {what[code]} ({'; '.join(texts)})" for code, texts in codes.items()] + (
        ["(the max |e| of a stopped run, up to its stop: --format csv)"] if codes else [])
