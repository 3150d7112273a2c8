"""Wall time of ``archsim reproduce thesis`` (target: under 2 minutes on this machine).

Runs the whole reproduction (T1-T9 with both identifiers, the gain sweep,
figures, report) into a fresh temporary directory and store, so nothing is
reused: once in this process (no Dask) and once on a local Dask cluster of one
worker per core.  Prints; asserts nothing.

    .venv/bin/python bench/reproduce.py
"""

from __future__ import annotations

import os
import tempfile
import time

from archsim.runner.distributed import Executor
from archsim.experiments.reproduce import run_thesis


def timed(executor: Executor) -> tuple[float, dict]:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        doc = run_thesis(tmp, executor=executor)
        return time.perf_counter() - t0, doc


def main() -> None:
    print(f"reproduce thesis, {os.cpu_count()} cores")
    for name, executor in (("in-process", Executor(workers=0, progress=False)),
                         (f"dask, {os.cpu_count()} workers", Executor(workers=None, progress=False))):
        wall, doc = timed(executor)
        agree = sum(e["agrees"] for e in doc["claims"])
        print(f"  {name:<18} {wall:6.1f} s wall for {doc['simulations']} simulations "
              f"({doc['simulations'] / wall:.1f} sim/s end to end); {agree}/{len(doc['claims'])} entries agree")


if __name__ == "__main__":
    main()
