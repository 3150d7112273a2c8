"""The same jobs give the same table in this process, on 1 Dask worker and on 2."""

import logging

import pandas as pd
import pytest

from archsim.runner.distributed import Executor, Progress, run_configs, run_jobs
from archsim.loop.run import LoopConfig
from archsim.runner.store import VOLATILE_COLUMNS, ResultStore
from archsim.experiments.sweep import parse_grid, sweep_jobs
from archsim.loop.timing import Timing

GRID = {"timing.lag_samples": "0,2", "speed_m_s": "1.25,3.5", "plant.noise_rad": "0.001", "seed": "0,1"}  # 8 runs, some diverge


@pytest.fixture(scope="module")
def two_workers():
    """An existing 2-worker cluster, reached by address as with --scheduler."""
    from dask.distributed import LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.ERROR)
    yield cluster.scheduler_address
    cluster.close()


def _stable(df):
    return df.drop(columns=list(VOLATILE_COLUMNS)).reset_index(drop=True)


def test_results_on_1_and_2_workers_are_identical(tmp_path, two_workers):
    jobs = sweep_jobs(parse_grid(GRID))
    serial = run_jobs(jobs, tmp_path / "serial", Executor(workers=0, progress=False))
    one = run_jobs(jobs, tmp_path / "one", Executor(workers=1, batch_size=3, progress=False))
    two = run_jobs(jobs, tmp_path / "two", Executor(scheduler=two_workers, batch_size=1, progress=False))
    assert len(serial) == 8 and serial["verdict"].nunique() > 1
    pd.testing.assert_frame_equal(_stable(one), _stable(serial))
    pd.testing.assert_frame_equal(_stable(two), _stable(serial))
    assert len(ResultStore(tmp_path / "two").part_files()) == 8  # one part per finished batch
    assert len(ResultStore(tmp_path / "one").part_files()) == 3


def test_run_configs_returns_job_order_with_labels_and_computes_only_what_is_missing(tmp_path, two_workers):
    configs = [LoopConfig(speed_m_s=s, timing=Timing(lag_samples=n)) for s in (3.5, 1.25) for n in (1, 0)]
    labels = [{"claim": f"c{i}"} for i in range(len(configs))]
    executor = Executor(scheduler=two_workers, progress=False)
    first = run_configs(configs[:2], tmp_path, executor)
    df = run_configs(configs + configs[:1], tmp_path, executor, labels=labels + [{"claim": "again"}])
    assert df.attrs["computed"] == 2 and df.attrs["reused"] == 2
    assert list(df.columns[:2]) == ["claim", "key"]
    assert list(df["claim"]) == ["c0", "c1", "c2", "c3", "again"]
    assert list(df["speed_m_s"]) == [3.5, 3.5, 1.25, 1.25, 3.5] and list(df["lag_samples"]) == [1, 0, 1, 0, 1]
    pd.testing.assert_frame_equal(_stable(df.iloc[:2].drop(columns="claim")), _stable(first))


def test_progress_line_counts_and_rate(capsys):
    import io

    buf = io.StringIO()
    p = Progress(4, "sweep", stream=buf)
    p.update(2)
    p.update(2)
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("sweep: 2/4 done (50%)") and "sim/s" in lines[0]
    assert lines[-1].startswith("sweep: 4/4 done (100%)")
