"""Simulations per second of a sweep: in this process, and on 1 and 2 local Dask workers.

Run on its own (``python bench/sweep.py``; ``make bench``).  Prints, asserts nothing.

Two figures per executor: *end to end* (a fresh ``LocalCluster`` per run, so
worker start-up, imports and numba cache loading included: what a user waits
for) and *warm* (workers already started and one simulation run on each: the
rate a long sweep settles at).  Each run writes to a fresh temporary store.
"""

from __future__ import annotations

import logging
import os
import sys
import tempfile
import time

from archsim.experiments.distributed import Executor, run_jobs
from archsim.experiments.jobs import make_job, run_batch
from archsim.loop.run import LoopConfig
from archsim.experiments.sweep import parse_grid, sweep_jobs

GRID = {"timing.lag_samples": "0,1", "speed_m_s": "1.25,2.5,3.5,4.25", "plant.noise_rad": "0.001", "seed": "0:15"}


def warm_up_jobs():
    speeds = parse_grid({"speed_m_s": GRID["speed_m_s"]})["speed_m_s"]
    return [make_job(LoopConfig(speed_m_s=s)) for s in speeds]


def timed(jobs, executor) -> float:
    with tempfile.TemporaryDirectory() as store:
        t0 = time.perf_counter()
        run_jobs(jobs, store, executor)
        return time.perf_counter() - t0


def warm_rate(jobs, n_workers: int) -> float:
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        client.run(run_batch, warm_up_jobs())  # every worker: imports, numba, each speed's trajectory
        return len(jobs) / timed(jobs, Executor(scheduler=cluster.scheduler_address, progress=False))


def main() -> None:
    jobs = sweep_jobs(parse_grid(GRID))
    n = len(jobs)
    print(f"sweep of {n} closed loops ({', '.join(f'{k} {v}' for k, v in GRID.items())}); {os.cpu_count()} cores")
    run_batch(warm_up_jobs())  # this process: what a worker's warm-up does
    serial = n / timed(jobs, Executor(workers=0, progress=False))
    print(f"  in this process (warm)      {serial:6.1f} sims/s")
    for workers in (1, 2):
        e2e = n / timed(jobs, Executor(workers=workers, progress=False))
        warm = warm_rate(jobs, workers)
        print(f"  {workers} Dask worker{'s' if workers > 1 else ' '}  end to end {e2e:6.1f} sims/s   warm {warm:6.1f} sims/s")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
