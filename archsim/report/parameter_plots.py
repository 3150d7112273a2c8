"""Identified against actual parameters over time (the thesis's Fig. 4.3, 4.4, 4.6), and their relative errors."""

from __future__ import annotations

from archsim.report.plots import _pyplot, _save

RUN_STYLE = {  # label -> (legend text, colour, line style)
    "position.clean": ("RLS, position model (4.31), noise-free", "tab:blue", "--"),
    "position.noisy": ("RLS, position model (4.31), sigma = 0.001 rad", "tab:red", "--"),
    "koivo-guo.clean": ("RLS, Koivo-Guo model (3.7), noise-free", "tab:purple", "--"),
    "mr.noisy": ("model reference, position model, sigma = 0.001 rad", "tab:green", "-."),
    "mr.clean": ("model reference, position model, noise-free", "tab:olive", "-."),
    "known.clean": ("RLS, position model, 2I and I known, noise-free", "tab:cyan", ":"),
    "known.noisy": ("RLS, position model, 2I and I known, sigma = 0.001 rad", "tab:orange", ":"),
}


def _name(key: str, idx) -> str:
    return f"{key}({', '.join(str(i + 1) for i in idx)})"


def plot_parameters(runs: list, elements: list[tuple[str, tuple]], path: str, title: str, ncols: int = 3) -> None:
    """One panel per element (``("P", (1, 3))`` is P(2,4)): the actual value (black) and each run's identified one."""
    plt = _pyplot()
    nrows = -(-len(elements) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 2.6 * nrows + 1.6), sharex=True, squeeze=False)
    for ax, (key, idx) in zip(axes.flat, elements):
        actual = runs[0].actual[key][(slice(None),) + tuple(idx)]
        ax.plot(runs[0].t_s, actual, color="k", lw=1.6, label="actual (the arm's dynamics)")
        lo, hi = actual.min(), actual.max()
        for run in runs:
            text, colour, ls = RUN_STYLE[run.label]
            ident = run.identified[key][(slice(None),) + tuple(idx)]
            ax.plot(run.t_s, ident, color=colour, ls=ls, lw=1.1, label=f"identified: {text}")
        span = max(hi - lo, 0.5 * max(abs(hi), abs(lo)), 1e-9)  # the actual curve's range, with room for the estimate
        ax.set_ylim(lo - span, hi + span)
        ax.set_title(_name(key, idx), fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(elements):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    ncol = len(labels) if len(labels) <= 3 else 2
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=10, y=1 - 0.12 / (2.6 * nrows + 1.6), va="top")
    height = 2.6 * nrows + 1.6
    legend_rows = -(-len(labels) // ncol)
    fig.subplots_adjust(left=0.06, right=0.98, top=1 - 0.85 / height, bottom=(0.75 + 0.2 * legend_rows) / height,
                        hspace=0.35, wspace=0.22)
    _save(fig, path)
    plt.close(fig)


def plot_parameter_errors(runs: list, path: str, title: str) -> None:
    """Relative error ||X_id - X|| / ||X|| over time for X = D, Q, P, one line per run (log scale)."""
    plt = _pyplot()
    keys = ("D", "Q", "P")
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), sharex=True)
    for ax, key in zip(axes, keys):
        for run in runs:
            if key in run.errors:
                text, colour, ls = RUN_STYLE[run.label]
                ax.semilogy(run.t_s, run.errors[key], color=colour, ls=ls, lw=1.1, label=text)
        ax.axhline(0.1, color="k", ls=":", lw=1, label="0.1: the 'tracks' threshold")
        ax.set_title(f"{key}: relative error", fontsize=10)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("||identified - actual|| / ||actual||")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.14, 1, 0.94))
    _save(fig, path)
    plt.close(fig)
