"""Sweeps at scale, each figure against its target (issue 12, items 2 and 4).

Run on its own (``python bench/sweep.py``; ``make bench``).  Prints, asserts nothing.

1. **Throughput**: a sweep of 10^4 runs end to end (jobs built, a fresh
   ``LocalCluster`` of one worker per core started, every run computed and
   stored, the table returned), as runs/s against the *kernel-only limit*:
   runs x per-run kernel time / cores, the per-run time being the median
   ``wall_s`` (the simulation alone) of runs done in this process just before,
   on the same machine under the same load.  Targets: <= 40 s, and scheduling
   overhead < 10 % (efficiency = limit / wall >= 90 %).
2. **Store reads**: the same sweep run again with every result stored, at
   each size, against the time computing it took (target < 15 %).
3. ``--big``: the same for 10^5 runs (target <= 6 min; takes minutes).

Each size uses a fresh temporary store.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

from archsim.experiments.distributed import Executor, batch_size, run_jobs
from archsim.experiments.jobs import run_batch
from archsim.experiments.sweep import parse_grid, sweep_jobs

#: 10^4 runs: 2 lags x 2 speeds x 2500 seeds, with encoder noise so each seed is a different run.
def grid(n: int) -> dict:
    return {"timing.lag_samples": "0,1", "speed_m_s": "1.25,2.5", "plant.noise_rad": "0.001",
            "seed": f"0:{n // 4 - 1}"}


def kernel_s(jobs, sample: int = 60) -> float:
    """Median simulation time of one run (``wall_s``), warm, in this process, over a spread of the jobs."""
    run_batch(jobs[:4])  # numba, trajectories
    step = max(1, len(jobs) // sample)
    rows = run_batch(jobs[::step][:sample])
    return statistics.median(r["wall_s"] for r in rows)


def one_size(n: int, cores: int, store_dir: str) -> dict:
    t0 = time.perf_counter()
    jobs = sweep_jobs(parse_grid(grid(n)))
    t_jobs = time.perf_counter() - t0
    per_run = kernel_s(jobs)
    executor = Executor(workers=cores, progress=False)
    t0 = time.perf_counter()
    table = run_jobs(jobs, store_dir, executor)
    t_run = time.perf_counter() - t0
    assert table.attrs["computed"] == n
    t0 = time.perf_counter()
    again = run_jobs(jobs, store_dir, executor)
    t_read = time.perf_counter() - t0
    assert again.attrs["reused"] == n
    return {"n": n, "jobs_s": t_jobs, "run_s": t_run, "read_s": t_read, "per_run_s": per_run,
            "batch": batch_size(n, executor), "parts": len(os.listdir(store_dir))}


def report(r: dict, cores: int, wall_target_s: float | None) -> None:
    n = r["n"]
    wall = r["jobs_s"] + r["run_s"]
    limit = n * r["per_run_s"] / cores
    eff = limit / wall
    print(f"\n{n} runs ({cores} cores; batches of {r['batch']}, {r['parts']} store parts)")
    print(f"  per-run kernel time (median wall_s here, now)   {r['per_run_s'] * 1e3:7.2f} ms")
    print(f"  kernel-only limit  n x t / cores                 {limit:7.1f} s   {cores / r['per_run_s']:7.1f} runs/s")
    target = f"   target <= {wall_target_s:.0f} s" if wall_target_s else ""
    print(f"  sweep end to end (jobs {r['jobs_s']:.1f} s + run {r['run_s']:.1f} s)   {wall:7.1f} s   "
          f"{n / wall:7.1f} runs/s{target}")
    print(f"  efficiency  limit / wall                         {100 * eff:6.1f} %     target >= 90 % "
          f"(overhead < 10 %)")
    print(f"  all stored: run again                            {r['read_s']:7.2f} s   "
          f"{100 * r['read_s'] / r['run_s']:6.1f} % of computing it   target < 15 %")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big", action="store_true", help="also 10^5 runs (minutes)")
    ap.add_argument("--sizes", default="100,1000,10000", help="sweep sizes (multiples of 4)")
    args = ap.parse_args(argv)
    cores = os.cpu_count() or 1
    sizes = [int(s) for s in args.sizes.split(",")] + ([100_000] if args.big else [])
    print(f"archsim sweeps on {cores} cores (load average now {os.getloadavg()[0]:.1f})")
    targets = {10_000: 40.0, 100_000: 360.0}
    for n in sizes:
        with tempfile.TemporaryDirectory() as store:
            report(one_size(n, cores, store), cores, targets.get(n))
        sys.stdout.flush()


if __name__ == "__main__":
    main()
