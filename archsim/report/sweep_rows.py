"""Which rows a sweep or compare plot draws (:mod:`archsim.report.sweep_plots`), apart from how it draws them.

Per point of a plot the worst of the runs it stands for (a stopped run's error is the divergence
threshold, never a result); what varies beyond the plotted columns becomes panels, up to
:data:`MAX_PANELS`, or is maximised over; the Pareto front leaves stopped runs out.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from archsim.loop.metrics import THRESHOLDS
from archsim.report.plot_style import BEHIND, RANK as _RANK, label as _label, tick as _tick

VERDICTS = tuple(_RANK)  # the loop's verdicts and a machine's "cannot keep up"

#: Columns that distinguish runs (a varied one that is not plotted becomes panels, or is maximised over).
DISTINGUISHING = ("config", "architecture", "plan", "controller", "identifier", "lag_mode", "id_mode", "pes",
                  "processors", "unit_us", "lag_samples", "id_every", "payload_kg", "noise_rad", "model.scale",
                  "seed", "speed_m_s")

#: Most panels of one figure; the rest of what varies is maximised over (and the title says so).
MAX_PANELS = 12

def effective_error(df: pd.DataFrame) -> pd.Series:
    """max |e|, or the divergence threshold for a run that diverged (or a machine that cannot keep up)."""
    diverged = df["diverged_at_s"].notna() | df["verdict"].eq(BEHIND)
    return df["max_abs_error_rad"].where(~diverged, THRESHOLDS.divergence_error_rad)


def worst(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Per group of ``by``: the largest effective error, the worst verdict, whether any diverged."""
    ident = df["stopped_by"].eq("identifier") if "stopped_by" in df.columns else pd.Series(False, index=df.index)
    behind = df["verdict"].eq(BEHIND)  # not simulated: drawn with the stopped runs, never on a line or front
    d = df.assign(_err=effective_error(df), _rank=df["verdict"].map(_RANK), _div=df["diverged_at_s"].notna() | behind,
                  _id=ident.fillna(False).astype(bool), _behind=behind)
    g = d.groupby(by, dropna=False, sort=True)
    out = g.agg(error=("_err", "max"), rank=("_rank", "max"), diverged=("_div", "any"),
                identifier_failed=("_id", "any"), behind=("_behind", "any")).reset_index()
    out["verdict"] = [VERDICTS[int(r)] for r in out["rank"]]
    return out


def others(df: pd.DataFrame, plotted: list[str]) -> list[str]:
    """Distinguishing columns that vary within a point of the plot (those the plotted columns do not fix)."""
    out = []
    for c in DISTINGUISHING:
        if c in df.columns and c not in plotted and df[c].nunique(dropna=True) > 1:
            if df.groupby(plotted, dropna=False)[c].nunique(dropna=True).max() > 1:
                out.append(c)
    return out


def facets(df: pd.DataFrame, plotted: list[str], most: int = MAX_PANELS) -> tuple[list[str], list[str]]:
    """(panel columns, columns maximised over): what varies beyond ``plotted`` becomes panels while
    they number at most ``most``; seeds (repetitions, not a condition) and the rest are maximised over."""
    panel, count = [], 1
    for c in others(df, plotted):
        k = df[c].nunique(dropna=True)
        if c != "seed" and count * k <= most:
            panel.append(c)
            count *= k
    rest = others(df, plotted + panel)
    return panel, rest


def panels_of(df: pd.DataFrame, panel: list[str]) -> list[tuple[str, pd.DataFrame]]:
    """(panel title, rows) for each combination of the panel columns' values, in sorted order."""
    if not panel:
        return [("", df)]
    out = []
    for key, grp in df.groupby(panel, sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        out.append((", ".join(f"{_label(c)} {_tick(v)}" for c, v in zip(panel, key)), grp))
    return out


def pareto_front(points: pd.DataFrame, x: str = "processors", y: str = "error") -> pd.DataFrame:
    """The points no other point beats on both: fewer-or-equal ``x`` and lower ``y``.  A run that stopped
    (``diverged``) is never on it: its error is not a result."""
    if "diverged" in points.columns:
        points = points[~points["diverged"].astype(bool)]
    pts = points.sort_values([x, y], kind="stable")
    best = np.inf
    keep = []
    for idx, r in pts.iterrows():
        if r[y] < best:
            keep.append(idx)
            best = r[y]
    return pts.loc[keep]
