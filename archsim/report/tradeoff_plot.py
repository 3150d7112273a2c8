"""The trade-off's figure: cost against max |e| for every algorithm, one panel per speed.

Waknis 1988, Sect. 3.6: "Arrangement of one processor per joint would be ideal"; the figure shows what
that arrangement costs and how well it tracks against the centralized machines at the same unit of
computation (:mod:`archsim.experiments.tradeoff`).  Every candidate that keeps up is drawn faint, each
algorithm's cheapest machine bold; a run that fails (over the fails threshold, or diverged) is drawn
in a band at the top, since its max |e| (only the samples before it stopped, for a diverged one) says
little.  Colour tells the structure (decentralized, centralized adaptive, non-adaptive baseline),
the marker the algorithm.
"""

from __future__ import annotations

import math

from archsim.loop.metrics import THRESHOLDS
from archsim.report.plot_style import MARKERS, log_y
from archsim.report.plots import _pyplot, _save

#: A colour per kind of algorithm.
GROUP_COLOUR = {"decentralized": "#d62728", "centralized": "#1f77b4", "baseline": "#7f7f7f"}
GROUP_LABEL = {"decentralized": "decentralized (one processor per joint)", "centralized": "centralized, adaptive",
               "baseline": "centralized, non-adaptive baseline"}
#: Markers enough for every algorithm of the space "all" (14) before they repeat.
MARKER_CYCLE = MARKERS + "dH8"
#: The labelled ticks of the error axis (rad), those within its range.
TICKS_RAD = (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2)
#: The band of failed runs, as multiples of the fails threshold (log axis).
BAND = (1.4, 4.5)
#: The spread of a band's points about their cost (processors), so that two algorithms at one cost both show.
BAND_SPREAD = 0.5


def _group(row) -> str:
    if row["structure"] == "decentralized":
        return "decentralized"
    return "centralized" if bool(row["adaptive"]) else "baseline"


def _fails(error: float, diverged: bool) -> bool:
    return bool(diverged) or not math.isfinite(error) or error > THRESHOLDS.fails_rad


def _points(tradeoff_or_table):
    """``(candidates, chosen, speeds, title)``: rows ``(algorithm, group, cost, error, fails, speed)``."""
    table = getattr(tradeoff_or_table, "table", tradeoff_or_table)
    cands = getattr(tradeoff_or_table, "candidates", None)
    speeds = list(getattr(tradeoff_or_table, "speeds", None) or
                  [float(c[len("verdict_v"):]) for c in table.columns if c.startswith("verdict_v")])
    title = tradeoff_or_table.title() if hasattr(tradeoff_or_table, "title") else ""
    chosen = []
    for r in table.to_dict("records"):
        if not isinstance(r.get("machine"), str) or not math.isfinite(float(r["cost"])):
            continue   # none keeps up: nothing to draw
        for v in speeds:
            e = float(r[f"max_abs_error_rad_v{v:g}"])
            chosen.append((r["algorithm"], _group(r), float(r["cost"]), e,
                           _fails(e, r.get(f"diverged_v{v:g}", False)), float(v)))
    faint = []
    if cands is not None and len(cands):
        for r in cands.to_dict("records"):
            e = float(r["max_abs_error_rad"])
            faint.append((r["algorithm"], _group(r), float(r["cost"]), e, _fails(e, r["diverged"]), float(r["speed_m_s"])))
    return faint, chosen, speeds, title


def plot_cost_vs_error(tradeoff_or_table, path: str) -> None:
    """Cost (thesis-speed processors) against max |e| (rad, log), one panel per speed, at ``path`` (PNG).

    ``tradeoff_or_table``: a :class:`archsim.experiments.tradeoff.Tradeoff` (its candidates drawn faint,
    its table's machines bold) or its ``table`` alone (the machines only).
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    plt = _pyplot()
    faint, chosen, speeds, title = _points(tradeoff_or_table)
    table = getattr(tradeoff_or_table, "table", tradeoff_or_table)
    algorithms = list(table["algorithm"])
    marker = {a: MARKER_CYCLE[i % len(MARKER_CYCLE)] for i, a in enumerate(algorithms)}
    groups = {r["algorithm"]: _group(r) for r in table.to_dict("records")}
    drawn = [e for *_, e, f, _ in faint + chosen if not f and e > 0]
    low = min(drawn, default=THRESHOLDS.tracks_rad) / 1.6
    band_lo, band_hi = THRESHOLDS.fails_rad * BAND[0], THRESHOLDS.fails_rad * BAND[1]

    def xy(algorithm: str, cost: float, error: float, fails: bool) -> tuple[float, float]:
        if not fails:
            return cost, error
        k = algorithms.index(algorithm) if algorithm in algorithms else 0   # one row of the band per algorithm
        share = (k + 0.5) / max(len(algorithms), 1)
        return cost + BAND_SPREAD * (share - 0.5), band_lo * math.pow(band_hi / band_lo, share)

    fig, axes = plt.subplots(1, len(speeds), figsize=(4.2 * len(speeds) + 3.6, 5.2), sharey=True, squeeze=False)
    costs = [c for _, _, c, *_ in faint + chosen]
    for ax, v in zip(axes[0], speeds):
        for points, bold in ((faint, False), (chosen, True)):
            for a, g, c, e, f, s in points:
                if s != v:
                    continue
                px, py = xy(a, c, e, f)
                ax.scatter([px], [py], marker=marker.get(a, "o"), s=70 if bold else 26,
                           facecolor=GROUP_COLOUR[g] if bold else "none", edgecolor="black" if bold else GROUP_COLOUR[g],
                           linewidths=1.0 if bold else 0.7, alpha=1.0 if bold else 0.45, zorder=3 if bold else 2)
        ax.axhspan(band_lo, band_hi, color="#f2f2f2", zorder=0)
        ax.text(0.01, math.sqrt(band_lo * band_hi), " fails", transform=ax.get_yaxis_transform(), va="center",
                ha="left", fontsize=8, color="#a00000")
        ax.axhline(THRESHOLDS.tracks_rad, color="#2ca02c", ls="--", lw=1)
        ax.axhline(THRESHOLDS.fails_rad, color="#d62728", ls=":", lw=0.8)
        log_y(ax)
        ax.set_ylim(low, band_hi)
        ax.set_yticks([t for t in TICKS_RAD if low <= t <= THRESHOLDS.fails_rad])
        if costs:
            ax.set_xlim(0, max(costs) * 1.08 + 0.5)
        ax.set_title(f"{v:g} m/s", fontsize=9)
        ax.set_xlabel("cost (processors at 25 us; processors x 25 us / unit)", fontsize=8)
        ax.grid(True, which="major", alpha=0.3)
    axes[0][0].set_ylabel("max |e| (rad, log)")
    nowhere = {r["algorithm"] for r in table.to_dict("records") if not isinstance(r.get("machine"), str)
               or not math.isfinite(float(r["cost"]))}
    handles = [Line2D([], [], ls="", marker=marker[a], markerfacecolor=GROUP_COLOUR[groups[a]],
                      markeredgecolor="black", markersize=7,
                      label=a + (": no machine keeps up" if a in nowhere else "")) for a in algorithms]
    handles += [Patch(color=GROUP_COLOUR[g], label=GROUP_LABEL[g]) for g in GROUP_COLOUR]
    handles += [Line2D([], [], ls="", marker="o", markerfacecolor="grey", markeredgecolor="black", markersize=7,
                       label="bold: its cheapest machine"),
                Line2D([], [], ls="", marker="o", markerfacecolor="none", markeredgecolor="grey", markersize=5,
                       label="faint: another machine that keeps up"),
                Line2D([], [], color="#2ca02c", ls="--", label=f"tracks: {THRESHOLDS.tracks_rad:g} rad"),
                Line2D([], [], color="#d62728", ls=":", label=f"fails: > {THRESHOLDS.fails_rad:g} rad"),
                Patch(color="#f2f2f2", label="band: fails or diverged")]
    width = fig.get_figwidth()
    room = 1 - 3.4 / width
    fig.legend(handles=handles, loc="center left", bbox_to_anchor=(room, 0.5), fontsize=7.5, frameon=False)
    head = "Cost against max |e|, every algorithm on every machine that keeps up"
    fig.suptitle(head + ("\n" + title if title else ""), fontsize=9)
    fig.subplots_adjust(left=0.75 / width, right=room - 0.15 / width, top=0.86, bottom=0.12, wspace=0.08)
    _save(fig, path)
    plt.close(fig)
