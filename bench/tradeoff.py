"""The trade-off of Chapter 3 (archsim.experiments.tradeoff), end to end.

Run on its own (``python bench/tradeoff.py``): every algorithm of the space ``all`` on its cheapest
machine that keeps up at the thesis's unit (25 us, Waknis 1988, Sect. 5.3.1) at 1.25, 2.5 and 4.25 m/s,
with a fresh temporary store.  Prints the Markdown (table and "Where one processor per joint wins and
where it loses") and the wall time, writes ``results/tradeoff/cost_vs_error.png`` and the tables
(``table.csv``, ``candidates.csv``, ``tradeoff.md``).  Asserts nothing; takes a few minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from archsim.experiments.tradeoff import SPEEDS_M_S, UNIT_US, tradeoff
from archsim.report.tradeoff_plot import plot_cost_vs_error
from archsim.runner.distributed import Executor
from archsim.runner.store import ResultStore


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results/tradeoff", help="folder of the plot and tables")
    p.add_argument("--workers", type=int, default=None, help="Dask workers (default one per core; 0 = serial)")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="archsim-tradeoff-") as store_dir:
        result = tradeoff(ResultStore(store_dir), Executor(workers=args.workers), SPEEDS_M_S, UNIT_US)
    wall_s = time.perf_counter() - start
    text = result.markdown()
    sys.stdout.write(text)
    (out / "tradeoff.md").write_text(text)
    result.table.to_csv(out / "table.csv", index=False)
    result.candidates.to_csv(out / "candidates.csv", index=False)
    plot_cost_vs_error(result, str(out / "cost_vs_error.png"))
    sys.stdout.write(f"\n{len(result.table)} algorithms, {result.candidates['config'].nunique()} candidates keep up; "
                     f"wall {wall_s:.0f} s; wrote {out / 'cost_vs_error.png'}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
