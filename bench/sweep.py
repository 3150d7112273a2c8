"""Sweeps at scale, each figure against its target.

Run on its own (``python bench/sweep.py``; ``make bench``).  Prints, asserts nothing.

1. **Throughput**: a sweep of 10^4 runs end to end (jobs built, a fresh
   ``LocalCluster`` of one worker per core started, every run computed and
   stored, the table returned), as runs/s against the *kernel-only limit*:
   runs x per-run kernel time / cores, the per-run time being the median
   ``wall_s`` (the simulation alone) of runs done in this process just before,
   on the same machine under the same load.  Targets: <= 40 s, and scheduling
   overhead < 10 % (efficiency = limit / wall >= 90 %).  On a machine shared
   with other work the wall figures move with the load; the CPU efficiency
   (simulation CPU over the CPU of the submitting process and its workers)
   does not.
2. **Store reads**: the same sweep run again with every result stored (its
   jobs built again, as a re-run of the command does, then ``run_jobs``), at
   each size, against the time computing it took, jobs included (target < 15 %).
3. ``--big``: the same for 10^5 runs (target <= 6 min; takes minutes).
4. A fully stored sweep of 10^5 runs coming back, jobs built included (``--stored``; target: seconds).

Each size uses a fresh temporary store.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import tempfile
import time

from archsim.runner.distributed import Executor, batch_size, run_jobs
from archsim.runner.jobs import run_batch
from archsim.experiments.sweep import parse_grid, sweep_jobs

#: 10^4 runs: 2 lags x 2 speeds x 2500 seeds, with encoder noise so each seed is a different run.
def grid(n: int) -> dict:
    return {"timing.lag_samples": "0,1", "speed_m_s": "1.25,2.5", "plant.noise_rad": "0.001",
            "seed": f"0:{n // 4 - 1}"}


def kernel_s(jobs, sample: int = 60) -> tuple[float, float]:
    """(wall, CPU) seconds of one simulation alone, medians, warm, in this process, over a spread of the jobs."""
    from archsim.loop.run import simulate

    run_batch(jobs[:4])  # numba, trajectories
    step = max(1, len(jobs) // sample)
    walls, cpus = [], []
    for job in jobs[::step][:sample]:
        w0, c0 = time.perf_counter(), time.process_time()
        simulate(job.loop)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus)


def _cpu() -> float:
    """CPU seconds of this process and of its children that ended (the local workers, once the cluster is closed)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def one_size(n: int, cores: int, store_dir: str) -> dict:
    t0 = time.perf_counter()
    jobs = sweep_jobs(parse_grid(grid(n)))
    t_jobs = time.perf_counter() - t0
    per_run, per_run_cpu = kernel_s(jobs)
    executor = Executor(workers=cores, progress=False)
    load = os.getloadavg()[0]
    c0, t0 = _cpu(), time.perf_counter()
    table = run_jobs(jobs, store_dir, executor)
    t_run, cpu_run = time.perf_counter() - t0, _cpu() - c0
    assert table.attrs["computed"] == n
    t0 = time.perf_counter()
    jobs = sweep_jobs(parse_grid(grid(n)))  # a re-run builds its jobs again
    t_again_jobs = time.perf_counter() - t0
    again = run_jobs(jobs, store_dir, executor)
    t_read = time.perf_counter() - t0
    assert again.attrs["reused"] == n
    plots_s = plot_time(again)
    return {"n": n, "plots_s": plots_s, "jobs_s": t_jobs, "run_s": t_run, "read_s": t_read, "again_jobs_s": t_again_jobs,
            "per_run_s": per_run,
            "per_run_cpu_s": per_run_cpu, "cpu_s": cpu_run, "load": load,
            "batch": batch_size(n, executor), "parts": len([f for f in os.listdir(store_dir) if f.startswith("part-")])}


def plot_time(table) -> float:
    """Wall seconds of a sweep's plots (``archsim.report.sweep_plots.plot_all``) of ``table``, warm."""
    from archsim.report.sweep_plots import plot_all
    df = table
    with tempfile.TemporaryDirectory() as out:
        plot_all(df, out)  # matplotlib and its fonts loaded: what a second sweep in a session pays
        t0 = time.perf_counter()
        plot_all(df, out)
        return time.perf_counter() - t0


def report(r: dict, cores: int, wall_target_s: float | None) -> None:
    n = r["n"]
    wall = r["jobs_s"] + r["run_s"]
    limit = n * r["per_run_s"] / cores
    print(f"\n{n} runs ({cores} cores, load average {r['load']:.1f} at the start; batches of {r['batch']}, "
          f"{r['parts']} store parts)")
    print(f"  one simulation alone (median, here, now)         {r['per_run_s'] * 1e3:7.2f} ms wall "
          f"{r['per_run_cpu_s'] * 1e3:7.2f} ms CPU")
    print(f"  kernel-only limit  n x t / cores                 {limit:7.1f} s   {cores / r['per_run_s']:7.1f} runs/s")
    target = f"   target <= {wall_target_s:.0f} s" if wall_target_s else ""
    print(f"  sweep end to end (jobs {r['jobs_s']:.1f} s + run {r['run_s']:.1f} s)   {wall:7.1f} s   "
          f"{n / wall:7.1f} runs/s{target}")
    print(f"  wall efficiency  limit / wall                    {100 * limit / wall:6.1f} %     target >= 90 %")
    sim_cpu = n * r["per_run_cpu_s"]
    print(f"  CPU efficiency  n x CPU per run / CPU of all     {100 * sim_cpu / r['cpu_s']:6.1f} %     "
          f"(driver + workers {r['cpu_s']:.1f} s CPU; overhead {r['cpu_s'] - sim_cpu:.1f} s, target < 10 %)")
    print(f"  jobs built (sweep_jobs)                          {r['jobs_s']:7.2f} s   "
          f"{1e6 * r['jobs_s'] / n:7.1f} us a job")
    print(f"  all stored: run again (jobs {r['again_jobs_s']:.2f} s + run {r['read_s'] - r['again_jobs_s']:.2f} s) "
          f"{r['read_s']:7.2f} s   "
          f"{100 * r['read_s'] / wall:6.1f} % of computing it   target < 15 %")
    print(f"  plots of them (sweep_plots.plot_all)             {r['plots_s']:7.2f} s   target <= 0.5 s")


def stored_read(n: int, store_dir: str) -> None:
    """A fully stored sweep of ``n`` runs coming back: jobs built, keys looked up, rows read, table in job order.

    Computing 10^5 runs takes many minutes, so the store is filled with
    *copies* of 64 computed rows, each under one of the sweep's keys (the
    read path sees n distinct keys in parts of 16,384 rows, as compaction
    leaves them); this times reading only, the rows are not results.
    """
    import pandas as pd

    from archsim.runner.distributed import table_of_batch
    from archsim.runner.compaction import MAX_PART_ROWS
    from archsim.runner.store import ResultStore

    t0 = time.perf_counter()
    jobs = sweep_jobs(parse_grid(grid(n)))
    t_jobs = time.perf_counter() - t0
    real = table_of_batch(jobs[:64]).to_pandas()
    store = ResultStore(store_dir)
    for start in range(0, n, MAX_PART_ROWS):
        chunk = jobs[start:start + MAX_PART_ROWS]
        rows = real.iloc[[i % len(real) for i in range(len(chunk))]].reset_index(drop=True)
        rows["key"] = [j.key for j in chunk]
        store.write_part(pd.DataFrame(rows))
    t0 = time.perf_counter()
    table = run_jobs(jobs, store_dir, Executor(workers=0, progress=False))
    t_read = time.perf_counter() - t0
    assert table.attrs["reused"] == n and len(table) == n
    print(f"\na fully stored sweep of {n} runs ({len(store.part_files())} parts; rows are copies, see stored_read)")
    print(f"  jobs built (sweep_jobs)                          {t_jobs:7.2f} s   {1e6 * t_jobs / n:7.1f} us a job")
    print(f"  run_jobs: keys looked up, rows read, job order   {t_read:7.2f} s")
    print(f"  together                                         {t_jobs + t_read:7.2f} s   target: seconds")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big", action="store_true", help="also 10^5 runs (minutes)")
    ap.add_argument("--sizes", default="100,1000,10000", help="sweep sizes (multiples of 4)")
    ap.add_argument("--stored", type=int, default=100_000, help="size of the fully stored sweep read back (0: none)")
    args = ap.parse_args(argv)
    cores = os.cpu_count() or 1
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()] + ([100_000] if args.big else [])
    print(f"archsim sweeps on {cores} cores (load average now {os.getloadavg()[0]:.1f})")
    targets = {10_000: 40.0, 100_000: 360.0}
    for n in sizes:
        with tempfile.TemporaryDirectory() as store:
            report(one_size(n, cores, store), cores, targets.get(n))
        sys.stdout.flush()
    if args.stored:
        with tempfile.TemporaryDirectory() as store:
            stored_read(args.stored, store)


if __name__ == "__main__":
    main()
