"""Plots of a sweep or compare table (at the edge: no simulation layer imports this).

Every plot takes the result DataFrame (the run record's columns: :mod:`archsim.loop.record`).  A run that stopped early (diverged, or its identifier
failed) has no meaningful max error, so it is drawn apart: a cross (diamond) in a band above the
divergence threshold (1 rad), never joined to the lines and never on a Pareto front.  Dimensions
that vary but are not plotted become panels (one per value, up to :data:`archsim.report.sweep_rows.MAX_PANELS`); only seeds,
or what does not fit in the panels, are maximised over, and the title says so.  Every title ends
with the conditions line (:mod:`archsim.report.conditions`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from archsim.loop.metrics import THRESHOLDS
from archsim.report.conditions import conditions_line, wrapped
from archsim.report.plot_style import (BEHIND, VERDICT_COLOUR as _VERDICT_COLOUR, bin_label as _bin_label,
                                       bins as _bins, label as _label, layout, log_y, series_colours, series_markers,
                                       sort_key as _sort_key, tick as _tick)
from archsim.report.plots import _pyplot, _save
from archsim.report.sweep_rows import VERDICTS, facets, others, panels_of, pareto_front, worst

#: Most columns of a verdict heatmap before its column values are binned (a page's width).
MAX_HEAT_COLUMNS = 16
#: Most speeds ``vs_processors`` draws a series (and a legend entry) of; more are maximised over.
MAX_SPEED_SERIES = 24
#: Where stopped runs are drawn: this factor above the divergence threshold, one step per series.
_STOP_BAND = 1.25


def _grid(plt, n: int, width: float, height: float, most_cols: int = 3, **kw):
    """A figure of ``n`` panels, at most ``most_cols`` a row; the axes as a flat list (no empty ones)."""
    cols = max(1, min(n, most_cols))
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False, **kw)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.remove()
    return fig, flat[:n]


def _title(main: str, df: pd.DataFrame, plotted: list[str], rest: list[str] | None = None, width: int = 90) -> str:
    """The plot's title: what it shows, what it maximises over (if anything), the conditions line."""
    rest = others(df, plotted) if rest is None else rest
    over = ""
    if rest:
        seeds = f"{df['seed'].nunique()} seeds" if "seed" in rest else None
        over = "\n(worst over " + ", ".join(seeds if c == "seed" else _label(c) for c in rest) + ")"
    return main + over + "\n" + wrapped(conditions_line(df, "varies", shown=plotted), width, indent="")


def _broken(grp: pd.DataFrame) -> np.ndarray:
    """A series' errors with a gap (nan) at each run that stopped: the line breaks there instead of
    joining the runs on either side as if the stopped one lay between them."""
    return np.where(grp["diverged"].to_numpy(bool), np.nan, grp["error"].to_numpy(float))


def _stop_y(i: int) -> float:
    """Where series ``i``'s stopped runs are drawn: in the band above the divergence threshold."""
    return THRESHOLDS.divergence_error_rad * _STOP_BAND * (1.08 ** (i % 8))


def _stops(ax, grp: pd.DataFrame, x: str, colour, i: int = 0) -> None:
    """Runs that stopped, in the band above the divergence threshold: x where the loop diverged, a diamond
    where the identifier failed (one height per series ``i``, so they do not hide each other)."""
    ident, behind = grp["identifier_failed"], grp["behind"]
    y = _stop_y(i)
    for sel, style in ((grp["diverged"] & ~ident & ~behind, dict(marker="x", ms=8, mew=2)),
                       (grp["diverged"] & ident & ~behind, dict(marker="D", ms=6, mfc="none", mew=1.5)),
                       (behind, dict(marker="s", ms=6, mfc="none", mew=1.5))):
        if sel.any():
            ax.plot(grp.loc[sel, x], [y] * int(sel.sum()), ls="none", color=colour, **style)


#: The legend entry of the band of stopped runs (and, after it, of machines that cannot keep up).
STOPPED_LABEL = "stopped runs: x diverged,\ndiamond identifier failed"


def _thresholds(ax, stopped: bool = False, behind: bool = False) -> None:
    ax.axhline(THRESHOLDS.tracks_rad, color=_VERDICT_COLOUR["tracks"], ls="--", lw=0.8, label="tracks limit")
    ax.axhline(THRESHOLDS.fails_rad, color=_VERDICT_COLOUR["fails"], ls="--", lw=0.8, label="fails limit")
    if stopped:  # the band of stopped runs: their error is not a result
        ax.axhspan(THRESHOLDS.divergence_error_rad * 1.1, _stop_y(7) * 1.1, color="0.92", zorder=0,
                   label=STOPPED_LABEL + (f",\nsquare {BEHIND}" if behind else ""))


def _beside(fig, legend, room: float) -> None:
    """The legend beside the axes, its top level with the top of the highest panel (not over the title)."""
    top = max(ax.get_position().y1 for ax in fig.axes)
    legend.set_bbox_to_anchor((room, top), transform=fig.transFigure)


def _legend_room(fig, labels) -> float:
    """The share of the figure's width the axes may take, leaving the legend beside them room for its
    longest label (7 pt text: about 0.06 in a character, plus the marker)."""
    need = 0.7 + 0.062 * max((len(line) for t in labels for line in str(t).splitlines()), default=10)
    return max(0.5, 1 - need / fig.get_figwidth())


def _series_name(series: str, value) -> str:
    """A legend entry: the value alone for a configuration (its name says what it is), else 'lag 2'."""
    return str(value) if series == "config" else f"{_label(series)} {_tick(value)}"


def plot_error_vs_speed(df: pd.DataFrame, path: str, series: str = "lag_samples") -> None:
    """Max tracking error against speed, one line per value of ``series`` (lag by default); a panel per
    value of what else varies."""
    plt = _pyplot()
    plotted = [series, "speed_m_s"]
    panel, rest = facets(df, plotted)
    parts = panels_of(df, panel)
    fig, axes = _grid(plt, len(parts), 10 if len(parts) == 1 else 4.6, 4.5 if len(parts) == 1 else 3.6,
                      sharey=True)
    values = sorted(df[series].dropna().unique(), key=_sort_key)
    colour = series_colours(values)
    behind = bool(df["verdict"].eq(BEHIND).any())
    stopped = bool(df["diverged_at_s"].notna().any()) or behind
    for ax, (name, sub) in zip(axes, parts):
        w = worst(sub, plotted)
        for value, grp in w.groupby(series, sort=True):
            grp = grp.sort_values("speed_m_s")
            i = values.index(value)
            ax.plot(grp["speed_m_s"], _broken(grp), marker="o", ms=4, color=colour[value],
                    label=_series_name(series, value))
            _stops(ax, grp, "speed_m_s", colour[value], i)
        _thresholds(ax, stopped, behind)
        log_y(ax)
        ax.set_xlabel("peak tool speed (m/s)")
        ax.grid(alpha=0.3, which="both")
        if name:
            ax.set_title(name, fontsize=9)
    axes[0].set_ylabel("max |e| over joints (rad)")
    handles, labels = axes[0].get_legend_handles_labels()
    room = _legend_room(fig, labels)
    legend = fig.legend(handles, labels, fontsize=7, loc="upper left", bbox_to_anchor=(room, 0.88),
               title=_label(series) if series != "config" else None, title_fontsize=7)
    title = _title("Max tracking error against speed", df, plotted + panel, rest)
    fig.suptitle(title, fontsize=9)
    layout(fig, room, title, panel_titles=bool(panel))
    _beside(fig, legend, room)
    _save(fig, path)
    plt.close(fig)


def plot_verdict_heatmap(df: pd.DataFrame, path: str, rows: str = "lag_samples", cols: str = "speed_m_s") -> None:
    """Verdict of each (rows, cols) cell, coloured, annotated with max |e| (or 'div' for a run that diverged,
    'id' for one whose identifier's update failed); a panel per value of what else varies.  More than
    :data:`MAX_HEAT_COLUMNS` column values are binned (each cell the worst of its bin), so it fits a page."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap

    plotted = [rows, cols]
    panel, rest = facets(df, plotted, most=6)
    parts = panels_of(df, panel)
    row_vals = sorted(df[rows].dropna().unique(), key=_sort_key)
    col_bins = _bins(sorted(df[cols].dropna().unique(), key=_sort_key), MAX_HEAT_COLUMNS)
    binned = any(len(b) > 1 for b in col_bins)
    where = {v: j for j, b in enumerate(col_bins) for v in b}
    label_in = max(len(_tick(v)) for v in row_vals) * 0.07 + 0.8
    cell_w = 0.55 if not binned else 0.62
    width = min(11.0, label_in + cell_w * len(col_bins) + 0.4)
    fig, axes = _grid(plt, len(parts), width, max(2.6, 1.3 + 0.4 * len(row_vals)), most_cols=max(1, int(11 // width)))
    cmap = ListedColormap([_VERDICT_COLOUR[v] for v in VERDICTS])
    any_stop = False
    for ax, (name, sub) in zip(axes, parts):
        w = worst(sub.assign(_bin=sub[cols].map(where)), [rows, "_bin"])
        grid = np.full((len(row_vals), len(col_bins)), np.nan)
        for _, r in w.iterrows():
            i, j = row_vals.index(r[rows]), int(r["_bin"])
            grid[i, j] = r["rank"]
            any_stop |= bool(r["diverged"])
            text = ("behind" if r["behind"] else "id" if r["identifier_failed"] else "div") if r["diverged"] \
                else f"{r['error']:.3f}"
            ax.text(j, i, text, ha="center", va="center", fontsize=6.5,
                    color="white" if r["rank"] == 2 else "black")
        ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=len(VERDICTS) - 0.5, aspect="auto", origin="lower")
        ax.set_xticks(range(len(col_bins)), [_bin_label(b) for b in col_bins], fontsize=7,
                      rotation=45 if binned else 0, ha="right" if binned else "center")
        ax.set_yticks(range(len(row_vals)), [_tick(v) for v in row_vals], fontsize=7)
        ax.set_xlabel(_label(cols) + (" (binned: worst of each bin)" if binned else ""), fontsize=8)
        ax.set_ylabel(_label(rows), fontsize=8)
        if name:
            ax.set_title(name, fontsize=8)
    names = [v for v in VERDICTS if v != BEHIND or df["verdict"].eq(BEHIND).any()]
    handles = [plt.Rectangle((0, 0), 1, 1, color=_VERDICT_COLOUR[v]) for v in names]
    if any_stop:  # say what the cell texts of stopped runs mean
        handles += [plt.Rectangle((0, 0), 1, 1, fill=False, lw=0)] * 2
        names += ["div: diverged", "id: identifier failed"]
    fig.set_figwidth(fig.get_figwidth() + 1.4)  # room for the legend beside the panels
    room = 1 - 1.4 / fig.get_figwidth()
    legend = fig.legend(handles, names, fontsize=7, loc="upper left", bbox_to_anchor=(room, 0.9))
    title = _title("Verdicts (cells: max |e| in rad)", df, plotted + panel, rest, width=max(50, int(fig.get_figwidth() * 11)))
    fig.suptitle(title, fontsize=8)
    layout(fig, room, title, fontsize=8, left_in=0.25 + label_in, bottom_in=1.0 if binned else 0.6,
           panel_titles=bool(panel))
    _beside(fig, legend, room)
    _save(fig, path)
    plt.close(fig)


def _determined(df: pd.DataFrame, columns: list[str]) -> list[str]:
    """``columns`` without those an earlier one determines (a config fixes its unit time)."""
    keep: list[str] = []
    for c in columns:
        if not any(df.groupby(o, dropna=False)[c].nunique(dropna=True).max() <= 1 for o in keep):
            keep.append(c)
    return keep


def _dodge(keys: list, width: float = 0.3) -> dict:
    """A small x offset per series key, so series at the same processor count do not hide each other."""
    if len(keys) <= 1:
        return {k: 0.0 for k in keys}
    return {k: -width / 2 + width * i / (len(keys) - 1) for i, k in enumerate(keys)}


def plot_vs_processors(df: pd.DataFrame, path: str) -> None:
    """Max error (a colour per unit time or config if they vary, a marker per speed) and latency against the
    processor count; series at the same count are set slightly apart.  More than :data:`MAX_SPEED_SERIES`
    speeds: the worst over them (a legend of each would not fit; the title says so)."""
    plt = _pyplot()
    from matplotlib.lines import Line2D

    x = "processors"
    varying = [c for c in ("config", "unit_us") if c in df.columns and df[c].nunique(dropna=True) > 1]
    rest = _determined(df, varying)
    series = ["speed_m_s"] + rest
    d = df.assign(processors=df[x].astype(float))
    n_speeds = int(df["speed_m_s"].nunique(dropna=True))
    over = f" (worst over {n_speeds} speeds)" if n_speeds > MAX_SPEED_SERIES else ""
    if over:
        d = d.assign(speed_m_s="all")
    w = worst(d, series + [x])
    keys = [tuple(r) for r in w[rest].drop_duplicates().sort_values(rest).itertuples(index=False)] if rest else [()]
    speeds = sorted(w["speed_m_s"].dropna().unique())
    markers = series_markers(speeds)
    colour = series_colours(keys)
    by_speed = series_colours(speeds)  # with nothing but speed varying, colour it too
    shift = _dodge(keys)
    stopped, behind = bool(w["diverged"].any()), bool(w["behind"].any())
    fig, (ax_e, ax_l) = plt.subplots(2, 1, figsize=(12 if rest else 10, 6.5), sharex=True)
    for value, grp in w.groupby(series, sort=True):
        grp = grp.sort_values(x)
        value = value if isinstance(value, tuple) else (value,)
        key = tuple(value[1:])
        name = ", ".join(_series_name(c, v) for c, v in zip(series, value))
        c = colour[key] if rest else by_speed[value[0]]
        grp = grp.assign(**{x: grp[x] + shift.get(key, 0.0)})
        ax_e.plot(grp[x], _broken(grp), marker=markers.get(value[0], "o"), ms=4, color=c, label=name)
        _stops(ax_e, grp, x, c, speeds.index(value[0]))
    _thresholds(ax_e, stopped, behind)
    log_y(ax_e)
    ax_e.set_ylabel("max |e| (rad)")
    ax_e.grid(alpha=0.3, which="both")
    handles = [Line2D([], [], color=colour[k], lw=2, label=", ".join(_series_name(c, v) for c, v in zip(rest, k)))
               for k in keys] if rest else []
    handles += [Line2D([], [], color="0.4" if rest else by_speed[v], marker=markers[v], ls="none" if rest else "-",
                       label=f"{_label('speed_m_s')} {_tick(v)}") for v in speeds]
    handles += [Line2D([], [], color="k", ls=":", label="period T")]
    if stopped:
        handles += [plt.Rectangle((0, 0), 1, 1, color="0.92",
                                  label=STOPPED_LABEL + (f",\nsquare {BEHIND}" if behind else ""))]
    room = _legend_room(fig, [h.get_label() for h in handles])
    legend = fig.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(room, 0.93))
    title = _title("Error and latency against processor count" + over, df, series + [x] + varying)
    ax_e.set_title(title, fontsize=9)
    lat = d.dropna(subset=["latency_s"])
    if not lat.empty:
        for key in keys:
            sel = lat if not rest else lat[np.logical_and.reduce([lat[c] == v for c, v in zip(rest, key)])]
            g = sel.groupby(x)["latency_s"].max().sort_index()
            ax_l.plot(g.index + shift.get(key, 0.0), g.values * 1e3, marker="s", ms=4,
                      color=colour[key] if rest else "C0", label=", ".join(map(_tick, key)) or "latency")
        for period in sorted(d["period_s"].dropna().unique()):
            ax_l.axhline(period * 1e3, color="k", ls=":", lw=1)
            ax_l.annotate(f"T = {period * 1e3:g} ms", (1.0, period * 1e3), xycoords=("axes fraction", "data"),
                          xytext=(-2, 2), textcoords="offset points", ha="right", va="bottom", fontsize=7)
        if lat["latency_s"].max() > 20 * lat["latency_s"].min() > 0:  # one slow machine would flatten the rest
            log_y(ax_l)
    _integer_ticks(ax_l, d[x])
    ax_l.set_ylabel("sample-to-torque latency (ms)")
    ax_l.set_xlabel("processors (all, counted by the DES)")
    ax_l.grid(alpha=0.3, which="both")
    layout(fig, room, title)
    _beside(fig, legend, room)
    _save(fig, path)
    plt.close(fig)


def _integer_ticks(ax, values: pd.Series, right: float = 0.5) -> None:
    """Processor counts on the x axis: whole numbers only, even when every run has the same count
    (matplotlib would tick 6.8, 6.84, ... around a single 7)."""
    from matplotlib.ticker import MaxNLocator

    lo, hi = float(values.min()), float(values.max())
    ax.set_xlim(lo - 0.5, hi + right)
    if hi - lo <= 12:
        ax.set_xticks(range(int(np.floor(lo)), int(np.ceil(hi)) + 1))
    else:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def _spread(ys: list[float], gap: float = 1.12) -> list[float]:
    """Label heights for points at ``ys`` (log axis), pushed apart by at least the factor ``gap``."""
    order = np.argsort(ys)
    out = list(ys)
    last = None
    for i in order:
        y = ys[i] if last is None else max(ys[i], last * gap)
        out[i] = last = y
    return out


def plot_pareto(df: pd.DataFrame, path: str) -> None:
    """Error of each architecture variant against its processors, the front of those that ran drawn; a panel
    per speed (and per value of what else varies); every point labelled."""
    plt = _pyplot()

    by = [c for c in ("config", "architecture", "unit_us", "pes", "processors") if c in df.columns
          and df[c].notna().any()]
    data = df.dropna(subset=["processors"])
    panel, rest = facets(data, by)
    parts = panels_of(data, panel)
    fig, axes = _grid(plt, len(parts), 7 if len(parts) == 1 else 4.0, 4.5 if len(parts) == 1 else 4.0, sharey=True)
    fig.set_figwidth(fig.get_figwidth() * 1.3)  # and the key
    any_behind = bool(data["verdict"].eq(BEHIND).any())  # the same legend entries in every panel
    named = next((c for c in ("config", "unit_us", "pes") if c in data.columns and data[c].nunique() > 1), None)
    names = sorted(data[named].dropna().unique(), key=_sort_key) if named else []
    # a point's label: its configuration's number in the key, or its PEs / unit time itself
    unit = {"unit_us": " us", "pes": " PEs"}.get(named, "")
    number = {v: (i + 1 if named == "config" else f"{_tick(v)}{unit}") for i, v in enumerate(names)}
    for ax, (name, sub) in zip(axes, parts):
        w = worst(sub, by)
        w = w.assign(processors=w["processors"].astype(float))
        ran = w[~w["diverged"]]
        for verdict in VERDICTS:  # in the verdicts' order, every panel alike
            if verdict == BEHIND:  # not simulated: drawn in the stopped band, below
                continue
            grp = ran[ran["verdict"] == verdict]
            ax.scatter(grp["processors"], grp["error"], color=_VERDICT_COLOUR[verdict], label=verdict, zorder=3)
        stop = w[w["diverged"] & ~w["behind"]]
        ax.scatter(stop["processors"], [_stop_y(0)] * len(stop), marker="x", color="k", label="stopped (off the front)",
                   zorder=3)
        if any_behind:  # as in the other plots: an open square in the stopped band
            late = w[w["behind"]]
            ax.scatter(late["processors"], [_stop_y(0)] * len(late), marker="s", facecolors="none",
                       edgecolors=_VERDICT_COLOUR[BEHIND], linewidths=1.5, label=f"{BEHIND} (off the front)", zorder=3)
        stop = w[w["diverged"]]
        front = pareto_front(w)
        ax.plot(front["processors"], front["error"], color="k", lw=1.2, drawstyle="steps-post", marker="o", ms=11,
                mfc="none", label="Pareto front", zorder=2)
        if named:  # every point labelled, the labels of one count at least ~6 % of the axis apart
            shown = pd.concat([ran, stop.assign(error=_stop_y(0))])
            low = min(float(shown["error"].min()), THRESHOLDS.tracks_rad) * 0.8
            gap = max(1.16, (_stop_y(7) * 1.1 / low) ** 0.06)
            for px, grp in shown.groupby("processors"):
                heights = _spread(list(grp["error"]), gap=gap)
                for (_, r), h in zip(grp.iterrows(), heights):
                    ax.annotate(str(number[r[named]]), (px, r["error"]), xytext=(px + 0.25, h), fontsize=6.5,
                                va="center", arrowprops=dict(arrowstyle="-", lw=0.4, color="0.6"))
        _thresholds(ax, bool(len(stop)))
        log_y(ax)
        _integer_ticks(ax, w["processors"], right=1.0)
        ax.set_xlabel("processors (all, counted by the DES)")
        ax.grid(alpha=0.3, which="both")
        if name:
            ax.set_title(name, fontsize=9)
    axes[0].set_ylabel("max |e| (rad)")
    handles, labels = axes[0].get_legend_handles_labels()
    from matplotlib.lines import Line2D

    if named == "config":  # a name is too long to print at each point: a number there, the key here
        handles += [Line2D([], [], ls="none", label=f"{i} {_tick(v)}") for v, i in number.items()]
    labels = labels + [h.get_label() for h in handles[len(labels):]]
    room = _legend_room(fig, labels)
    legend = fig.legend(handles, labels, fontsize=7, loc="upper left",
               bbox_to_anchor=(room, 0.9))
    title = _title("Pareto front: error against processors (stopped runs never on it)", data, by + panel, rest)
    fig.suptitle(title, fontsize=9)
    layout(fig, room, title, panel_titles=bool(panel))
    _beside(fig, legend, room)
    _save(fig, path)
    plt.close(fig)


def not_drawn(df: pd.DataFrame, series: str) -> dict[str, str | None]:
    """Per plot of :func:`plot_all`, why it is not drawn for ``df`` (None: it is)."""
    def count(c):
        return int(df[c].nunique(dropna=True)) if c in df.columns else 0

    def one(c):
        vals = df[c].dropna().unique() if c in df.columns else []
        return _tick(vals[0]) if len(vals) == 1 else "none"

    speeds = count("speed_m_s") > 1
    if not df["verdict"].ne(BEHIND).any():
        error = f"nothing was simulated (every machine: {BEHIND})"
    else:
        error = None if speeds else f"one speed ({one('speed_m_s')} m/s): it draws max |e| against speed"
    if "processors" not in df.columns or not df["processors"].notna().any():
        processors = "no architecture (--arch): it draws against the processor count"
    elif count("processors") > 1 or count("config") > 1:
        processors = None
    else:
        processors = f"one processor count ({one('processors')}) and one configuration"
    return {"error_vs_speed.png": error,
            "verdicts.png": (f"no {_label(series)} in the rows" if not count(series) else
                             None if count(series) > 1 or speeds else f"one {_label(series)} and one speed: one cell"),
            "vs_processors.png": processors, "pareto.png": processors}


def plot_all(df: pd.DataFrame, out_dir: str, series: str = "lag_samples") -> tuple[list[str], list[str]]:
    """The plots that make sense for what varies in ``df``: (paths written, one line per plot not drawn
    saying why)."""
    from pathlib import Path

    draw = {"error_vs_speed.png": lambda p: plot_error_vs_speed(df, p, series=series),
            "verdicts.png": lambda p: plot_verdict_heatmap(df, p, rows=series, cols="speed_m_s"),
            "vs_processors.png": lambda p: plot_vs_processors(df, p), "pareto.png": lambda p: plot_pareto(df, p)}
    written, skipped = [], []
    for name, why in not_drawn(df, series).items():
        if why is None:
            draw[name](str(Path(out_dir) / name))
            written.append(str(Path(out_dir) / name))
        else:
            skipped.append(f"{name} not drawn: {why}")
    return written, skipped
