"""Gantt chart of a schedule: processors and buses as rows, tasks as bars (matplotlib at the edge)."""

from __future__ import annotations

from pathlib import Path

_STAGE_COLOURS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3", "#8c8c8c")


def plot_gantt(result, path: str | Path, samples: tuple[int, ...] | None = None) -> Path:
    """Draw samples (default: the first three) of a :class:`ScheduleResult` to a PNG.

    Rows are the plan's resources in their dotted names; bars are coloured by
    stage, labelled with their step when wide enough; dashed lines mark the
    sample instants.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if samples is None:
        samples = tuple(range(min(3, result.samples)))
    tr = result.trace[result.trace["sample"].isin(samples)]
    rows = list(result.plan.resources)
    stages = [st.name for st in result.plan.stages]
    colour = {s: _STAGE_COLOURS[i % len(_STAGE_COLOURS)] for i, s in enumerate(stages)}
    T_ms = result.period_s * 1e3
    t_end = max(float(tr.finish_s.max()) * 1e3 if len(tr) else 0.0, (max(samples) + 1) * T_ms)
    fig, ax = plt.subplots(figsize=(12, 0.45 * len(rows) + 1.6))
    for _, r in tr.iterrows():
        y = rows.index(r.resource)
        x0, w = r.start_s * 1e3, (r.finish_s - r.start_s) * 1e3
        hatch = "//" if r.activity != "compute" else None
        alpha = 0.55 + 0.45 * ((r["sample"] - min(samples)) % 2 == 0)
        ax.barh(y, w, left=x0, height=0.7, color=colour[r.stage], alpha=alpha, edgecolor="black",
                linewidth=0.3, hatch=hatch)
        if w > 0.025 * t_end and r.activity == "compute":
            ax.text(x0 + w / 2, y, f"{r.step}·{r['sample']}", ha="center", va="center", fontsize=6)
    for k in range(min(samples), max(samples) + 2):
        ax.axvline(k * T_ms, color="grey", linestyle="--", linewidth=0.7)
    ax.set_yticks(range(len(rows)), rows, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("time (ms)")
    ax.set_xlim(0, t_end * 1.02)
    ax.set_title(f"{result.plan.name}: samples {', '.join(map(str, samples))} (T = {T_ms:g} ms)", fontsize=10)
    handles = [plt.Rectangle((0, 0), 1, 1, color=colour[s]) for s in stages]
    ax.legend(handles, stages, fontsize=7, loc="upper right", ncol=min(4, len(stages)))
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
