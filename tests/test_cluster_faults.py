"""Faults on a real Dask cluster: ``dask scheduler`` and ``dask worker`` processes on localhost, killed mid-sweep.

- a worker SIGKILLed mid-sweep: the scheduler gives its batches to the other
  worker, the sweep completes, every row is stored once and the table equals
  the serial (no Dask) table;
- the scheduler SIGKILLed mid-sweep: one line naming the scheduler and what
  is saved, exit code 2, no traceback; the same sweep re-run on a new cluster
  computes only what is missing and ends with the serial table.

``pytest -m slow`` adds workers under nannies killed again and again (each
restarted by its nanny) and a resume after the scheduler was killed twice.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from archsim.cli import main
from archsim.runner.store import VOLATILE_COLUMNS, ResultStore

ROOT = Path(__file__).resolve().parent.parent
DASK = Path(sys.executable).with_name("dask")
GRID = ["--lag", "0,1", "--speed", "1.25", "--noise", "0.001", "--seed", "0:59"]  # 120 runs: long enough (60 batches) to be killed mid-sweep at ~4 ms a run
N = 120
FLAGS = ["--batch", "2", "--format", "none", "--no-plots"]
SUMMARY = re.compile(r"(\d+) runs \((\d+) computed, (\d+) from ")
LOST = re.compile(r"^archsim: error: lost the Dask scheduler (tcp://\S+) mid-run \((\d+) of (\d+) runs saved in (.+)\); "
                  r"start it again \(or drop --scheduler\) and re-run the same command to resume$")
PROGRESS = re.compile(r"^sweep: \d+/\d+ done ")

pytestmark = pytest.mark.skipif(not DASK.exists(), reason="the dask command of this environment is not installed")


def _dask(*args, log: Path) -> subprocess.Popen:
    return subprocess.Popen([str(DASK), *args], stdout=open(log, "w"), stderr=subprocess.STDOUT, cwd=ROOT,
                            start_new_session=True)


class Cluster:
    """A ``dask scheduler`` and ``workers`` ``dask worker`` processes (single-threaded) on localhost."""

    def __init__(self, workdir: Path, workers: int = 2, nanny: bool = False):
        workdir.mkdir(parents=True, exist_ok=True)
        self.workdir = workdir
        sched_file = workdir / "scheduler.json"
        self.scheduler = _dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sched_file), log=workdir / "scheduler.log")
        deadline = time.monotonic() + 60
        while not sched_file.exists() or not sched_file.read_text().strip():
            assert time.monotonic() < deadline and self.scheduler.poll() is None, (workdir / "scheduler.log").read_text()
            time.sleep(0.05)
        time.sleep(0.1)  # the file is written whole, but give it a moment
        self.address = json.loads(sched_file.read_text())["address"]
        self.workers = [_dask("worker", self.address, "--nthreads", "1", "--no-dashboard", "--death-timeout", "30",
                              "--nanny" if nanny else "--no-nanny", log=workdir / f"worker{i}.log")
                        for i in range(workers)]
        from dask.distributed import Client

        with Client(self.address, timeout="30s") as client:
            client.wait_for_workers(workers, timeout=60)

    def worker_pids(self, n: int | None = None) -> list[int]:
        """The pids of the processes that run tasks (the nannies' children when there are nannies).

        With ``n``, first wait until ``n`` workers are up (a nanny restarting one).
        """
        from dask.distributed import Client

        from distributed.comm.core import CommClosedError

        with Client(self.address, timeout="10s") as client:
            for attempt in range(20):  # a worker that just died may still be listed
                if n is not None:
                    client.wait_for_workers(n, timeout=120)
                try:
                    return sorted(client.run(os.getpid).values())
                except (CommClosedError, OSError):
                    time.sleep(0.5)
            raise AssertionError("no stable set of workers")

    def close(self) -> None:
        for proc in [*self.workers, self.scheduler]:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()


def _stable(df):
    return df.drop(columns=list(VOLATILE_COLUMNS)).reset_index(drop=True)


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    base = tmp_path_factory.mktemp("serial")
    assert main(["sweep", *GRID, "--workers", "0", "--quiet", "--format", "none", "--no-plots",
                 "--store", str(base / "store"), "--out", str(base / "out")]) == 0
    return pd.read_parquet(base / "out" / "table.parquet")


def _sweep(address: str, store: Path, out: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "archsim.cli", "sweep", *GRID, *FLAGS, "--scheduler", address,
           "--store", str(store), "--out", str(out)]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            start_new_session=True)


def _wait_parts(proc, store: Path, n: int, timeout: float = 180) -> int:
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        parts = len(ResultStore(store).part_files())
        if parts >= n:
            return parts
        time.sleep(0.01)
    raise AssertionError(f"the sweep stored fewer than {n} parts (rc {proc.poll()})")


def _every_row_once(store: Path, serial) -> None:
    st = ResultStore(store)
    rows = st.read()
    on_disk = sum(pq.read_metadata(p).num_rows for p in st.live_parts())
    assert rows["key"].is_unique and len(rows) == N and on_disk == N, "a simulation stored twice or lost"
    assert set(rows["key"]) == set(serial["key"])


def _done(proc, serial, store: Path, out: Path, computed: int) -> str:
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "Traceback" not in err, err
    m = SUMMARY.search(err)
    assert m and (int(m[1]), int(m[2])) == (N, computed), err
    pd.testing.assert_frame_equal(_stable(pd.read_parquet(out / "table.parquet")), _stable(serial))
    _every_row_once(store, serial)
    return err


def test_a_worker_killed_mid_sweep_the_sweep_completes_every_row_once_equal_to_serial(serial, tmp_path):
    cluster = Cluster(tmp_path / "cluster")
    try:
        victim = cluster.worker_pids()[0]
        store, out = tmp_path / "store", tmp_path / "out"
        proc = _sweep(cluster.address, store, out)
        parts = _wait_parts(proc, store, 3)
        os.kill(victim, signal.SIGKILL)
        _done(proc, serial, store, out, computed=N)
        assert len(ResultStore(store).part_files()) == N // 2 and parts < N // 2  # killed before the end
    finally:
        cluster.close()


def _kill_scheduler_then_resume(serial, tmp_path, kills: int) -> None:
    store, out = tmp_path / "store", tmp_path / "out"
    saved = 0
    for k in range(kills):
        cluster = Cluster(tmp_path / f"cluster{k}")
        try:
            proc = _sweep(cluster.address, store, out)
            _wait_parts(proc, store, len(ResultStore(store).part_files()) + 2)
            os.killpg(cluster.scheduler.pid, signal.SIGKILL)
            _, err = proc.communicate(timeout=120)
        finally:
            cluster.close()
        lines = [x for x in err.splitlines() if x.strip() and not PROGRESS.match(x)]
        assert proc.returncode == 2 and len(lines) == 1, err
        m = LOST.match(lines[0])
        assert m and m[1] == cluster.address and int(m[3]) == N and Path(m[4]) == store, err
        assert int(m[2]) == len(ResultStore(store).keys()) > saved, err
        saved = int(m[2])
        assert saved < N
    cluster = Cluster(tmp_path / "cluster_resume")
    try:
        _done(_sweep(cluster.address, store, out), serial, store, out, computed=N - saved)
    finally:
        cluster.close()


def test_the_scheduler_killed_mid_sweep_one_line_then_a_resume_on_a_new_cluster_completes(serial, tmp_path):
    _kill_scheduler_then_resume(serial, tmp_path, kills=1)


@pytest.mark.slow
def test_the_scheduler_killed_twice_then_resume(serial, tmp_path):
    _kill_scheduler_then_resume(serial, tmp_path, kills=2)


@pytest.mark.slow
def test_workers_under_nannies_killed_again_and_again(serial, tmp_path):
    """Each worker process killed while it runs a batch; its nanny starts a new one, which joins the sweep."""
    cluster = Cluster(tmp_path / "cluster", nanny=True)
    try:
        store, out = tmp_path / "store", tmp_path / "out"
        proc = _sweep(cluster.address, store, out)
        killed = 0
        for target in (3, 7, 11):
            _wait_parts(proc, store, target)
            os.kill(cluster.worker_pids(2)[killed % 2], signal.SIGKILL)
            killed += 1
        _done(proc, serial, store, out, computed=N)
    finally:
        cluster.close()
