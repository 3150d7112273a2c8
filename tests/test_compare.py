"""``archsim compare`` on the shipped array and pipeline configs (thesis Sect. 5.3.3, claim T9)."""

import json

import pandas as pd

from archsim.cli import main
from archsim.experiments.compare import COLUMNS
from archsim.loop.metrics import VERDICTS


def test_compare_array_and_pipeline(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["compare", "array_thesis", "pipeline_thesis", "--workers", "0", "--store", str(tmp_path / "store")]
    assert main(args + ["--format", "json", "--out", str(out)]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 10 and list(rows[0]) == list(COLUMNS)
    assert [r["speed_m_s"] for r in rows[:5]] == [1.25, 1.5, 2.5, 3.5, 4.25]
    assert {r["config"] for r in rows} == {"array_thesis", "pipeline_thesis"}
    for name in ("compare.csv", "compare.md", "compare.parquet", "error_vs_speed.png", "verdicts.png",
                 "vs_processors.png", "pareto.png"):
        assert (out / name).stat().st_size > 0, name
    df = pd.read_parquet(out / "compare.parquet")
    assert list(df.columns[: len(COLUMNS)]) == list(COLUMNS)
    assert len(json.loads(df["rms_error_rad"][0])) == 6

    by = df.set_index(["config", "speed_m_s"])
    arr, pipe = by.loc["array_thesis"], by.loc["pipeline_thesis"]
    # The timings the two schedules hand the loop: the array waits for the fresh
    # Theta (lag 0), the pipeline's two modules give lag 3 (Fig. 5.2).
    assert (arr["lag_samples"] == 0).all() and (pipe["lag_samples"] == 3).all()
    rank = {v: i for i, v in enumerate(VERDICTS)}
    for speed in (3.5, 4.25):
        # T9: the array tracks at least as well as the pipeline at high speed.  Measured
        # with the shipped configs (unit 25 us) and the default identifier: the array is
        # degraded (0.076, 0.107 rad), the pipeline diverges (lag 3 against a gain near 1);
        # docs/sweeps.md has the whole table.
        assert rank[arr.loc[speed, "verdict"]] <= rank[pipe.loc[speed, "verdict"]], speed

    # The terminal table of the same run comes from the store (nothing recomputed).
    assert main(args + ["--format", "table"]) == 0
    text = capsys.readouterr().out
    assert "array_thesis" in text and "4.25 m/s" in text and ("FAILS" in text or "tracks" in text)
