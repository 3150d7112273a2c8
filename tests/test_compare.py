"""``archsim compare`` on the shipped array and pipeline configs (thesis Sect. 5.3.3, claim T9).

What the command prints and writes is checked against the same comparison
through the Python API (:func:`archsim.experiments.compare.compare`, own store):
the JSON rows, every file of ``--out`` and the data drawn in each plot.
"""

import io
import json

import numpy as np
import pandas as pd
import pytest

from archsim.cli import main
from archsim.experiments.compare import COLUMNS, DEFAULT_SPEEDS, SHOWN, compare
from archsim.report.comparison import TERMINAL_COLUMNS
from archsim.runner.distributed import Executor
from archsim.runner.store import VOLATILE_COLUMNS, ResultStore
from archsim.loop.metrics import THRESHOLDS, VERDICTS
from archsim.loop.run import LoopConfig
from archsim.report.conditions import conditions_line
from archsim.report.tables import STOPPED_ERROR_COLUMNS, cell, flat, row_cells

CONFIGS = ["array_thesis", "pipeline_thesis"]


def _stable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=list(VOLATILE_COLUMNS)).reset_index(drop=True)


def _via_csv(df: pd.DataFrame) -> pd.DataFrame:
    return pd.read_csv(io.StringIO(df.to_csv(index=False)))


def _drawn_error(row) -> float:
    """What the plots draw for a run: max |e|, or the divergence threshold for a run that diverged."""
    return THRESHOLDS.divergence_error_rad if pd.notna(row["diverged_at_s"]) else row["max_abs_error_rad"]


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    """The comparison through the Python API, computed into its own store."""
    store = tmp_path_factory.mktemp("api") / "store"
    df = compare(CONFIGS, store, DEFAULT_SPEEDS, LoopConfig(), Executor(workers=0, progress=False), samples=100)
    assert df.attrs["computed"] == len(CONFIGS) * len(DEFAULT_SPEEDS)
    return df


def test_compare_array_and_pipeline(tmp_path, capsys, figures, api):
    out, store = tmp_path / "out", tmp_path / "store"
    args = ["compare", *CONFIGS, "--workers", "0", "--quiet", "--store", str(store)]
    assert main(args + ["--format", "json", "--out", str(out)]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 10 and list(rows[0]) == list(COLUMNS)
    assert [r["speed_m_s"] for r in rows[:5]] == [1.25, 1.5, 2.5, 3.5, 4.25]
    assert [r["config"] for r in rows] == ["array_thesis"] * 5 + ["pipeline_thesis"] * 5
    expected = json.loads(api[list(COLUMNS)].to_json(orient="records"))
    for rec in expected:  # per-joint values and the scheduled graphs are lists in JSON (stored as JSON text)
        rec["rms_error_rad"], rec["scheduled"] = json.loads(rec["rms_error_rad"]), json.loads(rec["scheduled"])
    assert rows == expected
    assert rows[0]["scheduled"] == ["identifier", "control"] and rows[0]["algorithm"] == "actc/thesis"
    assert [r["lag_mode"] for r in rows[::5]] == ["literal", "literal"]

    # The files of --out hold the rows and values of that table.
    # (CSV and Parquet: per-joint values as columns, the thresholds too; the conditions line in the metadata)
    flat(api).to_parquet(tmp_path / "api.parquet", index=False)  # the same dtypes as read back from a file
    pd.testing.assert_frame_equal(_stable(pd.read_parquet(out / "compare.parquet")),
                                  _stable(pd.read_parquet(tmp_path / "api.parquet")))
    pd.testing.assert_frame_equal(_stable(pd.read_csv(out / "compare.csv")), _stable(_via_csv(flat(api))))
    import pyarrow.parquet as pq

    line = conditions_line(api)
    assert pq.read_schema(out / "compare.parquet").metadata[b"archsim.conditions"].decode() == line
    csv = pd.read_csv(out / "compare.csv")
    assert "rms_error_rad" not in csv.columns and "max_error_j1" not in csv.columns
    for j in range(6):
        assert list(csv[f"rms_error_rad_j{j + 1}"]) == pytest.approx([json.loads(v)[j] for v in api["rms_error_rad"]])
        assert list(csv[f"max_error_rad_j{j + 1}"]) == pytest.approx([json.loads(v)[j] for v in api["max_error_rad"]])
    assert (csv["tracks_limit_rad"] == THRESHOLDS.tracks_rad).all()
    md = (out / "compare.md").read_text().splitlines()
    assert md[0] == line and md[1] == ""
    md = md[2:]
    assert md[0] == "| " + " | ".join(SHOWN) + " |" and len(md) == 2 + len(api)
    for line, row, want in zip(md[2:], api[list(SHOWN)].itertuples(index=False), row_cells(api, list(SHOWN))):
        cells = [c.strip().strip("*") for c in line.strip("|").split("|")]
        assert cells == want
        # the cells are the values; a run that stopped has its error marked with the stop time
        stopped = pd.notna(row.diverged_at_s)
        for c, v, text in zip(SHOWN, row, cells):
            if c in STOPPED_ERROR_COLUMNS and stopped:
                assert text == f"{cell(v, c)} to {row.diverged_at_s:.2f} s"
            else:
                assert text == cell(v, c)

    by = api.set_index(["config", "speed_m_s"])
    arr, pipe = by.loc["array_thesis"], by.loc["pipeline_thesis"]
    # The timings the two schedules hand the loop: the array waits for the fresh
    # Theta (lag 0), the pipeline's two modules give lag 3 (Fig. 5.2).
    assert (arr["lag_samples"] == 0).all() and (pipe["lag_samples"] == 3).all()
    assert len(json.loads(arr["rms_error_rad"].iloc[0])) == 6
    rank = {v: i for i, v in enumerate(VERDICTS)}
    for speed in (3.5, 4.25):
        # T9: the array tracks at least as well as the pipeline at high speed.  Measured
        # with the shipped configs (unit 25 us) and the default identifier: the array is
        # degraded (0.076, 0.107 rad), the pipeline diverges (lag 3 against a gain near 1);
        # docs/sweeps.md has the whole table.
        assert rank[arr.loc[speed, "verdict"]] <= rank[pipe.loc[speed, "verdict"]], speed

    _check_plots(out, figures, api)

    # The terminal table of the same run comes from the store: nothing is recomputed or written.
    parts = ResultStore(store).part_files()
    assert main(args + ["--format", "table"]) == 0
    text = capsys.readouterr().out.splitlines()
    assert ResultStore(store).part_files() == parts
    # The conditions the two share (robot, trajectory, algorithm, lag mode, noise, period...) head it, once.
    assert text[0].startswith("conditions: robot puma600*, trajectory thesis*, speed per row, algorithm actc/thesis")
    assert "noise 0 rad*" in " ".join(text[:3]) and "period 16 ms*" in " ".join(text[:3])
    head = text.index("") + 1
    # one row per configuration, only what differs between them (or is the schedule's)
    shown = ["config", "processors", "unit_us", "latency_ms", "lag", "deadline"]
    assert text[head].split() == shown
    for line, config in zip(text[head + 2: head + 4], CONFIGS):
        r = api[api["config"] == config].iloc[0]
        assert line.split() == [config, str(r["processors"]), cell(r["unit_us"]), cell(r["latency_s"] * 1e3),
                                str(r["lag_samples"]), "yes" if r["deadline_met"] else "no"]
    assert max(len(t) for t in text) <= 120, max(len(t) for t in text)
    # what stopped a run, said once under the grid, with the failures of this table
    notes = [t for t in text if t.startswith(("id T s", "div T s"))]
    want_notes = {"identifier": "id T s", "loop": "div T s"}
    assert sorted(n.split(" = ")[0].strip() for n in notes) == sorted(
        {want_notes[b] for b in api["stopped_by"].dropna()})
    for n in notes:
        assert any(f in n for f in api["failure"].dropna())
    grid = {line.split()[0]: line for line in text[head + 5:] if line and not line.startswith(("id T s", "div T s", "("))}
    for (config, speed), r in by.iterrows():
        code = "id" if r["stopped_by"] == "identifier" else "div"
        want = (f"{code} {r['diverged_at_s']:.2f} s" if pd.notna(r["diverged_at_s"]) else f"{r['max_abs_error_rad']:.3f}")
        assert f"{want} {'FAILS' if r['verdict'] == 'fails' else r['verdict']}" in grid[config], (config, speed)


def _check_plots(out, figures, api) -> None:
    """Each PNG is the picture of the table: the points drawn are the runs' errors, verdicts and latencies;
    each series is named by its configuration and the algorithm it ran."""
    drawn = {(r["config"], r["speed_m_s"]): _drawn_error(r) for _, r in api.iterrows()}
    named = {r["config"]: f"{r['config']} ({r['algorithm']}, {r['lag_mode']})" for _, r in api.iterrows()}

    (ax,) = figures.png(out / "error_vs_speed.png").axes
    lines = {line.get_label(): line for line in ax.get_lines()}
    for config in CONFIGS:  # the line joins the runs that ran to the end; a stopped run is a marker apart
        line = lines[named[config]]
        stopped = [pd.notna(api.set_index(["config", "speed_m_s"]).loc[(config, s), "diverged_at_s"]) for s in DEFAULT_SPEEDS]
        np.testing.assert_array_equal(line.get_xdata(), DEFAULT_SPEEDS)
        np.testing.assert_array_equal(line.get_ydata(), [np.nan if st else drawn[(config, s)]
                                                         for s, st in zip(DEFAULT_SPEEDS, stopped)])
    stops = [y for line in ax.get_lines() if line.get_label().startswith("_") for y in line.get_ydata()]
    assert len(stops) == api["diverged_at_s"].notna().sum() and min(stops) > THRESHOLDS.divergence_error_rad

    ax = figures.png(out / "verdicts.png").axes[0]
    (image,) = ax.get_images()
    ranks = [[VERDICTS.index(api.set_index(["config", "speed_m_s"]).loc[(c, s), "verdict"]) for s in DEFAULT_SPEEDS]
             for c in CONFIGS]
    np.testing.assert_array_equal(np.asarray(image.get_array()), ranks)
    texts = sorted(t.get_text() for t in ax.texts)
    # a stopped run is labelled by what stopped it: its identifier ("id") or the loop diverging ("div")
    want = sorted(("id" if r["stopped_by"] == "identifier" else "div") if pd.notna(r["diverged_at_s"])
                  else f"{r['max_abs_error_rad']:.3f}" for _, r in api.iterrows())
    assert texts == want

    # vs_processors: both have 7 processors, so their series are set apart (array left, pipeline right);
    # a run that stopped is not on the line.
    ax_e, ax_l = figures.png(out / "vs_processors.png").axes
    lines = {line.get_label(): line for line in ax_e.get_lines()}
    shift = {"array_thesis": -0.15, "pipeline_thesis": 0.15}
    for _, r in api.iterrows():
        line = lines[f"speed (m/s) {r['speed_m_s']:g}, {named[r['config']]}"]
        ran = pd.isna(r["diverged_at_s"])
        assert list(line.get_xdata()) == [pytest.approx(r["processors"] + shift[r["config"]])]
        np.testing.assert_array_equal(line.get_ydata(), [drawn[(r["config"], r["speed_m_s"])] if ran else np.nan])
    latency = {line.get_label(): line for line in ax_l.get_lines()}
    for config, grp in api.groupby("config"):
        assert list(latency[named[config]].get_ydata()) == pytest.approx([grp["latency_s"].max() * 1e3])
    assert np.all(np.diff(ax_l.get_xticks()) % 1 == 0)  # integer processor ticks

    # Pareto: a panel per speed; the runs that ran at their error, the stopped ones in the band above
    # 1 rad, and never on the front.
    axes = figures.png(out / "pareto.png").axes
    assert [ax.get_title() for ax in axes] == [f"speed (m/s) {s:g}" for s in DEFAULT_SPEEDS]
    for ax, speed in zip(axes, DEFAULT_SPEEDS):
        runs = api[api["speed_m_s"] == speed]
        points = sorted(tuple(p) for coll in ax.collections for p in coll.get_offsets())
        want = sorted((float(r["processors"]), r["max_abs_error_rad"] if pd.isna(r["diverged_at_s"]) else
                       THRESHOLDS.divergence_error_rad * 1.25) for _, r in runs.iterrows())
        assert np.allclose(points, want, rtol=1e-12, atol=0) and len(points) == len(want)
        (front,) = [line for line in ax.get_lines() if line.get_label() == "Pareto front"]
        ran = runs[runs["diverged_at_s"].isna()]
        assert list(front.get_ydata()) == ([ran["max_abs_error_rad"].min()] if len(ran) else [])
