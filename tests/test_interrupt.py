"""Ctrl-C during a sweep or a comparison: one line, exit 130, no traceback, and a resume to the uninterrupted table.

The command runs in a subprocess of its own process group, and SIGINT goes to
the whole group, as a terminal's Ctrl-C does (so the local Dask workers get it
too).  The tests wait until a few parts are stored, interrupt, then re-run the
same command and compare its table with an uninterrupted run's.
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
from archsim.experiments.store import VOLATILE_COLUMNS, ResultStore

ROOT = Path(__file__).resolve().parent.parent
SWEEP = ["--lag", "0,1", "--speed", "1.25", "--noise", "0.001", "--seed", "0:23"]  # 48 runs
N = 48
PROGRESS = re.compile(r"^(sweep|compare): \d+/\d+ done ")
LINE = re.compile(r"^archsim: interrupted: (\d+) of (\d+) runs saved in (.+); re-run the same command to resume$")


def _stable(df):
    return df.drop(columns=list(VOLATILE_COLUMNS)).reset_index(drop=True)


def _interrupt(cmd: list[str], store: Path, after_parts: int) -> tuple[int, str, int]:
    """Start ``cmd``; once ``after_parts`` parts are stored, SIGINT its process group. (rc, stderr, parts then)."""
    # As from a shell: SIGINT at its default (the test process may have it ignored, which a child would inherit).
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    parts = 0
    try:
        deadline = time.monotonic() + 180
        while proc.poll() is None and time.monotonic() < deadline:
            parts = len(ResultStore(store).part_files())
            if parts >= after_parts:
                break
            time.sleep(0.01)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode, err, parts


def _check(rc: int, err: str, store: Path, total: int) -> int:
    lines = [x for x in err.splitlines() if x.strip() and not PROGRESS.match(x)]  # the progress line is not news
    assert rc == 130, err
    assert len(lines) == 1, err
    m = LINE.match(lines[0])
    assert m, err
    assert int(m[2]) == total and Path(m[3]) == store
    saved = int(m[1])
    assert saved == len(ResultStore(store).keys()) and 0 < saved < total
    assert not any(p.name.startswith(".tmp-") for p in store.iterdir())
    return saved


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
    cmd = [sys.executable, "-m", "archsim.cli", "sweep", *SWEEP, "--workers", workers, "--batch", "1",
           "--format", "none", "--no-plots", "--store", str(store), "--out", str(out)]
    for _ in range(3):  # on a loaded machine a sweep may end before the signal; then again, afresh
        rc, err, parts = _interrupt(cmd, store, after_parts=3)
        if rc != 0:
            break
        for p in store.iterdir():
            p.unlink()
    assert rc != 0, f"the sweep ended before the signal three times (parts seen: {parts})"
    saved = _check(rc, err, store, N)
    assert main(["sweep", *SWEEP, "--workers", "0", "--quiet", "--format", "none", "--no-plots",
                 "--store", str(store), "--out", str(out)]) == 0
    assert f"{N} runs ({N - saved} computed, {saved} from" in capsys.readouterr().err
    pd.testing.assert_frame_equal(_stable(pd.read_parquet(out / "table.parquet")), _stable(uninterrupted))
    stored = ResultStore(store).read()
    assert len(stored) == N and stored["key"].is_unique


def test_sigint_during_compare_one_line_exit_130_then_resume(tmp_path, capsys):
    store = tmp_path / "store"
    args = ["array_thesis", "pipeline_thesis", "--speeds", "1.25:2.5:0.25", "--format", "csv", "--store", str(store)]
    cmd = [sys.executable, "-m", "archsim.cli", "compare", *args, "--workers", "0", "--batch", "1"]
    rc, err, _ = _interrupt(cmd, store, after_parts=2)
    if rc == 0:
        pytest.skip("the comparison ended before the signal (a loaded machine)")
    saved = _check(rc, err, store, 12)
    assert main(["compare", *args, "--workers", "0", "--quiet"]) == 0
    resumed = capsys.readouterr().out
    assert main(["compare", *args, "--workers", "0", "--quiet", "--store", str(tmp_path / "fresh")]) == 0
    assert capsys.readouterr().out == resumed and saved < 12
