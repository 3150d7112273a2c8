"""What the sweep and compare plots share: verdict colours, series colours and markers that never run
out, axis labels, and a fixed layout (no ``tight_layout``: it draws the figure once more to measure it,
half of a plot's time)."""

from __future__ import annotations

import numpy as np

from archsim.des.keepup import ALL_VERDICTS, VERDICT as BEHIND

#: A colour per verdict; a machine that cannot keep up (nothing simulated) is grey.
VERDICT_COLOUR = {"tracks": "#2ca02c", "degraded": "#ff9f1c", "fails": "#d62728", BEHIND: "#7f7f7f"}
#: Verdict -> rank, best first (the worst of a group is the largest).
RANK = {v: i for i, v in enumerate(ALL_VERDICTS)}
#: Markers a series cycles through (a colour and a marker together tell 10 x 12 = 120 series apart).
MARKERS = "osD^vP*Xh<>p"
#: Up to this many series take matplotlib's categorical colours; more are spread over a colour map.
CATEGORICAL = 10


def series_colours(keys: list) -> dict:
    """A colour per series key: C0..C9, or for more keys colours spread evenly over ``viridis`` (the keys
    are in order: speeds, lags, unit times), so any number of series gets distinct colours."""
    if len(keys) <= CATEGORICAL:
        return {k: f"C{i}" for i, k in enumerate(keys)}
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    return {k: cmap(x) for k, x in zip(keys, np.linspace(0.0, 0.92, len(keys)))}


def series_markers(keys: list) -> dict:
    """A marker per series key, cycling through :data:`MARKERS`."""
    return {k: MARKERS[i % len(MARKERS)] for i, k in enumerate(keys)}


def layout(fig, room: float, title: str, fontsize: float = 9, left_in: float = 0.75, bottom_in: float = 0.6,
           panel_titles: bool = False) -> None:
    """Place the axes grid: the legend's share ``room`` on the right, the title's lines on top, tick
    labels and axis labels at the left and bottom (sizes in inches, as the fonts are)."""
    w, h = fig.get_figwidth(), fig.get_figheight()
    lines = title.count("\n") + 1
    top_in = lines * fontsize * 1.3 / 72 + 0.15 + (0.25 if panel_titles else 0.0)  # the top row's panel titles
    rows = max((ax.get_subplotspec().get_gridspec().nrows for ax in fig.axes if ax.get_subplotspec()), default=1)
    cols = max((ax.get_subplotspec().get_gridspec().ncols for ax in fig.axes if ax.get_subplotspec()), default=1)
    gap_h = bottom_in + (0.3 if panel_titles else 0.1)
    fig.subplots_adjust(left=left_in / w, right=room - 0.1 / w, top=1 - top_in / h, bottom=bottom_in / h,
                        hspace=gap_h / max((h - top_in - bottom_in) / rows - gap_h, 0.5),
                        wspace=0.25 / max((w * room - left_in) / cols, 0.5) if cols > 1 else 0.2)


def label(column: str) -> str:
    return {"lag_samples": "lag", "speed_m_s": "speed (m/s)", "pes": "PEs", "unit_us": "unit (us)",
            "payload_kg": "payload (kg)", "noise_rad": "noise (rad)", "processors": "processors",
            "model.scale": "model scale", "lag_mode": "lag mode"}.get(column, column)


def sort_key(v):
    return (0, float(v)) if isinstance(v, (int, float, np.integer, np.floating)) else (1, str(v))


def tick(v) -> str:
    if isinstance(v, (float, np.floating)):
        return f"{v:g}"
    return str(v)


def bins(values: list, most: int) -> list[list]:
    """Consecutive values in at most ``most`` bins of (nearly) equal count."""
    if len(values) <= most:
        return [[v] for v in values]
    edges = np.linspace(0, len(values), most + 1).round().astype(int)
    return [values[a:b] for a, b in zip(edges[:-1], edges[1:]) if b > a]


def bin_label(values: list) -> str:
    return tick(values[0]) if len(values) == 1 else f"{tick(values[0])}-{tick(values[-1])}"


def log_y(ax) -> None:
    """A log y axis with plain tick labels (``0.05``, not mathtext ``5 x 10^-2``: mathtext is parsed per
    label, most of a small plot's time); minor ticks labelled only when the axis spans under a decade."""
    from matplotlib.ticker import FuncFormatter

    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))

    def minor(v, _):
        lo, hi = ax.get_ylim()
        return f"{v:g}" if 0 < lo and hi / lo < 10 else ""

    ax.yaxis.set_minor_formatter(FuncFormatter(minor))
