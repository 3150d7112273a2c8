"""Ctrl-C during a sweep or a comparison: one line, exit 130, no traceback, and a resume to the uninterrupted table.

The command runs in a subprocess of its own process group, and SIGINT goes to
the whole group, as a terminal's Ctrl-C does (so the local Dask workers get it
too).  It runs through tests/hold_store.py, whose store holds the process still
once a given number of parts is written: the test waits for those parts,
interrupts, and the run is always under way then, with exactly that many runs
saved (no retry, no skip when a fast run ends first).  Then it re-runs the same
command and compares its table with an uninterrupted run's.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from archsim.cli import main
from archsim.runner.store import VOLATILE_COLUMNS, ResultStore

ROOT = Path(__file__).resolve().parent.parent
HOLD = Path(__file__).with_name("hold_store.py")
SWEEP = ["--lag", "0,1", "--speed", "1.25", "--noise", "0.001", "--seed", "0:23"]  # 48 runs
N = 48
PROGRESS = re.compile(r"^(sweep|compare): \d+/\d+ done ")
LINE = re.compile(r"^archsim: interrupted: (\d+) of (\d+) runs saved in (.+); re-run the same command to resume$")


def _stable(df):
    return df.drop(columns=list(VOLATILE_COLUMNS)).reset_index(drop=True)


def _interrupt(args: list[str], store: Path, after_parts: int) -> tuple[int, str]:
    """Run ``archsim ARGS`` held after ``after_parts`` parts (tests/hold_store.py); then SIGINT its process group.

    Returns (exit code, stderr)."""
    cmd = [sys.executable, str(HOLD), str(after_parts), *args]
    # As from a shell: SIGINT at its default (the test process may have it ignored, which a child would inherit).
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 240
        while proc.poll() is None and time.monotonic() < deadline:
            if len(ResultStore(store).part_files()) >= after_parts:
                break
            time.sleep(0.01)
        assert proc.poll() is None, f"the run ended (exit {proc.returncode}) before {after_parts} parts: {proc.stderr.read()}"
        assert len(ResultStore(store).part_files()) == after_parts, "no parts within 240 s"
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode, err


def _check(rc: int, err: str, store: Path, total: int, saved_then: int) -> None:
    lines = [x for x in err.splitlines() if x.strip() and not PROGRESS.match(x)]  # the progress line is not news
    assert rc == 130, err
    assert len(lines) == 1, err
    m = LINE.match(lines[0])
    assert m, err
    assert int(m[2]) == total and Path(m[3]) == store
    assert int(m[1]) == saved_then == len(ResultStore(store).keys()) < total, (err, saved_then)
    assert not any(p.name.startswith(".tmp-") for p in store.iterdir())


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    base = tmp_path_factory.mktemp("uninterrupted")
    assert main(["sweep", *SWEEP, "--workers", "0", "--quiet", "--format", "none", "--no-plots",
                 "--store", str(base / "store"), "--out", str(base / "out")]) == 0
    return pd.read_parquet(base / "out" / "table.parquet")


@pytest.mark.parametrize("workers", ["0", "2"])
def test_sigint_during_a_sweep_one_line_exit_130_and_the_resume_equals_the_uninterrupted_table(
        workers, uninterrupted, tmp_path, capsys):
    store, out = tmp_path / "store", tmp_path / "out"
    args = ["sweep", *SWEEP, "--workers", workers, "--batch", "1", "--format", "none", "--no-plots",
            "--store", str(store), "--out", str(out)]
    saved = 3
    rc, err = _interrupt(args, store, after_parts=saved)
    _check(rc, err, store, N, saved)
    assert main(["sweep", *SWEEP, "--workers", "0", "--quiet", "--format", "none", "--no-plots",
                 "--store", str(store), "--out", str(out)]) == 0
    assert f"{N} runs ({N - saved} computed, {saved} from" in capsys.readouterr().err
    pd.testing.assert_frame_equal(_stable(pd.read_parquet(out / "table.parquet")), _stable(uninterrupted))
    stored = ResultStore(store).read()
    assert len(stored) == N and stored["key"].is_unique


def test_sigint_during_compare_one_line_exit_130_then_resume(tmp_path, capsys):
    store = tmp_path / "store"
    args = ["array_thesis", "pipeline_thesis", "--speeds", "1.25:2.5:0.25", "--format", "csv", "--store", str(store)]
    saved = 2
    rc, err = _interrupt(["compare", *args, "--workers", "0", "--batch", "1"], store, after_parts=saved)
    _check(rc, err, store, 12, saved)
    assert main(["compare", *args, "--workers", "0"]) == 0
    resumed = capsys.readouterr()
    assert f"compare: {12 - saved}/{12 - saved} done (100%)" in resumed.err, resumed.err  # only the rest computed
    assert main(["compare", *args, "--workers", "0", "--quiet", "--store", str(tmp_path / "fresh")]) == 0
    assert capsys.readouterr().out == resumed.out
