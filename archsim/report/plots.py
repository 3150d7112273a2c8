"""Plots at the edge: nothing in the simulation layers (dynamics, loop, arch, experiments) imports this module."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str) -> None:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + ".tmp" + out.suffix)
    # zlib level 1: a tenth of the default's encoding time for a few per cent more bytes (flat-colour plots)
    fig.savefig(tmp, dpi=120, **({"pil_kwargs": {"compress_level": 1}} if out.suffix.lower() == ".png" else {}))
    tmp.replace(out)


def plot_tracking_error(result, path: str, title: str | None = None) -> None:
    """Per-joint position error over time, first three joints and last three (like thesis Fig. 4.1)."""
    plt = _pyplot()
    err = result.error_rad
    n = err.shape[1]
    groups = [list(range(min(3, n)))] + ([list(range(3, n))] if n > 3 else [])
    fig, axes = plt.subplots(len(groups), 1, figsize=(8, 3.2 * len(groups)), sharex=True, squeeze=False)
    for ax, joints in zip(axes[:, 0], groups):
        for j in joints:
            ax.plot(result.t_s, err[:, j], label=f"joint {j + 1}")
        if result.diverged_at_s is not None:  # the run stopped here: the figure says so, not only the title
            ax.axvline(result.diverged_at_s, color="k", ls=":", lw=1, label=f"stopped at {result.diverged_at_s:.2f} s")
        ax.set_ylabel("position error (rad)")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    s = result.summary()
    head = title or f"{s['controller']} / {s['identifier'] or '-'}: {s['speed_m_s']:.2f} m/s, lag {s['lag_samples']}"
    mode = s["config"].get("lag_mode")
    sub = (f"{mode} lag, " if mode else "") + f"max |e| {s['max_abs_error_rad']:.4f} rad, {s['verdict']}"
    if s["diverged_at_s"] is not None:
        sub += f" (diverged at {s['diverged_at_s']:.2f} s: {s['failure']})"
    from archsim.report.conditions import conditions_line, summary_frame, wrapped

    axes[0, 0].set_title(f"{head}\n{sub}\n{wrapped(conditions_line(summary_frame(s)), 100, indent='')}", fontsize=8)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


VERDICT_COLOURS = {"tracks": "#2ca02c", "degraded": "#ff7f0e", "fails": "#d62728"}


def plot_gain_sweep(sweep, path: str) -> None:
    """Measured identifier gain g (unlagged run) against lag N, verdict of each lagged run as colour, bound drawn over.

    ``sweep``: one row per run with identifier, param, value, speed_m_s, lag, verdict, gain_max.
    """
    from archsim.loop.metrics import lag_gain_bound

    plt = _pyplot()
    panels = sorted({(r.identifier, r.speed_m_s) for r in sweep.itertuples()})
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 4.2), squeeze=False)
    lags = np.arange(1, int(sweep["lag"].max()) + 1)
    fine = np.linspace(1, lags[-1], 200)
    for ax, (ident, speed) in zip(axes[0], panels):
        sub = sweep[(sweep["identifier"] == ident) & (sweep["speed_m_s"] == speed)]
        labels = []  # (text, gain): placed after the loop, pushed apart so close gains do not overlap
        for value, grp in sub.groupby("value"):
            first = grp[grp["lag"] == grp["lag"].min()]
            g = float(first["gain_max"].iloc[0]) if first["gain_max"].notna().any() else np.nan
            for r in grp.itertuples():
                diverged = "diverged_at_s" in grp and np.isfinite(float(r.diverged_at_s)) if r.diverged_at_s is not None else False
                ax.scatter(r.lag, g, color=VERDICT_COLOURS[r.verdict], s=44 if diverged else 36,
                           marker="x" if diverged else "o", zorder=3)
            labels.append((f"{grp['param'].iloc[0]}={value:g}", g))
        ax.plot(fine, [lag_gain_bound(x) for x in fine], color="k", lw=1.2, label="bound 2 sin(pi/(2(2N-1)))")
        ax.set_yscale("log")
        ax.set_xlabel("lag N (samples)")
        ax.set_ylabel("measured gain g (max, unlagged run)")
        ax.set_title(f"{ident}, {speed:g} m/s", fontsize=10)
        ax.set_xlim(0.5, lags[-1] + 2.2)
        ax.grid(alpha=0.3, which="both")
        finite = [(t, g) for t, g in labels if np.isfinite(g) and g > 0]
        order = sorted(range(len(finite)), key=lambda i: finite[i][1])
        lo, hi = ax.get_ylim()
        gap = max(1.15, (hi / lo) ** 0.055)  # labels at least ~5 % of the axis height apart
        last = None
        for i in order:
            text, g = finite[i]
            y = g if last is None else max(g, last * gap)
            last = y
            ax.annotate(text, (lags[-1], g), xytext=(lags[-1] + 0.3, y), fontsize=7, va="center",
                        arrowprops=dict(arrowstyle="-", lw=0.4, color="0.6"))
    for verdict, colour in VERDICT_COLOURS.items():
        axes[0, 0].scatter([], [], color=colour, label=verdict)
    axes[0, 0].scatter([], [], color=VERDICT_COLOURS["fails"], marker="x", label="diverged")
    # below the panels, not over the points
    fig.legend(*axes[0, 0].get_legend_handles_labels(), fontsize=7, loc="lower center", ncol=5)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    _save(fig, path)
    plt.close(fig)
