"""Readable plots (issue 11, item 5) on synthetic tables: panels per swept dimension instead of
'worst over', heatmaps that fit a page, stopped runs apart and off Pareto fronts."""

from __future__ import annotations

import numpy as np
import pandas as pd

from archsim.loop.metrics import THRESHOLDS
from archsim.report.sweep_plots import (MAX_HEAT_COLUMNS, facets, pareto_front, plot_error_vs_speed, plot_pareto,
                                        plot_verdict_heatmap, worst)


def _table(speeds, lags=(0, 1), noises=(0.0,), seeds=(0,)):
    rows = []
    for lag in lags:
        for noise in noises:
            for seed in seeds:
                for s in speeds:
                    err = 0.01 * (1 + lag) * s + noise * 10 + 0.001 * seed
                    stop = 0.5 if lag == 1 and s > 3 else None
                    verdict = "fails" if stop or err > 0.2 else ("tracks" if err <= 0.05 else "degraded")
                    rows.append({"lag_samples": lag, "noise_rad": noise, "seed": seed, "speed_m_s": s,
                                 "max_abs_error_rad": err, "diverged_at_s": stop, "verdict": verdict,
                                 "stopped_by": "loop" if stop else None, "robot": "puma600", "trajectory": "thesis",
                                 "algorithm": "actc/kalman", "lag_mode": "compensated", "payload_kg": 0.0,
                                 "model.scale": 1.0, "period_s": 0.016})
    return pd.DataFrame(rows)


def test_a_second_swept_dimension_becomes_panels_not_worst_over(tmp_path, figures):
    df = _table([1.0, 2.0, 3.5], noises=(0.0, 0.001))
    assert facets(df, ["lag_samples", "speed_m_s"]) == (["noise_rad"], [])
    plot_error_vs_speed(df, str(tmp_path / "e.png"))
    fig = figures.png(tmp_path / "e.png")
    assert [ax.get_title() for ax in fig.axes] == ["noise (rad) 0", "noise (rad) 0.001"]
    assert "worst over" not in fig._suptitle.get_text() and "conditions: robot puma600*" in fig._suptitle.get_text()
    # each panel draws its own noise's runs: lag 0 at noise 0.001 is 0.01 rad above noise 0's
    y = [dict((l.get_label(), l.get_ydata()) for l in ax.get_lines())["lag 0"] for ax in fig.axes]
    np.testing.assert_allclose(y[1] - y[0], 0.01)


def test_seeds_are_maximised_over_and_the_title_says_how_many(tmp_path, figures):
    df = _table([1.0, 2.0], seeds=(0, 1, 2))
    assert facets(df, ["lag_samples", "speed_m_s"]) == ([], ["seed"])
    plot_error_vs_speed(df, str(tmp_path / "e.png"))
    fig = figures.png(tmp_path / "e.png")
    assert "(worst over 3 seeds)" in fig._suptitle.get_text()
    (ax,) = fig.axes
    np.testing.assert_allclose(dict((l.get_label(), l.get_ydata()) for l in ax.get_lines())["lag 0"],
                               [0.012, 0.022])  # the worst seed (2)


def test_stopped_runs_are_drawn_apart_above_the_threshold(tmp_path, figures):
    df = _table([1.0, 2.0, 3.5, 4.0])
    plot_error_vs_speed(df, str(tmp_path / "e.png"))
    (ax,) = figures.png(tmp_path / "e.png").axes
    lines = {l.get_label(): l for l in ax.get_lines()}
    np.testing.assert_array_equal(lines["lag 1"].get_xdata(), [1.0, 2.0, 3.5, 4.0])
    assert np.isnan(lines["lag 1"].get_ydata()).tolist() == [False, False, True, True]  # it breaks at the stops
    marks = [l for l in ax.get_lines() if l.get_label().startswith("_") and len(l.get_xdata())]
    assert [list(m.get_xdata()) for m in marks] == [[3.5, 4.0]]
    assert min(marks[0].get_ydata()) > THRESHOLDS.divergence_error_rad


def test_a_heatmap_of_41_speeds_fits_a_page(tmp_path, figures):
    speeds = [round(0.5 + 0.1 * i, 1) for i in range(41)]
    df = _table(speeds, lags=(0, 1, 2, 3))
    plot_verdict_heatmap(df, str(tmp_path / "v.png"))
    fig = figures.png(tmp_path / "v.png")
    assert fig.get_figwidth() <= 12.5  # inches: was 33 (3,990 px at 120 dpi) at 41 speeds
    ax = fig.axes[0]
    (image,) = ax.get_images()
    assert image.get_array().shape == (4, MAX_HEAT_COLUMNS)
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels[0] == "0.5-0.7" and labels[-1].endswith("4.5")
    # each cell is the worst of its bin: lag 3's last bin holds 4.3..4.5 m/s
    assert "(binned: worst of each bin)" in ax.get_xlabel()


def test_few_speeds_are_not_binned(tmp_path, figures):
    plot_verdict_heatmap(_table([1.0, 2.0, 3.0]), str(tmp_path / "v.png"))
    ax = figures.png(tmp_path / "v.png").axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1", "2", "3"]


def test_the_pareto_front_leaves_out_runs_that_stopped():
    pts = pd.DataFrame({"processors": [1.0, 2.0, 7.0, 7.0], "error": [1.0, 0.3, 0.1, 0.5],
                        "diverged": [True, False, False, False]})
    front = pareto_front(pts)
    assert list(front["processors"]) == [2.0, 7.0]  # the diverged uniprocessor is not "the cheapest"
    assert list(pareto_front(pts.drop(columns="diverged"))["processors"]) == [1.0, 2.0, 7.0]


def test_pareto_plot_has_a_panel_per_speed_and_integer_ticks(tmp_path, figures):
    df = _table([1.0, 3.5]).assign(processors=lambda d: 3 + d["lag_samples"], config=lambda d: "c" + d["lag_samples"].astype(str))
    plot_pareto(df, str(tmp_path / "p.png"))
    axes = figures.png(tmp_path / "p.png").axes
    assert [ax.get_title() for ax in axes] == ["speed (m/s) 1", "speed (m/s) 3.5"]
    for ax in axes:
        assert all(float(t).is_integer() for t in ax.get_xticks())
    w = worst(df[df["speed_m_s"] == 3.5], ["config", "processors"])
    (front,) = [l for l in axes[1].get_lines() if l.get_label() == "Pareto front"]
    assert list(front.get_xdata()) == [3.0] and w["diverged"].tolist() == [False, True]
