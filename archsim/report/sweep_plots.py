"""Plots of a sweep or compare table (at the edge: no simulation layer imports this).

Every plot takes the result DataFrame (archsim.experiments.store.COLUMNS).  A diverged run
has no meaningful max error (it stopped early), so it is drawn as a cross at
the divergence threshold (1 rad).  When dimensions other than those plotted
vary, each point is the worst over them, and the title says over which.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from archsim.loop.metrics import THRESHOLDS, VERDICTS
from archsim.report.plots import _pyplot, _save

_VERDICT_COLOUR = {"tracks": "#2ca02c", "degraded": "#ff9f1c", "fails": "#d62728"}
_RANK = {v: i for i, v in enumerate(VERDICTS)}

#: Columns that distinguish runs (a varied one that is not plotted is maximised over).
DISTINGUISHING = ("config", "architecture", "controller", "identifier", "id_mode", "arch_width", "processors",
                  "unit_us", "lag_samples", "id_every", "payload_kg", "noise_rad", "seed", "speed_m_s")


def effective_error(df: pd.DataFrame) -> pd.Series:
    """max |e|, or the divergence threshold for a run that diverged."""
    diverged = df["diverged_at_s"].notna()
    return df["max_abs_error_rad"].where(~diverged, THRESHOLDS.divergence_error_rad)


def worst(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Per group of ``by``: the largest effective error, the worst verdict, whether any diverged."""
    ident = df["stopped_by"].eq("identifier") if "stopped_by" in df.columns else pd.Series(False, index=df.index)
    d = df.assign(_err=effective_error(df), _rank=df["verdict"].map(_RANK), _div=df["diverged_at_s"].notna(),
                  _id=ident.fillna(False).astype(bool))
    g = d.groupby(by, dropna=False, sort=True)
    out = g.agg(error=("_err", "max"), rank=("_rank", "max"), diverged=("_div", "any"),
                identifier_failed=("_id", "any")).reset_index()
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


def _label(column: str) -> str:
    return {"lag_samples": "lag", "speed_m_s": "speed (m/s)", "arch_width": "width", "unit_us": "unit (us)",
            "payload_kg": "payload (kg)", "noise_rad": "noise (rad)", "processors": "processors"}.get(column, column)


def _conditions(df: pd.DataFrame) -> str:
    """What every run of the plot shares: algorithm and lag mode, robot, noise (the stated conditions)."""
    parts = []
    for col, fmt in (("algorithm", "{}"), ("lag_mode", "{}"), ("robot", "{}"), ("noise_rad", "noise {:g} rad")):
        if col in df.columns:
            vals = df[col].dropna().unique()
            if len(vals) == 1:
                parts.append(fmt.format(vals[0]))
    return ", ".join(parts)


def _title(main: str, df: pd.DataFrame, plotted: list[str]) -> str:
    rest = others(df, plotted)
    cond = _conditions(df)
    return (main + (f"\n(worst over {', '.join(_label(c) for c in rest)})" if rest else "")
            + (f"\n{cond}" if cond else ""))


def _stops(ax, grp: pd.DataFrame, x: str, colour) -> None:
    """Runs that stopped, at the divergence threshold: x where the loop diverged, a diamond where the identifier failed."""
    ident = grp["identifier_failed"]
    loop = grp[grp["diverged"] & ~ident]
    ax.plot(loop[x], loop["error"], ls="none", marker="x", ms=9, mew=2, color=colour)
    failed = grp[grp["diverged"] & ident]
    ax.plot(failed[x], failed["error"], ls="none", marker="D", ms=7, mfc="none", mew=1.5, color=colour)


def _thresholds(ax) -> None:
    ax.axhline(THRESHOLDS.tracks_rad, color=_VERDICT_COLOUR["tracks"], ls="--", lw=0.8, label="tracks limit")
    ax.axhline(THRESHOLDS.fails_rad, color=_VERDICT_COLOUR["fails"], ls="--", lw=0.8, label="fails limit")


def plot_error_vs_speed(df: pd.DataFrame, path: str, series: str = "lag_samples") -> None:
    """Max tracking error against speed, one line per value of ``series`` (lag by default)."""
    plt = _pyplot()
    w = worst(df, [series, "speed_m_s"])
    fig, ax = plt.subplots(figsize=(10, 4.5))
    for value, grp in w.groupby(series, sort=True):
        grp = grp.sort_values("speed_m_s")
        (line,) = ax.plot(grp["speed_m_s"], grp["error"], marker="o", ms=4, label=f"{_label(series)} {value}")
        _stops(ax, grp, "speed_m_s", line.get_color())
    _thresholds(ax)
    ax.set_yscale("log")
    ax.set_xlabel("peak tool speed (m/s)")
    ax.set_ylabel("max |e| over joints (rad)\nx = diverged, diamond = identifier failed")
    ax.set_title(_title("Max tracking error against speed", df, [series, "speed_m_s"]), fontsize=10)
    ax.grid(alpha=0.3, which="both")
    # beside the axes, not over the data: a compare's labels name the algorithm too
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_verdict_heatmap(df: pd.DataFrame, path: str, rows: str = "lag_samples", cols: str = "speed_m_s") -> None:
    """Verdict of each (rows, cols) cell, coloured, annotated with max |e| (or 'div' for a run that diverged,
    'id' for one whose identifier's update failed)."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap

    w = worst(df, [rows, cols])
    row_vals = sorted(w[rows].dropna().unique(), key=_sort_key)
    col_vals = sorted(w[cols].dropna().unique(), key=_sort_key)
    grid = np.full((len(row_vals), len(col_vals)), np.nan)
    fig, ax = plt.subplots(figsize=(max(5.5, 2.5 + 0.75 * len(col_vals)), max(3.2, 1.6 + 0.5 * len(row_vals))))
    for _, r in w.iterrows():
        i, j = row_vals.index(r[rows]), col_vals.index(r[cols])
        grid[i, j] = r["rank"]
        text = ("id" if r["identifier_failed"] else "div") if r["diverged"] else f"{r['error']:.3f}"
        ax.text(j, i, text, ha="center", va="center", fontsize=7, color="white" if r["rank"] == 2 else "black")
    cmap = ListedColormap([_VERDICT_COLOUR[v] for v in VERDICTS])
    ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=len(VERDICTS) - 0.5, aspect="auto", origin="lower")
    ax.set_xticks(range(len(col_vals)), [_tick(v) for v in col_vals], fontsize=8)
    ax.set_yticks(range(len(row_vals)), [_tick(v) for v in row_vals], fontsize=8)
    ax.set_xlabel(_label(cols))
    ax.set_ylabel(_label(rows))
    handles = [plt.Rectangle((0, 0), 1, 1, color=_VERDICT_COLOUR[v]) for v in VERDICTS]
    names = list(VERDICTS)
    if w["diverged"].any():  # say what the cell texts of stopped runs mean
        handles += [plt.Rectangle((0, 0), 1, 1, fill=False, lw=0)] * 2
        names += ["div: diverged", "id: identifier failed"]
    ax.legend(handles, names, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(_title("Verdicts", df, [rows, cols]), fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_vs_processors(df: pd.DataFrame, path: str) -> None:
    """Max error (one line per speed, and unit time or config if they vary) and latency against processor count."""
    plt = _pyplot()
    from matplotlib.ticker import MaxNLocator

    x = "processors"
    series = ["speed_m_s"] + [c for c in ("unit_us", "config") if c in df.columns and df[c].nunique(dropna=True) > 1]
    w = worst(df.assign(processors=df[x].astype(float)), series + [x])
    fig, (ax_e, ax_l) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    # One line per series; drawn in the colour of its non-speed part (unit time, config) and the marker of
    # its speed, so the legend needs one entry per colour and one per marker, not one per line.
    rest = series[1:]
    keys = [tuple(r) for r in w[rest].drop_duplicates().sort_values(rest).itertuples(index=False)] if rest else [()]
    speeds = sorted(w["speed_m_s"].dropna().unique())
    markers = dict(zip(speeds, "osD^vP*Xh<>p"))
    colour = {k: f"C{i % 10}" for i, k in enumerate(keys)}
    by_speed = {v: f"C{i % 10}" for i, v in enumerate(speeds)}  # with nothing but speed varying, colour it too
    for value, grp in w.groupby(series, sort=True):
        grp = grp.sort_values(x)
        value = value if isinstance(value, tuple) else (value,)
        name = ", ".join(f"{_label(c)} {_tick(v)}" for c, v in zip(series, value))
        c = colour[tuple(value[1:])] if rest else by_speed[value[0]]
        ax_e.plot(grp[x], grp["error"], marker=markers.get(value[0], "o"), ms=4, color=c, label=name)
        _stops(ax_e, grp, x, c)
    _thresholds(ax_e)
    ax_e.set_yscale("log")
    ax_e.set_ylabel("max |e| (rad)\nx = diverged, diamond = identifier failed")
    ax_e.grid(alpha=0.3, which="both")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=colour[k], lw=2,
                      label=", ".join(f"{_label(c)} {_tick(v)}" for c, v in zip(rest, k)) or "all")
               for k in keys] if rest else []
    handles += [Line2D([], [], color="0.4" if rest else by_speed[v], marker=markers[v], ls="none" if rest else "-",
                       label=f"{_label('speed_m_s')} {_tick(v)}") for v in speeds]
    ax_e.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax_e.set_title(_title("Error and latency against processor count", df, series + [x]), fontsize=10)
    ax_l.xaxis.set_major_locator(MaxNLocator(integer=True))
    lat_by = [c for c in ("unit_us", "config") if c in df.columns and df[c].nunique(dropna=True) > 1]
    lat = df.dropna(subset=["latency_s"])
    if not lat.empty:
        for value, grp in (lat.groupby(lat_by, sort=True) if lat_by else [("", lat)]):
            g = grp.groupby(grp[x].astype(float))["latency_s"].max().sort_index()
            value = value if isinstance(value, tuple) else (value,)
            name = "latency" if not lat_by else ", ".join(f"{_label(c)} {_tick(v)}" for c, v in zip(lat_by, value))
            ax_l.plot(g.index, g.values * 1e3, marker="s", ms=4, label=name,
                      color=colour.get(tuple(value), None) if lat_by == rest else None)
        period = df["period_s"].dropna()
        if not period.empty:
            ax_l.axhline(period.max() * 1e3, color="k", ls=":", lw=1, label="period T")
        if lat["latency_s"].max() > 100 * lat["latency_s"].min() > 0:  # one slow machine would flatten the rest
            ax_l.set_yscale("log")
        ax_l.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax_l.set_ylabel("sample-to-torque latency (ms)")
    ax_l.set_xlabel("processors (counted by the DES)")
    ax_l.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def pareto_front(points: pd.DataFrame, x: str = "processors", y: str = "error") -> pd.DataFrame:
    """The points no other point beats on both: fewer-or-equal ``x`` and lower ``y``."""
    pts = points.sort_values([x, y], kind="stable")
    best = np.inf
    keep = []
    for idx, r in pts.iterrows():
        if r[y] < best:
            keep.append(idx)
            best = r[y]
    return pts.loc[keep]


def plot_pareto(df: pd.DataFrame, path: str) -> None:
    """Worst error over speeds (and the rest) of each architecture variant against its processors; front drawn."""
    plt = _pyplot()
    by = [c for c in ("config", "architecture", "unit_us", "arch_width", "processors") if c in df.columns
          and df[c].notna().any()]
    w = worst(df.dropna(subset=["processors"]), by)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for verdict, grp in w.groupby("verdict"):
        ax.scatter(grp["processors"].astype(float), grp["error"], color=_VERDICT_COLOUR[verdict], label=verdict,
                   zorder=3)
    front = pareto_front(w.assign(processors=w["processors"].astype(float)))
    ax.plot(front["processors"], front["error"], color="k", lw=1.2, drawstyle="steps-post", marker="o", ms=11,
            mfc="none", label="Pareto front", zorder=2)
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    named = "config" if "config" in w.columns and w["config"].nunique() > 1 else (
        "unit_us" if "unit_us" in w.columns and w["unit_us"].nunique() > 1 else None)
    if named:
        for _, r in front.iterrows():
            ax.annotate(_tick(r[named]), (r["processors"], r["error"]), fontsize=7, xytext=(4, 4),
                        textcoords="offset points")
    _thresholds(ax)
    ax.set_yscale("log")
    ax.set_xlabel("processors (counted by the DES)")
    ax.set_ylabel("worst max |e| (rad)")
    ax.set_title(_title("Pareto front: error against processors", df, by), fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def _sort_key(v):
    return (0, float(v)) if isinstance(v, (int, float, np.integer, np.floating)) else (1, str(v))


def _tick(v) -> str:
    if isinstance(v, (float, np.floating)):
        return f"{v:g}"
    return str(v)


def plot_all(df: pd.DataFrame, out_dir: str, series: str = "lag_samples") -> list[str]:
    """The plots that make sense for what varies in ``df``; returns the paths written."""
    from pathlib import Path

    out = Path(out_dir)
    written = []

    def varies(c):
        return c in df.columns and df[c].nunique(dropna=True) > 1

    if varies("speed_m_s"):
        p = str(out / "error_vs_speed.png")
        plot_error_vs_speed(df, p, series=series)
        written.append(p)
    if varies(series) or varies("speed_m_s"):
        p = str(out / "verdicts.png")
        plot_verdict_heatmap(df, p, rows=series, cols="speed_m_s")
        written.append(p)
    if "processors" in df.columns and df["processors"].notna().any() and (varies("processors") or varies("config")):
        p = str(out / "vs_processors.png")
        plot_vs_processors(df, p)
        written.append(p)
        p = str(out / "pareto.png")
        plot_pareto(df, p)
        written.append(p)
    return written
