"""Plots at the edge: nothing in the engine imports this module (STYLE.md, point 4)."""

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
    fig.savefig(tmp, dpi=120)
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
        ax.set_ylabel("position error (rad)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    s = result.summary()
    head = title or f"{s['controller']} / {s['identifier'] or '-'}: {s['speed_m_s']:.2f} m/s, lag {s['lag_samples']}"
    sub = f"max |e| {s['max_abs_error_rad']:.4f} rad, {s['verdict']}"
    if s["diverged_at_s"] is not None:
        sub += f" (diverged at {s['diverged_at_s']:.2f} s: {s['failure']})"
    axes[0, 0].set_title(f"{head}\n{sub}", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
