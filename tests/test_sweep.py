"""Sweep grids, the sweep command's errors and files, and resuming a sweep killed part-way."""

import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from archsim.cli import main
from archsim.errors import ConfigError
from archsim.runner.store import VOLATILE_COLUMNS, ResultStore
from archsim.experiments.sweep import dimensions, parse_grid, parse_values, points, sweep_jobs
from archsim.loop.metrics import THRESHOLDS, VERDICTS
from archsim.loop.run import LoopConfig, simulate
from archsim.loop.timing import Timing
from archsim.report.tables import cell

DIMENSIONS = {short: dimensions()[key] for short, key in {
    "lag": "timing.lag_samples", "speed": "speed_m_s", "noise": "plant.noise_rad", "identifier": "identifier",
    "id_every": "timing.id_every", "seed": "seed"}.items()}


def grid(**texts):
    """parse_grid from {key: text}, each as given by its flag."""
    return parse_grid({key: (dimensions()[key].flag, text) for key, text in texts.items()})


def test_ranges_include_both_ends_and_are_exact_decimals():
    assert parse_values("0:8", DIMENSIONS["lag"]) == list(range(9))
    assert parse_values("0:6:2,7", DIMENSIONS["lag"]) == [0, 2, 4, 6, 7]
    speeds = parse_values("0.5:4.5:0.5", DIMENSIONS["speed"])
    assert speeds == [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5]
    assert parse_values("0:0.3:0.1", DIMENSIONS["noise"]) == [0.0, 0.1, 0.2, 0.3]
    assert parse_values("1.25,1.5,1.25", DIMENSIONS["speed"]) == [1.25, 1.5]
    assert parse_values("thesis,kalman", DIMENSIONS["identifier"]) == ["thesis", "kalman"]


@pytest.mark.parametrize("dim, text", [
    ("lag", "5:2"), ("lag", "-1"), ("lag", "1.5"), ("lag", "a:b"), ("lag", "1:2:0"), ("lag", "1::2"),
    ("speed", "0:1"), ("speed", "0:1:0.5"), ("speed", "nan"), ("speed", ""), ("id_every", "0:2"),
    ("identifier", "magic"), ("seed", "0:1e9"),
])
def test_bad_values_name_the_argument(dim, text):
    with pytest.raises(ConfigError) as err:
        parse_values(text, DIMENSIONS[dim])
    assert err.value.key == DIMENSIONS[dim].flag


def test_grid_order_is_fixed_whatever_the_argument_order():
    a = points(grid(speed_m_s="1,2", **{"timing.lag_samples": "0:1"}))
    b = points(grid(**{"timing.lag_samples": "0:1"}, speed_m_s="1,2"))
    assert a == b == [{"timing.lag_samples": 0, "speed_m_s": 1.0}, {"timing.lag_samples": 0, "speed_m_s": 2.0},
                      {"timing.lag_samples": 1, "speed_m_s": 1.0}, {"timing.lag_samples": 1, "speed_m_s": 2.0}]
    with pytest.raises(ConfigError, match="temperature"):
        parse_grid({"temperature": ("--set temperature", "1:2")})


def test_sweep_jobs_set_each_dimension():
    jobs = sweep_jobs(grid(**{"timing.lag_samples": "2", "timing.id_every": "3", "plant.payload_kg": "5",
                              "plant.noise_rad": "0.001", "seed": "7", "speed_m_s": "2.5", "identifier": "thesis",
                              "timing.id_mode": "period"}))
    (c,) = [j.loop for j in jobs]
    assert (c.timing.lag_samples, c.timing.id_every, c.timing.id_mode) == (2, 3, "period")
    assert (c.payload_kg, c.noise_rad, c.seed, c.speed_m_s, c.identifier) == (5.0, 0.001, 7, 2.5, "thesis")
    arch = sweep_jobs(grid(processors="4,6", unit_us="10"), arch="array_thesis")
    assert [j.arch_columns["pes"] for j in arch] == [4, 6]
    assert arch[0].arch_columns["processors"] < arch[1].arch_columns["processors"]
    assert len({j.key for j in arch}) == 2


@pytest.mark.parametrize("args, name", [
    (["--lag", "5:2"], "--lag"),
    (["--speed", "0:1"], "--speed"),
    (["--speed", "1:2", "--lag", "x"], "--lag"),
    (["--processors", "2:4"], "--processors"),
    (["--arch", "array_thesis", "--lag", "1"], "--lag"),
    (["--arch", "pipeline_thesis", "--processors", "2"], "--processors"),
    (["--arch", "no_such_arch", "--speed", "1"], "--arch"),
    (["--lag", "500"], "--lag"),
    (["--lag", "1", "--workers", "-1"], "--workers"),
    (["--lag", "1", "--scheduler", "localhost"], "--scheduler"),
    (["--temperature", "3"], "--temperature"),
])
def test_bad_sweeps_exit_2_with_one_line_and_write_nothing(tmp_path, capsys, args, name):
    store, out = tmp_path / "store", tmp_path / "out"
    engine = [] if "--workers" in args else ["--workers", "0"]
    try:
        code = main(["sweep", *args, *engine, "--store", str(store), "--out", str(out)])
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    got = capsys.readouterr()
    err = got.err.splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("archsim: error: ") and name in err[0], err
    assert got.out == ""
    assert not store.exists() and not out.exists()


SWEEP = ["--lag", "0,1", "--speed", "1.25,2.5", "--noise", "0.001", "--seed", "0:15"]  # 64 runs that do not diverge
N_SWEEP = 64


def test_sweep_writes_table_and_plots_and_reuses_the_store(tmp_path, capsys, figures):
    store, out = tmp_path / "store", tmp_path / "out"
    args = ["sweep", "--lag", "0,2", "--speed", "1.25,3.5", "--workers", "0", "--quiet", "--store", str(store),
            "--out", str(out)]
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "4 runs (4 computed, 0 from" in captured.err and "3 tracks, 1 degraded, 0 fails" in captured.err
    table = pd.read_parquet(out / "table.parquet")
    assert list(table["lag_samples"]) == [0, 0, 2, 2] and list(table["speed_m_s"]) == [1.25, 3.5, 1.25, 3.5]
    for col in ("key", "config_json", "seed", "archsim_version", "max_error_rad_j6", "rms_error_rad_j1"):
        assert table[col].notna().all(), col
    # Each row is the run simulate() gives for that point (the default identifier, lag-compensated:
    # lag 2 still tracks at 1.25 m/s and degrades at 3.5 m/s, docs/algorithms.md "Lag modes").
    for _, row in table.iterrows():
        s = simulate(LoopConfig(speed_m_s=row["speed_m_s"], timing=Timing(lag_samples=int(row["lag_samples"])))).summary()
        assert (row["verdict"], row["max_abs_error_rad"], row["gain_max"]) == (s["verdict"], s["max_abs_error_rad"], s["gain_max"])
        assert (pd.isna(row["diverged_at_s"]), row["failure"] if pd.notna(row["failure"]) else None) == (
            s["diverged_at_s"] is None, s["failure"])
    assert list(table["verdict"]) == ["tracks", "tracks", "tracks", "degraded"]

    # table.csv holds the same rows and values; stdout and table.md the shown columns of them.
    reread = pd.read_csv(out / "table.csv")
    pd.testing.assert_frame_equal(reread, pd.read_csv(io.StringIO(table.to_csv(index=False))))
    shown = ["lag_samples", "speed_m_s", "max_abs_error_rad", "max_abs_error_arm_rad", "max_abs_error_wrist_rad",
             "rms_worst_rad", "gain_max", "gain_bound", "verdict",
             "diverged_at_s", "failure"]
    text = captured.out.splitlines()
    assert text[0].startswith("conditions: robot puma600*") and "noise 0 rad*" in " ".join(text[:3])
    text = text[text.index("") + 1:]  # the conditions line (issue 11), then the table
    # The terminal drops what every row shares (stated once under it) and the stop columns (a stopped run's
    # error says "to T s"; its failure is listed once); the files keep them all.
    varying = [c for c in shown if c not in ("diverged_at_s", "failure")
               and (c in ("max_abs_error_rad", "verdict") or table[c].astype(str).nunique() > 1)]
    assert text[0].split() == varying and len(text) >= 2 + len(table)
    same = [c for c in shown if c not in varying and c not in ("diverged_at_s", "failure")]
    assert not same or text[2 + len(table)].startswith("same in every row: " + same[0])
    md = (out / "table.md").read_text().splitlines()
    assert md[0].startswith("conditions: ") and md[1] == ""
    md = md[2:]
    assert md[0] == "| " + " | ".join(shown) + " |" and len(md) == 2 + len(table)
    for line, md_line, row in zip(text[2:], md[2:], table[shown].itertuples(index=False)):
        cells = [cell(v, c) for c, v in zip(shown, row)]
        assert line.split() == [v for c, v in zip(shown, cells) if c in varying]
        assert [c.strip().strip("*") for c in md_line.strip("|").split("|")] == cells

    # The plots draw those rows: error against speed per lag (a diverged run at the 1 rad
    # threshold) and the verdict of each (lag, speed) cell.
    drawn = np.where(table["diverged_at_s"].notna(), THRESHOLDS.divergence_error_rad, table["max_abs_error_rad"])
    (ax,) = figures.png(out / "error_vs_speed.png", min_bytes=5_000).axes
    lines = {line.get_label(): line for line in ax.get_lines()}
    for i, lag in enumerate((0, 2)):
        np.testing.assert_array_equal(lines[f"lag {lag}"].get_xdata(), [1.25, 3.5])
        np.testing.assert_array_equal(lines[f"lag {lag}"].get_ydata(), drawn[2 * i : 2 * i + 2])
    ax = figures.png(out / "verdicts.png", min_bytes=5_000).axes[0]
    np.testing.assert_array_equal(np.asarray(ax.get_images()[0].get_array()),
                                  np.reshape([VERDICTS.index(v) for v in table["verdict"]], (2, 2)))
    labels = [("id" if b == "identifier" else "div") if pd.notna(d) else f"{e:.3f}"
              for d, e, b in zip(table["diverged_at_s"], table["max_abs_error_rad"], table["stopped_by"])]
    assert sorted(t.get_text() for t in ax.texts) == sorted(labels)
    assert sorted(p.name for p in out.iterdir()) == [".archsim-files.json", "error_vs_speed.png", "table.csv",
                                                     "table.md", "table.parquet", "verdicts.png"]

    # Again: everything from the store, the same table.
    assert main(args + ["--format", "none"]) == 0
    again = capsys.readouterr()
    assert "0 computed, 4 from" in again.err and again.out == ""
    pd.testing.assert_frame_equal(_stable(pd.read_parquet(out / "table.parquet")), _stable(table))


def _stable(df):
    return df.drop(columns=list(VOLATILE_COLUMNS)).reset_index(drop=True)


def _start_and_kill(store: Path, out: Path, log: Path, after_parts: int = 3) -> int:
    """Run the sweep in a subprocess (its own process group) and SIGKILL it once ``after_parts`` parts exist."""
    cmd = [sys.executable, "-m", "archsim.cli", "sweep", *SWEEP, "--workers", "0", "--batch", "1", "--quiet",
           "--format", "none", "--store", str(store), "--out", str(out)]
    with open(log, "w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(ResultStore(store).part_files()) < after_parts and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    return proc.returncode


def test_a_killed_sweep_resumes_to_exactly_the_uninterrupted_rows(tmp_path, capsys):
    # On a loaded machine the sweep may finish between two polls; then try again with a fresh store.
    for attempt in range(3):
        killed_store, out, log = tmp_path / f"killed{attempt}", tmp_path / f"out{attempt}", tmp_path / f"log{attempt}"
        rc = _start_and_kill(killed_store, out, log)
        if rc == -signal.SIGKILL and len(ResultStore(killed_store).keys()) < N_SWEEP:
            break
    assert rc == -signal.SIGKILL, f"the sweep ended (rc {rc}) before the kill: {log.read_text()}"
    done = len(ResultStore(killed_store).keys())
    assert 3 <= done < N_SWEEP

    assert main(["sweep", *SWEEP, "--workers", "0", "--store", str(killed_store), "--out", str(out),
                 "--format", "none", "--no-plots"]) == 0
    assert f"{N_SWEEP - done} computed, {done} from" in capsys.readouterr().err
    resumed = pd.read_parquet(out / "table.parquet")

    fresh_out = tmp_path / "out_fresh"
    assert main(["sweep", *SWEEP, "--workers", "0", "--store", str(tmp_path / "fresh"), "--out", str(fresh_out),
                 "--format", "none", "--no-plots", "--batch", "5"]) == 0
    fresh = pd.read_parquet(fresh_out / "table.parquet")
    assert len(resumed) == N_SWEEP and resumed["key"].is_unique
    pd.testing.assert_frame_equal(_stable(resumed), _stable(fresh))
    stored = ResultStore(killed_store).read()
    assert len(stored) == N_SWEEP and stored["key"].is_unique
