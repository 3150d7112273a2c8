"""Sweep grids, the sweep command's errors and files, and resuming a sweep killed part-way."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from archsim.cli import main
from archsim.errors import ConfigError
from archsim.experiments.store import VOLATILE_COLUMNS, ResultStore
from archsim.experiments.sweep import DIMENSIONS, parse_grid, parse_values, points, sweep_jobs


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
    a = points(parse_grid({"speed": "1,2", "lag": "0:1"}))
    b = points(parse_grid({"lag": "0:1", "speed": "1,2"}))
    assert a == b == [{"lag": 0, "speed": 1.0}, {"lag": 0, "speed": 2.0}, {"lag": 1, "speed": 1.0},
                      {"lag": 1, "speed": 2.0}]
    with pytest.raises(ConfigError, match="temperature"):
        parse_grid({"temperature": "1:2"})


def test_sweep_jobs_set_each_dimension():
    jobs = sweep_jobs(parse_grid({"lag": "2", "id_every": "3", "payload": "5", "noise": "0.001", "seed": "7",
                                  "speed": "2.5", "identifier": "thesis", "id_mode": "period"}))
    (c,) = [j.loop for j in jobs]
    assert (c.timing.lag_samples, c.timing.id_every, c.timing.id_mode) == (2, 3, "period")
    assert (c.payload_kg, c.noise_rad, c.seed, c.speed_m_s, c.identifier) == (5.0, 0.001, 7, 2.5, "thesis")
    arch = sweep_jobs(parse_grid({"processors": "4,6", "unit_us": "10"}), arch="array_thesis")
    assert [j.arch_columns["arch_width"] for j in arch] == [4, 6]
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
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and name in err[0], err
    assert not store.exists() and not out.exists()


SWEEP = ["--lag", "0,1", "--speed", "1.25,2.5", "--noise", "0.001", "--seed", "0:15"]  # 64 runs that do not diverge
N_SWEEP = 64


def test_sweep_writes_table_and_plots_and_reuses_the_store(tmp_path, capsys):
    store, out = tmp_path / "store", tmp_path / "out"
    args = ["sweep", "--lag", "0,2", "--speed", "1.25,3.5", "--workers", "0", "--store", str(store), "--out", str(out)]
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "4 computed" in captured.err and "verdict" in captured.out
    table = pd.read_parquet(out / "table.parquet")
    assert len(table) == 4 and list(table["lag_samples"]) == [0, 0, 2, 2]
    for col in ("key", "config_json", "seed", "archsim_version", "max_error_j6", "rms_error_j1"):
        assert table[col].notna().all(), col
    for png in ("error_vs_speed.png", "verdicts.png"):
        assert (out / png).stat().st_size > 5_000
    assert {"table.csv", "table.md"} <= {p.name for p in out.iterdir()}
    assert main(args + ["--format", "none"]) == 0
    assert "0 computed, 4 from" in capsys.readouterr().err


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
